#include "io/bundle.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

namespace lodsmith {
namespace fs = std::filesystem;

StatusOr<std::string> PercentDecode(std::string_view uri) {
  std::string out;
  out.reserve(uri.size());
  for (size_t i = 0; i < uri.size(); ++i) {
    if (uri[i] != '%') {
      out.push_back(uri[i]);
      continue;
    }
    auto hex = [](char c) -> int {
      if (c >= '0' && c <= '9') return c - '0';
      if (c >= 'a' && c <= 'f') return c - 'a' + 10;
      if (c >= 'A' && c <= 'F') return c - 'A' + 10;
      return -1;
    };
    const int hi = i + 1 < uri.size() ? hex(uri[i + 1]) : -1;
    const int lo = i + 2 < uri.size() ? hex(uri[i + 2]) : -1;
    if (hi < 0 || lo < 0) return InvalidArgument("malformed percent escape in URI '" + std::string(uri) + "'");
    out.push_back(static_cast<char>(hi * 16 + lo));
    i += 2;
  }
  return out;
}

Status CheckBundlePath(std::string_view relative) {
  const std::string shown(relative.substr(0, 200));
  if (relative.empty()) return InvalidArgument("empty file reference");
  if (relative.find('\0') != std::string_view::npos) return PermissionDenied("file reference contains NUL");
  if (relative.find('\\') != std::string_view::npos)
    return PermissionDenied("file reference '" + shown + "' contains a backslash");
  // A scheme is letters/digits/+-. followed by ':' before any '/'.
  const size_t colon = relative.find(':');
  const size_t slash = relative.find('/');
  if (colon != std::string_view::npos && (slash == std::string_view::npos || colon < slash))
    return PermissionDenied("external URI '" + shown + "' is not allowed (only files inside the asset's folder)");
  if (relative.front() == '/' || relative.front() == '~')
    return PermissionDenied("absolute path '" + shown + "' is not allowed (only files inside the asset's folder)");
  size_t start = 0;
  while (start <= relative.size()) {
    size_t end = relative.find('/', start);
    if (end == std::string_view::npos) end = relative.size();
    if (relative.substr(start, end - start) == "..")
      return PermissionDenied("path '" + shown + "' leaves the asset's folder ('..')");
    start = end + 1;
  }
  return Status::Ok();
}

AssetBundle::AssetBundle(fs::path root, const ImportLimits& limits)
    : root_(std::move(root)), limits_(limits) {
  std::error_code ec;
  canonical_root_ = fs::weakly_canonical(root_.empty() ? fs::path(".") : root_, ec);
  if (ec) canonical_root_.clear();
}

StatusOr<fs::path> AssetBundle::Resolve(std::string_view relative) const {
  RETURN_IF_ERROR(CheckBundlePath(relative));
  if (canonical_root_.empty()) return IoError("cannot resolve asset folder '" + root_.string() + "'");
  const fs::path& root = canonical_root_;
  std::error_code ec;
  const fs::path full = fs::weakly_canonical(root / fs::path(std::string(relative)), ec);
  if (ec) return IoError("cannot resolve '" + std::string(relative) + "': " + ec.message());
  // Symlinks are followed by weakly_canonical: the target must still be inside the root.
  auto r = root.begin();
  auto f = full.begin();
  for (; r != root.end(); ++r, ++f) {
    if (f == full.end() || *r != *f)
      return PermissionDenied("'" + std::string(relative) + "' resolves outside the asset's folder");
  }
  return full;
}

bool AssetBundle::Exists(std::string_view relative) const {
  auto p = Resolve(relative);
  std::error_code ec;
  return p.ok() && fs::is_regular_file(*p, ec);
}

StatusOr<Bytes> AssetBundle::Read(std::string_view relative) {
  ASSIGN_OR_RETURN(fs::path full, Resolve(relative));
  const uint64_t remaining =
      limits_.max_total_bytes > bytes_read_ ? limits_.max_total_bytes - bytes_read_ : 0;
  auto bytes = ReadFileCapped(full, std::min(limits_.max_file_bytes, remaining));
  if (!bytes.ok()) return bytes.status().WithContext("'" + std::string(relative) + "'");
  bytes_read_ += bytes->size();
  return bytes;
}

StatusOr<Bytes> ReadFileCapped(const fs::path& path, uint64_t max_bytes) {
  std::error_code ec;
  if (!fs::exists(path, ec)) return NotFound("file not found: " + path.string());
  if (!fs::is_regular_file(path, ec)) return InvalidArgument("not a regular file: " + path.string());
  const uint64_t size = fs::file_size(path, ec);
  if (ec) return IoError("cannot stat " + path.string() + ": " + ec.message());
  if (size > max_bytes)
    return ResourceExhausted(path.string() + " is " + std::to_string(size) +
                             " bytes, over the limit of " + std::to_string(max_bytes));
  Bytes data(size);
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return IoError("cannot open " + path.string());
  const size_t got = size ? std::fread(data.data(), 1, size, f) : 0;
  std::fclose(f);
  if (got != size) return IoError("short read on " + path.string());
  return data;
}

Status WriteFileBytes(const fs::path& path, const Bytes& bytes) {
  std::error_code ec;
  if (path.has_parent_path()) fs::create_directories(path.parent_path(), ec);
  const fs::path tmp = path.string() + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) return IoError("cannot write " + path.string());
  const size_t put = bytes.empty() ? 0 : std::fwrite(bytes.data(), 1, bytes.size(), f);
  const bool ok = put == bytes.size() && std::fclose(f) == 0;
  if (!ok) {
    fs::remove(tmp, ec);
    return IoError("short write on " + path.string());
  }
  fs::rename(tmp, path, ec);
  if (ec) return IoError("cannot rename onto " + path.string() + ": " + ec.message());
  return Status::Ok();
}

}  // namespace lodsmith
