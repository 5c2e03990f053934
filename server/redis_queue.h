// The task queue on a Redis Stream with a consumer group (hiredis): the server XADDs tasks,
// workers XREADGROUP them, keep long tasks claimed with XCLAIM ... JUSTID heartbeats (which do
// not count as deliveries), XACK when done, and XAUTOCLAIM the tasks of a worker that died or
// hung (idle past a timeout). The delivery count tells a task that keeps killing its workers.
// Each instance holds one connection (not shared between threads); every call reconnects with
// backoff on a lost connection, and retries while Redis answers that it cannot serve yet
// (TransientRedisError), for up to `patience` seconds.
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "job/job.h"

struct redisContext;
struct redisReply;

namespace lodsmith::server {

// Whether a Redis error reply says the server cannot serve yet rather than that the command is
// wrong: LOADING (a restart reading its data), BUSY (a script running), TRYAGAIN, MASTERDOWN.
// (BUSYGROUP, "the group exists", is not one.)
bool TransientRedisError(std::string_view error);

struct RedisAddress {
  std::string host;
  int port = 6379;
};
// "redis://HOST:PORT" (PORT defaults to 6379).
StatusOr<RedisAddress> ParseRedisUrl(const std::string& url);

class RedisStream {
 public:
  struct Entry {
    std::string id, payload;
    uint64_t deliveries = 1;  // 1 on the first delivery
  };

  RedisStream(RedisAddress address, double patience_seconds = 30, std::string stream = "lodsmith:tasks",
              std::string group = "lodsmith-workers");
  ~RedisStream();
  RedisStream(const RedisStream&) = delete;
  RedisStream& operator=(const RedisStream&) = delete;

  Status EnsureGroup();
  StatusOr<std::string> Add(const std::string& payload);
  // A new entry for `consumer`, waiting up to block_ms; nullopt when none came.
  StatusOr<std::optional<Entry>> ReadNew(const std::string& consumer, int block_ms);
  // An entry pending longer than min_idle_ms with another (dead or stuck) consumer, now ours.
  StatusOr<std::optional<Entry>> ClaimStale(const std::string& consumer, int64_t min_idle_ms);
  // Resets the entry's idle time (the heartbeat of a long task); false when it is no longer ours.
  StatusOr<bool> Touch(const std::string& consumer, const std::string& id);
  Status Ack(const std::string& id);
  StatusOr<uint64_t> PendingCount();

 private:
  // Runs a command (argv form), reconnecting with backoff; the reply is freed by the caller.
  StatusOr<redisReply*> Command(const std::vector<std::string>& argv);
  StatusOr<uint64_t> Deliveries(const std::string& id);
  Status Connect();
  RedisAddress address_;
  double patience_;
  std::string stream_, group_;
  redisContext* ctx_ = nullptr;
};

}  // namespace lodsmith::server
