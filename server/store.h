// Job records and their events in SQLite (WAL), in the server's data folder. One connection,
// serialized by a mutex; every change is one transaction, so a job's state and the event that
// announces it land together or not at all (a SIGKILL leaves either the old or the new state).
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "job/job.h"
#include "lodsmith/v1/service.pb.h"

struct sqlite3;

namespace lodsmith::server {

class JobStore {
 public:
  static StatusOr<std::unique_ptr<JobStore>> Open(const std::string& path);
  ~JobStore();

  // A new job record (key: the (asset, spec) dedup key).
  Status Insert(const v1::Job& job, const std::string& key);
  // Updates the job (when given) and appends the events (their sequence numbers are assigned
  // here: one more than the job's last), in one transaction.
  Status Commit(const v1::Job* job, std::vector<v1::JobEvent>* events);

  StatusOr<std::optional<v1::Job>> Get(const std::string& id);
  StatusOr<std::optional<v1::Job>> FindByRequest(const std::string& client, const std::string& request_id);
  StatusOr<std::optional<v1::Job>> FindSucceeded(const std::string& key);
  StatusOr<std::vector<v1::Job>> List(size_t limit, v1::JobState state);
  StatusOr<std::vector<v1::Job>> Unfinished();
  StatusOr<size_t> CountActive(const std::string& client);
  // Jobs per state (for metrics).
  StatusOr<std::vector<std::pair<v1::JobState, size_t>>> CountByState();

  // Finished jobs (succeeded, failed, cancelled) last updated before `before_ms`.
  StatusOr<std::vector<v1::Job>> FinishedBefore(int64_t before_ms);
  // Removes jobs and their events, in one transaction.
  Status Delete(const std::vector<std::string>& ids);
  // Every blob a stored job names: its asset and its result files.
  StatusOr<std::set<std::string>> ReferencedBlobs();

  // Events of a job with sequence > after, in order, at most `limit`.
  StatusOr<std::vector<v1::JobEvent>> Events(const std::string& job, uint64_t after, size_t limit);

 private:
  explicit JobStore(sqlite3* db) : db_(db) {}
  Status Exec(const char* sql);
  // BEGIN IMMEDIATE, `body`, COMMIT (ROLLBACK when it fails); the caller holds mutex_.
  Status Transaction(const std::function<Status()>& body);
  StatusOr<std::vector<v1::Job>> Query(const std::string& sql, const std::vector<std::string>& args);
  std::mutex mutex_;
  sqlite3* db_;
};

}  // namespace lodsmith::server
