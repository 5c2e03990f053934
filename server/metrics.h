// Prometheus metrics: counters and task-duration histograms kept here, gauges read at scrape
// time; rendered in the text exposition format (version 0.0.4) and served over HTTP by
// cpp-httplib (GET /metrics).
#pragma once

#include <array>
#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

namespace httplib {
class Server;
}

namespace lodsmith::server {

class Metrics {
 public:
  std::atomic<uint64_t> candidates_scored{0}, uploads{0}, upload_bytes{0}, jobs_submitted{0}, jobs_rejected{0};
  std::atomic<uint64_t> jobs_expired{0}, blobs_expired{0}, blob_bytes_expired{0};  // retention
  // Task wall time by kind ("prepare", "rank", "run", "finish").
  void ObserveTask(const std::string& kind, double seconds);
  // Gauges, sampled when scraped: name -> (help, value); labelled series as name{labels}.
  using Gauges = std::function<std::map<std::string, double>()>;
  void SetGauges(Gauges g);
  std::string Render() const;

 private:
  static constexpr std::array<double, 10> kBuckets{0.01, 0.05, 0.1, 0.5, 1, 2.5, 5, 10, 30, 120};
  struct Histogram {
    std::array<uint64_t, kBuckets.size()> counts{};
    uint64_t count = 0;
    double sum = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::string, Histogram> tasks_;
  Gauges gauges_;
};

// GET /metrics on host:port (port 0: any free port). Returns the bound port, or -1.
class MetricsServer {
 public:
  explicit MetricsServer(const Metrics& metrics);
  ~MetricsServer();
  int Start(const std::string& host, int port);
  void Stop();

 private:
  const Metrics& metrics_;
  std::unique_ptr<httplib::Server> http_;
  std::thread thread_;
};

}  // namespace lodsmith::server
