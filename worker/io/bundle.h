// AssetBundle: the only way importers read files. An asset is one main file plus side files
// (buffers, textures, MTL) that must sit in the same folder tree. URIs are resolved relative to
// the bundle root; absolute paths, `..`, any URI scheme (file:, http:, ...) and symlinks that leave
// the root are refused, so an asset can never make lodsmith read a file outside its own folder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "io/limits.h"

namespace lodsmith {

using Bytes = std::vector<uint8_t>;

// Percent-decodes a URI reference ("a%20b.png" -> "a b.png"). Fails on malformed escapes.
StatusOr<std::string> PercentDecode(std::string_view uri);

// Checks that `relative` (already percent-decoded) names a file inside a bundle: not empty, no
// scheme, not absolute, no `..` component, no NUL or backslash.
Status CheckBundlePath(std::string_view relative);

class AssetBundle {
 public:
  // `root` is the folder that holds the asset; `limits` caps every read.
  AssetBundle(std::filesystem::path root, const ImportLimits& limits);

  // Reads a file named by a (percent-decoded) path relative to the root, refusing anything
  // outside it and anything over the per-file or total byte limit.
  StatusOr<Bytes> Read(std::string_view relative);
  bool Exists(std::string_view relative) const;

  const std::filesystem::path& root() const { return root_; }
  uint64_t bytes_read() const { return bytes_read_; }

 private:
  StatusOr<std::filesystem::path> Resolve(std::string_view relative) const;

  std::filesystem::path root_;
  std::filesystem::path canonical_root_;  // resolved once; empty when the root cannot be resolved
  ImportLimits limits_;
  uint64_t bytes_read_ = 0;
};

// Reads a whole file with a size cap (used for the main file of an asset).
StatusOr<Bytes> ReadFileCapped(const std::filesystem::path& path, uint64_t max_bytes);
Status WriteFileBytes(const std::filesystem::path& path, const Bytes& bytes);

}  // namespace lodsmith

namespace lodsmith {

// The side files an asset's main file references, as bundle paths relative to its folder: a
// glTF's (or GLB's) buffer and image URIs, an OBJ's MTL libraries and their texture maps. Data
// URIs are skipped; paths that leave the folder are refused; files that do not exist are left
// out (the importer reports them). For packing an asset into an upload.
StatusOr<std::vector<std::string>> ListSideFiles(const std::filesystem::path& main_file, const ImportLimits& limits);

}  // namespace lodsmith
