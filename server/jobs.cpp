#include "server/jobs.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <random>
#include <thread>

namespace lodsmith::server {
namespace fs = std::filesystem;

namespace {

int64_t NowMs() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string NewJobId() {
  std::random_device rd;
  static const char* hex = "0123456789abcdef";
  std::string id = "j";
  for (int i = 0; i < 5; ++i) {
    uint32_t v = rd();
    for (int k = 0; k < 4; ++k) id += hex[(v >> (4 * k)) & 15];
  }
  return id;
}

// Slots a job's tasks take: prepare, [rank per setting], run per setting, finish.
size_t PlannedTasks(const v1::SweepSpec& spec) {
  const size_t s = CountSettings(spec);
  return 2 + s * (spec.adaptive() ? 2 : 1);
}

}  // namespace

struct JobManager::Run {
  std::mutex m;  // guards job, terminal and the order of this job's commits
  v1::Job job;
  bool terminal = false;
  std::unique_ptr<SweepJob> sweep;
  std::atomic<bool> cancel{false};  // user cancel or a failure: tasks stop
  // Guarded by JobManager::mutex_:
  size_t outstanding = 0;  // tasks posted and not finished
  size_t reserved = 0;     // pool slots still held
  size_t phase_left = 0;   // tasks of the current phase not finished
  std::vector<char> rank_done, run_done;  // per setting (a remote task may report twice)
  fs::path workdir;
};

JobManager::JobManager(Options options, BlobStore& blobs, JobStore& store, Metrics& metrics)
    : options_(std::move(options)), blobs_(blobs), store_(store), metrics_(metrics),
      pool_(options_.workers, options_.queue_capacity) {}

JobManager::~JobManager() { pool_.Stop(); }

unsigned JobManager::TaskThreads(size_t tasks) const {
  return std::max(1u, unsigned(pool_.threads() / std::max<size_t>(tasks, 1)));
}

v1::JobEvent JobManager::Event(const std::string& job) const {
  v1::JobEvent e;
  e.set_job_id(job);
  e.set_unix_ms(NowMs());
  return e;
}

Status JobManager::Commit(const v1::Job* job, std::vector<v1::JobEvent> events) {
  const std::string id = job ? job->id() : events.empty() ? std::string() : events.front().job_id();
  RETURN_IF_ERROR(store_.Commit(job, &events));
  // Notified outside the lock: a callback may end its stream (and unsubscribe) from inside.
  std::vector<std::function<void()>> notify;
  {
    std::lock_guard<std::mutex> lock(subs_mutex_);
    for (auto& [token, sub] : subs_)
      if (sub.first == id) notify.push_back(sub.second);
  }
  for (auto& f : notify) f();
  return Status();
}

uint64_t JobManager::Subscribe(const std::string& job, std::function<void()> notify) {
  std::lock_guard<std::mutex> lock(subs_mutex_);
  const uint64_t t = next_sub_++;
  subs_[t] = {job, std::move(notify)};
  return t;
}

void JobManager::Unsubscribe(uint64_t token) {
  std::lock_guard<std::mutex> lock(subs_mutex_);
  subs_.erase(token);
}

size_t JobManager::jobs_in_memory() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return runs_.size();
}

void JobManager::Renew(v1::Job job) {
  if (!IsTerminal(job.state())) return;  // a live job's record belongs to its run
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (runs_.count(job.id())) return;
  }
  job.set_updated_unix_ms(NowMs());
  if (Status st = store_.Commit(&job, nullptr); !st.ok()) spdlog::warn("job {}: {}", job.id(), st.message());
}

StatusOr<JobManager::GcStats> JobManager::CollectGarbage(double retention_seconds) {
  std::lock_guard<std::mutex> admission(submit_mutex_);
  GcStats out;
  const int64_t cutoff = NowMs() - int64_t(retention_seconds * 1000);
  ASSIGN_OR_RETURN(std::vector<v1::Job> old, store_.FinishedBefore(cutoff));
  std::vector<std::string> ids;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const v1::Job& j : old)
      if (!runs_.count(j.id())) ids.push_back(j.id());  // its last tasks still hold it
  }
  RETURN_IF_ERROR(store_.Delete(ids));
  out.jobs = ids.size();
  ASSIGN_OR_RETURN(std::set<std::string> keep, store_.ReferencedBlobs());
  const auto before = std::filesystem::file_time_type::clock::now() -
                      std::chrono::duration_cast<std::filesystem::file_time_type::duration>(std::chrono::duration<double>(retention_seconds));
  ASSIGN_OR_RETURN(auto removed, blobs_.RemoveUnreferenced(keep, before));
  out.blobs = removed.first, out.bytes = removed.second;
  return out;
}

Status JobManager::CheckLimits(const v1::SweepSpec& spec) const {
  const JobLimitsConfig& l = options_.limits;
  const bool voxel = std::find(spec.methods().begin(), spec.methods().end(), v1::VOXEL) != spec.methods().end();
  if (voxel && spec.voxel().grid() > l.max_grid)
    return ResourceExhausted("spec: voxel.grid " + std::to_string(spec.voxel().grid()) + " is over this server's limit of " + std::to_string(l.max_grid));
  if (spec.score_grid() > l.max_grid)
    return ResourceExhausted("spec: score_grid " + std::to_string(spec.score_grid()) + " is over this server's limit of " + std::to_string(l.max_grid));
  if (spec.texture() == v1::TEXTURE_BAKE && spec.texture_size() > l.max_texture_size)
    return ResourceExhausted("spec: texture_size " + std::to_string(spec.texture_size()) + " is over this server's limit of " + std::to_string(l.max_texture_size));
  if (spec.curve_points() > l.max_curve_points)
    return ResourceExhausted("spec: curve_points " + std::to_string(spec.curve_points()) + " is over this server's limit of " + std::to_string(l.max_curve_points));
  // A sweep larger than the whole work queue never fits, however long its client waits.
  if (const size_t planned = PlannedTasks(spec); planned > pool_.capacity())
    return ResourceExhausted("spec: the sweep needs " + std::to_string(planned) + " tasks, more than this server's work queue holds (" +
                             std::to_string(pool_.capacity()) + " task slots, --queue-capacity): fewer methods or settings");
  return Status();
}

StatusOr<v1::SubmitJobResponse> JobManager::Submit(const v1::SubmitJobRequest& request, const std::string& client, bool* busy) {
  if (busy) *busy = false;
  std::lock_guard<std::mutex> admission(submit_mutex_);
  if (draining_) return Cancelled("the server is shutting down");
  v1::SubmitJobResponse response;
  if (request.request_id().size() > 128) return InvalidArgument("request_id is longer than 128 characters");
  if (!request.request_id().empty()) {
    ASSIGN_OR_RETURN(std::optional<v1::Job> same, store_.FindByRequest(client, request.request_id()));
    if (same) {
      Renew(*same);
      response.set_job_id(same->id());
      response.set_existing(true);
      response.set_state(same->state());
      return response;
    }
  }
  if (!BlobStore::IsDigest(request.asset_sha256()))
    return InvalidArgument("asset_sha256 '" + request.asset_sha256() + "' is not a SHA-256 digest (64 lowercase hex digits)");
  if (!blobs_.Has(request.asset_sha256())) return NotFound("asset " + request.asset_sha256() + " has not been uploaded");
  v1::SweepSpec spec = request.spec();
  ApplySpecDefaults(&spec);
  RETURN_IF_ERROR(ValidateSpec(spec));
  RETURN_IF_ERROR(CheckLimits(spec));
  const std::string key = Sha256Hex(request.asset_sha256() + "\n" + spec.SerializeAsString());
  if (!request.recompute()) {
    ASSIGN_OR_RETURN(std::optional<v1::Job> done, store_.FindSucceeded(key));
    if (done) {
      Renew(*done);
      response.set_job_id(done->id());
      response.set_existing(true);
      response.set_state(done->state());
      return response;
    }
  }
  ASSIGN_OR_RETURN(size_t active, store_.CountActive(client));
  if (active >= options_.limits.max_jobs_per_client) {
    if (busy) *busy = true;
    return ResourceExhausted("client " + client + " has " + std::to_string(active) + " jobs queued or running (limit " +
                             std::to_string(options_.limits.max_jobs_per_client) + ")");
  }
  const size_t planned = PlannedTasks(spec);
  if (!pool_.Reserve(planned)) {
    if (busy) *busy = true;
    return ResourceExhausted("the work queue is full (" + std::to_string(pool_.reserved()) + " of " +
                             std::to_string(pool_.capacity()) + " task slots taken; this job needs " + std::to_string(planned) + ")");
  }
  auto run = std::make_shared<Run>();
  run->reserved = planned;
  v1::Job& job = run->job;
  job.set_id(NewJobId());
  job.set_asset_sha256(request.asset_sha256());
  *job.mutable_spec() = spec;
  job.set_state(v1::QUEUED);
  job.set_request_id(request.request_id());
  job.set_client(client);
  job.set_created_unix_ms(NowMs());
  job.set_updated_unix_ms(job.created_unix_ms());
  job.set_settings(uint32_t(CountSettings(spec)));
  job.set_attempts(1);
  if (Status st = store_.Insert(job, key); !st.ok()) {
    pool_.Release(planned);
    return st;
  }
  v1::JobEvent e = Event(job.id());
  e.mutable_queued()->set_settings(job.settings());
  if (Status st = Commit(nullptr, {e}); !st.ok()) {
    pool_.Release(planned);
    return st;
  }
  spdlog::info("job {} queued: asset {}, {} settings, client {}", job.id(), job.asset_sha256(), job.settings(), client);
  response.set_job_id(job.id());
  response.set_state(v1::QUEUED);
  Start(run);
  return response;
}

Status JobManager::Recover() {
  ASSIGN_OR_RETURN(std::vector<v1::Job> jobs, store_.Unfinished());
  for (v1::Job& job : jobs) {
    auto run = std::make_shared<Run>();
    run->reserved = PlannedTasks(job.spec());
    pool_.Reserve(run->reserved, /*force=*/true);
    job.set_state(v1::QUEUED);
    job.set_attempts(job.attempts() + 1);
    job.set_settings_done(0);
    job.set_candidates_scored(0);
    job.set_updated_unix_ms(NowMs());
    run->job = job;
    v1::JobEvent e = Event(job.id());
    e.mutable_requeued()->set_reason("the server restarted while the job was unfinished; it runs again from the start");
    RETURN_IF_ERROR(Commit(&run->job, {e}));
    spdlog::info("job {} requeued after a restart (attempt {})", job.id(), job.attempts());
    Start(run);
  }
  return Status();
}

void JobManager::Start(std::shared_ptr<Run> run) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    run->workdir = options_.work_dir / run->job.id();
    runs_[run->job.id()] = run;
  }
  PostTask(run, "prepare", [this](Run& r) { Prepare(r); });
}

namespace {
// Test hook: LODSMITH_TEST_THROW_ONCE=<task kind> makes the first task of that kind throw, so the
// integration test can prove that an exception fails only its own job.
bool ThrowOnce(const char* kind) {
  static const char* env = std::getenv("LODSMITH_TEST_THROW_ONCE");
  static std::atomic<bool> thrown{false};
  return env && std::strcmp(env, kind) == 0 && !thrown.exchange(true);
}
}  // namespace

void JobManager::PostTask(std::shared_ptr<Run> run, const char* kind, std::function<void(Run&)> body) {
  if (draining_) return;  // left for the next start
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++run->outstanding;
  }
  pool_.Post([this, run, kind, body = std::move(body)] {
    const auto t0 = std::chrono::steady_clock::now();
    // A task that throws (an allocation failure, a library's exception) fails its job; the pool
    // thread and the server go on.
    try {
      if (ThrowOnce(kind)) throw std::runtime_error("injected by LODSMITH_TEST_THROW_ONCE");
      if (!run->cancel && !draining_) body(*run);
    } catch (const std::exception& e) {
      Fail(*run, Internal(std::string(kind) + " task failed: " + e.what()));
    } catch (...) {
      Fail(*run, Internal(std::string(kind) + " task failed with an unknown exception"));
    }
    metrics_.ObserveTask(kind, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    TaskDone(run);
  });
}

void JobManager::TaskDone(const std::shared_ptr<Run>& run, bool release_slot) {
  std::shared_ptr<Run> erased;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    --run->outstanding;
    if (release_slot && run->reserved > 0) {
      --run->reserved;
      pool_.Release(1);
    }
    bool terminal;
    {
      std::lock_guard<std::mutex> jl(run->m);
      terminal = run->terminal;
    }
    if (run->outstanding == 0 && (terminal || run->cancel || draining_)) {
      pool_.Release(run->reserved);
      run->reserved = 0;
      erased = run;
      runs_.erase(run->job.id());
    }
  }
  if (erased) {
    erased->sweep.reset();  // a finished, cancelled or failed job frees its memory here
    std::error_code ec;
    fs::remove_all(erased->workdir, ec);
  }
}

void JobManager::Fail(Run& run, const Status& st) {
  std::lock_guard<std::mutex> jl(run.m);
  if (run.terminal) return;
  run.cancel = true;
  run.terminal = true;
  run.job.set_state(v1::FAILED);
  run.job.set_error(st.message());
  run.job.set_updated_unix_ms(NowMs());
  v1::JobEvent e = Event(run.job.id());
  e.mutable_failed()->set_reason(st.message());
  if (Status c = Commit(&run.job, {e}); !c.ok()) spdlog::error("job {}: {}", run.job.id(), c.message());
  spdlog::warn("job {} failed: {}", run.job.id(), st.message());
}

void JobManager::Prepare(Run& run) {
  auto fail = [&](const Status& st) {
    if (!force_stop_ && !(st.code() == StatusCode::kCancelled && run.cancel)) Fail(run, st);
  };
  std::string asset;
  {
    std::lock_guard<std::mutex> jl(run.m);
    asset = run.job.asset_sha256();
  }
  StatusOr<std::string> blob = blobs_.Get(asset);
  if (!blob.ok()) return fail(blob.status());
  JobLimits limits;
  limits.max_file_bytes = options_.limits.max_file_bytes;
  limits.max_triangles = options_.limits.max_triangles;
  StatusOr<v1::AssetBundle> bundle = ParseBundle(*blob, limits);
  if (!bundle.ok()) return fail(bundle.status());
  std::error_code ec;
  fs::remove_all(run.workdir, ec);
  StatusOr<fs::path> main = UnpackBundle(*bundle, run.workdir);
  if (!main.ok()) return fail(main.status());
  bundle = Status();  // drop the copy
  blob = Status();
  SweepJob::Options o;
  o.limits = limits;
  o.threads = pool_.threads();
  o.cancelled = [this, &run] { return run.cancel.load() || force_stop_.load(); };
  v1::SweepSpec spec;
  {
    std::lock_guard<std::mutex> jl(run.m);
    spec = run.job.spec();
  }
  StatusOr<std::unique_ptr<SweepJob>> sweep = SweepJob::Create(*main, spec, o);
  if (!sweep.ok()) return fail(sweep.status());
  run.sweep = std::move(*sweep);
  const size_t n = run.sweep->setting_count();
  {
    std::lock_guard<std::mutex> jl(run.m);
    if (run.terminal) return;
    run.job.set_state(v1::RUNNING);
    run.job.set_updated_unix_ms(NowMs());
    if (Status st = Commit(&run.job, {}); !st.ok()) return fail(st);
  }
  std::shared_ptr<Run> self;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    self = runs_.at(run.job.id());
    run.phase_left = n;
  }
  for (size_t si = 0; si < n; ++si) Dispatch(self, si, spec.adaptive(), TaskThreads(n));
}

void JobManager::Dispatch(const std::shared_ptr<Run>& run, size_t si, bool ranking, unsigned threads) {
  if (!options_.publish) {
    if (ranking) PostTask(run, "rank", [this, si, threads](Run& r) { RankSetting(r, si, threads); });
    else PostTask(run, "run", [this, si, threads](Run& r) { RunSetting(r, si, threads); });
    return;
  }
  v1::QueuedTask t;
  {
    std::lock_guard<std::mutex> jl(run->m);
    if (run->terminal) return;
    t.set_job_id(run->job.id());
    t.set_attempt(run->job.attempts());
    t.set_asset_sha256(run->job.asset_sha256());
    *t.mutable_spec() = run->job.spec();
  }
  t.set_setting(uint32_t(si));
  t.set_ranking(ranking);
  t.set_label(run->sweep->setting_label(si));
  if (draining_) return;
  if (Status st = options_.publish(t); !st.ok()) Fail(*run, st.WithContext("queueing " + t.label()));
}

void JobManager::Started(Run& run, size_t si, bool ranking, unsigned threads) {
  std::lock_guard<std::mutex> jl(run.m);
  if (run.terminal) return;
  v1::JobEvent e = Event(run.job.id());
  e.mutable_setting_started()->set_setting(uint32_t(si));
  e.mutable_setting_started()->set_label(run.sweep->setting_label(si));
  e.mutable_setting_started()->set_ranking(ranking);
  e.mutable_setting_started()->set_threads(threads);
  (void)Commit(nullptr, {e});
}

void JobManager::RankSetting(Run& run, size_t si, unsigned threads) {
  Started(run, si, true, threads);
  if (Status st = run.sweep->Rank(si, threads); !st.ok()) {
    if (!force_stop_ && !(st.code() == StatusCode::kCancelled && run.cancel)) Fail(run, st.WithContext(run.sweep->setting_label(si)));
    return;
  }
  RankDone(run, si);
}

void JobManager::RankDone(Run& run, size_t si) {
  const std::string label = run.sweep->setting_label(si);
  std::shared_ptr<Run> self;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (run.rank_done.empty()) run.rank_done.assign(run.sweep->setting_count(), 0);
    if (run.rank_done[si]) return;  // a duplicate report
    run.rank_done[si] = 1;
  }
  {
    std::lock_guard<std::mutex> jl(run.m);
    if (run.terminal) return;
    v1::JobEvent e = Event(run.job.id());
    e.mutable_setting_finished()->set_setting(uint32_t(si));
    e.mutable_setting_finished()->set_label(label);
    e.mutable_setting_finished()->set_ranking(true);
    (void)Commit(nullptr, {e});
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (--run.phase_left > 0) return;
    auto it = runs_.find(run.job.id());
    if (it == runs_.end()) return;
    self = it->second;
  }
  // The first pass is complete: the full pass runs the settings it kept.
  const std::vector<bool> keep = run.sweep->SettingsToRun();
  size_t kept = 0, skipped = 0;
  std::vector<v1::JobEvent> events;
  for (size_t s = 0; s < keep.size(); ++s) {
    if (keep[s]) {
      ++kept;
      continue;
    }
    ++skipped;
    v1::JobEvent e = Event(run.job.id());
    e.mutable_setting_finished()->set_setting(uint32_t(s));
    e.mutable_setting_finished()->set_label(run.sweep->setting_label(s));
    e.mutable_setting_finished()->set_skipped(true);
    events.push_back(e);
  }
  {
    std::lock_guard<std::mutex> jl(run.m);
    if (run.terminal) return;
    run.job.set_settings_done(uint32_t(skipped));
    (void)Commit(&run.job, std::move(events));
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    run.phase_left = kept;
    const size_t unused = std::min(run.reserved, skipped);  // skipped settings free their slots
    run.reserved -= unused;
    pool_.Release(unused);
  }
  for (size_t s = 0; s < keep.size(); ++s)
    if (keep[s]) Dispatch(self, s, false, TaskThreads(kept));
}

void JobManager::RunSetting(Run& run, size_t si, unsigned threads) {
  Started(run, si, false, threads);
  StatusOr<std::vector<v1::Candidate>> cands = run.sweep->Run(si, threads);
  if (!cands.ok()) {
    if (!force_stop_ && !(cands.status().code() == StatusCode::kCancelled && run.cancel))
      Fail(run, cands.status().WithContext(run.sweep->setting_label(si)));
    return;
  }
  SettingDone(run, si, std::move(*cands));
}

void JobManager::SettingDone(Run& run, size_t si, std::vector<v1::Candidate> cands) {
  const std::string label = run.sweep->setting_label(si);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (run.run_done.empty()) run.run_done.assign(run.sweep->setting_count(), 0);
    if (run.run_done[si]) return;  // a duplicate report
    run.run_done[si] = 1;
  }
  {
    std::lock_guard<std::mutex> jl(run.m);
    if (run.terminal) return;
    std::vector<v1::JobEvent> events;
    for (v1::Candidate& c : cands) {
      v1::JobEvent e = Event(run.job.id());
      *e.mutable_candidate_scored() = std::move(c);
      events.push_back(std::move(e));
    }
    v1::JobEvent f = Event(run.job.id());
    f.mutable_setting_finished()->set_setting(uint32_t(si));
    f.mutable_setting_finished()->set_label(label);
    events.push_back(f);
    run.job.set_settings_done(run.job.settings_done() + 1);
    run.job.set_candidates_scored(run.job.candidates_scored() + cands.size());
    run.job.set_updated_unix_ms(NowMs());
    metrics_.candidates_scored += cands.size();
    if (Status st = Commit(&run.job, std::move(events)); !st.ok()) spdlog::error("job {}: {}", run.job.id(), st.message());
  }
  std::shared_ptr<Run> self;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (--run.phase_left > 0) return;
    auto it = runs_.find(run.job.id());
    if (it == runs_.end()) return;
    self = it->second;
  }
  PostTask(self, "finish", [this](Run& r) { Finish(r); });
}

StatusOr<v1::TaskReportResponse> JobManager::Report(const v1::TaskReport& report) {
  v1::TaskReportResponse resp;
  std::shared_ptr<Run> run;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = runs_.find(report.job_id());
    if (it != runs_.end()) {
      run = it->second;
      ++run->outstanding;  // keeps the job (and its SweepJob) in memory while this report runs
    }
  }
  if (!run) {
    resp.set_stale(true);
    return resp;
  }
  struct Leave {
    JobManager* m;
    std::shared_ptr<Run> r;
    ~Leave() { m->TaskDone(r, /*release_slot=*/false); }
  } leave{this, run};
  bool stale = !run->sweep;
  if (!stale) {
    std::lock_guard<std::mutex> jl(run->m);
    stale = run->terminal || run->job.attempts() != report.attempt();
  }
  if (stale || report.setting() >= run->sweep->setting_count()) {
    resp.set_stale(true);
    return resp;
  }
  const size_t si = report.setting();
  if (report.started()) {
    Started(*run, si, report.ranking(), 0);
    return resp;
  }
  if (!report.error().empty()) {
    Fail(*run, Status(StatusCode::kInternal, report.error()));
    return resp;  // leaving erases the failed job
  }
  ASSIGN_OR_RETURN(std::string bytes, blobs_.Get(report.result_sha256()));
  StatusOr<std::vector<v1::Candidate>> cands = run->sweep->Merge(bytes);
  if (!cands.ok()) return cands.status().WithContext("task result from " + report.worker());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (run->reserved > 0) {  // the remote task's slot
      --run->reserved;
      pool_.Release(1);
    }
  }
  if (report.ranking()) RankDone(*run, si);
  else SettingDone(*run, si, std::move(*cands));
  return resp;
}

void JobManager::MaybeErase(const std::shared_ptr<Run>& run) {
  bool erased = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (run->outstanding == 0 && runs_.count(run->job.id()) && runs_.at(run->job.id()) == run) {
      pool_.Release(run->reserved);
      run->reserved = 0;
      runs_.erase(run->job.id());
      erased = true;
    }
  }
  if (erased) {
    run->sweep.reset();
    std::error_code ec;
    fs::remove_all(run->workdir, ec);
  }
}

void JobManager::Finish(Run& run) {
  StatusOr<JobOutput> out = run.sweep->Finish();
  if (!out.ok()) {
    if (!force_stop_ && !(out.status().code() == StatusCode::kCancelled && run.cancel)) Fail(run, out.status());
    return;
  }
  std::vector<v1::ResultFile> files;
  for (const JobArtifact& a : out->artifacts) {
    StatusOr<std::string> d = blobs_.Put(a.bytes);
    if (!d.ok()) return Fail(run, d.status().WithContext("storing " + a.name));
    v1::ResultFile f;
    f.set_name(a.name);
    f.set_sha256(*d);
    f.set_size(a.bytes.size());
    files.push_back(f);
  }
  std::lock_guard<std::mutex> jl(run.m);
  if (run.terminal) return;
  std::vector<v1::JobEvent> events;
  v1::JobEvent fin = Event(run.job.id());
  v1::JobFinished* jf = fin.mutable_finished();
  for (const v1::LodSelected& s : out->selected) {
    v1::JobEvent e = Event(run.job.id());
    *e.mutable_lod_selected() = s;
    events.push_back(e);
    *jf->add_selected() = s;
    *run.job.add_selected() = s;
  }
  for (const v1::ResultFile& f : files) {
    *jf->add_files() = f;
    *run.job.add_files() = f;
  }
  jf->set_candidates(out->candidates);
  jf->set_seconds(out->seconds);
  events.push_back(fin);
  run.job.set_state(v1::SUCCEEDED);
  run.job.set_updated_unix_ms(NowMs());
  run.terminal = true;
  if (Status st = Commit(&run.job, std::move(events)); !st.ok()) {
    spdlog::error("job {}: {}", run.job.id(), st.message());
    return;
  }
  spdlog::info("job {} succeeded: {} candidates in {:.2f} s", run.job.id(), out->candidates, out->seconds);
}

StatusOr<v1::Job> JobManager::Cancel(const std::string& id) {
  std::shared_ptr<Run> run;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = runs_.find(id);
    if (it != runs_.end()) run = it->second;
  }
  if (!run) {
    ASSIGN_OR_RETURN(std::optional<v1::Job> job, store_.Get(id));
    if (!job) return NotFound("no job " + id);
    return *job;  // already finished (or left by a drain): nothing to cancel
  }
  v1::Job out;
  {
    std::lock_guard<std::mutex> jl(run->m);
    if (!run->terminal) {
      run->cancel = true;  // running tasks poll this and stop
      run->terminal = true;
      run->job.set_state(v1::CANCELLED);
      run->job.set_error("cancelled by the client");
      run->job.set_updated_unix_ms(NowMs());
      v1::JobEvent e = Event(id);
      e.mutable_cancelled()->set_reason("cancelled by the client");
      RETURN_IF_ERROR(Commit(&run->job, {e}));
      spdlog::info("job {} cancelled", id);
    }
    out = run->job;
  }
  MaybeErase(run);  // remote tasks are abandoned; running local ones erase it when they stop
  return out;
}

StatusOr<v1::Job> JobManager::Get(const std::string& id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = runs_.find(id);
    if (it != runs_.end()) {
      std::lock_guard<std::mutex> jl(it->second->m);
      return it->second->job;
    }
  }
  ASSIGN_OR_RETURN(std::optional<v1::Job> job, store_.Get(id));
  if (!job) return NotFound("no job " + id);
  return *job;
}

StatusOr<std::vector<v1::Job>> JobManager::List(size_t limit, v1::JobState state) {
  return store_.List(limit == 0 ? 50 : std::min<size_t>(limit, 1000), state);
}

StatusOr<std::vector<v1::JobEvent>> JobManager::Events(const std::string& id, uint64_t after, size_t limit) {
  return store_.Events(id, after, limit);
}

void JobManager::Drain(double grace_seconds) {
  {
    std::lock_guard<std::mutex> admission(submit_mutex_);
    draining_ = true;  // no new jobs, no new tasks
  }
  auto wait = [&](double seconds) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (pool_.running() > 0 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
  };
  wait(grace_seconds);
  if (pool_.running() > 0) {
    spdlog::warn("drain: {} tasks still running after {:.0f} s; stopping them (their jobs run again at the next start)",
                 pool_.running(), grace_seconds);
    force_stop_ = true;  // the tasks' cancel hooks fire
    wait(3);
  }
  pool_.Stop();
}

}  // namespace lodsmith::server
