#include "server/metrics.h"

#include <httplib.h>

#include <charconv>
#include <cstdio>
#include <sstream>

namespace lodsmith::server {

namespace {

// The shortest text that reads back as the same double (an ostream's default 6 digits would
// round a byte count of 270,553,xxx,xxx to 2.70553e+11).
std::string Number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

}  // namespace

void Metrics::ObserveTask(const std::string& kind, double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  Histogram& h = tasks_[kind];
  for (size_t i = 0; i < kBuckets.size(); ++i)
    if (seconds <= kBuckets[i]) ++h.counts[i];
  ++h.count;
  h.sum += seconds;
}

void Metrics::SetGauges(Gauges g) {
  std::lock_guard<std::mutex> lock(mutex_);
  gauges_ = std::move(g);
}

std::string Metrics::Render() const {
  std::ostringstream o;
  auto counter = [&](const char* name, const char* help, uint64_t v) {
    o << "# HELP " << name << " " << help << "\n# TYPE " << name << " counter\n" << name << " " << v << "\n";
  };
  counter("lodsmith_candidates_scored_total", "Candidates scored by the worker pool.", candidates_scored.load());
  counter("lodsmith_uploads_total", "Asset uploads accepted.", uploads.load());
  counter("lodsmith_upload_bytes_total", "Bytes of accepted uploads.", upload_bytes.load());
  counter("lodsmith_jobs_submitted_total", "Jobs accepted by SubmitJob (new or existing).", jobs_submitted.load());
  counter("lodsmith_jobs_rejected_total", "SubmitJob calls refused (full queue, limits).", jobs_rejected.load());
  counter("lodsmith_jobs_expired_total", "Finished jobs deleted by retention.", jobs_expired.load());
  counter("lodsmith_blobs_expired_total", "Blobs deleted by retention.", blobs_expired.load());
  counter("lodsmith_blob_bytes_expired_total", "Bytes of blobs deleted by retention.", blob_bytes_expired.load());
  Gauges g;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    g = gauges_;
    o << "# HELP lodsmith_task_duration_seconds Wall time of pool tasks by kind.\n"
         "# TYPE lodsmith_task_duration_seconds histogram\n";
    for (const auto& [kind, h] : tasks_) {
      for (size_t i = 0; i < kBuckets.size(); ++i)
        o << "lodsmith_task_duration_seconds_bucket{kind=\"" << kind << "\",le=\"" << kBuckets[i] << "\"} " << h.counts[i] << "\n";
      o << "lodsmith_task_duration_seconds_bucket{kind=\"" << kind << "\",le=\"+Inf\"} " << h.count << "\n";
      o << "lodsmith_task_duration_seconds_sum{kind=\"" << kind << "\"} " << Number(h.sum) << "\n";
      o << "lodsmith_task_duration_seconds_count{kind=\"" << kind << "\"} " << h.count << "\n";
    }
  }
  if (g) {
    std::string last;
    for (const auto& [series, value] : g()) {
      const std::string name = series.substr(0, series.find('{'));
      if (name != last) o << "# TYPE " << name << " gauge\n";
      last = name;
      o << series << " " << Number(value) << "\n";
    }
  }
  return o.str();
}

MetricsServer::MetricsServer(const Metrics& metrics) : metrics_(metrics), http_(std::make_unique<httplib::Server>()) {}
MetricsServer::~MetricsServer() { Stop(); }

int MetricsServer::Start(const std::string& host, int port) {
  http_->Get("/metrics", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(metrics_.Render(), "text/plain; version=0.0.4");
  });
  const int bound = port == 0 ? http_->bind_to_any_port(host.c_str()) : (http_->bind_to_port(host.c_str(), port) ? port : -1);
  if (bound < 0) return -1;
  thread_ = std::thread([this] { http_->listen_after_bind(); });
  return bound;
}

void MetricsServer::Stop() {
  if (http_) http_->stop();
  if (thread_.joinable()) thread_.join();
}

}  // namespace lodsmith::server
