// The distributed pool as deploy/docker-compose.yml runs it, as plain processes on loopback:
// redis-server (AOF on) + lodsmith-server --queue + three lodsmith-worker processes.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <atomic>
#include <mutex>
#include <random>
#include <set>

#include "server_process.h"

#if defined(__SANITIZE_ADDRESS__)
#define LODSMITH_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LODSMITH_ASAN 1
#endif
#endif

namespace lodsmith::test {
namespace {

#ifdef LODSMITH_ASAN
constexpr int kKillEveryMs = 4000;  // ASan makes tasks and worker start-up several times slower
constexpr int kKillTestJobs = 10;   // 20 took 175-300+ s under ASan on 2 cores, near the 300 s limit
#else
constexpr int kKillEveryMs = 1500;
constexpr int kKillTestJobs = 20;
#endif

const fs::path kJaiqua = fs::path(LODSMITH_TEST_DATA) / "ogre" / "jaiqua.obj";

int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

pid_t Spawn(const std::vector<std::string>& args, const fs::path& log, const std::vector<std::string>& env = {}) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    for (const std::string& e : env) ::putenv(const_cast<char*>(e.c_str()));
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

class Redis {
 public:
  explicit Redis(const fs::path& dir) : dir_(dir), port_(FreePort()) { Start(); }
  ~Redis() { Stop(SIGKILL); }
  void Start() {
    fs::create_directories(dir_);
    pid_ = Spawn({"redis-server", "--port", std::to_string(port_), "--bind", "127.0.0.1", "--dir", dir_.string(), "--appendonly", "yes",
                  "--appendfsync", "always", "--save", ""},
                 dir_ / "redis.log");
    for (int i = 0; i < 100; ++i) {  // until it accepts connections
      const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
      sockaddr_in a{};
      a.sin_family = AF_INET;
      a.sin_port = htons(uint16_t(port_));
      a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      const bool ok = ::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
      ::close(fd);
      if (ok) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    FAIL() << "redis-server did not start: " << ReadAll(dir_ / "redis.log");
  }
  void Stop(int sig) {
    if (pid_ <= 0) return;
    ::kill(pid_, sig);
    ::waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
  std::string url() const { return "redis://127.0.0.1:" + std::to_string(port_); }

 private:
  fs::path dir_;
  int port_;
  pid_t pid_ = -1;
};

// N workers, restarted when they die (the supervisor a container runtime would be).
class Workers {
 public:
  Workers(const fs::path& dir, const std::string& queue, const std::string& server, size_t n, std::vector<std::string> env = {},
          std::vector<std::string> flags = {})
      : dir_(dir), queue_(queue), server_(server), env_(std::move(env)), flags_(std::move(flags)), pids_(n, -1) {
    for (size_t i = 0; i < n; ++i) Start(i);
    supervisor_ = std::thread([this] {
      while (!stop_) {
        {
          std::lock_guard<std::mutex> lock(m_);
          for (size_t i = 0; i < pids_.size(); ++i) {
            int status;
            if (pids_[i] > 0 && ::waitpid(pids_[i], &status, WNOHANG) == pids_[i]) {
              ++deaths_;
              Start(i);
            }
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    });
  }
  ~Workers() {
    stop_ = true;
    supervisor_.join();
    for (pid_t p : pids_)
      if (p > 0) ::kill(p, SIGKILL), ::waitpid(p, nullptr, 0);
  }
  void Signal(size_t i, int sig) {
    std::lock_guard<std::mutex> lock(m_);
    if (pids_[i] > 0) ::kill(pids_[i], sig);
  }
  int deaths() const { return deaths_; }
  // Until every worker has logged that it consumes (its signal handling is in place).
  void WaitReady() const {
    for (int i = 0; i < 200; ++i) {
      bool all = true;
      for (size_t w = 0; w < pids_.size(); ++w) all &= log(w).find("consumer(s) on") != std::string::npos;
      if (all) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ADD_FAILURE() << "workers did not start: " << log(0);
  }
  std::string log(size_t i) const { return ReadAll(dir_ / ("worker" + std::to_string(i) + ".log")); }

 private:
  void Start(size_t i) {  // with m_ held (or before the supervisor runs)
    std::vector<std::string> args = {LODSMITH_WORKER_BIN, "--queue", queue_, "--server", server_, "--claim-idle-ms", "1500", "--cache",
                                     (dir_ / ("cache" + std::to_string(i))).string(), "--consumer",
                                     "w" + std::to_string(i) + "-" + std::to_string(restarts_++)};
    args.insert(args.end(), flags_.begin(), flags_.end());
    pids_[i] = Spawn(args, dir_ / ("worker" + std::to_string(i) + ".log"), env_);
  }
  fs::path dir_;
  std::string queue_, server_;
  std::vector<std::string> env_, flags_;
  std::vector<pid_t> pids_;
  std::mutex m_;
  std::thread supervisor_;
  std::atomic<bool> stop_{false};
  std::atomic<int> deaths_{0};
  int restarts_ = 0;
};

v1::SweepSpec JobSpec(int i) {
  v1::SweepSpec s;
  s.add_methods(v1::DIRECT);
  s.add_methods(v1::VOXEL);
  s.add_methods(v1::MESHOPT);
  s.mutable_voxel()->set_grid(64 + 4 * i);  // twenty different jobs
  s.mutable_voxel()->add_open(0);
  s.mutable_voxel()->add_open(1);
  s.add_lods()->set_ratio(0.5);
  s.add_lods()->set_ratio(0.2);
  s.set_score_grid(64);
  s.set_curve_points(3);
  return s;
}

// Submits `n` jobs, waits for them all; the LOD files of each (by job index).
std::vector<std::map<std::string, std::string>> RunJobs(ServerProcess& server, int n, std::vector<std::string>* failures) {
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  std::vector<std::string> ids;
  for (int i = 0; i < n; ++i) {
    v1::SubmitJobResponse r;
    grpc::Status st = Submit(*stub, asset, JobSpec(i), &r);
    EXPECT_TRUE(st.ok()) << st.error_message();
    ids.push_back(r.job_id());
  }
  std::vector<std::map<std::string, std::string>> out;
  for (const std::string& id : ids) {
    auto ev = Events(*server.Stub(), id, 0, SIZE_MAX, 300);
    if (ev.empty() || !ev.back().has_finished()) {
      failures->push_back(id + ": " + (ev.empty() ? "no events" : ev.back().DebugString()));
      out.emplace_back();
      continue;
    }
    auto files = Fetch(*stub, id);
    // The report's timings differ; what it says of the original's scoring solid (carried back
    // in each task's result by remote workers) must not.
    const nlohmann::json report = nlohmann::json::parse(files["report.json"], nullptr, false);
    EXPECT_TRUE(report.is_object() && report["input"].contains("score_reference")) << id;
    if (report.is_object()) files["score_reference"] = report["input"].value("score_reference", nlohmann::json()).dump();
    files.erase("report.json");
    files.erase("report.html");
    out.push_back(files);
  }
  return out;
}

TEST(Workers, KilledWorkersLoseNothingAndTheLodsMatchTheEmbeddedPool) {
  const fs::path dir = TempDir("workers-kill");
  std::vector<std::string> failures;
  std::vector<std::map<std::string, std::string>> embedded;
  {
    ServerProcess plain(dir / "embedded", {"--max-jobs-per-client", "100"});
    embedded = RunJobs(plain, kKillTestJobs, &failures);
  }
  ASSERT_TRUE(failures.empty()) << failures.front();
  Redis redis(dir / "redis");
  ServerProcess server(dir / "data", {"--queue", redis.url(), "--max-jobs-per-client", "100"});
  // Random kills can hit one task several times by chance; the three-strikes rule has its own
  // test (poison), so here a task may be delivered up to 50 times: the point is that nothing
  // is lost and nothing changes.
  Workers workers(dir, redis.url(), server.address(), 3, {}, {"--max-deliveries", "50"});
  // kill -9 a random worker every kKillEveryMs while the jobs run.
  std::atomic<bool> done{false};
  std::atomic<int> kills{0};
  std::thread killer([&] {
    std::mt19937 rng(7);
    while (!done) {
      std::this_thread::sleep_for(std::chrono::milliseconds(kKillEveryMs));
      if (done) break;
      workers.Signal(rng() % 3, SIGKILL);
      ++kills;
    }
  });
  auto distributed = RunJobs(server, kKillTestJobs, &failures);
  done = true;
  killer.join();
  for (const std::string& f : failures) ADD_FAILURE() << f;
  EXPECT_GE(kills.load(), 3);
  EXPECT_GE(workers.deaths(), 3);
  ASSERT_EQ(distributed.size(), embedded.size());
  for (size_t i = 0; i < embedded.size(); ++i) {
    EXPECT_EQ(distributed[i].size(), 4u) << "job " << i;  // lod1, lod2, lods, the score reference
    EXPECT_TRUE(distributed[i] == embedded[i]) << "job " << i << ": the LODs differ from the embedded pool's";
  }
}

TEST(Workers, AStoppedWorkersTaskIsReclaimedAndTheServerSurvivesSigkill) {
  const fs::path dir = TempDir("workers-stop");
  Redis redis(dir / "redis");
  auto server = std::make_unique<ServerProcess>(dir / "data", std::vector<std::string>{"--queue", redis.url()});
  Workers workers(dir, redis.url(), server->address(), 2);
  auto stub = server->Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  // One long voxel setting: whichever worker takes it is stopped mid-task.
  v1::SweepSpec spec;
  spec.add_methods(v1::VOXEL);
  spec.mutable_voxel()->set_grid(256);
  spec.set_score_grid(256);
  spec.set_curve_points(30);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, spec, &job).ok());
  auto first = Events(*stub, job.job_id(), 0, 2);  // queued, started
  ASSERT_EQ(first.size(), 2u);
  ASSERT_TRUE(first[1].has_setting_started());
  workers.Signal(0, SIGSTOP);
  workers.Signal(1, SIGSTOP);
  // Freeze the worker that logged taking the task (it logs before it reports the start); the
  // other one goes on and has to reclaim it. What proves the reclaim is the job finishing while
  // the holder is still frozen, and the second delivery in the other worker's log; how long that
  // takes depends on the machine (ASan beside other tests), so it is not asserted.
  const std::string taken = "job " + job.job_id() + " setting";
  const size_t frozen = workers.log(0).find(taken) != std::string::npos ? 0 : 1;
  const size_t live = 1 - frozen;
  ASSERT_NE(workers.log(frozen).find(taken), std::string::npos) << "no worker logged the task:\n" << workers.log(0) << workers.log(1);
  workers.Signal(live, SIGCONT);
  auto ev = Events(*stub, job.job_id(), first.back().sequence(), SIZE_MAX, 240);
  workers.Signal(frozen, SIGCONT);
  ASSERT_FALSE(ev.empty()) << "the frozen worker's task was not reclaimed";
  ASSERT_TRUE(ev.back().has_finished()) << "the frozen worker's task was not reclaimed: " << ev.back().DebugString();
  EXPECT_NE(workers.log(live).find("(delivery 2)"), std::string::npos) << workers.log(live);

  // SIGKILL the server with jobs queued in Redis; after the restart they all finish.
  std::vector<std::string> ids;
  for (int i = 0; i < 4; ++i) {
    v1::SubmitJobResponse r;
    ASSERT_TRUE(Submit(*stub, asset, JobSpec(i), &r).ok());
    ids.push_back(r.job_id());
  }
  Events(*stub, ids[0], 0, 3);
  const int port = server->port();
  server->Kill(SIGKILL);
  server = std::make_unique<ServerProcess>(dir / "data", std::vector<std::string>{"--queue", redis.url()}, "127.0.0.1", port);
  stub = server->Stub();
  for (const std::string& id : ids) {
    grpc::Status st;
    auto e = Events(*stub, id, 0, SIZE_MAX, 120, &st);
    ASSERT_FALSE(e.empty()) << id << ": " << st.error_code() << " " << st.error_message();
    EXPECT_TRUE(e.back().has_finished()) << id << ": " << e.back().DebugString();
  }
}

TEST(Workers, APoisonTaskFailsItsJobAfterThreeAttemptsAndTheOthersFinish) {
  const fs::path dir = TempDir("workers-poison");
  Redis redis(dir / "redis");
  ServerProcess server(dir / "data", {"--queue", redis.url()});
  auto stub = server.Stub();
  // The poison: a valid asset the workers are told (test-only variable) to crash on.
  auto poison_bundle = PackBundle(fs::path(LODSMITH_TEST_DATA) / "ogre" / "penguin.obj", JobLimits{});
  ASSERT_TRUE(poison_bundle.ok());
  const std::string poison = UploadBundle(*stub, poison_bundle->SerializeAsString());
  Workers workers(dir, redis.url(), server.address(), 3, {"LODSMITH_TEST_POISON_ASSET=" + poison});
  const std::string good = UploadFile(*stub, kJaiqua);
  v1::SweepSpec spec;
  spec.add_methods(v1::DIRECT);
  spec.set_score_grid(64);
  v1::SubmitJobResponse bad_job, good_job;
  ASSERT_TRUE(Submit(*stub, poison, spec, &bad_job).ok());
  ASSERT_TRUE(Submit(*stub, good, spec, &good_job).ok());
  auto bad = Events(*stub, bad_job.job_id(), 0, SIZE_MAX, 120);
  ASSERT_FALSE(bad.empty());
  ASSERT_TRUE(bad.back().has_failed()) << bad.back().DebugString();
  const std::string& reason = bad.back().failed().reason();
  EXPECT_NE(reason.find(poison), std::string::npos) << reason;      // names the asset digest
  EXPECT_NE(reason.find("direct"), std::string::npos) << reason;    // and the setting
  EXPECT_NE(reason.find("3 times"), std::string::npos) << reason;
  EXPECT_GE(workers.deaths(), 3);
  auto ok = Events(*stub, good_job.job_id(), 0, SIZE_MAX, 120);
  ASSERT_FALSE(ok.empty());
  EXPECT_TRUE(ok.back().has_finished()) << ok.back().DebugString();
}

TEST(Workers, TheAssetCacheKeepsOnlyTheMostRecentlyUsedAssets) {
  // --cache-assets 2, three assets one after another: the worker's cache ends with the last two.
  const fs::path dir = TempDir("workers-cache");
  Redis redis(dir / "redis");
  ServerProcess server(dir / "data", {"--queue", redis.url()});
  auto stub = server.Stub();
  Workers workers(dir, redis.url(), server.address(), 1, {}, {"--cache-assets", "2"});
  v1::SweepSpec spec;
  spec.add_methods(v1::DIRECT);
  spec.set_score_grid(64);
  std::vector<std::string> assets;
  for (const char* name : {"jaiqua.obj", "penguin.obj", "fish.obj"}) {
    assets.push_back(UploadFile(*stub, fs::path(LODSMITH_TEST_DATA) / "ogre" / name));
    v1::SubmitJobResponse job;
    ASSERT_TRUE(Submit(*stub, assets.back(), spec, &job).ok());
    auto ev = Events(*stub, job.job_id(), 0, SIZE_MAX, 120);
    ASSERT_FALSE(ev.empty());
    ASSERT_TRUE(ev.back().has_finished()) << name << ": " << ev.back().DebugString();
  }
  std::set<std::string> cached;
  for (const auto& e : fs::directory_iterator(dir / "cache0" / "blobs")) cached.insert(e.path().filename().string());
  EXPECT_EQ(cached, (std::set<std::string>{assets[1], assets[2]}));
}

TEST(Workers, WorkersDrainOnSigtermAndEverythingSurvivesARedisRestart) {
  const fs::path dir = TempDir("workers-redis");
  Redis redis(dir / "redis");
  ServerProcess server(dir / "data", {"--queue", redis.url(), "--max-jobs-per-client", "100"});
  Workers workers(dir, redis.url(), server.address(), 2);
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  std::vector<std::string> ids;
  for (int i = 0; i < 6; ++i) {
    v1::SubmitJobResponse r;
    ASSERT_TRUE(Submit(*stub, asset, JobSpec(i), &r).ok());
    ids.push_back(r.job_id());
  }
  Events(*stub, ids[0], 0, 3);  // work is under way
  workers.WaitReady();
  // SIGTERM: the worker finishes its task and exits 0 (the supervisor starts a new one).
  workers.Signal(0, SIGTERM);
  // Redis goes away and comes back (AOF): server and workers reconnect, nothing is lost.
  redis.Stop(SIGKILL);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  redis.Start();
  for (const std::string& id : ids) {
    auto e = Events(*stub, id, 0, SIZE_MAX, 180);
    ASSERT_FALSE(e.empty());
    EXPECT_TRUE(e.back().has_finished()) << id << ": " << e.back().DebugString();
  }
  // The drained worker exits once its task is done and acknowledged (after Redis is back).
  for (int i = 0; i < 600 && workers.log(0).find("stopped") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_NE(workers.log(0).find("draining"), std::string::npos) << workers.log(0);
  EXPECT_NE(workers.log(0).find("stopped"), std::string::npos) << workers.log(0);
}

// Workers run each task in a child under setrlimit: a task over its memory or CPU-time limit is
// killed, its job fails naming the limit, and the worker goes on with the next job.
TEST(Workers, TaskLimitsFailTheJobWithTheReasonAndTheWorkerGoesOn) {
#ifdef LODSMITH_ASAN
  GTEST_SKIP() << "address-space limits and ASan's shadow memory do not mix";
#endif
  const fs::path dir = TempDir("workers-limits");
  Redis redis(dir / "redis");
  ServerProcess server(dir / "data", {"--queue", redis.url()});
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  auto run = [&](const v1::SweepSpec& spec) {
    v1::SubmitJobResponse r;
    EXPECT_TRUE(Submit(*stub, asset, spec, &r).ok());
    auto e = Events(*stub, r.job_id(), 0, SIZE_MAX, 120);
    return e.empty() ? v1::JobEvent() : e.back();
  };
  v1::SweepSpec heavy;  // an opened 512^3 voxel setting: far over 150 MiB
  heavy.add_methods(v1::VOXEL);
  heavy.mutable_voxel()->set_grid(512);
  heavy.mutable_voxel()->add_open(2);  // the distance map alone is 512 MiB
  heavy.set_score_grid(64);
  v1::SweepSpec small;
  small.add_methods(v1::DIRECT);
  small.set_score_grid(64);
  {
    Workers workers(dir / "mem", redis.url(), server.address(), 1, {}, {"--task-memory-mb", "150"});
    const v1::JobEvent e = run(heavy);
    ASSERT_TRUE(e.has_failed()) << e.DebugString();
    EXPECT_NE(e.failed().reason().find("memory limit of 150 MiB"), std::string::npos) << e.failed().reason();
    EXPECT_TRUE(run(small).has_finished());  // the same worker goes on
    EXPECT_EQ(workers.deaths(), 0);
  }
  {
    // The limit sits well apart from both tasks, whatever the machine's speed: the small one takes
    // about 0.6 CPU-seconds here and over 1 on the CI machine (a limit of 1 s failed it there), the
    // slow one 15 here.
    Workers workers(dir / "cpu", redis.url(), server.address(), 1, {}, {"--task-cpu-seconds", "5"});
    v1::SweepSpec slow;
    slow.add_methods(v1::VOXEL);
    slow.mutable_voxel()->set_grid(512);
    slow.mutable_voxel()->add_open(6);
    slow.set_score_grid(512);
    slow.set_curve_points(60);
    const v1::JobEvent e = run(slow);
    ASSERT_TRUE(e.has_failed()) << e.DebugString();
    EXPECT_NE(e.failed().reason().find("CPU-time limit of 5 s"), std::string::npos) << e.failed().reason();
    v1::SweepSpec other = small;
    other.add_lods()->set_ratio(0.3);
    const v1::JobEvent o = run(other);
    EXPECT_TRUE(o.has_finished()) << o.DebugString();
    EXPECT_EQ(workers.deaths(), 0);
  }
}

}  // namespace
}  // namespace lodsmith::test
