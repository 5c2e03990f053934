#include "client/remote.h"

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <random>
#include <sstream>
#include <thread>

#include "io/bundle.h"
#include "job/job.h"
#include "lodsmith/v1/service.grpc.pb.h"

namespace lodsmith {
namespace {

namespace fs = std::filesystem;
constexpr int kExitFailed = 1, kExitUsage = 2, kExitUnavailable = 3, kExitBusy = 4, kExitInterrupted = 130;
// SubmitJob's trailing metadata on a refusal for the moment (service.proto).
constexpr char kRetryAfterMetadata[] = "lodsmith-retry-after-ms";

std::atomic<bool> g_interrupted{false};
void OnSigint(int) { g_interrupted = true; }

struct Client {
  std::unique_ptr<v1::Lodsmith::Stub> stub;
  std::string token, server;
  void Prepare(grpc::ClientContext* ctx) const {
    if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
  }
};

StatusOr<Client> Connect(const RemoteFlags& f) {
  Client c;
  c.server = f.server;
  if (c.server.empty()) {
    const char* env = std::getenv("LODSMITH_SERVER");
    c.server = env && *env ? env : "127.0.0.1:50051";
  }
  c.token = f.token;
  if (c.token.empty())
    if (const char* env = std::getenv("LODSMITH_TOKEN")) c.token = env;
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!f.tls_ca.empty() || f.tls) {
    grpc::SslCredentialsOptions ssl;
    if (!f.tls_ca.empty()) {
      std::ifstream in(f.tls_ca, std::ios::binary);
      if (!in) return NotFound("--tls-ca " + f.tls_ca + " cannot be read");
      std::ostringstream s;
      s << in.rdbuf();
      ssl.pem_root_certs = s.str();
    }
    creds = grpc::SslCredentials(ssl);
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(8 << 20);
  c.stub = v1::Lodsmith::NewStub(grpc::CreateCustomChannel(c.server, creds, args));
  return c;
}

int Report(const std::string& what, const grpc::Status& st) {
  std::fprintf(stderr, "lodsmith %s: %s (%s)\n", what.c_str(), st.error_message().c_str(),
               st.error_code() == grpc::StatusCode::UNAVAILABLE ? "server unavailable" :
               st.error_code() == grpc::StatusCode::UNAUTHENTICATED ? "unauthenticated: give --token or LODSMITH_TOKEN" :
               st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED ? "over a limit of this server" : "refused");
  return st.error_code() == grpc::StatusCode::UNAVAILABLE ? kExitUnavailable : kExitFailed;
}

std::string RandomId() {
  std::random_device rd;
  char b[33];
  std::snprintf(b, sizeof b, "%08x%08x%08x%08x", rd(), rd(), rd(), rd());
  return b;
}

// Progress bar on stderr (TTY only).
void Bar(const char* what, uint64_t done, uint64_t total) {
  const int width = 30;
  const double f = total ? double(done) / double(total) : 1.0;
  std::fprintf(stderr, "\r%s [", what);
  for (int i = 0; i < width; ++i) std::fputc(i < int(f * width) ? '#' : '.', stderr);
  std::fprintf(stderr, "] %5.1f%% %.1f/%.1f MiB   ", 100 * f, double(done) / 1048576.0, double(total) / 1048576.0);
}

StatusOr<v1::UploadResponse> Upload(const Client& c, const std::string& bytes, bool tty, grpc::Status* rpc) {
  const std::string digest = Sha256Hex(bytes);
  grpc::ClientContext ctx;
  c.Prepare(&ctx);
  v1::UploadResponse response;
  auto writer = c.stub->Upload(&ctx, &response);
  v1::UploadRequest req;
  req.mutable_header()->set_sha256(digest);
  req.mutable_header()->set_size(bytes.size());
  bool ok = writer->Write(req);
  constexpr size_t kChunk = 1u << 20;
  for (size_t off = 0; ok && off < bytes.size(); off += kChunk) {
    req.Clear();
    req.set_chunk(bytes.substr(off, kChunk));
    ok = writer->Write(req);
    if (tty) Bar("upload", std::min(bytes.size(), off + kChunk), bytes.size());
  }
  if (tty) std::fprintf(stderr, "\n");
  writer->WritesDone();
  *rpc = writer->Finish();
  if (!rpc->ok()) return Internal(rpc->error_message());
  return response;
}

std::string StateName(v1::JobState s) {
  std::string n = v1::JobState_Name(s);
  for (char& ch : n) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  return n;
}

// Follows a job's events until a terminal one, reconnecting (with the last sequence number) when
// the stream breaks. `on_event` sees every event exactly once.
struct WatchOutcome {
  bool terminal = false;
  v1::JobEvent last;
  grpc::Status error;
};

WatchOutcome Follow(const Client& c, const std::string& job, uint64_t after, const std::function<void(const v1::JobEvent&)>& on_event) {
  WatchOutcome out;
  int failures = 0;
  while (!g_interrupted) {
    grpc::ClientContext ctx;
    c.Prepare(&ctx);
    v1::WatchJobRequest req;
    req.set_job_id(job);
    req.set_after_sequence(after);
    std::atomic<bool> done{false};
    // Ctrl-C: cancel the blocking read.
    std::thread guard([&] {
      while (!done && !g_interrupted) std::this_thread::sleep_for(std::chrono::milliseconds(50));
      if (g_interrupted) ctx.TryCancel();
    });
    auto reader = c.stub->WatchJob(&ctx, req);
    v1::JobEvent e;
    bool got = false;
    while (reader->Read(&e)) {
      got = true;
      after = e.sequence();
      on_event(e);
      out.last = e;
      if (e.has_finished() || e.has_failed() || e.has_cancelled()) out.terminal = true;
    }
    grpc::Status st = reader->Finish();
    done = true;
    guard.join();
    if (out.terminal || g_interrupted) return out;
    if (st.ok()) continue;
    const bool retry = st.error_code() == grpc::StatusCode::UNAVAILABLE || st.error_code() == grpc::StatusCode::CANCELLED ||
                       st.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED || st.error_code() == grpc::StatusCode::INTERNAL;
    failures = got ? 0 : failures + 1;
    if (!retry || failures > 30) {
      out.error = st;
      return out;
    }
    // The server restarts or the network dropped: back off and resume from `after`.
    std::this_thread::sleep_for(std::chrono::milliseconds(std::min(2000, 100 * (1 << std::min(failures, 5)))));
  }
  return out;
}

int Fetch(const Client& c, const std::string& job, const std::string& dir, std::vector<v1::LodSelected>* selected) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) {
    std::fprintf(stderr, "lodsmith fetch: %s: %s\n", dir.c_str(), ec.message().c_str());
    return kExitFailed;
  }
  grpc::ClientContext ctx;
  c.Prepare(&ctx);
  v1::GetResultRequest req;
  req.set_job_id(job);
  auto reader = c.stub->GetResult(&ctx, req);
  v1::ResultChunk chunk;
  std::string name, sha, data;
  uint64_t size = 0;
  size_t files = 0;
  bool bad = false;
  while (reader->Read(&chunk)) {
    if (!chunk.name().empty()) {
      name = chunk.name(), sha = chunk.sha256(), size = chunk.size();
      data.clear();
      data.reserve(size_t(std::min<uint64_t>(size, 1ull << 30)));
      if (name.find('/') != std::string::npos || name.find("..") != std::string::npos) {
        std::fprintf(stderr, "lodsmith fetch: refusing result file name '%s'\n", name.c_str());
        return kExitFailed;
      }
    }
    if (chunk.offset() != data.size()) bad = true;
    data += chunk.data();
    if (chunk.last()) {
      if (bad || data.size() != size || Sha256Hex(data) != sha) {
        std::fprintf(stderr, "lodsmith fetch: %s arrived corrupted (size or SHA-256 mismatch)\n", name.c_str());
        return kExitFailed;
      }
      if (Status st = WriteFileBytes(fs::path(dir) / name, Bytes(data.begin(), data.end())); !st.ok()) {
        std::fprintf(stderr, "lodsmith fetch: %s\n", st.message().c_str());
        return kExitFailed;
      }
      ++files;
    }
  }
  grpc::Status st = reader->Finish();
  if (!st.ok()) return Report("fetch", st);
  if (selected) {
    grpc::ClientContext gctx;
    c.Prepare(&gctx);
    v1::GetJobRequest g;
    g.set_job_id(job);
    v1::Job j;
    if (c.stub->GetJob(&gctx, g, &j).ok()) selected->assign(j.selected().begin(), j.selected().end());
  }
  std::fprintf(stderr, "fetched %zu files into %s\n", files, dir.c_str());
  return 0;
}

std::string EventLine(const v1::JobEvent& e) {
  std::ostringstream o;
  o << "#" << e.sequence() << " ";
  if (e.has_queued()) o << "queued: " << e.queued().settings() << " settings";
  else if (e.has_requeued()) o << "requeued: " << e.requeued().reason();
  else if (e.has_setting_started()) o << (e.setting_started().ranking() ? "ranking " : "started ") << e.setting_started().label();
  else if (e.has_setting_finished())
    o << (e.setting_finished().skipped() ? "skipped " : e.setting_finished().ranking() ? "ranked " : "finished ") << e.setting_finished().label();
  else if (e.has_candidate_scored()) {
    const v1::Candidate& c = e.candidate_scored();
    char b[160];
    std::snprintf(b, sizeof b, "candidate %s: %llu triangles, score %.6f%s%s", c.label().c_str(), (unsigned long long)c.triangles(), c.score(),
                  c.lod() >= 0 ? (", LOD " + std::to_string(c.lod() + 1)).c_str() : "", c.probe() ? " (probe)" : "");
    o << b;
  } else if (e.has_lod_selected()) {
    const v1::LodSelected& s = e.lod_selected();
    o << "selected LOD " << s.lod() + 1 << ": " << s.label() << ", " << s.triangles() << " triangles, score " << s.score();
  } else if (e.has_finished()) o << "finished: " << e.finished().candidates() << " candidates in " << e.finished().seconds() << " s";
  else if (e.has_failed()) o << "failed: " << e.failed().reason();
  else if (e.has_cancelled()) o << "cancelled: " << e.cancelled().reason();
  return o.str();
}

void PrintJson(const google::protobuf::Message& m) {
  std::string s;
  google::protobuf::util::JsonPrintOptions po;
  (void)google::protobuf::util::MessageToJsonString(m, &s, po);
  std::cout << s << "\n" << std::flush;
}

int ExitFor(const WatchOutcome& w, const char* what) {
  if (g_interrupted) return kExitInterrupted;
  if (!w.terminal) return Report(what, w.error);
  if (w.last.has_failed()) {
    std::fprintf(stderr, "lodsmith %s: job failed: %s\n", what, w.last.failed().reason().c_str());
    return kExitFailed;
  }
  if (w.last.has_cancelled()) {
    std::fprintf(stderr, "lodsmith %s: job cancelled: %s\n", what, w.last.cancelled().reason().c_str());
    return kExitFailed;
  }
  return 0;
}

}  // namespace

int RunSubmit(const SweepFlags& sweep, const ExportOptions& export_flags, const RemoteFlags& remote, const SubmitFlags& submit) {
  auto spec = BuildSpec(sweep, export_flags);
  if (!spec.ok()) {
    std::fprintf(stderr, "lodsmith submit: %s\n", spec.status().message().c_str());
    return kExitUsage;
  }
  auto client = Connect(remote);
  if (!client.ok()) {
    std::fprintf(stderr, "lodsmith submit: %s\n", client.status().message().c_str());
    return kExitUsage;
  }
  auto bundle = PackBundle(sweep.input, JobLimits{});
  if (!bundle.ok()) {
    std::fprintf(stderr, "lodsmith submit: %s\n", bundle.status().message().c_str());
    return kExitFailed;
  }
  const bool tty = isatty(fileno(stderr)) && !remote.json;
  const std::string bytes = bundle->SerializeAsString();
  grpc::Status rpc;
  auto uploaded = Upload(*client, bytes, tty, &rpc);
  if (!uploaded.ok()) return Report("submit (upload)", rpc);
  if (!remote.json)
    std::fprintf(stderr, "uploaded %s: %zu files, %zu bytes%s\n", uploaded->sha256().c_str(), size_t(bundle->files_size()), bytes.size(),
                 uploaded->already_stored() ? " (already stored)" : "");

  v1::SubmitJobRequest req;
  req.set_asset_sha256(uploaded->sha256());
  *req.mutable_spec() = *spec;
  req.set_request_id(submit.request_id.empty() ? RandomId() : submit.request_id);
  req.set_recompute(submit.recompute);
  v1::SubmitJobResponse resp;
  // Idempotent by request id: safe to retry. A server that is not up yet is asked 4 times; one
  // that says it is busy (its queue is full, or this client has its most jobs running) is asked
  // again for up to --retry-busy seconds, from its hint on, backing off 1.5x (at most 30 s).
  const auto first_try = std::chrono::steady_clock::now();
  std::mt19937 jitter{std::random_device{}()};
  for (int attempt = 0, busy_attempt = 0;;) {
    grpc::ClientContext ctx;
    client->Prepare(&ctx);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    grpc::Status st = client->stub->SubmitJob(&ctx, req, &resp);
    if (st.ok()) break;
    if (st.error_code() == grpc::StatusCode::UNAVAILABLE && attempt < 3) {
      std::this_thread::sleep_for(std::chrono::milliseconds(500 << attempt++));
      continue;
    }
    const auto& trailer = ctx.GetServerTrailingMetadata();
    const auto hint = trailer.find(kRetryAfterMetadata);
    if (st.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED || hint == trailer.end()) return Report("submit", st);
    double delay_ms = 1000;
    try {
      delay_ms = std::clamp(std::stod(std::string(hint->second.data(), hint->second.size())), 100.0, 30000.0);
    } catch (const std::exception&) {
    }
    delay_ms = std::min(30000.0, delay_ms * std::pow(1.5, busy_attempt++)) * std::uniform_real_distribution<double>(0.8, 1.2)(jitter);
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - first_try).count();
    if (waited + delay_ms / 1000 > submit.retry_busy) {
      std::fprintf(stderr, "lodsmith submit: %s (server busy: the job was not accepted%s)\n", st.error_message().c_str(),
                   submit.retry_busy > 0 ? ", and --retry-busy has run out" : "; retry later, or give --retry-busy SECONDS to wait for room");
      return kExitBusy;
    }
    std::fprintf(stderr, "lodsmith submit: %s; server busy, retrying in %.1f s\n", st.error_message().c_str(), delay_ms / 1000);
    std::this_thread::sleep_for(std::chrono::milliseconds(int64_t(delay_ms)));
  }
  std::fprintf(stderr, "job %s%s\n", resp.job_id().c_str(), resp.existing() ? " (existing: same request or same asset and spec)" : "");
  if (submit.detach) {
    std::printf("%s\n", resp.job_id().c_str());
    return 0;
  }

  // Ctrl-C cancels the job (use --detach to leave it running).
  struct sigaction sa {};
  sa.sa_handler = OnSigint;
  sigaction(SIGINT, &sa, nullptr);
  const size_t budgets = size_t(spec->lods_size());
  // The live line shows the best candidate per LOD by what ranks them: the score, or the mean
  // surface distance (asked for, or measured unasked: the job fell back to it for an original
  // its score cannot rank).
  std::vector<double> best(budgets, -1);
  std::vector<std::string> best_label(budgets);
  const bool surface_asked = spec->surface_metric();
  bool by_distance = spec->selection_metric() == v1::METRIC_SURFACE;
  size_t scored = 0, settings_done = 0, settings = 0;
  const auto start = std::chrono::steady_clock::now();
  WatchOutcome w = Follow(*client, resp.job_id(), 0, [&](const v1::JobEvent& e) {
    if (remote.json) PrintJson(e);
    if (e.has_queued()) settings = e.queued().settings();
    if (e.has_requeued()) {
      std::fill(best.begin(), best.end(), -1);
      scored = settings_done = 0;
    }
    if (e.has_candidate_scored()) {
      ++scored;
      const v1::Candidate& c = e.candidate_scored();
      if (c.has_surface() && !surface_asked && spec->selection_metric() != v1::METRIC_VOLUME && !by_distance) {
        by_distance = true;
        std::fill(best.begin(), best.end(), -1);
      }
      if (c.lod() >= 0 && size_t(c.lod()) < budgets) {
        const double m = by_distance ? (c.has_surface() ? c.surface().mean_of_diagonal() : -1) : c.score();
        const double cur = best[c.lod()];
        if (m >= 0 && (cur < 0 || (by_distance ? m < cur : m > cur))) best[c.lod()] = m, best_label[c.lod()] = c.label();
      }
    }
    if (e.has_setting_finished() && !e.setting_finished().ranking()) ++settings_done;
    if (remote.json) return;
    if (tty) {
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      std::string line;
      char b[96];
      std::snprintf(b, sizeof b, "\r[%zu/%zu settings, %zu candidates, %.0f s] best:", settings_done, settings, scored, el);
      line = b;
      for (size_t l = 0; l < budgets; ++l) {
        if (best[l] < 0) continue;
        if (by_distance) std::snprintf(b, sizeof b, " LOD%zu d=%.2e (%s)", l + 1, best[l], best_label[l].c_str());
        else std::snprintf(b, sizeof b, " LOD%zu %.4f (%s)", l + 1, best[l], best_label[l].c_str());
        line += b;
      }
      std::fprintf(stderr, "%-110s", line.c_str());
      if (e.has_finished() || e.has_failed() || e.has_cancelled()) std::fprintf(stderr, "\n");
    } else if (!e.has_candidate_scored()) {
      std::fprintf(stderr, "%s\n", EventLine(e).c_str());
    }
  });
  if (g_interrupted) {
    std::fprintf(stderr, "\ninterrupted: cancelling job %s\n", resp.job_id().c_str());
    grpc::ClientContext ctx;
    client->Prepare(&ctx);
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    v1::CancelJobRequest cr;
    cr.set_job_id(resp.job_id());
    v1::Job j;
    grpc::Status st = client->stub->CancelJob(&ctx, cr, &j);
    if (!st.ok()) Report("cancel", st);
    return kExitInterrupted;
  }
  if (int code = ExitFor(w, "submit"); code != 0) return code;
  std::vector<v1::LodSelected> selected;
  if (int code = Fetch(*client, resp.job_id(), sweep.output_dir, &selected); code != 0) return code;
  if (!remote.json) {
    // The import's warnings, from the report the job wrote (skins, dropped textures, ...).
    std::ifstream rf(fs::path(sweep.output_dir) / "report.json");
    const nlohmann::json report = nlohmann::json::parse(rf, nullptr, false);
    if (report.is_object() && report.contains("input") && report["input"].is_object() &&
        report["input"].contains("warnings") && report["input"]["warnings"].is_array())
      for (const auto& warning : report["input"]["warnings"])
        if (warning.is_string())
          std::fprintf(stderr, "lodsmith submit: %s: warning: %s\n", sweep.input.c_str(), warning.get<std::string>().c_str());
    if (w.last.has_finished())
      std::printf("%s: job %s, %llu candidates in %.2f s -> %s/report.json\n", sweep.input.c_str(), resp.job_id().c_str(),
                  (unsigned long long)w.last.finished().candidates(), w.last.finished().seconds(), sweep.output_dir.c_str());
    PrintSelection(selected);
  }
  return 0;
}

int RunWatch(const RemoteFlags& remote, const std::string& job, uint64_t after) {
  auto client = Connect(remote);
  if (!client.ok()) {
    std::fprintf(stderr, "lodsmith watch: %s\n", client.status().message().c_str());
    return kExitUsage;
  }
  struct sigaction sa {};
  sa.sa_handler = OnSigint;  // Ctrl-C stops watching; the job goes on
  sigaction(SIGINT, &sa, nullptr);
  WatchOutcome w = Follow(*client, job, after, [&](const v1::JobEvent& e) {
    if (remote.json) PrintJson(e);
    else std::printf("%s\n", EventLine(e).c_str()), std::fflush(stdout);
  });
  return ExitFor(w, "watch");
}

int RunFetch(const RemoteFlags& remote, const std::string& job, const std::string& dir) {
  auto client = Connect(remote);
  if (!client.ok()) {
    std::fprintf(stderr, "lodsmith fetch: %s\n", client.status().message().c_str());
    return kExitUsage;
  }
  std::vector<v1::LodSelected> selected;
  if (int code = Fetch(*client, job, dir, &selected); code != 0) return code;
  PrintSelection(selected);
  return 0;
}

int RunCancel(const RemoteFlags& remote, const std::string& job) {
  auto client = Connect(remote);
  if (!client.ok()) {
    std::fprintf(stderr, "lodsmith cancel: %s\n", client.status().message().c_str());
    return kExitUsage;
  }
  grpc::ClientContext ctx;
  client->Prepare(&ctx);
  v1::CancelJobRequest req;
  req.set_job_id(job);
  v1::Job j;
  grpc::Status st = client->stub->CancelJob(&ctx, req, &j);
  if (!st.ok()) return Report("cancel", st);
  if (remote.json) PrintJson(j);
  else std::printf("%s %s\n", j.id().c_str(), StateName(j.state()).c_str());
  return 0;
}

int RunJobs(const RemoteFlags& remote, unsigned limit) {
  auto client = Connect(remote);
  if (!client.ok()) {
    std::fprintf(stderr, "lodsmith jobs: %s\n", client.status().message().c_str());
    return kExitUsage;
  }
  grpc::ClientContext ctx;
  client->Prepare(&ctx);
  v1::ListJobsRequest req;
  req.set_limit(limit);
  v1::ListJobsResponse resp;
  grpc::Status st = client->stub->ListJobs(&ctx, req, &resp);
  if (!st.ok()) return Report("jobs", st);
  if (remote.json) {
    for (const v1::Job& j : resp.jobs()) PrintJson(j);
    return 0;
  }
  std::printf("%-22s %-10s %-20s %-14s %9s %11s  %s\n", "job", "state", "created (UTC)", "asset", "settings", "candidates", "error");
  for (const v1::Job& j : resp.jobs()) {
    const time_t t = time_t(j.created_unix_ms() / 1000);
    char when[32];
    std::strftime(when, sizeof when, "%Y-%m-%d %H:%M:%S", std::gmtime(&t));
    std::printf("%-22s %-10s %-20s %-14s %4u/%-4u %11llu  %s\n", j.id().c_str(), StateName(j.state()).c_str(), when,
                j.asset_sha256().substr(0, 12).c_str(), j.settings_done(), j.settings(), (unsigned long long)j.candidates_scored(),
                j.error().c_str());
  }
  return 0;
}

}  // namespace lodsmith
