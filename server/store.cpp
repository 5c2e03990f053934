#include "server/store.h"

#include <sqlite3.h>

namespace lodsmith::server {
namespace {

// A prepared statement that finalizes itself.
class Stmt {
 public:
  Stmt(sqlite3* db, const std::string& sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql.c_str(), int(sql.size()), &s_, nullptr) != SQLITE_OK) s_ = nullptr;
  }
  ~Stmt() { sqlite3_finalize(s_); }
  bool ok() const { return s_ != nullptr; }
  void Text(int i, const std::string& v) { sqlite3_bind_text(s_, i, v.data(), int(v.size()), SQLITE_TRANSIENT); }
  void Blob(int i, const std::string& v) { sqlite3_bind_blob(s_, i, v.data(), int(v.size()), SQLITE_TRANSIENT); }
  void Int(int i, int64_t v) { sqlite3_bind_int64(s_, i, v); }
  int Step() { return sqlite3_step(s_); }
  void Reset() {
    sqlite3_reset(s_);
    sqlite3_clear_bindings(s_);
  }
  std::string ColumnBlob(int i) {
    const void* p = sqlite3_column_blob(s_, i);
    return p ? std::string(static_cast<const char*>(p), size_t(sqlite3_column_bytes(s_, i))) : std::string();
  }
  int64_t ColumnInt(int i) { return sqlite3_column_int64(s_, i); }
  Status Error(const std::string& what) const { return IoError("job store: " + what + ": " + sqlite3_errmsg(db_)); }

 private:
  sqlite3* db_;
  sqlite3_stmt* s_ = nullptr;
};

}  // namespace

StatusOr<std::unique_ptr<JobStore>> JobStore::Open(const std::string& path) {
  sqlite3* db = nullptr;
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr) != SQLITE_OK) {
    const std::string msg = db ? sqlite3_errmsg(db) : "out of memory";
    sqlite3_close(db);
    return IoError(path + ": " + msg);
  }
  std::unique_ptr<JobStore> store(new JobStore(db));
  sqlite3_busy_timeout(db, 5000);
  // WAL: readers never block the writer; synchronous=NORMAL is durable against process crashes
  // (a committed transaction survives SIGKILL), at one fsync per checkpoint instead of per commit.
  RETURN_IF_ERROR(store->Exec("PRAGMA journal_mode=WAL"));
  RETURN_IF_ERROR(store->Exec("PRAGMA synchronous=NORMAL"));
  RETURN_IF_ERROR(store->Exec(
      "CREATE TABLE IF NOT EXISTS jobs(id TEXT PRIMARY KEY, created INTEGER NOT NULL, client TEXT NOT NULL,"
      " request_id TEXT NOT NULL, key TEXT NOT NULL, state INTEGER NOT NULL, record BLOB NOT NULL);"
      "CREATE INDEX IF NOT EXISTS jobs_request ON jobs(client, request_id);"
      "CREATE INDEX IF NOT EXISTS jobs_key ON jobs(key, state);"
      "CREATE INDEX IF NOT EXISTS jobs_state ON jobs(state);"
      "CREATE TABLE IF NOT EXISTS events(job TEXT NOT NULL, seq INTEGER NOT NULL, event BLOB NOT NULL,"
      " PRIMARY KEY(job, seq)) WITHOUT ROWID;"));
  return store;
}

JobStore::~JobStore() { sqlite3_close(db_); }

Status JobStore::Exec(const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string msg = err ? err : "error";
    sqlite3_free(err);
    return IoError(std::string("job store: ") + msg);
  }
  return Status();
}

Status JobStore::Insert(const v1::Job& job, const std::string& key) {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, "INSERT INTO jobs(id, created, client, request_id, key, state, record) VALUES(?,?,?,?,?,?,?)");
  if (!s.ok()) return s.Error("insert");
  s.Text(1, job.id());
  s.Int(2, job.created_unix_ms());
  s.Text(3, job.client());
  s.Text(4, job.request_id());
  s.Text(5, key);
  s.Int(6, job.state());
  s.Blob(7, job.SerializeAsString());
  if (s.Step() != SQLITE_DONE) return s.Error("insert");
  return Status();
}

Status JobStore::Transaction(const std::function<Status()>& body) {
  RETURN_IF_ERROR(Exec("BEGIN IMMEDIATE"));
  Status st = body();
  if (!st.ok()) {
    (void)Exec("ROLLBACK");
    return st;
  }
  return Exec("COMMIT");
}

Status JobStore::Commit(const v1::Job* job, std::vector<v1::JobEvent>* events) {
  std::lock_guard<std::mutex> lock(mutex_);
  return Transaction([&]() -> Status {
    if (job) {
      Stmt s(db_, "UPDATE jobs SET state=?, record=? WHERE id=?");
      if (!s.ok()) return s.Error("update");
      s.Int(1, job->state());
      s.Blob(2, job->SerializeAsString());
      s.Text(3, job->id());
      if (s.Step() != SQLITE_DONE) return s.Error("update");
    }
    if (events && !events->empty()) {
      const std::string& id = events->front().job_id();
      uint64_t seq = 0;
      {
        Stmt q(db_, "SELECT COALESCE(MAX(seq), 0) FROM events WHERE job=?");
        if (!q.ok()) return q.Error("sequence");
        q.Text(1, id);
        if (q.Step() != SQLITE_ROW) return q.Error("sequence");
        seq = uint64_t(q.ColumnInt(0));
      }
      Stmt ins(db_, "INSERT INTO events(job, seq, event) VALUES(?,?,?)");
      if (!ins.ok()) return ins.Error("event");
      for (v1::JobEvent& e : *events) {
        e.set_sequence(++seq);
        ins.Text(1, e.job_id());
        ins.Int(2, int64_t(seq));
        ins.Blob(3, e.SerializeAsString());
        if (ins.Step() != SQLITE_DONE) return ins.Error("event");
        ins.Reset();
      }
    }
    return Status();
  });
}

StatusOr<std::vector<v1::Job>> JobStore::Query(const std::string& sql, const std::vector<std::string>& args) {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, sql);
  if (!s.ok()) return s.Error("query");
  for (size_t i = 0; i < args.size(); ++i) s.Text(int(i + 1), args[i]);
  std::vector<v1::Job> out;
  int rc;
  while ((rc = s.Step()) == SQLITE_ROW) {
    v1::Job j;
    if (!j.ParseFromString(s.ColumnBlob(0))) return Internal("job store: a job record does not parse");
    out.push_back(std::move(j));
  }
  if (rc != SQLITE_DONE) return s.Error("query");
  return out;
}

StatusOr<std::optional<v1::Job>> JobStore::Get(const std::string& id) {
  ASSIGN_OR_RETURN(std::vector<v1::Job> v, Query("SELECT record FROM jobs WHERE id=?", {id}));
  if (v.empty()) return std::optional<v1::Job>();
  return std::optional<v1::Job>(std::move(v[0]));
}

StatusOr<std::optional<v1::Job>> JobStore::FindByRequest(const std::string& client, const std::string& request_id) {
  ASSIGN_OR_RETURN(std::vector<v1::Job> v, Query("SELECT record FROM jobs WHERE client=? AND request_id=? LIMIT 1", {client, request_id}));
  if (v.empty()) return std::optional<v1::Job>();
  return std::optional<v1::Job>(std::move(v[0]));
}

StatusOr<std::optional<v1::Job>> JobStore::FindSucceeded(const std::string& key) {
  ASSIGN_OR_RETURN(std::vector<v1::Job> v,
                   Query("SELECT record FROM jobs WHERE key=? AND state=" + std::to_string(int(v1::SUCCEEDED)) +
                             " ORDER BY created LIMIT 1", {key}));
  if (v.empty()) return std::optional<v1::Job>();
  return std::optional<v1::Job>(std::move(v[0]));
}

StatusOr<std::vector<v1::Job>> JobStore::List(size_t limit, v1::JobState state) {
  std::string sql = "SELECT record FROM jobs";
  if (state != v1::JOB_STATE_UNSPECIFIED) sql += " WHERE state=" + std::to_string(int(state));
  sql += " ORDER BY created DESC, id DESC LIMIT " + std::to_string(limit);
  return Query(sql, {});
}

StatusOr<std::vector<v1::Job>> JobStore::Unfinished() {
  return Query("SELECT record FROM jobs WHERE state IN (" + std::to_string(int(v1::QUEUED)) + "," +
                   std::to_string(int(v1::RUNNING)) + ") ORDER BY created, id", {});
}

StatusOr<size_t> JobStore::CountActive(const std::string& client) {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, "SELECT COUNT(*) FROM jobs WHERE client=? AND state IN (" + std::to_string(int(v1::QUEUED)) + "," +
                  std::to_string(int(v1::RUNNING)) + ")");
  if (!s.ok()) return s.Error("count");
  s.Text(1, client);
  if (s.Step() != SQLITE_ROW) return s.Error("count");
  return size_t(s.ColumnInt(0));
}

StatusOr<std::vector<std::pair<v1::JobState, size_t>>> JobStore::CountByState() {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, "SELECT state, COUNT(*) FROM jobs GROUP BY state ORDER BY state");
  if (!s.ok()) return s.Error("count");
  std::vector<std::pair<v1::JobState, size_t>> out;
  int rc;
  while ((rc = s.Step()) == SQLITE_ROW) out.emplace_back(v1::JobState(s.ColumnInt(0)), size_t(s.ColumnInt(1)));
  if (rc != SQLITE_DONE) return s.Error("count");
  return out;
}

StatusOr<std::vector<v1::Job>> JobStore::FinishedBefore(int64_t before_ms) {
  ASSIGN_OR_RETURN(std::vector<v1::Job> done, Query("SELECT record FROM jobs WHERE state IN (" + std::to_string(int(v1::SUCCEEDED)) + "," +
                                                        std::to_string(int(v1::FAILED)) + "," + std::to_string(int(v1::CANCELLED)) +
                                                        ") ORDER BY created", {}));
  std::vector<v1::Job> out;
  for (v1::Job& j : done)
    if (j.updated_unix_ms() < before_ms) out.push_back(std::move(j));
  return out;
}

Status JobStore::Delete(const std::vector<std::string>& ids) {
  if (ids.empty()) return Status();
  std::lock_guard<std::mutex> lock(mutex_);
  return Transaction([&]() -> Status {
    Stmt jobs(db_, "DELETE FROM jobs WHERE id=?"), events(db_, "DELETE FROM events WHERE job=?");
    if (!jobs.ok() || !events.ok()) return jobs.Error("delete");
    for (const std::string& id : ids) {
      jobs.Text(1, id);
      events.Text(1, id);
      if (jobs.Step() != SQLITE_DONE || events.Step() != SQLITE_DONE) return jobs.Error("delete");
      jobs.Reset();
      events.Reset();
    }
    return Status();
  });
}

StatusOr<std::set<std::string>> JobStore::ReferencedBlobs() {
  ASSIGN_OR_RETURN(std::vector<v1::Job> all, Query("SELECT record FROM jobs", {}));
  std::set<std::string> out;
  for (const v1::Job& j : all) {
    out.insert(j.asset_sha256());
    for (const v1::ResultFile& f : j.files()) out.insert(f.sha256());
  }
  return out;
}

StatusOr<std::vector<v1::JobEvent>> JobStore::Events(const std::string& job, uint64_t after, size_t limit) {
  std::lock_guard<std::mutex> lock(mutex_);
  Stmt s(db_, "SELECT event FROM events WHERE job=? AND seq>? ORDER BY seq LIMIT ?");
  if (!s.ok()) return s.Error("events");
  s.Text(1, job);
  s.Int(2, int64_t(after));
  s.Int(3, int64_t(limit));
  std::vector<v1::JobEvent> out;
  int rc;
  while ((rc = s.Step()) == SQLITE_ROW) {
    v1::JobEvent e;
    if (!e.ParseFromString(s.ColumnBlob(0))) return Internal("job store: an event does not parse");
    out.push_back(std::move(e));
  }
  if (rc != SQLITE_DONE) return s.Error("events");
  return out;
}

}  // namespace lodsmith::server
