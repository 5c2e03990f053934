#include "server/data_lock.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace lodsmith::server {

namespace {

std::string Errno(int e) { return std::strerror(e); }

// What the holder wrote into the lock file ("pid 123 on host"), or "" when unreadable.
std::string Holder(int fd) {
  char buf[256];
  const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
  if (n <= 0) return "";
  std::string s(buf, size_t(n));
  while (!s.empty() && (s.back() == '\n' || s.back() == '\0')) s.pop_back();
  return s;
}

}  // namespace

StatusOr<DataLock> DataLock::Acquire(const std::filesystem::path& dir) {
  const std::filesystem::path file = dir / "lock";
  const int fd = ::open(file.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return IoError(file.string() + ": " + Errno(errno));
  struct flock lk {};
  lk.l_type = F_WRLCK;
  lk.l_whence = SEEK_SET;  // l_start = l_len = 0: the whole file
  if (::fcntl(fd, F_OFD_SETLK, &lk) != 0) {
    const int e = errno;
    std::string holder = (e == EAGAIN || e == EACCES) ? Holder(fd) : "";
    ::close(fd);
    if (e == EAGAIN || e == EACCES)
      return IoError("data folder " + dir.string() + " is in use by another lodsmith-server" +
                     (holder.empty() ? std::string() : " (" + holder + ")") +
                     "; each server needs a data folder of its own");
    return IoError(file.string() + ": cannot lock: " + Errno(e));
  }
  char host[256] = "";
  ::gethostname(host, sizeof host - 1);
  const std::string me = "pid " + std::to_string(::getpid()) + " on " + (host[0] ? host : "an unnamed host") + "\n";
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, me.data(), me.size(), 0) != ssize_t(me.size())) {
    const int e = errno;
    ::close(fd);
    return IoError(file.string() + ": " + Errno(e));
  }
  return DataLock(fd);
}

DataLock::~DataLock() {
  if (fd_ >= 0) ::close(fd_);
}

}  // namespace lodsmith::server
