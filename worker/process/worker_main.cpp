// lodsmith-worker: a pool process fed by a Redis stream. It takes a task (one setting of one
// job), fetches the job's asset from the server's blob store by digest (cached locally by
// digest), runs the task through the same entry point as the embedded pool (worker/job), stores
// the result in the server's blob store and reports it, then acknowledges the stream entry.
//   lodsmith-worker --queue redis://HOST:PORT --server ADDR [--concurrency N]
// A worker that dies or hangs loses nothing: its entry stays pending and another worker
// reclaims it after --claim-idle-ms (heartbeats keep long tasks claimed); a task delivered more
// than three times (it killed or hung three workers) fails its job instead. SIGTERM drains:
// the running tasks finish, then the process exits.
#include <grpcpp/grpcpp.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "io/image_io.h"
#include "job/job.h"
#include "lodsmith/v1/service.grpc.pb.h"
#include "server/redis_queue.h"

namespace fs = std::filesystem;
using namespace lodsmith;

namespace {

std::atomic<bool> g_draining{false};

struct Config {
  std::string queue, server = "127.0.0.1:50051", token, tls_ca, cache, consumer;
  unsigned concurrency = 1;
  int64_t claim_idle_ms = 30000;
  unsigned max_deliveries = 3;
  double patience = 60;
  uint64_t task_memory_mb = 0;   // per-task address-space limit (0: none); tasks then run in a child process
  uint64_t task_cpu_seconds = 0; // per-task CPU-time limit (0: none)
  size_t cache_assets = 8;       // assets kept in the cache folder
};

class Server {
 public:
  explicit Server(const Config& c) : token_(c.token) {
    std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
    if (!c.tls_ca.empty()) {
      grpc::SslCredentialsOptions ssl;
      std::ifstream in(c.tls_ca);
      std::ostringstream s;
      s << in.rdbuf();
      ssl.pem_root_certs = s.str();
      creds = grpc::SslCredentials(ssl);
    }
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(8 << 20);
    stub_ = v1::Lodsmith::NewStub(grpc::CreateCustomChannel(c.server, creds, args));
  }
  void Prepare(grpc::ClientContext* ctx, int seconds = 60) const {
    if (!token_.empty()) ctx->AddMetadata("authorization", "Bearer " + token_);
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(seconds));
  }
  // Retries while the server is unavailable (it may be restarting), up to `patience` seconds.
  template <typename F>
  grpc::Status Retry(double patience, F call) const {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(patience);
    int backoff = 100;
    for (;;) {
      grpc::Status st = call();
      if (st.ok() || st.error_code() != grpc::StatusCode::UNAVAILABLE || std::chrono::steady_clock::now() > deadline) return st;
      std::this_thread::sleep_for(std::chrono::milliseconds(backoff));
      backoff = std::min(2000, backoff * 2);
    }
  }
  StatusOr<std::string> GetBlob(const std::string& digest, double patience) const {
    std::string data;
    grpc::Status st = Retry(patience, [&] {
      data.clear();
      grpc::ClientContext ctx;
      Prepare(&ctx, 600);
      v1::GetBlobRequest req;
      req.set_sha256(digest);
      auto reader = stub_->GetBlob(&ctx, req);
      v1::BlobChunk chunk;
      while (reader->Read(&chunk)) data += chunk.data();
      return reader->Finish();
    });
    if (!st.ok()) return IoError("GetBlob " + digest + ": " + st.error_message());
    if (Sha256Hex(data) != digest) return IoError("GetBlob " + digest + ": the bytes do not match the digest");
    return data;
  }
  StatusOr<std::string> PutBlob(const std::string& bytes, double patience) const {
    v1::UploadResponse resp;
    grpc::Status st = Retry(patience, [&] {
      grpc::ClientContext ctx;
      Prepare(&ctx, 600);
      auto w = stub_->PutBlob(&ctx, &resp);
      v1::UploadRequest r;
      r.mutable_header()->set_sha256(Sha256Hex(bytes));
      r.mutable_header()->set_size(bytes.size());
      bool ok = w->Write(r);
      for (size_t off = 0; ok && off < bytes.size(); off += 1 << 20) {
        r.Clear();
        r.set_chunk(bytes.substr(off, 1 << 20));
        ok = w->Write(r);
      }
      w->WritesDone();
      return w->Finish();
    });
    if (!st.ok()) return IoError("PutBlob: " + st.error_message());
    return resp.sha256();
  }
  StatusOr<v1::TaskReportResponse> Report(const v1::TaskReport& report, double patience) const {
    v1::TaskReportResponse resp;
    grpc::Status st = Retry(patience, [&] {
      grpc::ClientContext ctx;
      Prepare(&ctx);
      return stub_->ReportTask(&ctx, report, &resp);
    });
    if (!st.ok()) return IoError("ReportTask: " + st.error_message());
    return resp;
  }
  // The job's state and attempt (nullopt when the server cannot say).
  std::optional<v1::Job> GetJob(const std::string& id) const {
    grpc::ClientContext ctx;
    Prepare(&ctx, 5);
    v1::GetJobRequest req;
    req.set_job_id(id);
    v1::Job j;
    if (!stub_->GetJob(&ctx, req, &j).ok()) return std::nullopt;
    return j;
  }

 private:
  std::string token_;
  std::unique_ptr<v1::Lodsmith::Stub> stub_;
};

bool Terminal(v1::JobState s) { return s == v1::SUCCEEDED || s == v1::FAILED || s == v1::CANCELLED; }

// One consumer: its own Redis connection, its own job context (reused while tasks of the same
// job attempt keep coming).
class Consumer {
 public:
  Consumer(const Config& c, const Server& server, server::RedisAddress addr, std::string name)
      : c_(c), server_(server), queue_(addr, c.patience), beat_queue_(addr, c.patience), name_(std::move(name)) {}

  void Loop() {
    while (!g_draining) {
      auto entry = queue_.ClaimStale(name_, c_.claim_idle_ms);
      if (entry.ok() && !*entry) entry = queue_.ReadNew(name_, 1000);
      if (!entry.ok()) {
        spdlog::warn("{}: {}", name_, entry.status().message());
        std::this_thread::sleep_for(std::chrono::seconds(1));
        continue;
      }
      if (!*entry) continue;
      Handle(**entry);
    }
  }

 private:
  void Handle(const server::RedisStream::Entry& e) {
    v1::QueuedTask task;
    if (!task.ParseFromString(e.payload)) {
      spdlog::error("{}: entry {} is not a lodsmith.v1.QueuedTask; dropped", name_, e.id);
      (void)queue_.Ack(e.id);
      return;
    }
    const std::string what = "job " + task.job_id() + " setting '" + task.label() + "'" + (task.ranking() ? " (ranking)" : "");
    v1::TaskReport report;
    report.set_job_id(task.job_id());
    report.set_attempt(task.attempt());
    report.set_setting(task.setting());
    report.set_ranking(task.ranking());
    report.set_worker(name_);
    if (e.deliveries > c_.max_deliveries) {
      // Delivered again after killing (or hanging) its workers every time: fail the job.
      report.set_error("task '" + task.label() + "' of asset " + task.asset_sha256() + " crashed or hung its worker " +
                       std::to_string(e.deliveries - 1) + " times; giving up");
      spdlog::error("{}: {}: {}", name_, what, report.error());
      (void)server_.Report(report, c_.patience);
      (void)queue_.Ack(e.id);
      return;
    }
    std::optional<v1::Job> job = server_.GetJob(task.job_id());
    if (job && (Terminal(job->state()) || job->attempts() != task.attempt())) {
      (void)queue_.Ack(e.id);  // finished, cancelled or restarted meanwhile
      return;
    }
    if (const char* poison = std::getenv("LODSMITH_TEST_POISON_ASSET"); poison && task.asset_sha256() == poison) {
      spdlog::critical("{}: LODSMITH_TEST_POISON_ASSET matches; crashing on purpose (tests only)", name_);
      std::abort();
    }
    spdlog::info("{}: {} (delivery {})", name_, what, e.deliveries);
    v1::TaskReport started = report;
    started.set_started(true);
    (void)server_.Report(started, c_.patience);

    // Heartbeat: keep the entry claimed and poll the job for cancellation.
    std::atomic<bool> cancelled{false}, reclaimed{false}, done{false};
    std::mutex m;
    std::condition_variable cv;
    std::thread beat([&] {
      std::unique_lock<std::mutex> lock(m);
      const auto period = std::chrono::milliseconds(std::max<int64_t>(100, c_.claim_idle_ms / 4));
      while (!done) {
        cv.wait_for(lock, period);
        if (done) break;
        auto mine = beat_queue_.Touch(name_, e.id);
        if (mine.ok() && !*mine) reclaimed = true, cancelled = true;  // another worker has it now
        if (auto j = server_.GetJob(task.job_id()); j && (Terminal(j->state()) || j->attempts() != task.attempt())) cancelled = true;
      }
    });
    Status st = Run(task, &cancelled, &report);
    {
      std::lock_guard<std::mutex> lock(m);
      done = true;
    }
    cv.notify_all();
    beat.join();
    if (reclaimed) {  // the entry is another worker's now: leave its acknowledgement to it
      spdlog::info("{}: {} was reclaimed by another worker while this one was stalled", name_, what);
      return;
    }
    if (cancelled) {
      spdlog::info("{}: {} stopped (the job was cancelled, failed or restarted)", name_, what);
      (void)queue_.Ack(e.id);
      return;
    }
    if (!st.ok()) {
      if (st.code() == StatusCode::kIoError) {  // the server or Redis went away: leave it pending
        spdlog::warn("{}: {}: {}", name_, what, st.message());
        return;
      }
      report.set_error(st.message());
    }
    auto resp = server_.Report(report, c_.patience);
    if (!resp.ok()) {
      spdlog::warn("{}: {}: {} (left pending for a retry)", name_, what, resp.status().message());
      return;
    }
    (void)queue_.Ack(e.id);
  }

  // The cache keeps the --cache-assets most recently used assets (`current` always): a worker
  // that lives for months does not fill its disk with every asset it ever saw.
  void TrimCache(const fs::path& dir, const fs::path& current) const {
    std::error_code ec;
    std::vector<std::pair<fs::file_time_type, fs::path>> files;
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (e.is_regular_file(ec) && e.path() != current) files.push_back({e.last_write_time(ec), e.path()});
    if (files.size() < c_.cache_assets) return;
    std::sort(files.begin(), files.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    for (size_t i = c_.cache_assets - 1; i < files.size(); ++i) fs::remove(files[i].second, ec);
  }

  Status Run(const v1::QueuedTask& task, std::atomic<bool>* cancelled, v1::TaskReport* report) {
    const std::string key = task.job_id() + "#" + std::to_string(task.attempt());
    if (key != job_key_) {
      job_.reset();
      job_key_.clear();
      // The asset, cached by digest (verified when fetched).
      const fs::path blob = fs::path(c_.cache) / "blobs" / task.asset_sha256();
      std::string bytes;
      std::error_code ec;
      if (fs::exists(blob, ec)) {
        std::ifstream in(blob, std::ios::binary);
        std::ostringstream s;
        s << in.rdbuf();
        bytes = s.str();
      }
      if (Sha256Hex(bytes) != task.asset_sha256()) {
        ASSIGN_OR_RETURN(bytes, server_.GetBlob(task.asset_sha256(), c_.patience));
        fs::create_directories(blob.parent_path(), ec);
        const fs::path tmp = blob.string() + ".tmp" + std::to_string(::getpid());
        std::ofstream(tmp, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
        fs::rename(tmp, blob, ec);
      } else {
        fs::last_write_time(blob, fs::file_time_type::clock::now(), ec);  // recently used
      }
      TrimCache(blob.parent_path(), blob);
      ASSIGN_OR_RETURN(v1::AssetBundle bundle, ParseBundle(bytes, JobLimits{}));
      const fs::path dir = fs::path(c_.cache) / "work" / name_;
      fs::remove_all(dir, ec);
      ASSIGN_OR_RETURN(fs::path main, UnpackBundle(bundle, dir));
      main_file_ = main;
      job_key_ = key;
      if (c_.task_memory_mb || c_.task_cpu_seconds) return RunAndStore(task, cancelled, report);  // the child imports
      job_key_.clear();
      SweepJob::Options o;
      o.threads = 1;
      o.cancelled = [this] { return cancel_flag_ && cancel_flag_->load(); };
      cancel_flag_ = cancelled;
      ASSIGN_OR_RETURN(job_, SweepJob::Create(main, task.spec(), o));
      job_key_ = key;
    }
    return RunAndStore(task, cancelled, report);
  }

  Status RunAndStore(const v1::QueuedTask& task, std::atomic<bool>* cancelled, v1::TaskReport* report) {
    cancel_flag_ = cancelled;
    std::string result;
    if (c_.task_memory_mb || c_.task_cpu_seconds) {
      ASSIGN_OR_RETURN(result, RunIsolated(task, cancelled));
    } else {
      if (!job_) return Internal("no job context");
      ASSIGN_OR_RETURN(result, job_->RunToBytes(task.setting(), task.ranking(), 1));
    }
    ASSIGN_OR_RETURN(std::string digest, server_.PutBlob(result, c_.patience));
    report->set_result_sha256(digest);
    return Status();
  }

  // The task in a child process under setrlimit (address space, CPU time): a task over a limit
  // is killed without taking the worker with it, and fails its job with a reason naming the
  // limit. The child rebuilds the job from the unpacked asset (no state is shared back).
  StatusOr<std::string> RunIsolated(const v1::QueuedTask& task, std::atomic<bool>* cancelled) {
    int fds[2];
    if (::pipe2(fds, O_CLOEXEC) != 0) return Internal("pipe failed");
    const fs::path main = main_file_;
    const pid_t pid = ::fork();
    if (pid < 0) return Internal("fork failed");
    if (pid == 0) {
      ::close(fds[0]);
      if (c_.task_memory_mb) {
        // On top of what the process maps already (libraries, the parent's thread stacks): the
        // limit is what the task itself may allocate.
        unsigned long pages = 0;
        if (FILE* f = std::fopen("/proc/self/statm", "r")) {
          if (std::fscanf(f, "%lu", &pages) != 1) pages = 0;
          std::fclose(f);
        }
        const rlim_t bytes = rlim_t(pages) * rlim_t(::sysconf(_SC_PAGESIZE)) + (rlim_t(c_.task_memory_mb) << 20);
        rlimit r{bytes, bytes};
        ::setrlimit(RLIMIT_AS, &r);
      }
      if (c_.task_cpu_seconds) {
        rlimit r{rlim_t(c_.task_cpu_seconds), rlim_t(c_.task_cpu_seconds + 2)};  // SIGXCPU, then SIGKILL
        ::setrlimit(RLIMIT_CPU, &r);
      }
      std::string out;
      try {
        SweepJob::Options o;
        o.threads = 1;
        auto job = SweepJob::Create(main, task.spec(), o);
        StatusOr<std::string> r = job.ok() ? (*job)->RunToBytes(task.setting(), task.ranking(), 1) : StatusOr<std::string>(job.status());
        out = r.ok() ? "R" + *r : "E" + r.status().message();
        // An importer that caught the allocation failure reports it as a status.
        if (!r.ok() && c_.task_memory_mb && r.status().message().find("bad_alloc") != std::string::npos) out = "M";
      } catch (const std::bad_alloc&) {
        out = "M";
      }
      for (size_t off = 0; off < out.size();) {
        const ssize_t w = ::write(fds[1], out.data() + off, out.size() - off);
        if (w <= 0) break;
        off += size_t(w);
      }
      ::_exit(0);
    }
    ::close(fds[1]);
    std::string out;
    bool killed = false;
    char buf[1 << 16];
    for (;;) {
      pollfd p{fds[0], POLLIN, 0};
      const int ready = ::poll(&p, 1, 200);
      if (ready > 0) {
        const ssize_t n = ::read(fds[0], buf, sizeof buf);
        if (n <= 0) break;
        out.append(buf, size_t(n));
      }
      if (!killed && cancelled->load()) ::kill(pid, SIGKILL), killed = true;
    }
    ::close(fds[0]);
    int status = 0;
    rusage ru{};
    ::wait4(pid, &status, 0, &ru);
    const double cpu = double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
    if (killed) return Cancelled("task stopped");
    if (WIFSIGNALED(status)) {
      const int sig = WTERMSIG(status);
      if (c_.task_cpu_seconds && (sig == SIGXCPU || (sig == SIGKILL && cpu >= double(c_.task_cpu_seconds))))
        return ResourceExhausted("task '" + task.label() + "' exceeded the CPU-time limit of " + std::to_string(c_.task_cpu_seconds) +
                                 " s (--task-cpu-seconds) and was killed");
      return Internal("task '" + task.label() + "' crashed (signal " + std::to_string(sig) + ")" +
                      (c_.task_memory_mb ? ", possibly at the memory limit of " + std::to_string(c_.task_memory_mb) + " MiB" : ""));
    }
    if (out == "M")
      return ResourceExhausted("task '" + task.label() + "' exceeded the memory limit of " + std::to_string(c_.task_memory_mb) +
                               " MiB (--task-memory-mb) and was stopped");
    if (!out.empty() && out[0] == 'R') return out.substr(1);
    if (!out.empty() && out[0] == 'E') return InvalidArgument(out.substr(1));
    return Internal("task '" + task.label() + "' ended without a result");
  }

  const Config& c_;
  const Server& server_;
  fs::path main_file_;
  server::RedisStream queue_, beat_queue_;
  std::string name_;
  std::unique_ptr<SweepJob> job_;
  std::string job_key_;
  std::atomic<bool>* cancel_flag_ = nullptr;
};

}  // namespace

int main(int argc, char** argv) {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  Config c;
  char host[256] = "worker";
  gethostname(host, sizeof host - 1);
  c.consumer = std::string(host) + "-" + std::to_string(::getpid());
  c.cache = (fs::temp_directory_path() / "lodsmith-worker-cache").string();
  CLI::App app{"lodsmith-worker: runs sweep tasks from a Redis stream for lodsmith-server"};
  app.add_option("--queue", c.queue, "redis://HOST:PORT")->required();
  app.add_option("--server", c.server, "lodsmith-server address (blobs, reports)")->capture_default_str();
  app.add_option("--concurrency", c.concurrency, "Tasks at once (one core each)")->check(CLI::Range(1, 256))->capture_default_str();
  app.add_option("--token", c.token, "Bearer token for the server (default $LODSMITH_TOKEN)");
  app.add_option("--tls-ca", c.tls_ca, "PEM CA: connect to the server with TLS");
  app.add_option("--cache", c.cache, "Folder for cached input blobs and work files")->capture_default_str();
  app.add_option("--cache-assets", c.cache_assets, "Assets kept in the cache (the most recently used)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--consumer", c.consumer, "Name in the consumer group (default HOST-PID)");
  app.add_option("--claim-idle-ms", c.claim_idle_ms, "Reclaim a task idle this long (its worker died or hung)")->capture_default_str();
  app.add_option("--max-deliveries", c.max_deliveries, "Deliveries after which a task fails its job")->capture_default_str();
  app.add_option("--task-memory-mb", c.task_memory_mb, "Address-space limit per task (MiB; 0 = none); tasks then run in a child process")
      ->capture_default_str();
  app.add_option("--task-cpu-seconds", c.task_cpu_seconds, "CPU-time limit per task (s; 0 = none); a task over it fails its job")
      ->capture_default_str();
  app.add_option("--patience", c.patience, "Seconds to retry a lost server or Redis connection")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (c.token.empty())
    if (const char* t = std::getenv("LODSMITH_TOKEN")) c.token = t;
  spdlog::set_pattern("%Y-%m-%d %H:%M:%S.%e %^%l%$ [worker] %v");
  auto addr = server::ParseRedisUrl(c.queue);
  if (!addr.ok()) {
    spdlog::critical("{}", addr.status().message());
    return 2;
  }
  {
    server::RedisStream setup(*addr, c.patience);
    if (Status st = setup.EnsureGroup(); !st.ok()) {
      spdlog::critical("{}", st.message());
      return 2;
    }
  }
  // Task children inherit the image libraries mapped here, before their address-space limit,
  // instead of mapping them under it (what the process maps already is not the task's).
  if (c.task_memory_mb) {
    if (Status st = LoadImageCodec(); !st.ok()) spdlog::warn("{}: textured assets will fail: {}", c.consumer, st.message());
  }
  Server server(c);
  std::vector<std::unique_ptr<Consumer>> consumers;
  std::vector<std::thread> threads;
  for (unsigned i = 0; i < c.concurrency; ++i) {
    consumers.push_back(std::make_unique<Consumer>(c, server, *addr, c.consumer + "-" + std::to_string(i)));
    threads.emplace_back([&, i] { consumers[i]->Loop(); });
  }
  spdlog::info("{}: {} consumer(s) on {} for {}", c.consumer, c.concurrency, c.queue, c.server);
  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("{}: draining (running tasks finish, no new ones)", c.consumer);
  g_draining = true;
  for (auto& t : threads) t.join();
  spdlog::info("{}: stopped", c.consumer);
  return 0;
}
