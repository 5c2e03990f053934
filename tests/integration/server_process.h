// Integration-test helpers: lodsmith-server as a real process on loopback (fork/exec, port file),
// a stub, and the calls most tests make (upload a bundle, submit, follow events, fetch files).
#pragma once

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "job/job.h"
#include "lodsmith/v1/service.grpc.pb.h"

namespace lodsmith::test {

namespace fs = std::filesystem;

inline fs::path TempDir(const std::string& name) {
  const fs::path p = fs::temp_directory_path() / ("lodsmith-it-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

inline std::string ReadAll(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

class ServerProcess {
 public:
  // Starts lodsmith-server on 127.0.0.1:0 with `data` and extra flags; waits until it serves.
  // `port` 0: any free port (a restart on the same data may pass the previous one).
  ServerProcess(const fs::path& data, std::vector<std::string> extra = {}, std::string host = "127.0.0.1", int port = 0)
      : data_(data), extra_(std::move(extra)), host_(std::move(host)), port_(port) {
    Start();
  }
  ~ServerProcess() { Kill(SIGKILL); }

  void Start() {
    const fs::path port_file = data_.string() + ".port";
    fs::remove(port_file);
    const fs::path metrics_file = data_.string() + ".log";
    std::vector<std::string> args = {LODSMITH_SERVER_BIN, "--listen", "127.0.0.1:" + std::to_string(port_), "--data", data_.string(),
                                     "--port-file", port_file.string(), "--metrics-listen", "127.0.0.1:0"};
    args.insert(args.end(), extra_.begin(), extra_.end());
    pid_ = ::fork();
    if (pid_ == 0) {
      const int fd = ::open(metrics_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      ::_exit(127);
    }
    for (int i = 0; i < 400 && !fs::exists(port_file); ++i) {
      int status;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_TRUE(fs::exists(port_file)) << "lodsmith-server did not start:\n" << ReadAll(metrics_file);
    std::istringstream ports(ReadAll(port_file));
    ports >> port_ >> metrics_port_;
  }

  // Sends `sig`; for SIGKILL/SIGTERM waits for the exit and returns the seconds it took.
  double Kill(int sig) {
    if (pid_ <= 0) return 0;
    const auto t0 = std::chrono::steady_clock::now();
    ::kill(pid_, sig);
    if (sig != SIGKILL && sig != SIGTERM) return 0;
    int status = 0;
    ::waitpid(pid_, &status, 0);
    exit_status_ = status;
    pid_ = -1;
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  int exit_status() const { return exit_status_; }

  std::string address() const { return host_ + ":" + std::to_string(port_); }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }
  std::unique_ptr<v1::Lodsmith::Stub> Stub(std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials()) const {
    grpc::ChannelArguments args;
    args.SetMaxReceiveMessageSize(8 << 20);
    return v1::Lodsmith::NewStub(grpc::CreateCustomChannel(address(), creds, args));
  }
  std::string log() const { return ReadAll(data_.string() + ".log"); }

  const std::string& metrics_error() const { return last_error_; }
  // A plain HTTP/1.0 GET on loopback (the body, or "" on any failure; 5 s timeout).
  std::string HttpGet(int port, const std::string& path) const {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return "";
    timeval tv{5, 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    std::string out;
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
      const std::string req = "GET " + path + " HTTP/1.0\r\nHost: 127.0.0.1\r\n\r\n";
      if (::send(fd, req.data(), req.size(), 0) == ssize_t(req.size())) {
        char buf[65536];
        for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;) out.append(buf, size_t(n));
      }
    }
    ::close(fd);
    const size_t body = out.find("\r\n\r\n");
    if (out.rfind("HTTP/1.", 0) != 0 || out.find(" 200 ") == std::string::npos || body == std::string::npos) {
      last_error_ = "GET " + path + " failed: " + out.substr(0, 80);
      return "";
    }
    return out.substr(body + 4);
  }
  // One gauge or counter from /metrics (-1 when absent).
  double Metric(const std::string& series) const {
    const std::string body = HttpGet(metrics_port_, "/metrics");
    if (body.empty()) return -1;
    std::istringstream in(body);
    for (std::string line; std::getline(in, line);)
      if (line.rfind(series + " ", 0) == 0) return std::stod(line.substr(series.size() + 1));
    return -1;
  }

 private:
  mutable std::string last_error_;
  fs::path data_;
  std::vector<std::string> extra_;
  std::string host_;
  pid_t pid_ = -1;
  int port_ = 0, metrics_port_ = 0, exit_status_ = 0;
};

inline void Auth(grpc::ClientContext* ctx, const std::string& token) {
  if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
}

// Uploads raw bytes with the given header (digest/size may be wrong on purpose).
inline grpc::Status UploadRaw(v1::Lodsmith::Stub& stub, const std::string& bytes, const std::string& digest, uint64_t size,
                              v1::UploadResponse* response, const std::string& token = "") {
  grpc::ClientContext ctx;
  Auth(&ctx, token);
  auto w = stub.Upload(&ctx, response);
  v1::UploadRequest r;
  r.mutable_header()->set_sha256(digest);
  r.mutable_header()->set_size(size);
  w->Write(r);
  for (size_t off = 0; off < bytes.size(); off += 1 << 20) {
    r.Clear();
    r.set_chunk(bytes.substr(off, 1 << 20));
    if (!w->Write(r)) break;
  }
  w->WritesDone();
  return w->Finish();
}

inline std::string BundleOf(const std::string& main, const std::string& bytes) {
  v1::AssetBundle b;
  b.set_main(main);
  v1::BundleFile* f = b.add_files();
  f->set_path(main);
  f->set_data(bytes);
  return b.SerializeAsString();
}

inline std::string UploadBundle(v1::Lodsmith::Stub& stub, const std::string& bundle, const std::string& token = "") {
  v1::UploadResponse resp;
  grpc::Status st = UploadRaw(stub, bundle, Sha256Hex(bundle), bundle.size(), &resp, token);
  EXPECT_TRUE(st.ok()) << st.error_message();
  return resp.sha256();
}

inline std::string UploadFile(v1::Lodsmith::Stub& stub, const fs::path& asset, const std::string& token = "") {
  auto b = PackBundle(asset, JobLimits{});
  EXPECT_TRUE(b.ok()) << b.status().message();
  return b.ok() ? UploadBundle(stub, b->SerializeAsString(), token) : "";
}

// `retry_after`, if given: the refusal's `lodsmith-retry-after-ms` trailing metadata, or "".
inline grpc::Status Submit(v1::Lodsmith::Stub& stub, const std::string& asset, const v1::SweepSpec& spec, v1::SubmitJobResponse* resp,
                           const std::string& request_id = "", const std::string& token = "", std::string* retry_after = nullptr) {
  grpc::ClientContext ctx;
  Auth(&ctx, token);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
  v1::SubmitJobRequest req;
  req.set_asset_sha256(asset);
  *req.mutable_spec() = spec;
  req.set_request_id(request_id);
  const grpc::Status st = stub.SubmitJob(&ctx, req, resp);
  if (retry_after) {
    const auto& trailer = ctx.GetServerTrailingMetadata();
    const auto it = trailer.find("lodsmith-retry-after-ms");
    *retry_after = it == trailer.end() ? "" : std::string(it->second.data(), it->second.size());
  }
  return st;
}

inline bool Terminal(const v1::JobEvent& e) { return e.has_finished() || e.has_failed() || e.has_cancelled(); }

// Every event after `after` until the terminal one (or `max` events, or the deadline). Waits for
// the channel to connect (the tests mean "once it serves", as a client that retries would): after
// a restart on the same address a new channel shares the old one's subchannel, and if the old
// channel kept calling while the server was down, that subchannel is still backing off (measured:
// a call 1.5 s into such an outage failed at once with UNAVAILABLE though the new server was
// listening).
inline std::vector<v1::JobEvent> Events(v1::Lodsmith::Stub& stub, const std::string& job, uint64_t after = 0, size_t max = SIZE_MAX,
                                        double timeout_s = 240, grpc::Status* status = nullptr) {
  grpc::ClientContext ctx;
  ctx.set_wait_for_ready(true);
  ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::milliseconds(int64_t(timeout_s * 1000)));
  v1::WatchJobRequest req;
  req.set_job_id(job);
  req.set_after_sequence(after);
  auto reader = stub.WatchJob(&ctx, req);
  std::vector<v1::JobEvent> out;
  v1::JobEvent e;
  while (out.size() < max && reader->Read(&e)) {
    out.push_back(e);
    if (Terminal(e)) break;
  }
  if (out.size() >= max && !(out.size() && Terminal(out.back()))) ctx.TryCancel();
  grpc::Status st = reader->Finish();
  if (status) *status = st;
  return out;
}

inline std::map<std::string, std::string> Fetch(v1::Lodsmith::Stub& stub, const std::string& job, grpc::Status* status = nullptr) {
  grpc::ClientContext ctx;
  v1::GetResultRequest req;
  req.set_job_id(job);
  auto reader = stub.GetResult(&ctx, req);
  std::map<std::string, std::string> files;
  v1::ResultChunk c;
  std::string name, sha;
  while (reader->Read(&c)) {
    if (!c.name().empty()) name = c.name(), sha = c.sha256();
    files[name] += c.data();
    if (c.last()) {
      EXPECT_EQ(Sha256Hex(files[name]), sha) << name;
    }
  }
  grpc::Status st = reader->Finish();
  if (status) *status = st;
  return files;
}

inline v1::Job GetJob(v1::Lodsmith::Stub& stub, const std::string& id) {
  grpc::ClientContext ctx;
  v1::GetJobRequest req;
  req.set_job_id(id);
  v1::Job j;
  EXPECT_TRUE(stub.GetJob(&ctx, req, &j).ok());
  return j;
}

}  // namespace lodsmith::test
