#include "io/assimp_import.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <sstream>

extern char** environ;

namespace lodsmith {
namespace {

// What assimp reads well enough to be worth offering: the interchange formats of DCC tools and
// engines. (Its other readers are old game and scanner formats; they stay refused by name.)
constexpr std::array<const char*, 13> kAssimpFormats = {".fbx", ".dae", ".zae", ".3ds", ".x",   ".off", ".lwo",
                                                        ".ac",  ".ms3d", ".ase", ".b3d", ".3mf", ".blend"};

// lodsmith-assimp beside the executable (the build tree's bin/) or in ../lib/lodsmith/ from it
// (an installed layout), as the image module is found.
StatusOr<std::filesystem::path> FindHelper() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec || !exe.is_absolute())
    return Internal("cannot find the executable's folder to start lodsmith-assimp (/proc/self/exe: " + ec.message() + ")");
  std::string tried;
  for (const std::filesystem::path& candidate :
       {exe.parent_path() / "lodsmith-assimp", exe.parent_path() / "../lib/lodsmith/lodsmith-assimp"}) {
    if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    tried += (tried.empty() ? "" : ", ") + candidate.lexically_normal().string();
  }
  return Unimplemented("this format needs lodsmith-assimp, which is not installed (looked at " + tried + ")");
}

struct Fd {
  int fd = -1;
  ~Fd() { Close(); }
  void Close() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
};

struct HelperResult {
  Bytes out;
  std::vector<std::string> warnings;
};

// Runs lodsmith-assimp on `bytes` and collects its stdout. Its stdin is a socket, written with
// MSG_NOSIGNAL, so a converter that dies early cannot kill this process with SIGPIPE.
StatusOr<HelperResult> RunHelper(const Bytes& bytes, const std::string& name, const std::filesystem::path& root,
                                 bool list, const ImportLimits& limits) {
  ASSIGN_OR_RETURN(const std::filesystem::path helper, FindHelper());
  int in_pair[2], out_pipe[2], err_pipe[2];
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, in_pair) != 0) return Internal("socketpair failed");
  Fd in_child{in_pair[0]}, in_parent{in_pair[1]};
  if (::pipe2(out_pipe, O_CLOEXEC) != 0) return Internal("pipe failed");
  Fd out_parent{out_pipe[0]}, out_child{out_pipe[1]};
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) return Internal("pipe failed");
  Fd err_parent{err_pipe[0]}, err_child{err_pipe[1]};

  std::vector<std::string> args = {helper.string(),
                                   "--root",
                                   root.string(),
                                   "--name",
                                   name,
                                   "--max-memory",
                                   std::to_string(limits.max_converter_memory_bytes),
                                   "--max-cpu",
                                   std::to_string(limits.max_converter_seconds),
                                   "--max-file-bytes",
                                   std::to_string(limits.max_file_bytes),
                                   "--max-total-bytes",
                                   std::to_string(limits.max_total_bytes)};
  if (list) args.push_back("--list");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);

  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, in_child.fd, STDIN_FILENO);
  posix_spawn_file_actions_adddup2(&actions, out_child.fd, STDOUT_FILENO);
  posix_spawn_file_actions_adddup2(&actions, err_child.fd, STDERR_FILENO);
  pid_t pid = -1;
  const int spawned = ::posix_spawn(&pid, helper.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return Internal("cannot start " + helper.string() + ": " + std::strerror(spawned));
  in_child.Close();
  out_child.Close();
  err_child.Close();
  ::fcntl(in_parent.fd, F_SETFL, O_NONBLOCK);

  // Everything the converter prints is bounded: the GLB by the asset's total byte limit (it
  // holds the file's geometry and its textures), the messages by 64 KiB.
  const uint64_t max_out = limits.max_total_bytes + (1u << 20);
  constexpr size_t kMaxErr = 64 << 10;
  HelperResult result;
  std::string err;
  size_t written = 0;
  bool over = false, timed_out = false, failed_poll = false;
  int poll_errno = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(limits.max_converter_seconds);
  while (out_parent.fd >= 0 || err_parent.fd >= 0) {
    std::array<pollfd, 3> fds{};
    int n = 0;
    if (in_parent.fd >= 0) fds[n++] = {in_parent.fd, POLLOUT, 0};
    if (out_parent.fd >= 0) fds[n++] = {out_parent.fd, POLLIN, 0};
    if (err_parent.fd >= 0) fds[n++] = {err_parent.fd, POLLIN, 0};
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    const int ready = ::poll(fds.data(), nfds_t(n), int(std::min<int64_t>(left.count(), 1000)));
    if (ready < 0 && errno != EINTR) {
      failed_poll = true;
      poll_errno = errno;
      break;
    }
    for (int k = 0; k < n && ready > 0; ++k) {
      if (fds[k].revents == 0) continue;
      if (fds[k].fd == in_parent.fd) {
        const ssize_t w = ::send(in_parent.fd, bytes.data() + written, bytes.size() - written, MSG_NOSIGNAL);
        if (w > 0) written += size_t(w);
        if ((w < 0 && errno != EAGAIN && errno != EINTR) || written == bytes.size()) in_parent.Close();
        continue;
      }
      std::array<uint8_t, 1 << 16> chunk;
      const ssize_t r = ::read(fds[k].fd, chunk.data(), chunk.size());
      if (r < 0 && (errno == EINTR || errno == EAGAIN)) continue;
      if (r <= 0) {
        (fds[k].fd == out_parent.fd ? out_parent : err_parent).Close();
        continue;
      }
      if (fds[k].fd == out_parent.fd) {
        if (result.out.size() + size_t(r) > max_out) {
          over = true;
          break;
        }
        result.out.insert(result.out.end(), chunk.begin(), chunk.begin() + r);
      } else if (err.size() < kMaxErr) {
        err.append(reinterpret_cast<const char*>(chunk.data()), size_t(std::min<size_t>(size_t(r), kMaxErr - err.size())));
      }
    }
    if (over) break;
  }
  if (timed_out || over || failed_poll) ::kill(pid, SIGKILL);  // (it may be blocked writing to us)
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out)
    return ResourceExhausted("the converter (assimp) took longer than " + std::to_string(limits.max_converter_seconds) +
                             " s and was stopped");
  if (over) return ResourceExhausted("the converted scene is over the asset's byte limit");
  if (failed_poll) return Internal(std::string("reading the converter's output failed: ") + std::strerror(poll_errno));

  std::string error;
  std::istringstream lines(err);
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("warning: ", 0) == 0) result.warnings.push_back(line.substr(9));
    else if (line.rfind("error: ", 0) == 0) error = line.substr(7);
  }
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    if (sig == SIGXCPU || sig == SIGKILL)
      return ResourceExhausted("the converter (assimp) used more than " + std::to_string(limits.max_converter_seconds) +
                               " s of CPU time and was stopped");
    return InvalidArgument(std::string("the converter (assimp) crashed on this file (signal ") + std::to_string(sig) +
                           ", " + strsignal(sig) + ")");
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    if (error == "out of memory" || error.find("bad_alloc") != std::string::npos)
      return ResourceExhausted("the converter (assimp) ran out of its " +
                               std::to_string(limits.max_converter_memory_bytes >> 20) + " MiB of memory");
    // Every failure the converter handles ends with an "error:" line; anything else is a crash
    // that a runtime (the sanitizers, std::terminate) turned into an exit status.
    if (error.empty())
      return InvalidArgument("the converter (assimp) crashed on this file (exit status " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ", no message)");
    return InvalidArgument(error);
  }
  return result;
}

}  // namespace

bool IsAssimpFormat(const std::string& ext) {
  return std::find(kAssimpFormats.begin(), kAssimpFormats.end(), ext) != kAssimpFormats.end();
}

std::string AssimpFormatList() {
  std::string s;
  for (const char* e : kAssimpFormats) s += (s.empty() ? "" : ", ") + std::string(e);
  return s;
}

StatusOr<Scene> ImportAssimp(const Bytes& bytes, const std::string& name, const std::filesystem::path& root,
                             const ImportOptions& options) {
  ASSIGN_OR_RETURN(HelperResult converted, RunHelper(bytes, name, root, false, options.limits));
  // The GLB is self-contained (the converter embedded the textures), so it reads no side file;
  // the bundle only answers "missing" for anything it might still name.
  AssetBundle bundle(root, options.limits);
  auto scene = ImportGltf(converted.out, "the converted GLB", bundle, options);
  if (!scene.ok()) return scene.status();
  scene->warnings.insert(scene->warnings.begin(), converted.warnings.begin(), converted.warnings.end());
  return scene;
}

StatusOr<std::vector<std::string>> ListAssimpSideFiles(const Bytes& bytes, const std::string& name,
                                                       const std::filesystem::path& root, const ImportLimits& limits) {
  auto listed = RunHelper(bytes, name, root, true, limits);
  if (!listed.ok()) return std::vector<std::string>{};  // the importer names the problem
  std::vector<std::string> out;
  std::istringstream lines(std::string(listed->out.begin(), listed->out.end()));
  for (std::string line; std::getline(lines, line);)
    if (!line.empty() && CheckBundlePath(line).ok()) out.push_back(line);
  return out;
}

}  // namespace lodsmith
