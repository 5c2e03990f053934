#include "server/cas.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

namespace lodsmith::server {
namespace fs = std::filesystem;

namespace {

Status WriteAll(int fd, const char* p, size_t n, const std::string& what) {
  while (n > 0) {
    const ssize_t w = ::write(fd, p, n);
    if (w < 0) {
      if (errno == EINTR) continue;
      return IoError(what + ": " + std::strerror(errno));
    }
    p += w;
    n -= size_t(w);
  }
  return Status();
}

Status FsyncDir(const fs::path& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return IoError(dir.string() + ": " + std::strerror(errno));
  const int r = ::fsync(fd);
  ::close(fd);
  return r == 0 ? Status() : IoError(dir.string() + ": fsync: " + std::strerror(errno));
}

}  // namespace

bool BlobStore::IsDigest(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

StatusOr<BlobStore> BlobStore::Open(const fs::path& root) {
  std::error_code ec;
  fs::create_directories(root / "tmp", ec);
  if (ec) return IoError(root.string() + ": " + ec.message());
  for (const auto& e : fs::directory_iterator(root / "tmp", ec)) fs::remove(e.path(), ec);
  return BlobStore(root);
}

fs::path BlobStore::PathOf(const std::string& d) const { return root_ / d.substr(0, 2) / d.substr(2); }

bool BlobStore::Has(const std::string& d) const {
  std::error_code ec;
  return IsDigest(d) && fs::is_regular_file(PathOf(d), ec);
}

StatusOr<uint64_t> BlobStore::Size(const std::string& d) const {
  if (!IsDigest(d)) return InvalidArgument("'" + d + "' is not a SHA-256 digest");
  std::error_code ec;
  const uint64_t n = fs::file_size(PathOf(d), ec);
  if (ec) return NotFound("blob " + d + " is not stored");
  return n;
}

StatusOr<std::string> BlobStore::Put(const std::string& bytes, bool* existed) {
  const std::string d = Sha256Hex(bytes);
  if (existed) *existed = false;
  {
    // Stored again: the retention clock restarts. A blob removed just before is written anew.
    std::lock_guard<std::mutex> lock(*renew_);
    std::error_code ec;  // fails when the blob is not stored
    fs::last_write_time(PathOf(d), fs::file_time_type::clock::now(), ec);
    if (!ec) {
      if (existed) *existed = true;
      return d;
    }
  }
  static std::atomic<uint64_t> counter{0};
  const fs::path tmp = root_ / "tmp" / (d + "." + std::to_string(::getpid()) + "." + std::to_string(counter++));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return IoError(tmp.string() + ": " + std::strerror(errno));
  Status st = WriteAll(fd, bytes.data(), bytes.size(), tmp.string());
  if (st.ok() && ::fsync(fd) != 0) st = IoError(tmp.string() + ": fsync: " + std::strerror(errno));
  ::close(fd);
  std::error_code ec;
  if (st.ok()) {
    const fs::path dst = PathOf(d);
    fs::create_directories(dst.parent_path(), ec);
    if (!ec) fs::rename(tmp, dst, ec);  // atomic: readers see nothing or the whole blob
    if (ec) st = IoError(dst.string() + ": " + ec.message());
    if (st.ok()) st = FsyncDir(dst.parent_path());
  }
  if (!st.ok()) {
    fs::remove(tmp, ec);
    return st;
  }
  return d;
}

StatusOr<std::string> BlobStore::Get(const std::string& d) const {
  if (!IsDigest(d)) return InvalidArgument("'" + d + "' is not a SHA-256 digest");
  std::ifstream in(PathOf(d), std::ios::binary);
  if (!in) return NotFound("blob " + d + " is not stored");
  std::ostringstream s;
  s << in.rdbuf();
  std::string bytes = s.str();
  if (Sha256Hex(bytes) != d) return Internal("blob " + d + " is corrupted (its digest does not match)");
  return bytes;
}

StatusOr<std::pair<uint64_t, uint64_t>> BlobStore::RemoveUnreferenced(const std::set<std::string>& keep, fs::file_time_type before) {
  uint64_t blobs = 0, bytes = 0;
  std::error_code ec;
  for (const auto& dir : fs::directory_iterator(root_, ec)) {
    const std::string prefix = dir.path().filename().string();
    if (prefix.size() != 2 || !dir.is_directory(ec)) continue;  // tmp/ and anything foreign stay
    for (const auto& f : fs::directory_iterator(dir.path(), ec)) {
      const std::string d = prefix + f.path().filename().string();
      if (!IsDigest(d) || keep.count(d)) continue;
      std::lock_guard<std::mutex> lock(*renew_);
      std::error_code fe;
      const auto when = fs::last_write_time(f.path(), fe);
      if (fe || when >= before) continue;
      const uint64_t size = fs::file_size(f.path(), fe);
      if (fs::remove(f.path(), fe) && !fe) ++blobs, bytes += size;
    }
  }
  if (ec) return IoError(root_.string() + ": " + ec.message());
  return std::make_pair(blobs, bytes);
}

}  // namespace lodsmith::server
