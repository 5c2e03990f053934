// Jobs: admission (limits, idempotency, dedup of finished work), the task state machine on the
// worker pool (prepare -> [rank settings] -> run settings -> finish), events, cancellation,
// restart recovery and graceful drain. Every state change is committed to the JobStore with the
// event that announces it; watchers are notified after the commit.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "server/cas.h"
#include "server/metrics.h"
#include "server/pool.h"
#include "server/store.h"

namespace lodsmith::server {

struct JobLimitsConfig {
  uint64_t max_upload_bytes = 512ull << 20;  // serialized bundle
  uint64_t max_file_bytes = 512ull << 20;    // one file of a bundle
  uint64_t max_triangles = 20'000'000;       // of an imported asset
  int max_grid = 512;                        // voxel.grid and score_grid
  uint32_t max_texture_size = 4096;
  uint32_t max_curve_points = 200;
  unsigned max_jobs_per_client = 16;         // queued + running
};

class JobManager {
 public:
  struct Options {
    std::filesystem::path work_dir;  // unpacked bundles, one folder per running job
    unsigned workers = 0;            // 0: one per core
    size_t queue_capacity = 256;     // task slots
    JobLimitsConfig limits;
    // Remote workers (lodsmith-worker over a Redis stream): queues a setting task instead of
    // running it on the pool; results come back through Report. Empty: the embedded pool.
    std::function<Status(const v1::QueuedTask&)> publish;
  };
  JobManager(Options options, BlobStore& blobs, JobStore& store, Metrics& metrics);
  ~JobManager();

  // Requeues the jobs a previous process left queued or running.
  Status Recover();

  // Errors: kInvalidArgument (spec, unknown asset), kResourceExhausted (queue full, the client's
  // job limit, the spec over this server's limits), kCancelled (shutting down). `busy` (if given)
  // says whether a refusal is for the moment only (queue full, job limit): the same request can
  // be accepted once work finishes.
  StatusOr<v1::SubmitJobResponse> Submit(const v1::SubmitJobRequest& request, const std::string& client, bool* busy = nullptr);
  StatusOr<v1::Job> Cancel(const std::string& id);
  StatusOr<v1::Job> Get(const std::string& id);
  StatusOr<std::vector<v1::Job>> List(size_t limit, v1::JobState state);
  StatusOr<std::vector<v1::JobEvent>> Events(const std::string& id, uint64_t after, size_t limit);
  // A remote worker's report (started, a result blob, or an error). Stale reports (a finished,
  // cancelled or restarted job, a setting already done) are answered and ignored.
  StatusOr<v1::TaskReportResponse> Report(const v1::TaskReport& report);

  // Called (on some thread, with no lock held) after new events of `job` are committed. A
  // callback may still run once after Unsubscribe: it must guard its own lifetime.
  uint64_t Subscribe(const std::string& job, std::function<void()> notify);
  void Unsubscribe(uint64_t token);

  // Refuses new jobs; lets running tasks finish for up to `grace_seconds`, then stops them.
  // Unfinished jobs stay queued/running in the store and run again after a restart.
  void Drain(double grace_seconds);

  // Retention: deletes the finished jobs (with their events) last updated more than
  // `retention_seconds` ago, then the blobs no remaining job names (assets, results, remote
  // workers' task results) that were last stored that long ago. Admission waits meanwhile, so a
  // job is never admitted on an asset being removed. A finished job reused by SubmitJob counts
  // as updated then.
  struct GcStats {
    size_t jobs = 0;
    uint64_t blobs = 0, bytes = 0;
  };
  StatusOr<GcStats> CollectGarbage(double retention_seconds);

  const WorkerPool& pool() const { return pool_; }
  size_t jobs_in_memory() const;

  static bool IsTerminal(v1::JobState s) { return s == v1::SUCCEEDED || s == v1::FAILED || s == v1::CANCELLED; }

 private:
  struct Run;
  void Start(std::shared_ptr<Run> run);
  void PostTask(std::shared_ptr<Run> run, const char* kind, std::function<void(Run&)> body);
  void Prepare(Run& run);
  // threads: each task's in the embedded pool (TaskThreads of the pass; unused when publishing).
  void Dispatch(const std::shared_ptr<Run>& run, size_t setting, bool ranking, unsigned threads);
  void RankSetting(Run& run, size_t setting, unsigned threads);
  void RunSetting(Run& run, size_t setting, unsigned threads);
  // threads: the task's in the embedded pool, 0 for a remote worker's.
  void Started(Run& run, size_t setting, bool ranking, unsigned threads);
  // Threads per task when `tasks` tasks of one job's pass share the pool (at least 1).
  unsigned TaskThreads(size_t tasks) const;
  void RankDone(Run& run, size_t setting);
  void SettingDone(Run& run, size_t setting, std::vector<v1::Candidate> candidates);
  void MaybeErase(const std::shared_ptr<Run>& run);
  void Finish(Run& run);
  void Fail(Run& run, const Status& st);
  // A task (or a remote report) is done with the job; the last one out of a finished,
  // cancelled or failed job frees it. `release_slot`: the task held one of the job's slots.
  void TaskDone(const std::shared_ptr<Run>& run, bool release_slot = true);
  // Commits the job record and events, then notifies watchers.
  Status Commit(const v1::Job* job, std::vector<v1::JobEvent> events);
  v1::JobEvent Event(const std::string& job) const;
  Status CheckLimits(const v1::SweepSpec& spec) const;
  // A finished job handed out again by SubmitJob: its retention starts over.
  void Renew(v1::Job job);

  Options options_;
  BlobStore& blobs_;
  JobStore& store_;
  Metrics& metrics_;
  WorkerPool pool_;
  std::atomic<bool> draining_{false}, force_stop_{false};
  mutable std::mutex mutex_;  // guards runs_ and each Run's job record
  std::map<std::string, std::shared_ptr<Run>> runs_;
  std::mutex submit_mutex_;  // serializes admission (idempotency and per-client limits)
  std::mutex subs_mutex_;
  std::map<uint64_t, std::pair<std::string, std::function<void()>>> subs_;
  uint64_t next_sub_ = 1;
};

}  // namespace lodsmith::server
