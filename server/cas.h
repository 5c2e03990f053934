// Content-addressed blob store on the filesystem: blobs named by their SHA-256 (hex), written to a
// temporary file, fsynced, renamed into place (and the folder fsynced), so a blob is either
// absent or complete after any crash. Reads verify the digest. Thread-safe.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <set>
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

  // Removes the blobs not in `keep` that were last stored before `before` (a Put of an existing
  // blob renews it). Returns the blobs and bytes removed.
  StatusOr<std::pair<uint64_t, uint64_t>> RemoveUnreferenced(const std::set<std::string>& keep, std::filesystem::file_time_type before);

 private:
  explicit BlobStore(std::filesystem::path root) : root_(std::move(root)) {}
  std::filesystem::path PathOf(const std::string& sha256) const;
  std::filesystem::path root_;
  // Orders a Put that renews an existing blob against RemoveUnreferenced's check and removal of
  // it (a renewed blob is never removed under the caller that renewed it).
  std::shared_ptr<std::mutex> renew_ = std::make_shared<std::mutex>();
};

}  // namespace lodsmith::server
