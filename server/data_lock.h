// One lodsmith-server per data folder. Two servers on one folder would both resume the same
// unfinished jobs, delete each other's work files at start-up and collect each other's blobs, so
// the server holds an exclusive lock on DIR/lock for as long as it runs: an open file
// description lock (fcntl F_OFD_SETLK), which the kernel drops when the process ends, however it
// ends (a SIGKILL leaves no stale lock), and which NFS carries to its lock manager. The file
// names the holder (pid and host) for the message a second server prints.
#pragma once

#include <filesystem>
#include <string>

#include "core/status.h"

namespace lodsmith::server {

class DataLock {
 public:
  // Locks `dir` (which must exist) or fails with kIoError: naming the folder and the holder
  // when another process has it, else the lock file and the system's reason.
  static StatusOr<DataLock> Acquire(const std::filesystem::path& dir);

  DataLock(DataLock&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
  DataLock& operator=(DataLock&&) = delete;
  DataLock(const DataLock&) = delete;
  ~DataLock();

 private:
  explicit DataLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

}  // namespace lodsmith::server
