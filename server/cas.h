// Content-addressed blob store on the filesystem: blobs named by their SHA-256 (hex), written to a
// temporary file, fsynced, renamed into place (and the folder fsynced), so a blob is either
// absent or complete after any crash. Reads verify the digest. Thread-safe.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "job/job.h"

namespace lodsmith::server {

class BlobStore {
 public:
  // Creates `root` (and its tmp/ folder) when missing; removes stale temporary files.
  static StatusOr<BlobStore> Open(const std::filesystem::path& root);

  // Stores `bytes`; returns their digest. `*existed` tells whether an identical blob was there.
  StatusOr<std::string> Put(const std::string& bytes, bool* existed = nullptr);
  // Reads a blob and checks its digest (a corrupted blob is reported, never returned).
  StatusOr<std::string> Get(const std::string& sha256) const;
  bool Has(const std::string& sha256) const;
  StatusOr<uint64_t> Size(const std::string& sha256) const;

  static bool IsDigest(const std::string& s);  // 64 lowercase hex digits

 private:
  explicit BlobStore(std::filesystem::path root) : root_(std::move(root)) {}
  std::filesystem::path PathOf(const std::string& sha256) const;
  std::filesystem::path root_;
};

}  // namespace lodsmith::server
