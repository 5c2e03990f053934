#include "server/redis_queue.h"

#include <hiredis/hiredis.h>

#include <chrono>
#include <string_view>
#include <thread>

namespace lodsmith::server {

StatusOr<RedisAddress> ParseRedisUrl(const std::string& url) {
  const std::string prefix = "redis://";
  if (url.rfind(prefix, 0) != 0) return InvalidArgument("queue '" + url + "' is not redis://HOST:PORT");
  std::string rest = url.substr(prefix.size());
  if (!rest.empty() && rest.back() == '/') rest.pop_back();
  RedisAddress a;
  const size_t colon = rest.rfind(':');
  a.host = colon == std::string::npos ? rest : rest.substr(0, colon);
  if (colon != std::string::npos) {
    try {
      a.port = std::stoi(rest.substr(colon + 1));
    } catch (...) {
      return InvalidArgument("queue '" + url + "': bad port");
    }
  }
  if (a.host.empty() || a.port <= 0 || a.port > 65535) return InvalidArgument("queue '" + url + "' is not redis://HOST:PORT");
  return a;
}

bool TransientRedisError(std::string_view error) {
  for (std::string_view code : {"LOADING ", "BUSY ", "TRYAGAIN ", "MASTERDOWN "})
    if (error.substr(0, code.size()) == code) return true;
  return false;
}

RedisStream::RedisStream(RedisAddress address, double patience, std::string stream, std::string group)
    : address_(std::move(address)), patience_(patience), stream_(std::move(stream)), group_(std::move(group)) {}

RedisStream::~RedisStream() {
  if (ctx_) redisFree(ctx_);
}

Status RedisStream::Connect() {
  if (ctx_) redisFree(ctx_);
  timeval tv{2, 0};
  ctx_ = redisConnectWithTimeout(address_.host.c_str(), address_.port, tv);
  if (!ctx_ || ctx_->err) {
    const std::string msg = ctx_ ? ctx_->errstr : "out of memory";
    if (ctx_) redisFree(ctx_);
    ctx_ = nullptr;
    return IoError("redis " + address_.host + ":" + std::to_string(address_.port) + " unavailable: " + msg);
  }
  timeval cmd{10, 0};  // longer than any BLOCK we use
  redisSetTimeout(ctx_, cmd);
  return Status();
}

StatusOr<redisReply*> RedisStream::Command(const std::vector<std::string>& argv) {
  std::vector<const char*> ptrs;
  std::vector<size_t> lens;
  for (const std::string& a : argv) ptrs.push_back(a.data()), lens.push_back(a.size());
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(patience_);
  int backoff_ms = 100;
  Status last;
  for (;;) {
    if (!ctx_) last = Connect();
    if (ctx_) {
      auto* reply = static_cast<redisReply*>(redisCommandArgv(ctx_, int(argv.size()), ptrs.data(), lens.data()));
      if (reply && reply->type == REDIS_REPLY_ERROR && TransientRedisError(std::string_view(reply->str, reply->len))) {
        // Up but not serving yet (a restarted Redis reading its AOF answers LOADING): wait and
        // retry on the same connection, as for a lost one.
        last = IoError("redis " + argv[0] + ": " + std::string(reply->str, reply->len));
        freeReplyObject(reply);
      } else if (reply) {
        if (reply->type == REDIS_REPLY_ERROR) {
          Status st = Internal("redis " + argv[0] + ": " + std::string(reply->str, reply->len));
          freeReplyObject(reply);
          return st;
        }
        return reply;
      } else {
        last = IoError("redis connection lost: " + std::string(ctx_->errstr));
        redisFree(ctx_);
        ctx_ = nullptr;
      }
    }
    if (std::chrono::steady_clock::now() >= deadline) return last;
    std::this_thread::sleep_for(std::chrono::milliseconds(backoff_ms));
    backoff_ms = std::min(2000, backoff_ms * 2);
  }
}

Status RedisStream::EnsureGroup() {
  auto r = Command({"XGROUP", "CREATE", stream_, group_, "0", "MKSTREAM"});
  if (!r.ok()) {
    if (r.status().message().find("BUSYGROUP") != std::string::npos) return Status();  // exists
    return r.status();
  }
  freeReplyObject(*r);
  return Status();
}

StatusOr<std::string> RedisStream::Add(const std::string& payload) {
  ASSIGN_OR_RETURN(redisReply * r, Command({"XADD", stream_, "*", "task", payload}));
  std::string id = r->type == REDIS_REPLY_STRING ? std::string(r->str, r->len) : "";
  freeReplyObject(r);
  if (id.empty()) return Internal("redis XADD: no id");
  return id;
}

namespace {

// [id, [field, value, ...]] -> the "task" value.
bool ParseEntry(const redisReply* e, RedisStream::Entry* out) {
  if (!e || e->type != REDIS_REPLY_ARRAY || e->elements != 2 || e->element[0]->type != REDIS_REPLY_STRING) return false;
  out->id.assign(e->element[0]->str, e->element[0]->len);
  const redisReply* fields = e->element[1];
  if (!fields || fields->type != REDIS_REPLY_ARRAY) return false;
  for (size_t i = 0; i + 1 < fields->elements; i += 2)
    if (std::string(fields->element[i]->str, fields->element[i]->len) == "task")
      out->payload.assign(fields->element[i + 1]->str, fields->element[i + 1]->len);
  return true;
}

}  // namespace

StatusOr<uint64_t> RedisStream::Deliveries(const std::string& id) {
  ASSIGN_OR_RETURN(redisReply * r, Command({"XPENDING", stream_, group_, id, id, "1"}));
  uint64_t n = 1;
  if (r->type == REDIS_REPLY_ARRAY && r->elements == 1 && r->element[0]->type == REDIS_REPLY_ARRAY && r->element[0]->elements == 4)
    n = uint64_t(r->element[0]->element[3]->integer);
  freeReplyObject(r);
  return n;
}

StatusOr<std::optional<RedisStream::Entry>> RedisStream::ReadNew(const std::string& consumer, int block_ms) {
  ASSIGN_OR_RETURN(redisReply * r, Command({"XREADGROUP", "GROUP", group_, consumer, "COUNT", "1", "BLOCK",
                                            std::to_string(block_ms), "STREAMS", stream_, ">"}));
  std::optional<Entry> out;
  if (r->type == REDIS_REPLY_ARRAY && r->elements == 1) {
    const redisReply* s = r->element[0];
    if (s->type == REDIS_REPLY_ARRAY && s->elements == 2 && s->element[1]->type == REDIS_REPLY_ARRAY && s->element[1]->elements > 0) {
      Entry e;
      if (ParseEntry(s->element[1]->element[0], &e)) out = std::move(e);
    }
  }
  freeReplyObject(r);
  return out;
}

StatusOr<std::optional<RedisStream::Entry>> RedisStream::ClaimStale(const std::string& consumer, int64_t min_idle_ms) {
  ASSIGN_OR_RETURN(redisReply * r, Command({"XAUTOCLAIM", stream_, group_, consumer, std::to_string(min_idle_ms), "0-0", "COUNT", "1"}));
  std::optional<Entry> out;
  if (r->type == REDIS_REPLY_ARRAY && r->elements >= 2 && r->element[1]->type == REDIS_REPLY_ARRAY && r->element[1]->elements > 0) {
    Entry e;
    if (ParseEntry(r->element[1]->element[0], &e)) out = std::move(e);
  }
  freeReplyObject(r);
  if (out) {
    ASSIGN_OR_RETURN(out->deliveries, Deliveries(out->id));
  }
  return out;
}

StatusOr<bool> RedisStream::Touch(const std::string& consumer, const std::string& id) {
  // Only while it is still ours (another worker may have reclaimed it while this one was stuck).
  ASSIGN_OR_RETURN(redisReply * p, Command({"XPENDING", stream_, group_, id, id, "1"}));
  bool mine = p->type == REDIS_REPLY_ARRAY && p->elements == 1 && p->element[0]->type == REDIS_REPLY_ARRAY &&
              p->element[0]->elements == 4 && std::string(p->element[0]->element[1]->str, p->element[0]->element[1]->len) == consumer;
  freeReplyObject(p);
  if (!mine) return false;
  ASSIGN_OR_RETURN(redisReply * r, Command({"XCLAIM", stream_, group_, consumer, "0", id, "JUSTID"}));
  const bool ours = r->type == REDIS_REPLY_ARRAY && r->elements == 1;
  freeReplyObject(r);
  return ours;
}

Status RedisStream::Ack(const std::string& id) {
  ASSIGN_OR_RETURN(redisReply * r, Command({"XACK", stream_, group_, id}));
  freeReplyObject(r);
  return Status();
}

StatusOr<uint64_t> RedisStream::PendingCount() {
  ASSIGN_OR_RETURN(redisReply * r, Command({"XPENDING", stream_, group_}));
  uint64_t n = 0;
  if (r->type == REDIS_REPLY_ARRAY && r->elements >= 1 && r->element[0]->type == REDIS_REPLY_INTEGER) n = uint64_t(r->element[0]->integer);
  freeReplyObject(r);
  return n;
}

}  // namespace lodsmith::server
