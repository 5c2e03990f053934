// RedisStream against a scripted fake Redis on loopback: an error reply that means "not serving
// yet" (a restarted Redis loading its AOF answers LOADING) is waited out within the patience, as
// a lost connection is; any other error reply fails the call at once.
#include "server/redis_queue.h"

#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <string>
#include <thread>
#include <vector>

namespace lodsmith::server {
namespace {

// Accepts one connection and answers each command with the next scripted reply (hiredis writes
// a command in one write and waits for its reply, so one read is one command here).
class FakeRedis {
 public:
  explicit FakeRedis(std::vector<std::string> replies) : replies_(std::move(replies)) {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_EQ(::listen(fd_, 4), 0);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { Serve(); });
  }
  ~FakeRedis() {
    ::shutdown(fd_, SHUT_RDWR);  // wakes an accept that never got a client
    thread_.join();
    ::close(fd_);
  }
  int port() const { return port_; }
  int commands() const { return commands_; }

 private:
  void Serve() {
    const int c = ::accept(fd_, nullptr, nullptr);
    if (c < 0) return;
    char buf[4096];
    for (const std::string& reply : replies_) {
      if (::read(c, buf, sizeof buf) <= 0) break;  // the client hung up
      ++commands_;
      if (::write(c, reply.data(), reply.size()) != ssize_t(reply.size())) break;
    }
    ::close(c);
  }
  std::vector<std::string> replies_;
  int fd_ = -1, port_ = 0;
  std::atomic<int> commands_{0};
  std::thread thread_;
};

const std::string kLoading = "-LOADING Redis is loading the dataset in memory\r\n";

TEST(RedisStream, LoadingIsWaitedOutAndTheCommandGoesThrough) {
  FakeRedis redis({kLoading, kLoading, "$3\r\n1-0\r\n"});
  RedisStream stream({"127.0.0.1", redis.port()}, 10);
  auto id = stream.Add("task");
  ASSERT_TRUE(id.ok()) << id.status().ToString();
  EXPECT_EQ(*id, "1-0");
  EXPECT_EQ(redis.commands(), 3);
}

TEST(RedisStream, OtherErrorsFailAtOnceAndLoadingFailsOnlyPastThePatience) {
  {
    FakeRedis redis({"-ERR unknown command 'XADD'\r\n", "$3\r\n1-0\r\n"});
    RedisStream stream({"127.0.0.1", redis.port()}, 10);
    auto id = stream.Add("task");
    ASSERT_FALSE(id.ok());
    EXPECT_NE(id.status().message().find("ERR unknown command"), std::string::npos) << id.status().message();
    EXPECT_EQ(redis.commands(), 1);
  }
  {
    FakeRedis redis(std::vector<std::string>(100, kLoading));
    RedisStream stream({"127.0.0.1", redis.port()}, 0.3);
    auto id = stream.Add("task");
    ASSERT_FALSE(id.ok());
    EXPECT_NE(id.status().message().find("LOADING"), std::string::npos) << id.status().message();
    EXPECT_GE(redis.commands(), 2);
  }
}

TEST(RedisStream, TransientErrorsAreTheNotServingYetOnes) {
  EXPECT_TRUE(TransientRedisError("LOADING Redis is loading the dataset in memory"));
  EXPECT_TRUE(TransientRedisError("BUSY Redis is busy running a script."));
  EXPECT_TRUE(TransientRedisError("TRYAGAIN Multiple keys request during rehashing of slot"));
  EXPECT_TRUE(TransientRedisError("MASTERDOWN Link with MASTER is down"));
  EXPECT_FALSE(TransientRedisError("BUSYGROUP Consumer Group name already exists"));
  EXPECT_FALSE(TransientRedisError("ERR unknown command"));
  EXPECT_FALSE(TransientRedisError("NOGROUP No such key"));
}

}  // namespace
}  // namespace lodsmith::server
