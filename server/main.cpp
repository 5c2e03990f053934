// lodsmith-server: the gRPC service with its embedded worker pool.
//   lodsmith-server --listen ADDR --data DIR [--workers N] [--config FILE]
// The config file (TOML/INI, the long flag names as keys) holds defaults; flags override it.
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <signal.h>
#include <sys/statvfs.h>
#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "server/cas.h"
#include "server/data_lock.h"
#include "server/jobs.h"
#include "server/metrics.h"
#include "server/redis_queue.h"
#include "server/service.h"
#include "server/store.h"

namespace fs = std::filesystem;
using namespace lodsmith;
using namespace lodsmith::server;

namespace {

struct Config {
  std::string listen = "127.0.0.1:50051";
  std::string data = "lodsmith-data";
  unsigned workers = 0;
  size_t queue_capacity = 256;
  JobLimitsConfig limits;
  std::string tls_cert, tls_key, tokens_file;
  std::string metrics_listen;
  std::string log_format = "text", log_level = "info";
  double shutdown_grace = 25;
  std::string port_file;
  std::string queue;  // redis://HOST:PORT: tasks go to lodsmith-worker processes
  double queue_patience = 30;
  double retention_hours = 168;  // finished jobs and unreferenced blobs kept this long (0: forever)
  double gc_interval = 600;      // seconds between retention passes
};

// JSON-escapes the log message (for --log-format json).
class JsonMessage : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&, spdlog::memory_buf_t& dest) override {
    for (char c : std::string_view(msg.payload.data(), msg.payload.size())) {
      switch (c) {
        case '"': dest.append(std::string_view("\\\"")); break;
        case '\\': dest.append(std::string_view("\\\\")); break;
        case '\n': dest.append(std::string_view("\\n")); break;
        case '\r': dest.append(std::string_view("\\r")); break;
        case '\t': dest.append(std::string_view("\\t")); break;
        default:
          if (static_cast<unsigned char>(c) < 0x20) {
            char b[8];
            std::snprintf(b, sizeof b, "\\u%04x", c);
            dest.append(std::string_view(b));
          } else {
            dest.push_back(c);
          }
      }
    }
  }
  std::unique_ptr<custom_flag_formatter> clone() const override { return std::make_unique<JsonMessage>(); }
};

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// "token" or "name token" per line; # comments.
StatusOr<std::map<std::string, std::string>> ReadTokens(const std::string& path) {
  std::ifstream in(path);
  if (!in) return NotFound("tokens file " + path + " cannot be read");
  std::map<std::string, std::string> tokens;
  std::string line;
  size_t n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string a, b;
    ls >> a >> b;
    if (a.empty()) continue;
    const std::string token = b.empty() ? a : b, name = b.empty() ? "token" + std::to_string(tokens.size() + 1) : a;
    if (token.size() < 16) return InvalidArgument(path + ":" + std::to_string(n) + ": a token must have at least 16 characters");
    tokens[token] = name;
  }
  if (tokens.empty()) return InvalidArgument("tokens file " + path + " holds no token");
  return tokens;
}

Status Validate(const Config& c) {
  if (c.listen.empty()) return InvalidArgument("--listen is empty");
  if (c.data.empty()) return InvalidArgument("--data is empty");
  if (c.workers > 256) return InvalidArgument("--workers " + std::to_string(c.workers) + " is over 256");
  if (c.queue_capacity < 4 || c.queue_capacity > 1000000) return InvalidArgument("--queue-capacity must be in 4..1000000");
  if (c.limits.max_upload_bytes == 0 || c.limits.max_file_bytes == 0 || c.limits.max_triangles == 0)
    return InvalidArgument("upload, file and triangle limits must be positive");
  if (c.limits.max_grid < 8 || c.limits.max_grid > 1024) return InvalidArgument("--max-grid must be in 8..1024");
  if (c.limits.max_jobs_per_client == 0) return InvalidArgument("--max-jobs-per-client must be at least 1");
  if (c.tls_cert.empty() != c.tls_key.empty()) return InvalidArgument("--tls-cert and --tls-key go together");
  for (const std::string& f : {c.tls_cert, c.tls_key})
    if (!f.empty() && !std::ifstream(f)) return NotFound("cannot read " + f);
  if (c.log_format != "text" && c.log_format != "json") return InvalidArgument("--log-format is text or json");
  if (spdlog::level::from_str(c.log_level) == spdlog::level::off && c.log_level != "off")
    return InvalidArgument("--log-level '" + c.log_level + "' is not trace, debug, info, warn, error or off");
  if (!(c.shutdown_grace >= 0 && c.shutdown_grace <= 300)) return InvalidArgument("--shutdown-grace must be in 0..300 s");
  if (!(c.retention_hours >= 0 && c.retention_hours <= 1e6)) return InvalidArgument("--retention-hours must be in 0..1000000 (0: keep forever)");
  if (!(c.gc_interval >= 0.1 && c.gc_interval <= 86400)) return InvalidArgument("--gc-interval must be in 0.1..86400 s");
  return Status();
}

std::pair<std::string, int> SplitHostPort(const std::string& addr) {
  const size_t colon = addr.rfind(':');
  if (colon == std::string::npos) return {addr, -1};
  try {
    return {addr.substr(0, colon), std::stoi(addr.substr(colon + 1))};
  } catch (...) {
    return {addr, -1};
  }
}

}  // namespace

int main(int argc, char** argv) {
  // Signals are taken by sigwait below: block them before any thread starts.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  Config c;
  CLI::App app{"lodsmith-server: LOD sweeps as a gRPC service (embedded worker pool)"};
  app.set_config("--config", "", "Config file (TOML/INI; keys are the long flag names, e.g. queue-capacity = 64); flags override it");
  app.allow_config_extras(false);  // an unknown key is an error, not silently ignored
  app.add_option("--listen", c.listen, "gRPC address (host:port; port 0 picks a free one)")->capture_default_str();
  app.add_option("--data", c.data, "Data folder: job database, blobs, work files")->capture_default_str();
  app.add_option("--workers", c.workers, "Worker threads (0 = one per core)")->capture_default_str();
  app.add_option("--queue-capacity", c.queue_capacity, "Task slots; a job that does not fit is refused at once")->capture_default_str();
  app.add_option("--max-upload-bytes", c.limits.max_upload_bytes, "Largest upload (serialized bundle)")->capture_default_str();
  app.add_option("--max-file-bytes", c.limits.max_file_bytes, "Largest file inside a bundle")->capture_default_str();
  app.add_option("--max-triangles", c.limits.max_triangles, "Most triangles an asset may have")->capture_default_str();
  app.add_option("--max-grid", c.limits.max_grid, "Largest voxel.grid / score_grid")->capture_default_str();
  app.add_option("--max-texture-size", c.limits.max_texture_size, "Largest baked atlas")->capture_default_str();
  app.add_option("--max-curve-points", c.limits.max_curve_points, "Most curve points per setting")->capture_default_str();
  app.add_option("--max-jobs-per-client", c.limits.max_jobs_per_client, "Queued + running jobs per client")->capture_default_str();
  app.add_option("--tls-cert", c.tls_cert, "PEM server certificate (with --tls-key: TLS on)");
  app.add_option("--tls-key", c.tls_key, "PEM private key");
  app.add_option("--tokens-file", c.tokens_file, "Bearer tokens, one per line ('token' or 'name token'); auth on");
  app.add_option("--metrics-listen", c.metrics_listen, "Prometheus /metrics over HTTP on host:port (empty: off)");
  app.add_option("--log-format", c.log_format, "text | json (one JSON object per line)")->capture_default_str();
  app.add_option("--log-level", c.log_level, "trace | debug | info | warn | error | off")->capture_default_str();
  app.add_option("--shutdown-grace", c.shutdown_grace, "Seconds running tasks get to finish on SIGTERM")->capture_default_str();
  app.add_option("--queue", c.queue, "redis://HOST:PORT: send tasks to lodsmith-worker processes over a Redis stream (default: the embedded pool)");
  app.add_option("--queue-patience", c.queue_patience, "Seconds to keep retrying a lost Redis connection before a job fails")->capture_default_str();
  app.add_option("--retention-hours", c.retention_hours,
                 "Finished jobs are deleted this long after their last update or reuse, then the blobs no job names (0 = keep forever)")
      ->capture_default_str();
  app.add_option("--gc-interval", c.gc_interval, "Seconds between retention passes")->capture_default_str();
  app.add_option("--port-file", c.port_file, "Once serving, write the bound gRPC port (line 1) and metrics port (line 2, 0 = off) to this file");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  if (c.log_format == "json") {
    auto f = std::make_unique<spdlog::pattern_formatter>(spdlog::pattern_time_type::utc);
    f->add_flag<JsonMessage>('*').set_pattern("{\"time\":\"%Y-%m-%dT%H:%M:%S.%eZ\",\"level\":\"%l\",\"msg\":\"%*\"}");
    spdlog::set_formatter(std::move(f));
  } else {
    spdlog::set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ %v");
  }
  auto fail = [](const std::string& m) {
    spdlog::critical("{}", m);
    return 2;
  };
  if (Status st = Validate(c); !st.ok()) return fail("config: " + st.message());
  spdlog::set_level(spdlog::level::from_str(c.log_level));
  ServiceOptions so;
  if (!c.tokens_file.empty()) {
    auto tokens = ReadTokens(c.tokens_file);
    if (!tokens.ok()) return fail("config: " + tokens.status().message());
    so.tokens = std::move(*tokens);
  }
  so.max_upload_bytes = c.limits.max_upload_bytes;
  so.bundle_limits.max_file_bytes = c.limits.max_file_bytes;
  so.bundle_limits.max_triangles = c.limits.max_triangles;

  std::error_code ec;
  fs::create_directories(c.data, ec);
  if (ec) return fail(c.data + ": " + ec.message());
  // Before anything in the folder is touched (the work files below are deleted at start-up).
  auto data_lock = DataLock::Acquire(c.data);
  if (!data_lock.ok()) return fail(data_lock.status().message());
  auto blobs = BlobStore::Open(fs::path(c.data) / "blobs");
  if (!blobs.ok()) return fail(blobs.status().message());
  auto store = JobStore::Open((fs::path(c.data) / "jobs.db").string());
  if (!store.ok()) return fail(store.status().message());
  Metrics metrics;
  JobManager::Options jo;
  jo.work_dir = fs::path(c.data) / "work";
  jo.workers = c.workers;
  jo.queue_capacity = c.queue_capacity;
  jo.limits = c.limits;
  fs::remove_all(jo.work_dir, ec);  // a previous process's unpacked bundles
  std::unique_ptr<RedisStream> queue;
  std::mutex queue_mutex;
  if (!c.queue.empty()) {
    auto addr = ParseRedisUrl(c.queue);
    if (!addr.ok()) return fail("config: " + addr.status().message());
    queue = std::make_unique<RedisStream>(*addr, c.queue_patience);
    if (Status st = queue->EnsureGroup(); !st.ok()) return fail(st.message());
    jo.publish = [&queue, &queue_mutex](const v1::QueuedTask& t) -> Status {
      std::lock_guard<std::mutex> lock(queue_mutex);  // one connection
      return queue->Add(t.SerializeAsString()).status();
    };
    spdlog::info("tasks go to the Redis stream lodsmith:tasks at {}", c.queue);
  }
  JobManager jobs(jo, *blobs, **store, metrics);
  metrics.SetGauges([&jobs, &store, data = c.data] {
    std::map<std::string, double> g;
    // The data folder's file system: a full disk fails jobs as they store their results.
    if (struct statvfs fs; ::statvfs(data.c_str(), &fs) == 0) {
      g["lodsmith_data_free_bytes"] = double(fs.f_bavail) * double(fs.f_frsize);
      g["lodsmith_data_size_bytes"] = double(fs.f_blocks) * double(fs.f_frsize);
    }
    g["lodsmith_queue_depth"] = double(jobs.pool().queued());
    g["lodsmith_tasks_running"] = double(jobs.pool().running());
    g["lodsmith_task_slots_reserved"] = double(jobs.pool().reserved());
    g["lodsmith_workers"] = double(jobs.pool().threads());
    g["lodsmith_jobs_in_memory"] = double(jobs.jobs_in_memory());
    std::map<v1::JobState, size_t> by_state = {{v1::QUEUED, 0}, {v1::RUNNING, 0}, {v1::SUCCEEDED, 0}, {v1::FAILED, 0}, {v1::CANCELLED, 0}};
    if (auto counts = (*store)->CountByState(); counts.ok())
      for (auto [s, n] : *counts) by_state[s] = n;
    for (auto [s, n] : by_state) {
      std::string name = v1::JobState_Name(s);
      for (char& ch : name) ch = char(std::tolower(static_cast<unsigned char>(ch)));
      g["lodsmith_jobs{state=\"" + name + "\"}"] = double(n);
    }
    return g;
  });
  if (Status st = jobs.Recover(); !st.ok()) return fail("recovering jobs: " + st.message());

  Service service(so, jobs, *blobs, metrics);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!c.tls_cert.empty()) {
    grpc::SslServerCredentialsOptions ssl;
    ssl.pem_key_cert_pairs.push_back({ReadText(c.tls_key), ReadText(c.tls_cert)});
    creds = grpc::SslServerCredentials(ssl);
  }
  int port = 0;
  builder.AddListeningPort(c.listen, creds, &port);
  builder.RegisterService(&service);
  builder.SetMaxReceiveMessageSize(8 << 20);  // upload chunks are at most 4 MiB
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (!server || port == 0) return fail("cannot listen on " + c.listen);
  server->GetHealthCheckService()->SetServingStatus(true);

  MetricsServer metrics_server(metrics);
  int metrics_port = 0;
  if (!c.metrics_listen.empty()) {
    auto [host, mport] = SplitHostPort(c.metrics_listen);
    metrics_port = mport < 0 ? -1 : metrics_server.Start(host, mport);
    if (metrics_port < 0) return fail("cannot serve metrics on " + c.metrics_listen);
    spdlog::info("metrics on http://{}:{}/metrics", host, metrics_port);
  }
  const std::string host = c.listen.substr(0, c.listen.rfind(':'));
  spdlog::info("lodsmith-server listening on {}:{} ({}, {} workers, data {}){}", host, port, c.tls_cert.empty() ? "plaintext" : "TLS",
               jobs.pool().threads(), c.data, so.tokens.empty() ? "" : ", bearer-token auth");
  if (!c.port_file.empty()) {
    const std::string tmp = c.port_file + ".tmp";
    std::ofstream(tmp) << port << "\n" << metrics_port << "\n";
    fs::rename(tmp, c.port_file, ec);
  }

  // Retention on its own thread: a pass every --gc-interval seconds until shutdown.
  std::mutex gc_mutex;
  std::condition_variable gc_wake;
  bool gc_stop = false;
  std::thread gc;
  if (c.retention_hours > 0) {
    gc = std::thread([&] {
      std::unique_lock<std::mutex> lock(gc_mutex);
      while (!gc_wake.wait_for(lock, std::chrono::duration<double>(c.gc_interval), [&] { return gc_stop; })) {
        lock.unlock();
        StatusOr<JobManager::GcStats> r = jobs.CollectGarbage(c.retention_hours * 3600);
        if (!r.ok()) {
          spdlog::warn("retention: {}", r.status().message());
        } else if (r->jobs || r->blobs) {
          metrics.jobs_expired += r->jobs, metrics.blobs_expired += r->blobs, metrics.blob_bytes_expired += r->bytes;
          spdlog::info("retention: {} finished jobs and {} blobs ({} bytes) older than {} h deleted", r->jobs, r->blobs, r->bytes, c.retention_hours);
        }
        lock.lock();
      }
    });
  }
  auto stop_gc = [&] {
    {
      std::lock_guard<std::mutex> lock(gc_mutex);
      gc_stop = true;
    }
    gc_wake.notify_all();
    if (gc.joinable()) gc.join();
  };

  int sig = 0;
  sigwait(&signals, &sig);
  stop_gc();
  spdlog::info("{}: draining (health NOT_SERVING, new jobs refused, {:.0f} s for running tasks)", sig == SIGTERM ? "SIGTERM" : "SIGINT",
               c.shutdown_grace);
  server->GetHealthCheckService()->SetServingStatus(false);
  jobs.Drain(c.shutdown_grace);
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  metrics_server.Stop();
  spdlog::info("stopped");
  return 0;
}
