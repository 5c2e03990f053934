// glTF 2.0 import through tinygltf; KHR_draco_mesh_compression is decoded here with Draco, not
// by tinygltf's decoder (which indexes bufferViews, accessors and Draco attribute ids unchecked:
// found by fuzz_gltf).
// Before tinygltf sees the file, a pre-pass validates the GLB container and the JSON's declared
// sizes and URIs against ImportLimits, so nothing a file claims is allocated unchecked. tinygltf
// reads side files only through callbacks bound to the AssetBundle, and images are decoded by
// OpenImageIO (image_io) rather than stb, with the same limits.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_INCLUDE_STB_IMAGE
#define TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE
#define TINYGLTF_USE_CPP14
#include <tiny_gltf.h>

#include <draco/compression/decode.h>
#include <meshoptimizer.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <tuple>
#include <unordered_set>

#include "core/mat4.h"
#include "io/alloc_budget.h"
#include "io/export.h"
#include "io/gltf_schema.h"
#include "io/image_io.h"
#include "io/material_ranges.h"
#include "io/import.h"

namespace lodsmith {
namespace {

using Mat4 = Mat4d;  // column-major, as glTF

Mat4 NodeMatrix(const tinygltf::Node& n) {
  if (n.matrix.size() == 16) {
    Mat4 m;
    for (int i = 0; i < 16; ++i) m[i] = n.matrix[i];
    return m;
  }
  Mat4 t = Mat4Identity(), r = Mat4Identity(), s = Mat4Identity();
  if (n.translation.size() == 3) { t[12] = n.translation[0]; t[13] = n.translation[1]; t[14] = n.translation[2]; }
  if (n.rotation.size() == 4) {
    const double x = n.rotation[0], y = n.rotation[1], z = n.rotation[2], w = n.rotation[3];
    r = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0,
         2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0,
         2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0,
         0, 0, 0, 1};
  }
  if (n.scale.size() == 3) { s[0] = n.scale[0]; s[5] = n.scale[1]; s[10] = n.scale[2]; }
  return MulMat4(t, MulMat4(r, s));
}

// --- Pre-pass: GLB container and declared sizes -------------------------------------------

struct GlbParts {
  std::string_view json;
  uint64_t bin_length = 0;
  uint64_t bin_offset = 0;  // of the BIN chunk's data in the file
  bool has_bin = false;
};

uint32_t ReadU32(const uint8_t* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return v;  // glTF is little-endian; so is every platform lodsmith builds on
}

StatusOr<GlbParts> ParseGlbContainer(const Bytes& b) {
  if (b.size() < 20) return InvalidArgument("truncated GLB: " + std::to_string(b.size()) + " bytes, the header alone is 20");
  if (ReadU32(&b[4]) != 2) return Unimplemented("GLB version " + std::to_string(ReadU32(&b[4])) + " (only 2 is supported)");
  const uint64_t length = ReadU32(&b[8]);
  if (length > b.size())
    return InvalidArgument("truncated GLB: header declares " + std::to_string(length) + " bytes, file has " + std::to_string(b.size()));
  if (length < 20) return InvalidArgument("GLB header declares a length of " + std::to_string(length) + " bytes");
  GlbParts parts;
  uint64_t offset = 12;
  int chunk = 0;
  while (offset + 8 <= length) {
    const uint64_t clen = ReadU32(&b[offset]);
    const uint32_t ctype = ReadU32(&b[offset + 4]);
    if (offset + 8 + clen > length)
      return InvalidArgument("GLB chunk " + std::to_string(chunk) + " declares " + std::to_string(clen) +
                             " bytes but only " + std::to_string(length - offset - 8) + " remain");
    if (chunk == 0) {
      if (ctype != 0x4E4F534A) return InvalidArgument("the first GLB chunk is not JSON");
      parts.json = std::string_view(reinterpret_cast<const char*>(&b[offset + 8]), clen);
    } else if (chunk == 1 && ctype == 0x004E4942) {
      parts.has_bin = true;
      parts.bin_length = clen;
      parts.bin_offset = offset + 8;
    }
    offset += 8 + clen;
    ++chunk;
  }
  if (chunk == 0) return InvalidArgument("GLB has no JSON chunk");
  if (offset != length && offset + 8 > length && offset < length)
    return InvalidArgument("GLB has " + std::to_string(length - offset) + " trailing bytes after its last chunk");
  return parts;
}

uint64_t JsonU64(const nlohmann::json& j, const char* key, uint64_t fallback = 0) {
  auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return fallback;
  if (it->is_number_unsigned()) return it->get<uint64_t>();
  if (it->is_number_integer()) {
    const int64_t v = it->get<int64_t>();
    return v < 0 ? UINT64_MAX : uint64_t(v);
  }
  const double d = it->get<double>();
  return (d < 0 || !std::isfinite(d)) ? UINT64_MAX : d > 1.8e19 ? UINT64_MAX : uint64_t(d);
}

Status CheckUri(const std::string& uri, const char* what, size_t index, const AssetBundle& bundle) {
  if (uri.rfind("data:", 0) == 0) return Status::Ok();
  ASSIGN_OR_RETURN(std::string decoded, PercentDecode(uri));
  Status st = CheckBundlePath(decoded);
  if (!st.ok()) return st.WithContext(std::string(what) + " " + std::to_string(index));
  if (!bundle.Exists(decoded))
    return NotFound(std::string(what) + " " + std::to_string(index) + ": side file '" + decoded +
                    "' is missing from the asset's folder");
  return Status::Ok();
}

// KHR_draco_mesh_compression is decoded by the converter, not by tinygltf; tinygltf without its
// Draco decoder refuses an indices accessor without a bufferView, which Draco primitives have, so
// their "indices" (only a declaration: Draco holds the faces) are dropped before tinygltf reads
// the JSON. Returns whether any primitive was changed.
bool DropDracoIndices(nlohmann::json& j) {
  bool changed = false;
  auto meshes = j.find("meshes");
  if (meshes == j.end() || !meshes->is_array()) return false;
  for (auto& mesh : *meshes) {
    if (!mesh.is_object() || !mesh.contains("primitives") || !mesh["primitives"].is_array()) continue;
    for (auto& prim : mesh["primitives"]) {
      if (!prim.is_object() || !prim.contains("extensions") || !prim["extensions"].is_object()) continue;
      if (prim["extensions"].contains("KHR_draco_mesh_compression") && prim.erase("indices") > 0) changed = true;
    }
  }
  return changed;
}

// --- EXT_meshopt_compression ---------------------------------------------------------------------
// A compressed bufferView: its extension names the compressed bytes (another buffer's range) and
// their layout; the parent view's own range receives the decoded data. gltfpack writes such
// files with a placeholder buffer (no uri, often marked `fallback`) that holds nothing until the
// views decoding into it are decoded. meshoptimizer's decoders do the decoding (they are written
// for untrusted input); every precondition they assert is checked here first.

struct MeshoptView {
  size_t view = 0;                                  // the parent bufferView
  uint64_t buffer = 0, offset = 0, length = 0;      // the compressed bytes
  uint64_t stride = 0, count = 0;                   // the decoded layout
  enum Mode { kAttributes, kTriangles, kIndices } mode = kAttributes;
  enum Filter { kNone, kOctahedral, kQuaternion, kExponential } filter = kNone;
};

// The extension of bufferView `i` (JSON `v`), checked against the spec's rules and the buffers'
// declared lengths. Returns nullopt when the view has no such extension.
StatusOr<std::optional<MeshoptView>> ParseMeshoptView(const nlohmann::json& v, size_t i,
                                                      const std::vector<uint64_t>& buffer_lengths) {
  auto exts = v.find("extensions");
  if (exts == v.end() || !exts->is_object()) return std::optional<MeshoptView>();
  auto it = exts->find("EXT_meshopt_compression");
  if (it == exts->end()) return std::optional<MeshoptView>();
  const std::string what = "bufferView " + std::to_string(i) + ": EXT_meshopt_compression";
  const nlohmann::json& e = *it;
  if (!e.is_object()) return InvalidArgument(what + " is not an object");
  MeshoptView m;
  m.view = i;
  m.buffer = JsonU64(e, "buffer", UINT64_MAX);
  m.offset = JsonU64(e, "byteOffset", 0);
  m.length = JsonU64(e, "byteLength", UINT64_MAX);
  m.stride = JsonU64(e, "byteStride", UINT64_MAX);
  m.count = JsonU64(e, "count", UINT64_MAX);
  for (auto [value, key] : {std::pair{m.buffer, "buffer"}, {m.length, "byteLength"}, {m.stride, "byteStride"}, {m.count, "count"}})
    if (value == UINT64_MAX) return InvalidArgument(what + " has no valid '" + key + "'");
  if (m.offset == UINT64_MAX) return InvalidArgument(what + " has an invalid 'byteOffset'");
  if (m.buffer >= buffer_lengths.size()) return OutOfRange(what + ": buffer " + std::to_string(m.buffer) + " does not exist");
  if (m.offset > buffer_lengths[m.buffer] || m.length > buffer_lengths[m.buffer] - m.offset)
    return OutOfRange(what + ": the compressed data (offset " + std::to_string(m.offset) + ", length " +
                      std::to_string(m.length) + ") runs past buffer " + std::to_string(m.buffer) + " (" +
                      std::to_string(buffer_lengths[m.buffer]) + " bytes)");
  const std::string mode = e.contains("mode") && e["mode"].is_string() ? e["mode"].get<std::string>() : "";
  if (mode == "ATTRIBUTES") m.mode = MeshoptView::kAttributes;
  else if (mode == "TRIANGLES") m.mode = MeshoptView::kTriangles;
  else if (mode == "INDICES") m.mode = MeshoptView::kIndices;
  else return InvalidArgument(what + ": mode '" + mode + "' is not ATTRIBUTES, TRIANGLES or INDICES");
  std::string filter = "NONE";
  if (e.contains("filter")) {
    if (!e["filter"].is_string()) return InvalidArgument(what + ": filter is not a string");
    filter = e["filter"].get<std::string>();
  }
  if (filter == "NONE") m.filter = MeshoptView::kNone;
  else if (filter == "OCTAHEDRAL") m.filter = MeshoptView::kOctahedral;
  else if (filter == "QUATERNION") m.filter = MeshoptView::kQuaternion;
  else if (filter == "EXPONENTIAL") m.filter = MeshoptView::kExponential;
  else return InvalidArgument(what + ": filter '" + filter + "' is not NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL");
  const std::string stride = std::to_string(m.stride);
  if (m.mode == MeshoptView::kAttributes) {
    if (m.stride == 0 || m.stride % 4 != 0 || m.stride > 256)
      return InvalidArgument(what + ": byteStride " + stride + " of ATTRIBUTES data is not a multiple of 4 up to 256");
  } else {
    if (m.stride != 2 && m.stride != 4) return InvalidArgument(what + ": byteStride " + stride + " of index data is not 2 or 4");
    if (m.filter != MeshoptView::kNone) return InvalidArgument(what + ": index data takes no filter (" + filter + ")");
    if (m.mode == MeshoptView::kTriangles && m.count % 3 != 0)
      return InvalidArgument(what + ": TRIANGLES count " + std::to_string(m.count) + " is not a multiple of 3");
  }
  if (m.filter == MeshoptView::kOctahedral && m.stride != 4 && m.stride != 8)
    return InvalidArgument(what + ": the OCTAHEDRAL filter needs a byteStride of 4 or 8, not " + stride);
  if (m.filter == MeshoptView::kQuaternion && m.stride != 8)
    return InvalidArgument(what + ": the QUATERNION filter needs a byteStride of 8, not " + stride);
  const uint64_t parent_length = JsonU64(v, "byteLength", UINT64_MAX);
  if (m.count > parent_length / m.stride || m.count * m.stride != parent_length)
    return InvalidArgument(what + ": " + std::to_string(m.count) + " elements of " + stride + " bytes do not fill the view's " +
                           std::to_string(parent_length) + " bytes");
  if (v.contains("byteStride") && JsonU64(v, "byteStride", UINT64_MAX) != m.stride)
    return InvalidArgument(what + ": byteStride " + stride + " differs from the view's own");
  // The codec's densest case is 2 header bits for 16 equal bytes (64:1; the index codecs reach
  // less), so a view that claims more than 64 decoded bytes per compressed byte is not one
  // meshoptimizer wrote, and nothing is allocated for the claim.
  if (parent_length / 64 > m.length)
    return InvalidArgument(what + ": " + std::to_string(m.length) + " compressed bytes cannot decode to " +
                           std::to_string(parent_length) + " (the codec holds at most 64 bytes per byte)");
  return std::optional<MeshoptView>(m);
}

// Decodes every compressed view into its parent view's bytes (after tinygltf has loaded the
// buffers: the sources hold the compressed data, placeholders zeros as far as their views reach).
Status DecodeMeshoptViews(tinygltf::Model& model, const std::vector<MeshoptView>& views) {
  for (const MeshoptView& m : views) {
    const std::string what = "bufferView " + std::to_string(m.view) + ": EXT_meshopt_compression";
    const tinygltf::BufferView& view = model.bufferViews.at(m.view);
    const std::vector<unsigned char>& src = model.buffers.at(m.buffer).data;
    if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size())
      return OutOfRange(what + ": the view's buffer does not exist");
    std::vector<unsigned char>& dst = model.buffers[size_t(view.buffer)].data;
    const uint64_t bytes = m.count * m.stride;
    if (m.offset > src.size() || m.length > src.size() - m.offset || view.byteOffset > dst.size() || bytes > dst.size() - view.byteOffset)
      return OutOfRange(what + ": the data runs past its buffer");
    if (size_t(view.buffer) == m.buffer && m.offset < view.byteOffset + bytes && view.byteOffset < m.offset + m.length)
      return InvalidArgument(what + ": the compressed data overlaps the view it decodes into");
    unsigned char* out = dst.data() + view.byteOffset;
    const unsigned char* in = src.data() + m.offset;
    const int rc = m.mode == MeshoptView::kAttributes ? meshopt_decodeVertexBuffer(out, m.count, m.stride, in, m.length)
                   : m.mode == MeshoptView::kTriangles ? meshopt_decodeIndexBuffer(out, m.count, m.stride, in, m.length)
                                                       : meshopt_decodeIndexSequence(out, m.count, m.stride, in, m.length);
    if (rc != 0)
      return InvalidArgument(what + ": the compressed data does not decode (" +
                             (rc == -1 ? std::string("unsupported version or header") : rc == -2 ? std::string("truncated or malformed")
                                                                                                   : "error " + std::to_string(rc)) + ")");
    switch (m.filter) {
      case MeshoptView::kNone: break;
      case MeshoptView::kOctahedral: meshopt_decodeFilterOct(out, m.count, m.stride); break;
      case MeshoptView::kQuaternion: meshopt_decodeFilterQuat(out, m.count, m.stride); break;
      case MeshoptView::kExponential: meshopt_decodeFilterExp(out, m.count, m.stride); break;
    }
  }
  return Status::Ok();
}

// Checks declared sizes and URIs before tinygltf allocates anything for them. When the JSON has
// to change for tinygltf (DropDracoIndices), the new text is left in `rewritten`.
// EXT_meshopt_compression's views come back in `meshopt`, and its placeholder buffers (only
// compressed views decode into them) in `placeholders` (the synthetic uri the rewritten JSON gives
// each -> its byteLength), which the file callbacks serve as zeros for the decoder to fill.
Status PrePass(std::string_view json_text, const GlbParts* glb, const AssetBundle& bundle, const ImportLimits& limits,
               std::string& rewritten, std::vector<MeshoptView>& meshopt, std::map<std::string, uint64_t>& placeholders) {
  nlohmann::json j = nlohmann::json::parse(json_text.begin(), json_text.end(), nullptr, false);
  if (j.is_discarded()) return InvalidArgument("the glTF JSON does not parse");
  // A glTF 1.0 asset fails the 2.0 schema at its first dictionary ("/accessors: expected an
  // array"): name the version instead (1.0 files say "1.0", some exporters wrote the number 1).
  if (auto a = j.find("asset"); j.is_object() && a != j.end() && a->is_object() && a->contains("version")) {
    const auto& v = (*a)["version"];
    if (v.is_number()) return Unimplemented("glTF version " + v.dump() + " (only 2.x is supported)");
    if (v.is_string() && v.get<std::string>().rfind("2.", 0) != 0)
      return Unimplemented("glTF version " + v.get<std::string>() + " (only 2.x is supported)");
  }
  RETURN_IF_ERROR(CheckGltfSchema(j));
  auto asset = j.find("asset");
  if (asset == j.end() || !asset->is_object()) return InvalidArgument("missing required 'asset' object");
  auto version = asset->find("version");
  if (version == asset->end() || !version->is_string()) return InvalidArgument("missing 'asset.version'");
  if (version->get<std::string>().rfind("2.", 0) != 0)
    return Unimplemented("glTF version " + version->get<std::string>() + " (only 2.x is supported)");
  uint64_t total = 0;
  std::vector<uint64_t> buffer_lengths;
  std::vector<size_t> no_uri;    // buffers with neither a uri nor the GLB binary chunk
  std::vector<size_t> with_uri;  // buffers with a uri (checked once placeholders are known)
  if (auto buffers = j.find("buffers"); buffers != j.end() && buffers->is_array()) {
    for (size_t i = 0; i < buffers->size(); ++i) {
      const auto& buf = (*buffers)[i];
      if (!buf.is_object()) return InvalidArgument("buffer " + std::to_string(i) + " is not an object");
      const uint64_t len = JsonU64(buf, "byteLength", UINT64_MAX);
      if (len == UINT64_MAX) return InvalidArgument("buffer " + std::to_string(i) + " has no valid byteLength");
      buffer_lengths.push_back(len);
      if (len > limits.max_file_bytes)
        return ResourceExhausted("buffer " + std::to_string(i) + " declares " + std::to_string(len) +
                                 " bytes, over the limit of " + std::to_string(limits.max_file_bytes));
      total += len;
      if (buf.contains("uri")) {
        if (!buf["uri"].is_string()) return InvalidArgument("buffer " + std::to_string(i) + ": uri is not a string");
        with_uri.push_back(i);
      } else if (i == 0 && glb) {
        if (!glb->has_bin) return InvalidArgument("buffer 0 refers to the GLB binary chunk, which is missing");
        if (len > glb->bin_length)
          return InvalidArgument("buffer 0 declares " + std::to_string(len) + " bytes but the GLB binary chunk has " +
                                 std::to_string(glb->bin_length));
      } else {
        no_uri.push_back(i);  // an EXT_meshopt_compression placeholder, or an error (below)
      }
    }
  }
  if (total > limits.max_total_bytes)
    return ResourceExhausted("buffers declare " + std::to_string(total) + " bytes in all, over the limit of " +
                             std::to_string(limits.max_total_bytes));
  // Every bufferView inside its buffer: tinygltf hands image bufferViews to the image callback
  // without a bounds check (found by fuzz_glb).
  if (auto views = j.find("bufferViews"); views != j.end() && views->is_array()) {
    for (size_t i = 0; i < views->size(); ++i) {
      const auto& v = (*views)[i];
      if (!v.is_object()) return InvalidArgument("bufferView " + std::to_string(i) + " is not an object");
      const uint64_t b = JsonU64(v, "buffer", UINT64_MAX), off = JsonU64(v, "byteOffset", 0), len = JsonU64(v, "byteLength", UINT64_MAX);
      if (b >= buffer_lengths.size()) return OutOfRange("bufferView " + std::to_string(i) + ": buffer does not exist");
      if (off == UINT64_MAX || len == UINT64_MAX || off > buffer_lengths[b] || len > buffer_lengths[b] - off)
        return OutOfRange("bufferView " + std::to_string(i) + " (offset " + std::to_string(off) + ", length " +
                          std::to_string(len) + ") runs past buffer " + std::to_string(b) + " (" +
                          std::to_string(buffer_lengths[b]) + " bytes)");
      ASSIGN_OR_RETURN(std::optional<MeshoptView> m, ParseMeshoptView(v, i, buffer_lengths));
      if (m) meshopt.push_back(*m);
    }
  }
  // A placeholder: a buffer that only compressed views decode into (every view on it is one, and
  // no compressed data comes from it). Its own data, if it has any, is never needed: a fallback
  // buffer's file (gltfpack -cf) is not read, and need not be there. A buffer without data is
  // valid only as a placeholder.
  // One pass over the views and one over the compressed ones (a file may have many of both).
  const nlohmann::json no_views = nlohmann::json::array();
  const nlohmann::json& views = j.contains("bufferViews") && j["bufferViews"].is_array() ? j["bufferViews"] : no_views;
  const size_t nb = buffer_lengths.size();
  std::vector<uint8_t> compressed(views.size(), 0), used(nb, 0), plain(nb, 0), source(nb, 0);
  std::vector<uint64_t> extent(nb, 4);  // how far the views decoding into each buffer reach
  for (const MeshoptView& m : meshopt) {
    compressed[m.view] = 1;
    source[m.buffer] = 1;
    const uint64_t b = JsonU64(views[m.view], "buffer", UINT64_MAX);  // checked above: a buffer
    extent[b] = std::max(extent[b], JsonU64(views[m.view], "byteOffset", 0) + m.count * m.stride);
  }
  for (size_t i = 0; i < views.size(); ++i) {
    const uint64_t b = JsonU64(views[i], "buffer", UINT64_MAX);
    used[b] = 1;
    plain[b] |= !compressed[i];
  }
  auto placeholder = [&](size_t b) { return used[b] && !plain[b] && !source[b]; };
  std::vector<size_t> placeholder_buffers;
  for (size_t b : with_uri) {
    if (placeholder(b)) placeholder_buffers.push_back(b);
    else RETURN_IF_ERROR(CheckUri(j["buffers"][b]["uri"].get<std::string>(), "buffer", b, bundle));
  }
  for (size_t b : no_uri) {
    if (!placeholder(b))
      return InvalidArgument("buffer " + std::to_string(b) + " has no uri" +
                             (meshopt.empty() ? ""
                              : source[b]     ? " and holds EXT_meshopt_compression data"
                              : plain[b]      ? " and a bufferView without EXT_meshopt_compression reads it"
                                              : ""));
    placeholder_buffers.push_back(b);
  }
  // Only the part the views decode into is allocated (a placeholder may declare more).
  for (size_t b : placeholder_buffers) {
    const std::string uri = "lodsmith:meshopt-placeholder-" + std::to_string(b);
    placeholders[uri] = extent[b];
    j["buffers"][b]["uri"] = uri;
    j["buffers"][b]["byteLength"] = extent[b];
  }
  if (auto images = j.find("images"); images != j.end() && images->is_array()) {
    for (size_t i = 0; i < images->size(); ++i) {
      const auto& img = (*images)[i];
      if (img.is_object() && img.contains("uri") && img["uri"].is_string())
        RETURN_IF_ERROR(CheckUri(img["uri"].get<std::string>(), "image", i, bundle));
    }
  }
  if (auto accessors = j.find("accessors"); accessors != j.end() && accessors->is_array()) {
    for (size_t i = 0; i < accessors->size(); ++i) {
      const auto& a = (*accessors)[i];
      if (!a.is_object()) continue;
      const uint64_t count = JsonU64(a, "count", 0);
      if (count > limits.max_accessor_elements)
        return ResourceExhausted("accessor " + std::to_string(i) + " declares " + std::to_string(count) +
                                 " elements, over the limit of " + std::to_string(limits.max_accessor_elements));
    }
  }
  if (auto nodes = j.find("nodes"); nodes != j.end() && nodes->is_array() && nodes->size() > limits.max_nodes)
    return ResourceExhausted(std::to_string(nodes->size()) + " nodes, over the limit of " + std::to_string(limits.max_nodes));
  rewritten.clear();
  if (DropDracoIndices(j) || !placeholders.empty()) rewritten = j.dump();
  return Status::Ok();
}

// --- tinygltf callbacks bound to the bundle ---------------------------------------------------

struct CallbackContext {
  AssetBundle* bundle;
  std::string error;
  std::map<std::string, uint64_t> placeholders;  // EXT_meshopt_compression's, served as zeros
};

bool FsFileExists(const std::string& path, void* user) {
  auto* ctx = static_cast<CallbackContext*>(user);
  return ctx->placeholders.count(path) > 0 || ctx->bundle->Exists(path);
}

std::string FsExpand(const std::string& path, void*) { return path; }

bool FsReadWholeFile(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  auto* ctx = static_cast<CallbackContext*>(user);
  if (auto it = ctx->placeholders.find(path); it != ctx->placeholders.end()) {
    out->assign(size_t(it->second), 0);  // within the limits PrePass checked
    return true;
  }
  auto bytes = ctx->bundle->Read(path);
  if (!bytes.ok()) {
    if (err) *err += bytes.status().message();
    ctx->error = bytes.status().message();
    return false;
  }
  *out = std::move(bytes).value();
  return true;
}

bool FsWriteWholeFile(std::string* err, const std::string&, const std::vector<unsigned char>&, void*) {
  if (err) *err = "lodsmith never writes through the importer";
  return false;
}

// Keeps the encoded bytes; OpenImageIO decodes them later with the project's limits.
bool KeepImageBytes(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                    const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);
  image->width = -1;
  image->height = -1;
  image->as_is = true;
  return true;
}

// --- Accessors ------------------------------------------------------------------------------

int ComponentCount(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT2: return 4;
    case TINYGLTF_TYPE_MAT3: return 9;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

int ComponentSize(int ct) {
  switch (ct) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT: return 4;
    default: return 0;
  }
}

double ReadComponent(const uint8_t* p, int ct, bool normalized) {
  switch (ct) {
    case TINYGLTF_COMPONENT_TYPE_BYTE: { int8_t v; std::memcpy(&v, p, 1); return normalized ? std::max(v / 127.0, -1.0) : v; }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE: { uint8_t v = *p; return normalized ? v / 255.0 : v; }
    case TINYGLTF_COMPONENT_TYPE_SHORT: { int16_t v; std::memcpy(&v, p, 2); return normalized ? std::max(v / 32767.0, -1.0) : v; }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: { uint16_t v; std::memcpy(&v, p, 2); return normalized ? v / 65535.0 : v; }
    case TINYGLTF_COMPONENT_TYPE_INT: { int32_t v; std::memcpy(&v, p, 4); return v; }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: { uint32_t v; std::memcpy(&v, p, 4); return v; }
    case TINYGLTF_COMPONENT_TYPE_FLOAT: { float v; std::memcpy(&v, p, 4); return v; }
    default: return 0;
  }
}

// Reads one bufferView-backed block of `count` elements of `ncomp` components into `out`
// (doubles, count * ncomp), with every byte range checked.
Status ReadBlock(const tinygltf::Model& m, int view_index, uint64_t byte_offset, uint64_t count, int ncomp,
                 int ct, bool normalized, std::vector<double>& out, const std::string& what) {
  if (view_index < 0 || view_index >= int(m.bufferViews.size()))
    return OutOfRange(what + ": bufferView " + std::to_string(view_index) + " does not exist");
  const tinygltf::BufferView& view = m.bufferViews[view_index];
  if (view.buffer < 0 || view.buffer >= int(m.buffers.size()))
    return OutOfRange(what + ": buffer " + std::to_string(view.buffer) + " does not exist");
  const auto& data = m.buffers[view.buffer].data;
  const uint64_t elem = uint64_t(ComponentSize(ct)) * ncomp;
  const uint64_t stride = view.byteStride ? view.byteStride : elem;
  if (stride < elem) return InvalidArgument(what + ": byteStride " + std::to_string(stride) + " is smaller than the element");
  if (uint64_t(view.byteOffset) + view.byteLength > data.size())
    return OutOfRange(what + ": bufferView " + std::to_string(view_index) + " runs past the end of its buffer");
  if (count > 0 && byte_offset + (count - 1) * stride + elem > view.byteLength)
    return OutOfRange(what + ": " + std::to_string(count) + " elements run past the end of bufferView " +
                      std::to_string(view_index));
  out.resize(count * ncomp);
  const uint8_t* base = data.data() + view.byteOffset + byte_offset;
  const int cs = ComponentSize(ct);
  for (uint64_t i = 0; i < count; ++i)
    for (int c = 0; c < ncomp; ++c) out[i * ncomp + c] = ReadComponent(base + i * stride + c * cs, ct, normalized);
  return Status::Ok();
}

// Reads an accessor as doubles (count * components), applying normalization and sparse storage.
Status ReadAccessor(const tinygltf::Model& m, int index, std::vector<double>& out, int& ncomp, const std::string& what,
                    const ImportLimits& limits) {
  if (index < 0 || index >= int(m.accessors.size()))
    return OutOfRange(what + ": accessor " + std::to_string(index) + " does not exist");
  const tinygltf::Accessor& a = m.accessors[index];
  ncomp = ComponentCount(a.type);
  if (ncomp == 0 || ComponentSize(a.componentType) == 0)
    return InvalidArgument(what + ": accessor " + std::to_string(index) + " has an invalid type or componentType");
  if (a.count > limits.max_accessor_elements)
    return ResourceExhausted(what + ": accessor " + std::to_string(index) + " is too large");
  if (a.bufferView >= 0) {
    RETURN_IF_ERROR(ReadBlock(m, a.bufferView, a.byteOffset, a.count, ncomp, a.componentType, a.normalized, out, what));
  } else {
    out.assign(a.count * ncomp, 0.0);
  }
  if (a.sparse.isSparse) {
    const uint64_t n = a.sparse.count;
    if (n > a.count) return InvalidArgument(what + ": sparse count exceeds the accessor count");
    std::vector<double> idx, val;
    RETURN_IF_ERROR(ReadBlock(m, a.sparse.indices.bufferView, a.sparse.indices.byteOffset, n, 1,
                              a.sparse.indices.componentType, false, idx, what + " (sparse indices)"));
    RETURN_IF_ERROR(ReadBlock(m, a.sparse.values.bufferView, a.sparse.values.byteOffset, n, ncomp, a.componentType,
                              a.normalized, val, what + " (sparse values)"));
    for (uint64_t i = 0; i < n; ++i) {
      const double t = idx[i];
      if (t < 0 || t >= double(a.count)) return OutOfRange(what + ": sparse index out of range");
      for (int c = 0; c < ncomp; ++c) out[uint64_t(t) * ncomp + c] = val[i * ncomp + c];
    }
  }
  return Status::Ok();
}

// --- KHR_materials_* ------------------------------------------------------------------------------

// The material extensions a LOD carries, with their factors and textures. Each field is checked
// against the range its specification gives and each textureInfo against the schema, so nothing
// of the file's JSON reaches the output unread. (KHR_materials_pbrSpecularGlossiness is not
// here: its diffuse becomes the base color.)
struct MaterialField {
  const char* name;
  int components;     // 1: a number; 3: an array of three
  double min, max;    // inclusive
  bool zero_ok = false;  // 0 is allowed besides [min, max] (KHR_materials_ior)
};
struct MaterialExtensionRule {
  const char* name;
  std::vector<MaterialField> fields;
  std::vector<const char*> textures = {};  // textureInfo keys (a normal map's has a scale: ExtensionTexture::IsNormalMap)
};
const std::vector<MaterialExtensionRule>& MaterialExtensionRules() {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  static const std::vector<MaterialExtensionRule> rules = {
      {"KHR_materials_anisotropy", {{"anisotropyStrength", 1, 0, 1}, {"anisotropyRotation", 1, -kInf, kInf}}, {"anisotropyTexture"}},
      {"KHR_materials_clearcoat", {{"clearcoatFactor", 1, 0, 1}, {"clearcoatRoughnessFactor", 1, 0, 1}},
       {"clearcoatTexture", "clearcoatRoughnessTexture", "clearcoatNormalTexture"}},
      {"KHR_materials_diffuse_transmission", {{"diffuseTransmissionFactor", 1, 0, 1}, {"diffuseTransmissionColorFactor", 3, 0, 1}},
       {"diffuseTransmissionTexture", "diffuseTransmissionColorTexture"}},
      {"KHR_materials_dispersion", {{"dispersion", 1, 0, kInf}}},
      {"KHR_materials_emissive_strength", {{"emissiveStrength", 1, 0, kInf}}},
      {"KHR_materials_ior", {{"ior", 1, 1, kInf, true}}},
      {"KHR_materials_iridescence", {{"iridescenceFactor", 1, 0, 1}, {"iridescenceIor", 1, 1, kInf},
                                     {"iridescenceThicknessMinimum", 1, 0, kInf}, {"iridescenceThicknessMaximum", 1, 0, kInf}},
       {"iridescenceTexture", "iridescenceThicknessTexture"}},
      {"KHR_materials_sheen", {{"sheenColorFactor", 3, 0, 1}, {"sheenRoughnessFactor", 1, 0, 1}}, {"sheenColorTexture", "sheenRoughnessTexture"}},
      {"KHR_materials_specular", {{"specularFactor", 1, 0, 1}, {"specularColorFactor", 3, 0, kInf}}, {"specularTexture", "specularColorTexture"}},
      {"KHR_materials_transmission", {{"transmissionFactor", 1, 0, 1}}, {"transmissionTexture"}},
      {"KHR_materials_unlit", {}},
      {"KHR_materials_volume", {{"thicknessFactor", 1, 0, kInf}, {"attenuationDistance", 1, 1e-300, kInf},
                                {"attenuationColor", 3, 0, 1}}, {"thicknessTexture"}},
  };
  return rules;
}

// A texture of a material extension, as read: the textureInfo's key, and the info itself.
struct ExtensionTextureInfo {
  std::string key;
  tinygltf::TextureInfo info;
  double scale = 1;  // a normal texture's
};

// Extension `name` of a material (`value`, its object) as JSON text for Material::extensions
// (its factors) and its textures, or why it is not carried ("" and `why` set). A textureInfo is
// checked as the schema has it: an index, optionally texCoord, a normal texture's scale and
// KHR_texture_transform; whether the texture exists and which UV set it reads is the caller's.
std::string CarriedMaterialExtension(const std::string& name, const tinygltf::Value& value, std::vector<ExtensionTextureInfo>* textures,
                                     std::string* why) {
  textures->clear();
  const auto& rules = MaterialExtensionRules();
  auto refuse = [&](std::string reason) {
    *why = std::move(reason);
    return std::string();
  };
  auto rule = std::find_if(rules.begin(), rules.end(), [&](const MaterialExtensionRule& r) { return name == r.name; });
  if (rule == rules.end()) return refuse("lodsmith does not know it");
  if (!value.IsObject()) return refuse("it is not an object");
  nlohmann::json out = nlohmann::json::object();
  for (const std::string& key : value.Keys()) {
    if (key == "extensions" || key == "extras") continue;  // not carried
    if (std::find_if(rule->textures.begin(), rule->textures.end(), [&](const char* t) { return key == t; }) != rule->textures.end()) {
      const tinygltf::Value& v = value.Get(key);
      const bool normal = Material::ExtensionTexture::IsNormalMap(key);
      if (!v.IsObject()) return refuse("its " + key + " is not an object");
      ExtensionTextureInfo t;
      t.key = key;
      for (const std::string& k : v.Keys()) {
        const tinygltf::Value& x = v.Get(k);
        if (k == "index" && x.IsInt() && x.Get<int>() >= 0) t.info.index = x.Get<int>();
        else if (k == "texCoord" && x.IsInt() && x.Get<int>() >= 0) t.info.texCoord = x.Get<int>();
        else if (k == "scale" && normal && (x.IsNumber() || x.IsInt()) && std::isfinite(x.GetNumberAsDouble())) t.scale = x.GetNumberAsDouble();
        else if (k == "extensions" && x.IsObject()) {
          for (const std::string& e : x.Keys()) {
            if (e != "KHR_texture_transform") return refuse("its " + key + " has an extension lodsmith does not know ('" + ValidUtf8(e) + "')");
            t.info.extensions[e] = x.Get(e);
          }
        } else if (k != "extras") {
          return refuse("its " + key + " has an invalid or unknown field ('" + ValidUtf8(k) + "')");
        }
      }
      if (t.info.index < 0) return refuse("its " + key + " has no texture index");
      textures->push_back(std::move(t));
      continue;
    }
    if (key.ends_with("Texture"))
      return refuse("it has a texture lodsmith does not know ('" + ValidUtf8(key) + "')");
    auto field = std::find_if(rule->fields.begin(), rule->fields.end(), [&](const MaterialField& f) { return key == f.name; });
    if (field == rule->fields.end()) return refuse("it has a field lodsmith does not know ('" + ValidUtf8(key) + "')");
    const tinygltf::Value& v = value.Get(key);
    auto number = [&](const tinygltf::Value& x, double* d) {
      if (!x.IsNumber() && !x.IsInt()) return false;
      *d = x.GetNumberAsDouble();
      return std::isfinite(*d) && ((*d >= field->min && *d <= field->max) || (field->zero_ok && *d == 0));
    };
    double d = 0;
    if (field->components == 1) {
      if (!number(v, &d)) return refuse("its " + key + " is not a number in range");
      out[key] = d;
    } else {
      if (!v.IsArray() || v.ArrayLen() != size_t(field->components))
        return refuse("its " + key + " is not an array of " + std::to_string(field->components));
      nlohmann::json a = nlohmann::json::array();
      for (int k = 0; k < field->components; ++k) {
        if (!number(v.Get(k), &d)) return refuse("its " + key + " holds a value out of range");
        a.push_back(d);
      }
      out[key] = a;
    }
  }
  return out.dump();
}

// --- KHR_draco_mesh_compression -----------------------------------------------------------------

// Reads the compressed attribute `unique_id` of `mesh` as doubles (points * components), with
// the component count of the glTF accessor that describes it.
Status ReadDracoAttribute(const tinygltf::Model& m, const draco::Mesh& mesh, int accessor, int unique_id,
                          std::vector<double>& out, int& ncomp, const std::string& what) {
  if (accessor < 0 || accessor >= int(m.accessors.size()))
    return OutOfRange(what + ": accessor " + std::to_string(accessor) + " does not exist");
  ncomp = ComponentCount(m.accessors[accessor].type);
  if (ncomp == 0 || ncomp > 4)
    return InvalidArgument(what + ": accessor " + std::to_string(accessor) + " has an invalid type for a Draco attribute");
  const draco::PointAttribute* attr = unique_id < 0 ? nullptr : mesh.GetAttributeByUniqueId(uint32_t(unique_id));
  if (!attr) return InvalidArgument(what + ": Draco attribute id " + std::to_string(unique_id) + " is not in the compressed mesh");
  if (attr->num_components() != ncomp)
    return InvalidArgument(what + ": the Draco attribute has " + std::to_string(int(attr->num_components())) +
                           " components, the accessor " + std::to_string(ncomp));
  // Numbers only: a bool attribute's bytes are read as C++ bool, which any byte but 0 or 1 is not
  // (fuzz_draco).
  const draco::DataType type = attr->data_type();
  if (type == draco::DT_BOOL || type <= draco::DT_INVALID || type >= draco::DT_TYPES_COUNT)
    return InvalidArgument(what + ": the Draco attribute's data type (" + std::to_string(int(type)) +
                           ") is not a number type a glTF attribute can hold");
  const uint32_t points = mesh.num_points();
  out.resize(size_t(points) * ncomp);
  float v[4];
  for (uint32_t i = 0; i < points; ++i) {
    const draco::AttributeValueIndex at = attr->mapped_index(draco::PointIndex(i));
    if (at.value() >= attr->size() || !attr->ConvertValue<float>(at, int8_t(ncomp), v))
      return InvalidArgument(what + ": the Draco attribute cannot be read for point " + std::to_string(i));
    for (int c = 0; c < ncomp; ++c) out[size_t(i) * ncomp + c] = v[c];
  }
  return Status::Ok();
}

// --- Conversion -------------------------------------------------------------------------------

struct UvTransform {
  double offset[2] = {0, 0};
  double rotation = 0;
  double scale[2] = {1, 1};
  int texcoord = -1;  // override of the texture's texCoord, -1 = none
  bool identity() const {
    return offset[0] == 0 && offset[1] == 0 && rotation == 0 && scale[0] == 1 && scale[1] == 1;
  }
};

UvTransform ReadTextureTransform(const tinygltf::ExtensionMap& ext) {
  UvTransform t;
  auto it = ext.find("KHR_texture_transform");
  if (it == ext.end() || !it->second.IsObject()) return t;
  const tinygltf::Value& v = it->second;
  auto num = [](const tinygltf::Value& x, double fb) { return x.IsNumber() ? x.GetNumberAsDouble() : fb; };
  if (v.Has("offset") && v.Get("offset").IsArray() && v.Get("offset").ArrayLen() == 2) {
    t.offset[0] = num(v.Get("offset").Get(0), 0);
    t.offset[1] = num(v.Get("offset").Get(1), 0);
  }
  if (v.Has("rotation")) t.rotation = num(v.Get("rotation"), 0);
  if (v.Has("scale") && v.Get("scale").IsArray() && v.Get("scale").ArrayLen() == 2) {
    t.scale[0] = num(v.Get("scale").Get(0), 1);
    t.scale[1] = num(v.Get("scale").Get(1), 1);
  }
  if (v.Has("texCoord") && v.Get("texCoord").IsInt()) t.texcoord = v.Get("texCoord").GetNumberAsInt();
  return t;
}

bool SameTransform(const UvTransform& a, const UvTransform& b) {
  return a.offset[0] == b.offset[0] && a.offset[1] == b.offset[1] && a.rotation == b.rotation && a.scale[0] == b.scale[0] &&
         a.scale[1] == b.scale[1];
}

// The two UV sets of a material, as the scene's uv0 and uv1: source[0] is the base color
// texture's set (else TEXCOORD_0), source[1] the first other set another texture reads (-1:
// none; the primitive then keeps its lowest other set, such as lightmap UVs no texture of the
// file reads). Each with the KHR_texture_transform of the first texture on it.
struct MaterialUvSets {
  int source[2] = {0, -1};
  UvTransform transform[2];
  bool fixed[2] = {false, false};  // a texture has given the set its transform
};

class GltfConverter {
 public:
  // `origin`: Scene::origin to convert about, instead of the one StaticOrigin finds.
  GltfConverter(const tinygltf::Model& m, const ImportOptions& options, Scene& scene,
                std::optional<std::array<double, 3>> origin = std::nullopt)
      : m_(m), options_(options), scene_(scene), forced_origin_(origin) {}

  Status Run() {
    RETURN_IF_ERROR(ConvertImagesAndMaterials());
    std::vector<int> roots;
    if (!m_.scenes.empty()) {
      const int si = m_.defaultScene >= 0 && m_.defaultScene < int(m_.scenes.size()) ? m_.defaultScene : 0;
      roots = m_.scenes[si].nodes;
    } else {
      // No scene: every node that is nobody's child is a root.
      std::vector<bool> is_child(m_.nodes.size(), false);
      for (const auto& n : m_.nodes)
        for (int c : n.children)
          if (c >= 0 && c < int(m_.nodes.size())) is_child[c] = true;
      for (size_t i = 0; i < m_.nodes.size(); ++i)
        if (!is_child[i]) roots.push_back(int(i));
    }
    std::vector<uint8_t> on_path(m_.nodes.size(), 0);
    // The joints of the skins mesh nodes use: a static mesh below one moves with it (a prop in a
    // hand, a helmet on a head), so it is bound to its nearest joint (BindAttachments).
    is_joint_.assign(m_.nodes.size(), 0);
    node_morph_set_.assign(m_.nodes.size(), -1);
    for (const auto& n : m_.nodes)
      if (n.mesh >= 0 && n.skin >= 0 && size_t(n.skin) < m_.skins.size())
        for (int j : m_.skins[size_t(n.skin)].joints)
          if (j >= 0 && size_t(j) < m_.nodes.size()) is_joint_[size_t(j)] = 1;
    // The nodes an animation moves (translation, rotation, scale): a static mesh at or below one
    // (a wheel, a door, a turret, a windmill's blades) moves with it, so it is bound rigidly to
    // it as to a joint, and the LODs carry the motion as a skin whose joints are those nodes.
    // (Animated() reads their tracks when a mesh is below, so one whose keyframes are all broken
    // does not make a skin that nothing moves.)
    animated_.assign(m_.nodes.size(), 0);
    for (size_t a = 0; a < m_.animations.size(); ++a)
      for (size_t c = 0; c < m_.animations[a].channels.size(); ++c) {
        const tinygltf::AnimationChannel& ch = m_.animations[a].channels[c];
        if (ch.target_node >= 0 && size_t(ch.target_node) < m_.nodes.size() &&
            (ch.target_path == "translation" || ch.target_path == "rotation" || ch.target_path == "scale")) {
          animated_[size_t(ch.target_node)] = -1;
          node_channels_.push_back({ch.target_node, a, c});
        }
      }
    std::sort(node_channels_.begin(), node_channels_.end());
    // A static asset far from the world's origin keeps its detail: the positions are taken
    // relative to the middle of its world box (in double, before rounding to float).
    scene_.origin = forced_origin_ ? *forced_origin_ : StaticOrigin(roots);
    Mat4 root = Mat4Identity();
    for (int k = 0; k < 3; ++k) root[12 + k] = -scene_.origin[k];
    for (int r : roots) RETURN_IF_ERROR(Visit(r, root, 0, on_path, -1, root));
    BindAttachments();
    RETURN_IF_ERROR(ConvertSkeletons());
    // What a static mesh pipeline cannot carry over, said once each rather than dropped silently.
    if (static_skinned_ > 0)
      scene_.warnings.push_back(std::to_string(static_skinned_) + " skinned primitive instance(s) (first: " + first_static_skinned_ +
                                ") are static meshes in the bind pose: " + static_skinned_why_);
    if (skinned_instanced_ > 0)
      scene_.warnings.push_back("EXT_mesh_gpu_instancing on " + std::to_string(skinned_instanced_) + " skinned mesh instance(s) (first: node " +
                                std::to_string(first_skinned_instanced_) + ") is ignored: a skinned mesh is drawn once");
    if (gpu_instances_ > 0)
      scene_.warnings.push_back("EXT_mesh_gpu_instancing: " + std::to_string(gpu_instances_) + " instances of " +
                                std::to_string(gpu_instanced_nodes_) +
                                " node(s) are expanded into copies; the LODs are written without instancing");
    if (!unequal_targets_.empty())
      scene_.warnings.push_back("mesh '" + unequal_targets_ +
                                "' has primitives with different numbers of morph targets (glTF needs one count per mesh): its targets are dropped");
    ConvertAnimations();
    return Status::Ok();
  }

 private:
  // Scene::origin for the scene below `roots` (SceneOrigin of its world box): zero for an asset
  // with skins or node animation (their skeletons stay in the file's frame). The box is the
  // POSITION accessors' min/max (which glTF requires) through each mesh node's world matrix, a
  // node's own place where they are missing; anything malformed is left to Visit to refuse. The
  // origin only decides how precisely the positions are kept, never where they are.
  std::array<double, 3> StaticOrigin(const std::vector<int>& roots) const {
    if (!m_.skins.empty()) return {0, 0, 0};
    for (const auto& a : m_.animations)
      for (const auto& ch : a.channels)
        if (ch.target_path == "translation" || ch.target_path == "rotation" || ch.target_path == "scale") return {0, 0, 0};
    const double inf = std::numeric_limits<double>::infinity();
    std::array<double, 3> lo = {inf, inf, inf}, hi = {-inf, -inf, -inf};
    auto add = [&](const Mat4& m, double x, double y, double z) {
      for (int k = 0; k < 3; ++k) {
        const double w = m[k] * x + m[4 + k] * y + m[8 + k] * z + m[12 + k];
        lo[k] = std::min(lo[k], w), hi[k] = std::max(hi[k], w);
      }
    };
    struct Item {
      int node;
      Mat4 world;
      uint32_t depth;
    };
    std::vector<Item> stack;
    for (int r : roots) stack.push_back({r, Mat4Identity(), 0});
    uint64_t visits = 0;
    while (!stack.empty()) {
      Item it = std::move(stack.back());
      stack.pop_back();
      if (it.node < 0 || size_t(it.node) >= m_.nodes.size() || it.depth > options_.limits.max_node_depth ||
          ++visits > options_.limits.max_instances)
        return {0, 0, 0};  // Visit refuses it, or it is too large to look at twice
      const tinygltf::Node& node = m_.nodes[size_t(it.node)];
      const Mat4 world = MulMat4(it.world, NodeMatrix(node));
      if (node.mesh >= 0 && size_t(node.mesh) < m_.meshes.size()) {
        for (const auto& prim : m_.meshes[size_t(node.mesh)].primitives) {
          auto at = prim.attributes.find("POSITION");
          const tinygltf::Accessor* a =
              at != prim.attributes.end() && at->second >= 0 && size_t(at->second) < m_.accessors.size() ? &m_.accessors[size_t(at->second)] : nullptr;
          if (a && a->minValues.size() == 3 && a->maxValues.size() == 3 && !a->normalized) {
            for (int c = 0; c < 8; ++c)
              add(world, (c & 1 ? a->maxValues : a->minValues)[0], (c & 2 ? a->maxValues : a->minValues)[1],
                  (c & 4 ? a->maxValues : a->minValues)[2]);
          } else {
            add(world, 0, 0, 0);
          }
        }
      }
      for (int c : node.children) stack.push_back({c, world, it.depth + 1});
    }
    return SceneOrigin(lo, hi);
  }

  // `anchor`: the nearest joint or animated node at or above the parent (-1: none), placed by
  // `anchor_world`.
  Status Visit(int index, const Mat4& parent, uint32_t depth, std::vector<uint8_t>& on_path, int anchor, const Mat4& anchor_world) {
    if (index < 0 || index >= int(m_.nodes.size())) return OutOfRange("node " + std::to_string(index) + " does not exist");
    if (on_path[index]) return InvalidArgument("node " + std::to_string(index) + " is its own ancestor (the node graph has a cycle)");
    if (depth > options_.limits.max_node_depth) return ResourceExhausted("the node hierarchy is deeper than " + std::to_string(options_.limits.max_node_depth));
    const tinygltf::Node& node = m_.nodes[index];
    const Mat4 world = MulMat4(parent, NodeMatrix(node));
    on_path[index] = 1;
    const bool joint = is_joint_[size_t(index)] != 0 || (animated_[size_t(index)] != 0 && HasMeshBelow(index) && Animated(index));
    if (joint) anchor = index;
    const Mat4& at = joint ? world : anchor_world;
    if (node.mesh >= 0) {
      if (node.mesh >= int(m_.meshes.size())) return OutOfRange("node " + std::to_string(index) + " references mesh " + std::to_string(node.mesh) + " which does not exist");
      if (++instances_ > options_.limits.max_instances) return ResourceExhausted("more than " + std::to_string(options_.limits.max_instances) + " mesh instances");
      int skin = -1;
      refused_why_.clear();
      if (node.skin >= 0) {
        ASSIGN_OR_RETURN(skin, SkinFor(index, node.skin, world));
      }
      ASSIGN_OR_RETURN(std::vector<Mat4> instances, InstanceMatrices(index));
      if (!instances.empty() && node.skin >= 0) {
        // A skinned mesh is placed by its joints, not by its node: instances of it would all
        // coincide (the extension leaves the case undefined). Drawn once.
        if (skinned_instanced_++ == 0) first_skinned_instanced_ = index;  // said once, at the end
        instances.clear();
      }
      const bool instanced = !instances.empty();
      if (instanced) gpu_instances_ += instances.size(), ++gpu_instanced_nodes_;
      if (!instanced) instances.push_back(Mat4Identity());
      int shared_morph_set = -1;  // GPU instances share their node's weights: one morph set
      for (size_t i = 0; i < instances.size(); ++i) {
        if (i > 0 && ++instances_ > options_.limits.max_instances)
          return ResourceExhausted("more than " + std::to_string(options_.limits.max_instances) + " mesh instances");
        const size_t before = scene_.primitives.size();
        const Mat4 placed = instanced ? MulMat4(world, instances[i]) : world;  // the same bits without instancing
        RETURN_IF_ERROR(AddMesh(node.mesh, placed, skin, shared_morph_set));
        if (i == 0) shared_morph_set = last_morph_set_;
        if (last_morph_set_ >= 0 && node_morph_set_[size_t(index)] < 0) node_morph_set_[size_t(index)] = last_morph_set_;
        if (node.skin < 0 && anchor >= 0)
          for (size_t p = before; p < scene_.primitives.size(); ++p) attachments_.push_back({p, anchor, at});
      }
    }
    for (int c : node.children) RETURN_IF_ERROR(Visit(c, world, depth + 1, on_path, anchor, at));
    on_path[index] = 0;
    return Status::Ok();
  }

  // Whether an animation moves glTF node `n`: a translation, rotation or scale channel whose
  // track reads well (read once here; ConvertAnimations takes the tracks from track_cache_).
  bool Animated(int n) {
    if (animated_[size_t(n)] >= 0) return animated_[size_t(n)] > 0;
    animated_[size_t(n)] = 0;
    auto it = std::lower_bound(node_channels_.begin(), node_channels_.end(), NodeChannel{n, 0, 0});
    for (; it != node_channels_.end() && it->node == n; ++it) {
      const tinygltf::Animation& anim = m_.animations[it->animation];
      const std::string what = "animation " + std::to_string(it->animation) + " channel " + std::to_string(it->channel);
      const auto& track = track_cache_.emplace(std::make_pair(it->animation, it->channel), ReadTrack(anim, anim.channels[it->channel], -1, what)).first->second;
      if (track.ok()) animated_[size_t(n)] = 1;
    }
    return animated_[size_t(n)] > 0;
  }

  // Whether glTF node `n` or one below it has a mesh: one post-order walk over the graph the
  // first time, memoized (a node on a cycle counts as none; Visit fails such a graph anyway).
  bool HasMeshBelow(int n) {
    if (mesh_below_.empty()) {
      const size_t count = m_.nodes.size();
      mesh_below_.assign(count, -1);  // -1 not reached, 2 on the walk's path, 0 / 1 known
      std::vector<std::pair<int, size_t>> stack;  // (node, next child)
      for (size_t r = 0; r < count; ++r) {
        if (mesh_below_[r] != -1) continue;
        stack.push_back({int(r), 0});
        mesh_below_[r] = 2;
        while (!stack.empty()) {
          auto& [i, next] = stack.back();
          const std::vector<int>& children = m_.nodes[size_t(i)].children;
          if (next < children.size()) {
            const int c = children[next++];
            if (c >= 0 && size_t(c) < count && mesh_below_[size_t(c)] == -1) {
              mesh_below_[size_t(c)] = 2;
              stack.push_back({c, 0});
            }
            continue;
          }
          bool below = m_.nodes[size_t(i)].mesh >= 0;
          for (int c : children) below |= c >= 0 && size_t(c) < count && mesh_below_[size_t(c)] == 1;
          mesh_below_[size_t(i)] = below ? 1 : 0;
          stack.pop_back();
        }
      }
    }
    return mesh_below_[size_t(n)] == 1;
  }

  // EXT_mesh_gpu_instancing: the node's mesh is drawn once per instance, instance i placed by the
  // node's world matrix times its TRANSLATION, ROTATION and SCALE (each optional, one per
  // instance; rotations may be normalized integers, as KHR_mesh_quantization allows). Like node
  // instances, each becomes its own world-space copy. Empty without the extension.
  StatusOr<std::vector<Mat4>> InstanceMatrices(int index) {
    const tinygltf::Node& node = m_.nodes[size_t(index)];
    auto it = node.extensions.find("EXT_mesh_gpu_instancing");
    if (it == node.extensions.end()) return std::vector<Mat4>();
    const std::string what = "node " + std::to_string(index) + ": EXT_mesh_gpu_instancing";
    if (!it->second.IsObject() || !it->second.Has("attributes") || !it->second.Get("attributes").IsObject())
      return InvalidArgument(what + " has no attributes object");
    const tinygltf::Value& attributes = it->second.Get("attributes");
    struct Attribute {
      const char* name;
      int components;
      std::vector<double> values;
    } trs[3] = {{"TRANSLATION", 3, {}}, {"ROTATION", 4, {}}, {"SCALE", 3, {}}};
    uint64_t count = UINT64_MAX;
    for (Attribute& a : trs) {
      if (!attributes.Has(a.name)) continue;
      const tinygltf::Value& v = attributes.Get(a.name);
      if (!v.IsInt() && !v.IsNumber()) return InvalidArgument(what + ": " + a.name + " is not an accessor index");
      const double accessor = v.GetNumberAsDouble();
      if (!(accessor >= 0 && accessor < double(m_.accessors.size())) || accessor != std::floor(accessor))
        return OutOfRange(what + ": " + a.name + " accessor " + (v.IsInt() ? std::to_string(v.Get<int>()) : std::to_string(accessor)) + " does not exist");
      int nc = 0;
      RETURN_IF_ERROR(ReadAccessor(m_, int(accessor), a.values, nc, what + " " + a.name, options_.limits));
      if (nc != a.components)
        return InvalidArgument(what + ": " + a.name + " has " + std::to_string(nc) + " components, not " + std::to_string(a.components));
      const uint64_t n = a.values.size() / uint64_t(a.components);
      if (count != UINT64_MAX && n != count)
        return InvalidArgument(what + ": its attributes have different counts (" + std::to_string(count) + " and " + std::to_string(n) + ")");
      count = n;
    }
    if (count == UINT64_MAX) return InvalidArgument(what + " has none of TRANSLATION, ROTATION and SCALE");
    if (count == 0) return InvalidArgument(what + " has no instances");
    if (count > options_.limits.max_instances)
      return ResourceExhausted(what + ": " + std::to_string(count) + " instances, over the limit of " +
                               std::to_string(options_.limits.max_instances) + " mesh instances");
    std::vector<Mat4> out(count);
    tinygltf::Node trs_node;
    for (uint64_t i = 0; i < count; ++i) {
      trs_node.translation.clear(), trs_node.rotation.clear(), trs_node.scale.clear();
      if (!trs[0].values.empty()) trs_node.translation.assign(&trs[0].values[3 * i], &trs[0].values[3 * i] + 3);
      if (!trs[1].values.empty()) {
        trs_node.rotation.assign(&trs[1].values[4 * i], &trs[1].values[4 * i] + 4);
        // A quantized rotation is unit only to its precision: normalized here.
        double n2 = 0;
        for (double c : trs_node.rotation) n2 += c * c;
        if (!(n2 > 0) || !std::isfinite(n2))
          return InvalidArgument(what + ": instance " + std::to_string(i) + " has a zero or non-finite rotation");
        for (double& c : trs_node.rotation) c /= std::sqrt(n2);
      }
      if (!trs[2].values.empty()) trs_node.scale.assign(&trs[2].values[3 * i], &trs[2].values[3 * i] + 3);
      out[i] = NodeMatrix(trs_node);
    }
    return out;
  }

  // --- Skins -----------------------------------------------------------------------------------

  // The Scene skin of glTF skin `skin` on a mesh placed by `world` (its inverse bind matrices
  // times world^-1, since the scene's positions are in world space); -1 when the skin cannot be
  // carried (said in a warning), which leaves the mesh static.
  StatusOr<int> SkinFor(int node, int skin, const Mat4& world) {
    if (skin >= int(m_.skins.size()))
      return OutOfRange("node " + std::to_string(node) + " references skin " + std::to_string(skin) + " which does not exist");
    // A non-finite transform fails the import at its positions; it cannot key a skin (no order).
    if (!std::all_of(world.begin(), world.end(), [](double v) { return std::isfinite(v); })) return -1;
    if (auto it = skin_keys_.find({skin, world}); it != skin_keys_.end()) {
      refused_why_ = skin_why_[it->second];
      return skin_scene_[it->second];
    }
    const tinygltf::Skin& src = m_.skins[skin];
    const std::string what = "skin " + std::to_string(skin);
    int result = -1;
    std::string problem;
    std::vector<double> ibm;
    int nc = 16;
    const std::optional<Mat4> inverse = AffineInverse(world);
    // What this skin reads: its joints, or its inverse-bind accessor when that declares more.
    const uint64_t reads = std::max<uint64_t>(src.joints.size(), src.inverseBindMatrices >= 0 && size_t(src.inverseBindMatrices) < m_.accessors.size()
                                                                     ? m_.accessors[size_t(src.inverseBindMatrices)].count
                                                                     : 0);
    if (src.joints.empty()) problem = what + " has no joints";
    else if (skin_joints_ + reads > options_.limits.max_skin_joints)
      problem = what + ": the skins of all skinned instances would hold more than " +
                std::to_string(options_.limits.max_skin_joints) + " joints or inverse bind matrices (limit max_skin_joints)";
    else skin_joints_ += reads;  // charged for the reading, whatever it finds: the work stays bounded
    if (problem.empty() && src.joints.size() > 65536)
      problem = what + " has " + std::to_string(src.joints.size()) + " joints (JOINTS_0 holds at most 65536)";
    if (problem.empty() && !inverse) problem = "the transform of node " + std::to_string(node) + " cannot be inverted";
    for (size_t j = 0; j < src.joints.size() && problem.empty(); ++j) {
      const int n = src.joints[j];
      if (n < 0 || n >= int(m_.nodes.size())) problem = what + ": joint " + std::to_string(j) + " is node " + std::to_string(n) + ", which does not exist";
    }
    if (problem.empty()) {  // no node twice (sorted: linearithmic in the joints)
      std::vector<std::pair<int, size_t>> order;
      for (size_t j = 0; j < src.joints.size(); ++j) order.push_back({src.joints[j], j});
      std::sort(order.begin(), order.end());
      for (size_t k = 1; k < order.size() && problem.empty(); ++k)
        if (order[k].first == order[k - 1].first)
          problem = what + ": node " + std::to_string(order[k].first) + " is joint " + std::to_string(order[k - 1].second) + " and " +
                    std::to_string(order[k].second);
    }
    if (problem.empty() && src.skeleton >= int(m_.nodes.size())) problem = what + ": its skeleton node does not exist";
    if (problem.empty() && src.inverseBindMatrices >= 0) {
      const Status st = ReadAccessor(m_, src.inverseBindMatrices, ibm, nc, what + " inverseBindMatrices", options_.limits);
      if (!st.ok()) problem = st.message();
      else if (nc != 16) problem = what + ": inverseBindMatrices is not MAT4";
      else if (ibm.size() / 16 < src.joints.size())
        problem = what + ": " + std::to_string(ibm.size() / 16) + " inverse bind matrices for " + std::to_string(src.joints.size()) + " joints";
      else if (!std::all_of(ibm.begin(), ibm.end(), [](double v) { return std::isfinite(v); }))
        problem = what + ": an inverse bind matrix is not finite";
    }
    if (problem.empty()) {
      Skin out;
      out.name = src.name;
      out.skeleton = src.skeleton;
      for (size_t j = 0; j < src.joints.size(); ++j) {
        out.joints.push_back(src.joints[j]);  // glTF node indices until ConvertSkeletons
        Mat4 b = Mat4Identity();
        if (!ibm.empty()) std::copy(ibm.begin() + 16 * j, ibm.begin() + 16 * (j + 1), b.begin());
        const Mat4 r = MulMat4(b, *inverse);
        std::array<float, 16> f;
        for (int k = 0; k < 16; ++k) f[k] = float(r[k]);
        out.inverse_bind.push_back(f);
      }
      result = int(scene_.skins.size());
      scene_.skins.push_back(std::move(out));
    }
    skin_keys_.emplace(std::make_pair(skin, world), skin_scene_.size());
    skin_scene_.push_back(result);
    skin_why_.push_back(problem);
    refused_why_ = problem;
    return result;
  }

  static std::optional<Mat4> AffineInverse(const Mat4& m) {
    const double d = Det3(m);
    if (!(std::abs(d) > 0) || !std::isfinite(d)) return std::nullopt;
    const Mat4 it = NormalMatrix(m);  // inverse transpose of the 3x3
    Mat4 r = Mat4Identity();
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 3; ++col) r[col * 4 + row] = it[row * 4 + col];
    for (int row = 0; row < 3; ++row) r[12 + row] = -(r[row] * m[12] + r[4 + row] * m[13] + r[8 + row] * m[14]);
    return r;
  }

  // Binds each static primitive below a joint or an animated node rigidly to it (one influence,
  // weight 1): to that joint of a carried skin whose inverse bind matrix undoes the joint's
  // placement in the file (the usual case: the file's pose is the bind pose), else to an
  // "attachments" skin whose inverse bind matrices are the inverses of the nodes' placements (an
  // animated node that is no skin's joint always goes there). Either way, the node's rest
  // transform gives the primitive where the file has it, and an animation moves it along.
  void BindAttachments() {
    if (attachments_.empty()) return;
    int attachments = -1;
    // Where each glTF node is a joint of a carried skin: (skin, joint) pairs, a list per node.
    std::vector<uint32_t> first(m_.nodes.size(), UINT32_MAX), next;
    std::vector<std::pair<int, int>> at;
    for (size_t s = 0; s < scene_.skins.size(); ++s)
      for (size_t j = 0; j < scene_.skins[s].joints.size(); ++j) {
        const size_t n = size_t(scene_.skins[s].joints[j]);
        at.push_back({int(s), int(j)});
        next.push_back(first[n]);
        first[n] = uint32_t(at.size() - 1);
      }
    // Per joint node, what its attachments are bound to (worked out once: a node has one place).
    std::vector<std::pair<int, int>> bound(m_.nodes.size(), {-2, -2});
    auto bind = [](Primitive& p, int skin, int joint) {
      p.skin = skin;
      p.joints.assign(p.positions.size(), Joints{uint16_t(joint), 0, 0, 0});
      p.weights.assign(p.positions.size(), Vec4{1, 0, 0, 0});
    };
    for (const Attachment& a : attachments_) {
      // A joint whose skeleton is not carried, and that no animation moves: the mesh stays static.
      // (Visit did not ask Animated of a joint: asked here.)
      if (first[size_t(a.joint)] == UINT32_MAX && !Animated(a.joint)) continue;
      Primitive& p = scene_.primitives[a.primitive];
      auto& [skin, joint] = bound[size_t(a.joint)];
      if (skin != -2) {  // this joint's attachments were worked out already
        if (skin >= 0) bind(p, skin, joint);
        continue;
      }
      skin = joint = -1;
      const std::optional<Mat4> inverse = AffineInverse(a.world);
      if (!inverse) continue;
      const double tolerance = 1e-4 * std::max({1.0, std::abs(a.world[12]), std::abs(a.world[13]), std::abs(a.world[14])});
      for (uint32_t e = first[size_t(a.joint)]; e != UINT32_MAX && skin < 0; e = next[e]) {
        const auto [s, j] = at[e];
        Mat4 ibm;
        for (int k = 0; k < 16; ++k) ibm[k] = scene_.skins[size_t(s)].inverse_bind[size_t(j)][k];
        const Mat4 r = MulMat4(ibm, a.world);  // the identity when the file's pose is the bind pose
        bool identity = true;
        for (int k = 0; k < 16; ++k) identity &= std::abs(r[k] - Mat4Identity()[k]) <= tolerance;
        if (identity) skin = s, joint = j;
      }
      if (skin < 0) {
        if (attachments < 0) {
          if (skin_joints_ + 1 > options_.limits.max_skin_joints) continue;
          attachments = int(scene_.skins.size());
          scene_.skins.push_back({});
          scene_.skins.back().name = "attachments";
        }
        Skin& sk = scene_.skins[size_t(attachments)];
        if (skin_joints_ + 1 > options_.limits.max_skin_joints || sk.joints.size() >= 65536) continue;
        ++skin_joints_;
        sk.joints.push_back(a.joint);  // once per joint node (bound caches the result)
        std::array<float, 16> f;
        for (int k = 0; k < 16; ++k) f[k] = float((*inverse)[k]);
        sk.inverse_bind.push_back(f);
        skin = attachments, joint = int(sk.joints.size() - 1);
      }
      bind(p, skin, joint);
    }
  }

  void StaticSkinned(const std::string& what, const std::string& why) {
    if (static_skinned_++ == 0) {
      first_static_skinned_ = what;
      static_skinned_why_ = why;
    }
  }

  // JOINTS_n / WEIGHTS_n of a skinned primitive (sets 0 and 1), as four influences per vertex:
  // the largest weights, merged per joint, normalized. A problem leaves the primitive static.
  template <typename Read>
  Status ReadSkinning(const tinygltf::Primitive& src, Read& read, size_t nv, int skin, const std::string& what, Primitive& p) {
    if (!src.attributes.count("JOINTS_0") || !src.attributes.count("WEIGHTS_0")) {
      StaticSkinned(what, "it has no JOINTS_0 and WEIGHTS_0");
      return Status::Ok();
    }
    const size_t joints = scene_.skins[skin].joints.size();
    std::vector<std::array<std::pair<float, uint32_t>, 8>> influences(nv);
    for (auto& v : influences) v.fill({0.0f, 0u});
    std::string problem;
    std::vector<double> jd, wd;
    for (int set = 0; set < 2 && problem.empty(); ++set) {
      auto j = src.attributes.find("JOINTS_" + std::to_string(set));
      auto w = src.attributes.find("WEIGHTS_" + std::to_string(set));
      if (j == src.attributes.end() || w == src.attributes.end()) break;
      int jn = 0, wn = 0;
      if (Status st = read(j->first, j->second, jd, jn); !st.ok()) return st;
      if (Status st = read(w->first, w->second, wd, wn); !st.ok()) return st;
      if (jn != 4 || jd.size() != nv * 4) return InvalidArgument(what + ": " + j->first + " is not VEC4 with one entry per vertex");
      if (wn != 4 || wd.size() != nv * 4) return InvalidArgument(what + ": " + w->first + " is not VEC4 with one entry per vertex");
      for (size_t v = 0; v < nv && problem.empty(); ++v)
        for (int k = 0; k < 4; ++k) {
          const double weight = wd[v * 4 + k], joint = jd[v * 4 + k];
          if (!std::isfinite(weight) || weight < 0) {
            problem = w->first + " of vertex " + std::to_string(v) + " is " + std::to_string(weight);
            break;
          }
          if (weight == 0) continue;
          if (!(joint >= 0 && joint < double(joints)) || joint != std::floor(joint)) {
            problem = j->first + " of vertex " + std::to_string(v) + " is " + std::to_string(joint) + ", the skin has " +
                      std::to_string(joints) + " joints";
            break;
          }
          influences[v][size_t(set) * 4 + size_t(k)] = {float(weight), uint32_t(joint)};
        }
    }
    if (problem.empty()) {
      p.joints.resize(nv);
      p.weights.resize(nv);
      for (size_t v = 0; v < nv && problem.empty(); ++v) {
        auto& in = influences[v];
        for (size_t a = 0; a < in.size(); ++a)  // one entry per joint
          for (size_t b = a + 1; b < in.size(); ++b)
            if (in[b].first > 0 && in[a].first > 0 && in[b].second == in[a].second) in[a].first += in[b].first, in[b].first = 0;
        std::stable_sort(in.begin(), in.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
        const double sum = double(in[0].first) + in[1].first + in[2].first + in[3].first;
        if (!(sum > 0)) {
          problem = "the weights of vertex " + std::to_string(v) + " are all zero";
          break;
        }
        for (int k = 0; k < 4; ++k) {
          p.weights[v][k] = in[k].first > 0 ? float(in[k].first / sum) : 0.0f;
          p.joints[v][k] = in[k].first > 0 ? uint16_t(in[k].second) : 0;
        }
      }
    }
    if (!problem.empty()) {
      p.joints.clear();
      p.weights.clear();
      StaticSkinned(what, problem);
      return Status::Ok();
    }
    p.skin = skin;
    return Status::Ok();
  }

  // The nodes the carried skins need (their joints, skeleton roots and the ancestors of both) as
  // Scene::nodes, parents first; skin joints renumbered to them.
  Status ConvertSkeletons() {
    if (scene_.skins.empty()) return Status::Ok();
    const size_t n = m_.nodes.size();
    std::vector<int> parent(n, -1);
    for (size_t i = 0; i < n; ++i)
      for (int c : m_.nodes[i].children)
        if (c >= 0 && size_t(c) < n && parent[c] < 0 && size_t(c) != i) parent[c] = int(i);
    std::vector<uint8_t> needed(n, 0);
    auto need = [&](int node) {
      for (size_t steps = 0; node >= 0 && !needed[node] && steps <= n; ++steps, node = parent[node]) needed[node] = 1;
    };
    for (const Skin& s : scene_.skins) {
      for (int j : s.joints) need(j);
      need(s.skeleton);
    }
    // Parents first: a walk down from the roots (a node on a parent cycle is never reached).
    std::vector<int> remap(n, -1);
    std::vector<int> stack;
    for (size_t r = n; r-- > 0;)
      if (parent[r] < 0 && needed[r]) stack.push_back(int(r));
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      if (remap[i] >= 0) continue;
      const tinygltf::Node& src = m_.nodes[i];
      Node out;
      out.name = src.name;
      out.parent = parent[i] >= 0 ? remap[parent[i]] : -1;
      out.has_matrix = src.matrix.size() == 16;
      if (out.has_matrix) std::copy(src.matrix.begin(), src.matrix.end(), out.matrix.begin());
      if (src.translation.size() == 3) std::copy(src.translation.begin(), src.translation.end(), out.translation.begin());
      if (src.rotation.size() == 4) std::copy(src.rotation.begin(), src.rotation.end(), out.rotation.begin());
      if (src.scale.size() == 3) std::copy(src.scale.begin(), src.scale.end(), out.scale.begin());
      auto finite = [](const auto& a) { return std::all_of(a.begin(), a.end(), [](double v) { return std::isfinite(v); }); };
      if (!finite(out.matrix) || !finite(out.translation) || !finite(out.rotation) || !finite(out.scale))
        return InvalidArgument("node " + std::to_string(i) + " has a non-finite transform");
      remap[i] = int(scene_.nodes.size());
      scene_.nodes.push_back(std::move(out));
      const auto& children = src.children;
      for (size_t k = children.size(); k-- > 0;)
        if (children[k] >= 0 && size_t(children[k]) < n && needed[children[k]] && parent[children[k]] == i) stack.push_back(children[k]);
    }
    std::vector<int> skin_remap(scene_.skins.size(), -1);
    std::vector<Skin> kept;
    for (size_t s = 0; s < scene_.skins.size(); ++s) {
      Skin& skin = scene_.skins[s];
      bool ok = true;
      for (int& j : skin.joints) ok &= (j = remap[j]) >= 0;
      skin.skeleton = skin.skeleton >= 0 ? remap[skin.skeleton] : -1;
      if (!ok) continue;
      skin_remap[s] = int(kept.size());
      kept.push_back(std::move(skin));
    }
    scene_.skins = std::move(kept);
    for (Primitive& p : scene_.primitives) {
      if (p.skin < 0) continue;
      p.skin = skin_remap[p.skin];
      if (p.skin < 0) {
        p.joints.clear();
        p.weights.clear();
        StaticSkinned(p.name, "its skin's joints are on a cycle of parents");
      }
    }
    node_remap_ = std::move(remap);
    return Status::Ok();
  }

  // The animation channels that move carried nodes (translation, rotation, scale), as tracks;
  // the others are counted and named in one warning.
  void ConvertAnimations() {
    size_t other_nodes = 0, morph = 0, bad = 0;
    std::string first_bad;
    for (size_t a = 0; a < m_.animations.size(); ++a) {
      const tinygltf::Animation& src = m_.animations[a];
      Animation out;
      out.name = src.name;
      for (size_t c = 0; c < src.channels.size(); ++c) {
        const tinygltf::AnimationChannel& ch = src.channels[c];
        const std::string what = "animation " + std::to_string(a) + " channel " + std::to_string(c);
        const bool weights = ch.target_path == "weights";
        const int node = ch.target_node < 0 ? -1
                         : weights       ? (size_t(ch.target_node) < node_morph_set_.size() ? node_morph_set_[ch.target_node] : -1)
                                         : (size_t(ch.target_node) < node_remap_.size() ? node_remap_[ch.target_node] : -1);
        if (node < 0 && weights) { ++morph; continue; }  // a node whose mesh has no carried morph targets
        auto cached = track_cache_.find({a, c});
        if (node < 0 && cached != track_cache_.end() && !cached->second.ok()) {  // read by Animated: why it is dropped
          if (bad++ == 0) first_bad = cached->second.status().message();
          continue;
        }
        if (node < 0) { ++other_nodes; continue; }
        StatusOr<AnimationTrack> track = cached != track_cache_.end() ? std::move(cached->second) : ReadTrack(src, ch, node, what);
        if (track.ok()) track->node = node;
        if (!track.ok()) {
          if (bad++ == 0) first_bad = track.status().message();
          continue;
        }
        out.tracks.push_back(std::move(track).value());
      }
      if (!out.tracks.empty()) scene_.animations.push_back(std::move(out));
    }
    if (other_nodes > 0)
      scene_.warnings.push_back(std::to_string(other_nodes) +
                                " animation channel(s) move nodes that are not part of a carried skeleton: dropped");
    if (morph > 0)
      scene_.warnings.push_back(std::to_string(morph) + " animation channel(s) of morph target weights on nodes without carried targets: dropped");
    if (bad > 0) scene_.warnings.push_back(std::to_string(bad) + " animation channel(s) with invalid keyframes dropped (first: " + first_bad + ")");
  }

  StatusOr<AnimationTrack> ReadTrack(const tinygltf::Animation& anim, const tinygltf::AnimationChannel& ch, int node,
                                     const std::string& what) {
    AnimationTrack t;
    t.node = node;
    int components = 0;
    if (ch.target_path == "translation") t.path = AnimationTrack::Path::kTranslation, components = 3;
    else if (ch.target_path == "rotation") t.path = AnimationTrack::Path::kRotation, components = 4;
    else if (ch.target_path == "scale") t.path = AnimationTrack::Path::kScale, components = 3;
    else if (ch.target_path == "weights") t.path = AnimationTrack::Path::kWeights, components = int(scene_.morph_sets[size_t(node)].weights.size());
    else return InvalidArgument(what + ": unknown path '" + ch.target_path + "'");
    // Weights are a SCALAR accessor, one value per target and key; the others one VECn per key.
    const int accessor_components = t.path == AnimationTrack::Path::kWeights ? 1 : components;
    if (m_.nodes[size_t(ch.target_node)].matrix.size() == 16)
      return InvalidArgument(what + ": its node has a matrix, which cannot be animated");
    if (ch.sampler < 0 || ch.sampler >= int(anim.samplers.size())) return OutOfRange(what + ": sampler " + std::to_string(ch.sampler) + " does not exist");
    const tinygltf::AnimationSampler& s = anim.samplers[size_t(ch.sampler)];
    size_t per_key = 1;
    if (s.interpolation == "LINEAR" || s.interpolation.empty()) t.interpolation = AnimationTrack::Interpolation::kLinear;
    else if (s.interpolation == "STEP") t.interpolation = AnimationTrack::Interpolation::kStep;
    else if (s.interpolation == "CUBICSPLINE") t.interpolation = AnimationTrack::Interpolation::kCubicSpline, per_key = 3;
    else return InvalidArgument(what + ": unknown interpolation '" + s.interpolation + "'");
    // Charged by what the accessors declare before either is read (channels may share them).
    for (int a : {s.input, s.output})
      if (a < 0 || a >= int(m_.accessors.size())) return OutOfRange(what + ": accessor " + std::to_string(a) + " does not exist");
    const uint64_t declared = m_.accessors[size_t(s.input)].count + m_.accessors[size_t(s.output)].count * uint64_t(accessor_components);
    if (animation_values_ + declared > options_.limits.max_animation_values)
      return ResourceExhausted(what + ": the animations would hold more than " + std::to_string(options_.limits.max_animation_values) +
                               " keyframe values (limit max_animation_values)");
    animation_values_ += declared;
    std::vector<double> in, out;
    int nc = 0;
    RETURN_IF_ERROR(ReadAccessor(m_, s.input, in, nc, what + " input", options_.limits));
    if (nc != 1 || m_.accessors[size_t(s.input)].componentType != TINYGLTF_COMPONENT_TYPE_FLOAT)
      return InvalidArgument(what + ": its input is not float SCALAR");
    RETURN_IF_ERROR(ReadAccessor(m_, s.output, out, nc, what + " output", options_.limits));
    if (nc != accessor_components)
      return InvalidArgument(what + ": its output is not " + (accessor_components == 1 ? std::string("SCALAR") : "VEC" + std::to_string(components)));
    if (in.empty()) return InvalidArgument(what + ": no keyframes");
    if (out.size() != in.size() * per_key * size_t(components))
      return InvalidArgument(what + ": " + std::to_string(in.size()) + " keyframes but " + std::to_string(out.size() / size_t(components)) +
                             " output values" + (t.path == AnimationTrack::Path::kWeights ? " (of " + std::to_string(components) + " targets each)" : ""));
    for (size_t i = 0; i < in.size(); ++i)
      if (!std::isfinite(in[i]) || in[i] < 0 || (i > 0 && !(float(in[i]) > float(in[i - 1]))))
        return InvalidArgument(what + ": keyframe times are not non-negative and strictly increasing (key " + std::to_string(i) + ")");
    if (!std::all_of(out.begin(), out.end(), [](double v) { return std::isfinite(v) && std::abs(v) < 3.4e38; }))
      return InvalidArgument(what + ": a keyframe value is not finite");
    t.times.assign(in.begin(), in.end());
    t.values.assign(out.begin(), out.end());
    return t;
  }

  // The morph targets of one primitive (POSITION and NORMAL displacements; TANGENT ones are not
  // carried), into the scene's world space: positions by the node's linear part, normals by its
  // normal matrix scaled as the base normal was to unit length (so that normalize(N + w dN) is
  // the file's, transformed). Every primitive of the mesh instance joins its one MorphSet.
  Status ReadTargets(const tinygltf::Primitive& src, const tinygltf::Mesh& mesh, const Mat4& world, size_t nv,
                     const std::vector<double>& normal_len, const std::string& what, Primitive& p, int& morph_set) {
    std::vector<MorphTarget> targets(src.targets.size());
    const Mat4 nm = NormalMatrix(world);
    std::vector<double> data;
    int nc = 0;
    bool any_normals = false;
    for (size_t t = 0; t < src.targets.size(); ++t) {
      for (const auto& [attribute, accessor] : src.targets[t]) {
        const bool position = attribute == "POSITION";
        if (!position && (attribute != "NORMAL" || p.normals.empty())) continue;
        const std::string label = what + " morph target " + std::to_string(t) + " " + attribute;
        if (accessor < 0 || accessor >= int(m_.accessors.size()))
          return OutOfRange(label + ": accessor " + std::to_string(accessor) + " does not exist");
        if (m_.accessors[size_t(accessor)].count != nv)
          return InvalidArgument(label + ": " + std::to_string(m_.accessors[size_t(accessor)].count) + " entries for " +
                                 std::to_string(nv) + " vertices");
        if (morph_values_ + 3 * uint64_t(nv) > options_.limits.max_morph_values)
          return ResourceExhausted(label + ": the morph targets would hold more than " + std::to_string(options_.limits.max_morph_values) +
                                   " displacement values (limit max_morph_values)");
        morph_values_ += 3 * uint64_t(nv);
        RETURN_IF_ERROR(ReadAccessor(m_, accessor, data, nc, label, options_.limits));
        if (nc != 3 || data.size() != nv * 3) return InvalidArgument(label + " is not VEC3");
        std::vector<Vec3>& out = position ? targets[t].positions : targets[t].normals;
        out.resize(nv);
        const Mat4& m = position ? world : nm;
        for (size_t v = 0; v < nv; ++v) {
          const double scale = position ? 1.0 : normal_len[v] > 0 ? 1.0 / normal_len[v] : 0.0;
          for (int k = 0; k < 3; ++k) {
            const double d = (m[k] * data[v * 3] + m[4 + k] * data[v * 3 + 1] + m[8 + k] * data[v * 3 + 2]) * scale;
            if (!std::isfinite(d) || std::abs(d) > 3.4e38)
              return InvalidArgument(label + ": vertex " + std::to_string(v) + " has a non-finite displacement (NaN or Inf)");
            out[v][k] = float(d);
          }
        }
        any_normals = any_normals || !position;
      }
    }
    for (MorphTarget& t : targets) {  // a target may move only positions or only normals
      if (t.positions.empty()) t.positions.assign(nv, Vec3{0, 0, 0});
      if (any_normals && t.normals.empty()) t.normals.assign(nv, Vec3{0, 0, 0});
    }
    if (morph_set < 0) {
      MorphSet set;
      set.name = mesh.name;
      set.weights.assign(src.targets.size(), 0.0f);
      if (mesh.weights.size() == src.targets.size())
        for (size_t t = 0; t < mesh.weights.size(); ++t)
          set.weights[t] = std::isfinite(mesh.weights[t]) ? float(std::clamp(mesh.weights[t], -1e6, 1e6)) : 0.0f;
      const tinygltf::Value& names = mesh.extras.IsObject() && mesh.extras.Has("targetNames") ? mesh.extras.Get("targetNames") : tinygltf::Value();
      if (names.IsArray() && names.ArrayLen() == src.targets.size())
        for (size_t t = 0; t < names.ArrayLen(); ++t)
          set.target_names.push_back(names.Get(int(t)).IsString() ? names.Get(int(t)).Get<std::string>() : "target" + std::to_string(t));
      morph_set = int(scene_.morph_sets.size());
      scene_.morph_sets.push_back(std::move(set));
    }
    p.morph_set = morph_set;
    p.targets = std::move(targets);
    return Status::Ok();
  }

  // `shared_morph_set`: the morph set its targets join (-1: a new one, made on the first
  // primitive with targets).
  Status AddMesh(int mesh_index, const Mat4& world, int skin, int shared_morph_set = -1) {
    const tinygltf::Mesh& mesh = m_.meshes[mesh_index];
    // glTF gives every primitive of a mesh the same number of targets; a mesh that does not
    // keeps none (warned), rather than exporting primitives whose targets disagree.
    size_t ntargets = 0;
    bool unequal = false;
    for (const tinygltf::Primitive& pr : mesh.primitives)
      if (!pr.targets.empty()) {
        if (ntargets != 0 && pr.targets.size() != ntargets) unequal = true;
        ntargets = pr.targets.size();
      }
    if (unequal && unequal_targets_.empty()) unequal_targets_ = mesh.name.empty() ? "mesh" + std::to_string(mesh_index) : mesh.name;
    int morph_set = shared_morph_set;  // this instance's, else made on its first primitive with targets
    last_morph_set_ = -1;
    for (size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      const tinygltf::Primitive& src = mesh.primitives[pi];
      const std::string name = (mesh.name.empty() ? "mesh" + std::to_string(mesh_index) : mesh.name) + "/" + std::to_string(pi);
      const std::string what = "mesh " + std::to_string(mesh_index) + " primitive " + std::to_string(pi);
      if (src.mode >= 0 && src.mode <= 3) {
        scene_.warnings.push_back(what + ": points/lines primitive skipped");
        continue;
      }
      if (src.mode > 6) return InvalidArgument(what + ": unknown primitive mode " + std::to_string(src.mode));
      auto pos_it = src.attributes.find("POSITION");
      if (pos_it == src.attributes.end()) {
        scene_.warnings.push_back(what + ": no POSITION attribute, skipped");
        continue;
      }
      Primitive p;
      p.name = name;
      if (src.material >= int(scene_.materials.size()))
        return OutOfRange(what + ": material " + std::to_string(src.material) + " does not exist");
      p.material = src.material;
      const draco::Mesh* draco = nullptr;
      std::map<std::string, int> draco_ids;
      RETURN_IF_ERROR(DracoOf(src, what, draco, draco_ids));
      // An attribute comes from the Draco mesh when the extension names it, else from its accessor
      // (and then must have one entry per Draco point).
      auto read = [&](const std::string& attribute, int accessor, std::vector<double>& out, int& ncomp) -> Status {
        const std::string label = what + " " + attribute;
        if (auto id = draco_ids.find(attribute); id != draco_ids.end())
          return ReadDracoAttribute(m_, *draco, accessor, id->second, out, ncomp, label);
        RETURN_IF_ERROR(ReadAccessor(m_, accessor, out, ncomp, label, options_.limits));
        if (draco && out.size() != size_t(draco->num_points()) * ncomp)
          return InvalidArgument(label + ": " + std::to_string(out.size() / ncomp) + " entries, the Draco mesh has " +
                                 std::to_string(draco->num_points()) + " points");
        return Status::Ok();
      };
      std::vector<double> data;
      int nc = 0;
      RETURN_IF_ERROR(read("POSITION", pos_it->second, data, nc));
      if (nc != 3) return InvalidArgument(what + ": POSITION is not VEC3");
      const size_t nv = data.size() / 3;
      p.positions.resize(nv);
      for (size_t v = 0; v < nv; ++v) {
        const double x = data[v * 3], y = data[v * 3 + 1], z = data[v * 3 + 2];
        for (int k = 0; k < 3; ++k)
          p.positions[v][k] = float(world[k] * x + world[4 + k] * y + world[8 + k] * z + world[12 + k]);
      }
      std::vector<double> normal_len;  // each normal's length after the node's normal matrix
      if (skin >= 0) RETURN_IF_ERROR(ReadSkinning(src, read, nv, skin, what, p));
      else if (!refused_why_.empty()) StaticSkinned(what, refused_why_);
      if (auto it = src.attributes.find("NORMAL"); it != src.attributes.end()) {
        RETURN_IF_ERROR(read("NORMAL", it->second, data, nc));
        if (nc != 3 || data.size() != nv * 3) return InvalidArgument(what + ": NORMAL is not VEC3 with one entry per vertex");
        const Mat4 nm = NormalMatrix(world);
        p.normals.resize(nv);
        normal_len.resize(nv);
        for (size_t v = 0; v < nv; ++v) {
          double n[3];
          for (int k = 0; k < 3; ++k) n[k] = nm[k] * data[v * 3] + nm[4 + k] * data[v * 3 + 1] + nm[8 + k] * data[v * 3 + 2];
          const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
          normal_len[v] = len;
          for (int k = 0; k < 3; ++k) p.normals[v][k] = len > 0 ? float(n[k] / len) : 0.0f;
        }
      }
      // TANGENT: its direction follows the surface (the node's linear part, not the normal
      // matrix); a mirroring node flips the bitangent's sign. Without normals glTF ignores it.
      if (auto it = src.attributes.find("TANGENT"); it != src.attributes.end() && !p.normals.empty()) {
        RETURN_IF_ERROR(read("TANGENT", it->second, data, nc));
        if (nc != 4 || data.size() != nv * 4) return InvalidArgument(what + ": TANGENT is not VEC4 with one entry per vertex");
        const double flip = Det3(world) < 0 ? -1 : 1;
        p.tangents.resize(nv);
        for (size_t v = 0; v < nv; ++v) {
          const double* t = &data[v * 4];
          Vec4 out;
          for (int k = 0; k < 3; ++k) out[k] = float(world[k] * t[0] + world[4 + k] * t[1] + world[8 + k] * t[2]);
          out[3] = float(t[3] * flip);
          p.tangents[v] = OrthonormalTangent(p.normals[v], out);  // unit, perpendicular, w = +-1
        }
      }
      if (!src.targets.empty() && !unequal) RETURN_IF_ERROR(ReadTargets(src, mesh, world, nv, normal_len, what, p, morph_set));
      // UV sets: the material's two (MaterialUvSets), each with its KHR_texture_transform applied.
      const MaterialUvSets sets = p.material >= 0 ? uv_sets_[p.material] : MaterialUvSets{};
      int second = sets.source[1];
      if (second < 0)  // no texture on another set: keep the lowest other one (lightmap UVs)
        for (int k = 0; k < 8 && second < 0; ++k)
          if (k != sets.source[0] && src.attributes.count("TEXCOORD_" + std::to_string(k))) second = k;
      for (int slot = 0; slot < 2; ++slot) {
        const int set = slot == 0 ? sets.source[0] : second;
        if (set < 0) continue;
        auto it = src.attributes.find("TEXCOORD_" + std::to_string(set));
        if (it == src.attributes.end()) continue;
        RETURN_IF_ERROR(read(it->first, it->second, data, nc));
        if (nc != 2 || data.size() != nv * 2) return InvalidArgument(what + ": " + it->first + " is not VEC2 with one entry per vertex");
        const UvTransform& tt = sets.transform[slot];
        std::vector<Vec2>& uv = slot == 0 ? p.uv0 : p.uv1;
        uv.resize(nv);
        const double c = std::cos(tt.rotation), s = std::sin(tt.rotation);
        for (size_t v = 0; v < nv; ++v) {
          double u = data[v * 2], w = data[v * 2 + 1];
          if (!tt.identity()) {
            // KHR_texture_transform: T * R * S, rotation counter-clockwise in UV space.
            const double su = u * tt.scale[0], sw = w * tt.scale[1];
            u = c * su + s * sw + tt.offset[0];
            w = -s * su + c * sw + tt.offset[1];
          }
          uv[v] = {float(u), float(w)};
        }
      }
      if (auto it = src.attributes.find("COLOR_0"); it != src.attributes.end()) {
        RETURN_IF_ERROR(read("COLOR_0", it->second, data, nc));
        if ((nc != 3 && nc != 4) || data.size() != nv * nc) return InvalidArgument(what + ": COLOR_0 is not VEC3/VEC4 with one entry per vertex");
        p.colors.resize(nv);
        for (size_t v = 0; v < nv; ++v)
          p.colors[v] = {float(data[v * nc]), float(data[v * nc + 1]), float(data[v * nc + 2]), nc == 4 ? float(data[v * nc + 3]) : 1.0f};
      }
      // Indices, then strips and fans become lists.
      std::vector<uint32_t> idx;
      if (draco) {
        // Draco decodes to a triangle list whatever the mode says.
        idx.reserve(size_t(draco->num_faces()) * 3);
        for (draco::FaceIndex f(0); f < draco->num_faces(); ++f)
          for (int k = 0; k < 3; ++k) {
            const uint32_t v = draco->face(f)[k].value();
            if (v >= nv)
              return OutOfRange(what + ": Draco face " + std::to_string(f.value()) + " references point " + std::to_string(v) +
                                " of " + std::to_string(nv));
            idx.push_back(v);
          }
      } else if (src.indices >= 0) {
        RETURN_IF_ERROR(ReadAccessor(m_, src.indices, data, nc, what + " indices", options_.limits));
        const int ct = m_.accessors[src.indices].componentType;
        if (nc != 1 || (ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
                        ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT))
          return InvalidArgument(what + ": indices must be unsigned scalar integers");
        idx.resize(data.size());
        for (size_t i = 0; i < data.size(); ++i) {
          if (data[i] >= double(nv))
            return OutOfRange(what + ": index " + std::to_string(uint64_t(data[i])) + " at position " + std::to_string(i) +
                              " is out of range (" + std::to_string(nv) + " vertices)");
          idx[i] = uint32_t(data[i]);
        }
      } else {
        idx.resize(nv);
        for (size_t i = 0; i < nv; ++i) idx[i] = uint32_t(i);
      }
      if (draco) {
        p.indices = std::move(idx);
      } else if (src.mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        for (size_t i = 2; i < idx.size(); ++i) {
          if (i % 2 == 0) p.indices.insert(p.indices.end(), {idx[i - 2], idx[i - 1], idx[i]});
          else p.indices.insert(p.indices.end(), {idx[i - 1], idx[i - 2], idx[i]});
        }
      } else if (src.mode == TINYGLTF_MODE_TRIANGLE_FAN) {
        for (size_t i = 2; i < idx.size(); ++i) p.indices.insert(p.indices.end(), {idx[0], idx[i - 1], idx[i]});
      } else {
        if (idx.size() % 3 != 0) return InvalidArgument(what + ": triangle list has " + std::to_string(idx.size()) + " indices, not a multiple of 3");
        p.indices = std::move(idx);
      }
      // A mirroring transform flips the winding.
      if (Det3(world) < 0)
        for (size_t t = 0; t < p.indices.size(); t += 3) std::swap(p.indices[t + 1], p.indices[t + 2]);
      scene_.primitives.push_back(std::move(p));
      if (scene_.triangle_count() > options_.limits.max_triangles)
        return ResourceExhausted("more than " + std::to_string(options_.limits.max_triangles) + " triangles after expanding instances");
    }
    last_morph_set_ = morph_set;
    return Status::Ok();
  }

  static double Det3(const Mat4& m) {
    return m[0] * (m[5] * m[10] - m[9] * m[6]) - m[4] * (m[1] * m[10] - m[9] * m[2]) + m[8] * (m[1] * m[6] - m[5] * m[2]);
  }

  // Inverse transpose of the upper 3x3 (as a Mat4 with the same layout).
  static Mat4 NormalMatrix(const Mat4& m) {
    const double d = Det3(m);
    Mat4 r = Mat4Identity();
    if (d == 0) return r;
    // cofactor matrix / det == inverse transpose
    auto at = [&](int row, int col) { return m[col * 4 + row]; };
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 3; ++col) {
        const int r0 = (row + 1) % 3, r1 = (row + 2) % 3, c0 = (col + 1) % 3, c1 = (col + 2) % 3;
        r[col * 4 + row] = (at(r0, c0) * at(r1, c1) - at(r0, c1) * at(r1, c0)) / d;
      }
    return r;
  }

  Status ConvertImagesAndMaterials() {
    uint64_t decoded_bytes = 0;
    scene_.images.resize(m_.images.size());
    // Each texture's image: the core source, else EXT_texture_webp's (the core source, when there
    // is one, is the fallback and is preferred). Only those images are decoded: one that only an
    // extension lodsmith does not read names (a KTX2 image beside its PNG fallback) is not.
    std::vector<int> texture_source(m_.textures.size(), -1);
    std::vector<uint8_t> used(m_.images.size(), 0);
    for (size_t i = 0; i < m_.textures.size(); ++i) {
      const auto& t = m_.textures[i];
      int source = t.source;
      if (auto it = t.extensions.find("EXT_texture_webp"); source < 0 && it != t.extensions.end() && it->second.IsObject() &&
                                                            it->second.Get("source").IsInt())
        source = it->second.Get("source").GetNumberAsInt();
      if (source >= 0 && source < int(m_.images.size())) {
        texture_source[i] = source;
        used[size_t(source)] = 1;
      } else if (!t.extensions.empty()) {
        std::string names;
        for (const auto& [name, value] : t.extensions) names += (names.empty() ? "" : ", ") + name;
        scene_.warnings.push_back("texture " + std::to_string(i) + " has no image lodsmith can read (only through " + names +
                                  "): dropped");
      }
    }
    for (size_t i = 0; i < m_.images.size(); ++i) {
      const tinygltf::Image& src = m_.images[i];
      Image& dst = scene_.images[i];
      dst.name = src.name.empty() ? (src.uri.rfind("data:", 0) == 0 ? "image" + std::to_string(i) : src.uri) : src.name;
      if (!options_.decode_images || !used[i]) continue;
      Bytes bytes;
      if (src.bufferView >= 0) {
        if (src.bufferView >= int(m_.bufferViews.size())) return OutOfRange("image " + std::to_string(i) + ": bufferView does not exist");
        const auto& view = m_.bufferViews[src.bufferView];
        if (view.buffer < 0 || view.buffer >= int(m_.buffers.size()) ||
            uint64_t(view.byteOffset) + view.byteLength > m_.buffers[view.buffer].data.size())
          return OutOfRange("image " + std::to_string(i) + ": bufferView runs past its buffer");
        const auto& d = m_.buffers[view.buffer].data;
        bytes.assign(d.begin() + view.byteOffset, d.begin() + view.byteOffset + view.byteLength);
      } else if (src.image.empty() && src.uri.rfind("data:", 0) == 0) {
        // tinygltf decodes data URIs of PNG, JPEG, BMP and GIF only (a WebP one comes back empty).
        const size_t comma = src.uri.find(',');
        if (comma == std::string::npos || comma < 12 || src.uri.compare(comma - 7, 7, ";base64") != 0)
          return InvalidArgument("image " + std::to_string(i) + ": a data URI that is not base64");
        const std::string decoded = tinygltf::base64_decode(src.uri.substr(comma + 1));
        bytes.assign(decoded.begin(), decoded.end());
      } else {
        bytes.assign(src.image.begin(), src.image.end());
      }
      std::string hint = dst.name;
      if (src.mimeType == "image/png") hint = "image.png";
      if (src.mimeType == "image/jpeg") hint = "image.jpg";
      if (src.mimeType == "image/webp") hint = "image.webp";
      auto img = DecodeImage(bytes, hint, options_.limits);
      if (!img.ok()) return img.status().WithContext("image " + std::to_string(i));
      decoded_bytes += img->pixels.size();
      if (decoded_bytes > options_.limits.max_decoded_image_bytes)
        return ResourceExhausted("decoded images exceed " + std::to_string(options_.limits.max_decoded_image_bytes) + " bytes");
      img->name = dst.name;
      dst = std::move(img).value();
    }
    for (const auto& s : m_.samplers) {
      Sampler d;
      d.mag_filter = s.magFilter > 0 ? s.magFilter : 0;
      d.min_filter = s.minFilter > 0 ? s.minFilter : 0;
      d.wrap_s = s.wrapS;
      d.wrap_t = s.wrapT;
      scene_.samplers.push_back(d);
    }
    for (size_t i = 0; i < m_.textures.size(); ++i) {
      const auto& t = m_.textures[i];
      Texture d;
      d.image = texture_source[i];
      d.sampler = t.sampler >= 0 && t.sampler < int(m_.samplers.size()) ? t.sampler : -1;
      if (!options_.decode_images) d.image = -1;
      scene_.textures.push_back(d);
    }
    auto texref = [&](int index, float scale) {
      TextureRef r;
      r.texture = index >= 0 && index < int(scene_.textures.size()) && scene_.textures[index].image >= 0 ? index : -1;
      r.scale = scale;
      return r;
    };
    for (const auto& src : m_.materials) {
      Material d;
      d.name = src.name;
      const auto& pbr = src.pbrMetallicRoughness;
      if (pbr.baseColorFactor.size() == 4)
        for (int k = 0; k < 4; ++k) d.base_color_factor[k] = float(pbr.baseColorFactor[k]);
      d.base_color = texref(pbr.baseColorTexture.index, 1.0f);
      if (d.base_color.texture < 0) FallbackBaseColor(src, d, texref);
      d.metallic_factor = float(pbr.metallicFactor);
      d.roughness_factor = float(pbr.roughnessFactor);
      d.metallic_roughness = texref(pbr.metallicRoughnessTexture.index, 1.0f);
      d.normal = texref(src.normalTexture.index, float(src.normalTexture.scale));
      d.occlusion = texref(src.occlusionTexture.index, float(src.occlusionTexture.strength));
      d.emissive = texref(src.emissiveTexture.index, 1.0f);
      if (src.emissiveFactor.size() == 3)
        for (int k = 0; k < 3; ++k) d.emissive_factor[k] = float(src.emissiveFactor[k]);
      d.alpha_mode = src.alphaMode == "MASK" ? AlphaMode::kMask : src.alphaMode == "BLEND" ? AlphaMode::kBlend : AlphaMode::kOpaque;
      d.alpha_cutoff = float(src.alphaCutoff);
      d.double_sided = src.doubleSided;
      // Two UV sets are imported (MaterialUvSets); a texture on a third cannot be mapped by
      // either: dropped, and said so.
      MaterialUvSets sets;
      // Set 0 is the base color texture's set, else TEXCOORD_0.
      if (pbr.baseColorTexture.index >= 0) sets.source[0] = -1;
      std::string dropped, mixed;
      // Whether `ref` reads one of the two sets (a texture on a third is dropped, and named when
      // `name_drop`).
      auto place = [&](TextureRef& ref, const auto& info, const std::string& what, bool name_drop = true) {
        if (info.index < 0) return false;
        const UvTransform t = ReadTextureTransform(info.extensions);
        const int set = t.texcoord >= 0 ? t.texcoord : info.texCoord;
        for (int slot = 0; slot < 2; ++slot) {  // (the schema check refuses a negative texCoord)
          if (sets.source[slot] < 0) sets.source[slot] = set;
          if (sets.source[slot] != set) continue;
          if (!sets.fixed[slot]) sets.transform[slot] = t, sets.fixed[slot] = true;
          else if (!SameTransform(sets.transform[slot], t)) mixed += std::string(mixed.empty() ? "" : ", ") + what;
          ref.uv_set = slot;
          return true;
        }
        if (ref.texture >= 0 && name_drop) dropped += std::string(dropped.empty() ? "" : ", ") + what + " (TEXCOORD_" + std::to_string(set) + ")";
        ref.texture = -1;
        return false;
      };
      place(d.base_color, pbr.baseColorTexture, "base color");
      place(d.metallic_roughness, pbr.metallicRoughnessTexture, "metallic-roughness");
      place(d.normal, src.normalTexture, "normal");
      place(d.occlusion, src.occlusionTexture, "occlusion");
      place(d.emissive, src.emissiveTexture, "emissive");
      // KHR_materials_*: carried when every field checks and every texture is readable and on
      // one of the two UV sets (after the core textures'); else dropped whole, and named.
      for (const auto& [ext, value] : src.extensions) {
        if (ext.rfind("KHR_materials_", 0) != 0 || ext == "KHR_materials_pbrSpecularGlossiness") continue;
        std::string why;
        std::vector<ExtensionTextureInfo> infos;
        std::string text = CarriedMaterialExtension(ext, value, &infos, &why);
        std::vector<Material::ExtensionTexture> placed;
        for (const ExtensionTextureInfo& t : infos) {
          if (text.empty()) break;
          TextureRef ref = texref(t.info.index, float(t.scale));
          if (ref.texture < 0) {
            why = "its " + t.key + " names texture " + std::to_string(t.info.index) + ", which does not exist or has no image lodsmith reads";
            text.clear();
          } else if (!place(ref, t.info, t.key, false)) {
            why = "its " + t.key + " reads a third UV set";
            text.clear();
          } else {
            placed.push_back({ext, t.key, ref});
          }
        }
        if (!text.empty()) {
          d.extensions.emplace_back(ext, std::move(text));
          d.extension_textures.insert(d.extension_textures.end(), placed.begin(), placed.end());
          continue;
        }
        auto& [count, first, reason] = dropped_material_extensions_[ValidUtf8(ext)];
        if (count++ == 0) first = "'" + src.name + "'", reason = why;
      }
      SanitizeMaterialFactors(d, scene_.materials.size(), &scene_.warnings);
      if (!dropped.empty()) {
        std::string imported;
        for (int set : sets.source)
          if (set >= 0) imported += (imported.empty() ? "TEXCOORD_" : " and TEXCOORD_") + std::to_string(set);
        scene_.warnings.push_back("material " + std::to_string(scene_.materials.size()) + " ('" + d.name + "'): " + dropped +
                                  " texture(s) dropped: they use a third UV set (" + imported + " are imported)");
      }
      if (!mixed.empty())
        scene_.warnings.push_back("material " + std::to_string(scene_.materials.size()) + " ('" + d.name + "'): " + mixed +
                                  " texture(s) share a UV set with another texture but have a different KHR_texture_transform;"
                                  " the first texture's transform is applied to the set");
      uv_sets_.push_back(sets);
      scene_.materials.push_back(d);
    }
    for (const auto& [ext, drop] : dropped_material_extensions_) {
      const auto& [count, first, why] = drop;
      scene_.warnings.push_back(ext + " on " + std::to_string(count) + " material(s) (first: " + first + ") is dropped: " + why +
                                "; the core material is used");
    }
    return Status::Ok();
  }

  // Base color from KHR_materials_pbrSpecularGlossiness (diffuse) for assets that have no core
  // baseColorTexture.
  template <typename TexRef>
  static void FallbackBaseColor(const tinygltf::Material& src, Material& d, TexRef&& texref) {
    if (auto it = src.extensions.find("KHR_materials_pbrSpecularGlossiness"); it != src.extensions.end() && it->second.IsObject()) {
      const tinygltf::Value& sg = it->second;
      if (sg.Has("diffuseTexture") && sg.Get("diffuseTexture").Has("index"))
        d.base_color = texref(sg.Get("diffuseTexture").Get("index").GetNumberAsInt(), 1.0f);
      if (sg.Has("diffuseFactor") && sg.Get("diffuseFactor").IsArray() && sg.Get("diffuseFactor").ArrayLen() == 4)
        for (int k = 0; k < 4; ++k) d.base_color_factor[k] = float(sg.Get("diffuseFactor").Get(k).GetNumberAsDouble());
    }
  }

  // KHR_draco_mesh_compression of `src`, if any: the decoded mesh (cached by bufferView, so an
  // instanced mesh is decoded once) and the extension's attribute ids by name.
  Status DracoOf(const tinygltf::Primitive& src, const std::string& what, const draco::Mesh*& mesh,
                 std::map<std::string, int>& ids) {
    mesh = nullptr;
    ids.clear();
    auto ext = src.extensions.find("KHR_draco_mesh_compression");
    if (ext == src.extensions.end()) return Status::Ok();
    const tinygltf::Value& v = ext->second;
    if (!v.IsObject() || !v.Get("bufferView").IsInt() || !v.Get("attributes").IsObject())
      return InvalidArgument(what + ": KHR_draco_mesh_compression needs an integer bufferView and an attributes object");
    const tinygltf::Value& attributes = v.Get("attributes");
    for (const std::string& key : attributes.Keys()) {
      if (!attributes.Get(key).IsInt())
        return InvalidArgument(what + ": Draco attribute id of " + key + " is not an integer");
      if (src.attributes.find(key) == src.attributes.end())
        return InvalidArgument(what + ": Draco attribute " + key + " is not among the primitive's attributes");
      ids[key] = attributes.Get(key).GetNumberAsInt();
    }
    const int view_index = v.Get("bufferView").GetNumberAsInt();
    if (auto it = draco_.find(view_index); it != draco_.end()) {
      mesh = it->second.get();
      return Status::Ok();
    }
    if (view_index < 0 || view_index >= int(m_.bufferViews.size()))
      return OutOfRange(what + ": Draco bufferView " + std::to_string(view_index) + " does not exist");
    const tinygltf::BufferView& view = m_.bufferViews[view_index];
    if (view.buffer < 0 || view.buffer >= int(m_.buffers.size()) ||
        uint64_t(view.byteOffset) + view.byteLength > m_.buffers[view.buffer].data.size())
      return OutOfRange(what + ": Draco bufferView " + std::to_string(view_index) + " runs past its buffer");
    draco::DecoderBuffer in;
    in.Init(reinterpret_cast<const char*>(m_.buffers[view.buffer].data.data() + view.byteOffset), view.byteLength);
    draco::Decoder decoder;
    // Draco trusts the counts in the stream (buffers and loops sized by them, unchecked against
    // the data), so it decodes under an allocation budget proportional to the compressed size.
    const ImportLimits& limits = options_.limits;
    const uint64_t per_byte = limits.draco_decode_bytes_per_byte;
    const uint64_t scaled = per_byte && view.byteLength > (UINT64_MAX >> 1) / per_byte ? UINT64_MAX >> 1 : view.byteLength * per_byte;
    const uint64_t proportional = (16ull << 20) + scaled;
    const uint64_t budget = std::min(limits.max_draco_decode_bytes, proportional);
    // Nothing but the decoder runs inside the budget (the error text is built after it).
    std::optional<draco::StatusOr<std::unique_ptr<draco::Mesh>>> decoded;
    bool over_budget = false;
    {
      AllocationBudget scope(budget);
      try {
        decoded.emplace(decoder.DecodeMeshFromBuffer(&in));
      } catch (const std::bad_alloc&) {
        if (!scope.exceeded()) throw;
        over_budget = true;
      }
    }
    if (over_budget) {
      const std::string head = what + ": decoding the Draco data (" + std::to_string(view.byteLength) + " bytes) needs more than " +
                               std::to_string(budget >> 20) + " MiB";
      if (budget < proportional) return ResourceExhausted(head + " (limit max_draco_decode_bytes)");
      return ResourceExhausted(head + ", out of proportion to its size: the stream declares more than it holds "
                               "(limit draco_decode_bytes_per_byte)");
    }
    if (!decoded->ok())
      return InvalidArgument(what + ": the Draco data does not decode (" + decoded->status().error_msg_string() + ")");
    std::unique_ptr<draco::Mesh> decoded_mesh = std::move(*decoded).value();
    if (decoded_mesh->num_faces() > options_.limits.max_triangles || decoded_mesh->num_points() > options_.limits.max_vertices)
      return ResourceExhausted(what + ": the Draco mesh has " + std::to_string(decoded_mesh->num_faces()) + " triangles and " +
                               std::to_string(decoded_mesh->num_points()) + " points, over the limits");
    mesh = decoded_mesh.get();
    draco_[view_index] = std::move(decoded_mesh);
    return Status::Ok();
  }

  const tinygltf::Model& m_;
  const ImportOptions& options_;
  const std::optional<std::array<double, 3>> forced_origin_;
  std::map<int, std::unique_ptr<draco::Mesh>> draco_;
  Scene& scene_;
  uint64_t instances_ = 0;
  uint64_t gpu_instances_ = 0, gpu_instanced_nodes_ = 0;  // EXT_mesh_gpu_instancing, expanded
  uint64_t skinned_instanced_ = 0;                         // ... and ignored on skinned meshes
  int first_skinned_instanced_ = -1;
  // Skins: (glTF skin, world matrix of the mesh node) -> Scene::skins index (-1: not carried).
  std::map<std::pair<int, Mat4>, size_t> skin_keys_;  // -> index into skin_scene_ and skin_why_
  std::vector<int> skin_scene_;
  uint64_t skin_joints_ = 0;                 // joints of the carried skins so far
  uint64_t animation_values_ = 0;            // keyframe floats carried so far
  std::vector<std::string> skin_why_;       // why each is not carried ("" when it is)
  std::string refused_why_;                 // why the current mesh instance's skin is not carried
  std::vector<int> node_remap_;             // glTF node -> Scene::nodes (-1: not carried)
  std::vector<uint8_t> is_joint_;           // per glTF node: a joint of a skin some mesh node uses
  // Material extensions not carried: name -> (materials, the first one's name, why).
  std::map<std::string, std::tuple<size_t, std::string, std::string>> dropped_material_extensions_;
  std::vector<int8_t> animated_;            // per glTF node: 1 an animation moves it (TRS), 0 none, -1 not read yet
  struct NodeChannel {
    int node;
    size_t animation, channel;
    auto operator<=>(const NodeChannel&) const = default;
  };
  std::vector<NodeChannel> node_channels_;  // the TRS channels, by target node
  std::vector<int8_t> mesh_below_;          // per glTF node (HasMeshBelow), empty until asked
  std::map<std::pair<size_t, size_t>, StatusOr<AnimationTrack>> track_cache_;  // (animation, channel) -> read by Animated
  struct Attachment {
    size_t primitive;  // in scene_.primitives
    int joint;         // glTF node
    Mat4 world;        // the joint's placement in the file
  };
  std::vector<Attachment> attachments_;     // static primitives below a joint or an animated node
  size_t static_skinned_ = 0;               // skinned primitive instances left static
  std::string first_static_skinned_, static_skinned_why_;
  std::vector<MaterialUvSets> uv_sets_;  // per material
  uint64_t morph_values_ = 0;    // morph target components read so far (limit max_morph_values)
  int last_morph_set_ = -1;      // the morph set AddMesh last made (-1: none)
  std::vector<int> node_morph_set_;  // per glTF node: its mesh instance's morph set, -1 = none
  std::string unequal_targets_;  // the first mesh whose primitives' target counts differ
};

}  // namespace

StatusOr<Scene> ImportGltf(const Bytes& bytes, const std::string& name, AssetBundle& bundle, const ImportOptions& options) {
  const bool is_glb = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  GlbParts glb;
  std::string_view json_text;
  if (is_glb) {
    ASSIGN_OR_RETURN(glb, ParseGlbContainer(bytes));
    json_text = glb.json;
  } else {
    if (bytes.empty()) return InvalidArgument("empty file");
    json_text = std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  }
  std::string rewritten;
  std::vector<MeshoptView> meshopt;
  CallbackContext ctx{&bundle, {}, {}};
  RETURN_IF_ERROR(PrePass(json_text, is_glb ? &glb : nullptr, bundle, options.limits, rewritten, meshopt, ctx.placeholders));
  Bytes rebuilt;  // the GLB again around the rewritten JSON
  if (!rewritten.empty()) {
    json_text = rewritten;
    if (is_glb) rebuilt = GlbContainer(rewritten, glb.has_bin ? &bytes[glb.bin_offset] : nullptr, glb.bin_length);
  }
  const Bytes& file = rebuilt.empty() ? bytes : rebuilt;

  tinygltf::TinyGLTF loader;
  tinygltf::FsCallbacks fs{&FsFileExists, &FsExpand, &FsReadWholeFile, &FsWriteWholeFile, &ctx};
  loader.SetFsCallbacks(fs);
  loader.SetImageLoader(&KeepImageBytes, nullptr);
  loader.SetStoreOriginalJSONForExtrasAndExtensions(false);
  tinygltf::Model model;
  std::string err, warn;
  bool ok = false;
  try {
    if (is_glb) {
      ok = loader.LoadBinaryFromMemory(&model, &err, &warn, file.data(), unsigned(file.size()), "");
    } else {
      ok = loader.LoadASCIIFromString(&model, &err, &warn, json_text.data(), unsigned(json_text.size()), "");
    }
  } catch (const std::exception& e) {
    return InvalidArgument(std::string("glTF parse failed: ") + e.what());
  }
  if (!ok) {
    while (!err.empty() && (err.back() == '\n' || err.back() == ' ')) err.pop_back();
    if (!ctx.error.empty() && err.empty()) err = ctx.error;
    return InvalidArgument("invalid glTF: " + (err.empty() ? std::string("tinygltf refused the file") : err));
  }
  std::vector<std::string> notes;
  for (const auto& req : model.extensionsRequired) {
    static const char* kSupported[] = {"KHR_draco_mesh_compression", "KHR_mesh_quantization", "KHR_texture_transform",
                                       "EXT_texture_webp", "EXT_meshopt_compression", "EXT_mesh_gpu_instancing"};
    if (std::find(std::begin(kSupported), std::end(kSupported), req) != std::end(kSupported)) continue;
    // Material and shading extensions do not change geometry. Those given by factors alone are
    // carried (the converter names the others it drops); the core material stands in for the rest.
    if (req.rfind("KHR_materials_", 0) == 0 && req != "KHR_materials_pbrSpecularGlossiness") continue;
    if (req == "KHR_materials_pbrSpecularGlossiness" || req == "KHR_technique_webgl") {
      notes.push_back("required extension " + req + " is not supported; its core material fallback is used");
      continue;
    }
    return Unimplemented("the asset requires extension " + req + ", which lodsmith does not support");
  }
  RETURN_IF_ERROR(DecodeMeshoptViews(model, meshopt));
  auto convert = [&](std::optional<std::array<double, 3>> origin) -> StatusOr<Scene> {
    Scene s;
    s.warnings = notes;
    GltfConverter conv(model, options, s, origin);
    RETURN_IF_ERROR(conv.Run());
    return s;
  };
  ASSIGN_OR_RETURN(Scene scene, convert(std::nullopt));
  // The origin came from the POSITION accessors' min/max. Where those lie (gltf-validator's
  // ACCESSOR_MIN_MISMATCH), the positions can sit far from it, their detail rounded away. Then
  // the positions themselves place it: converted about zero, where floats are as precise as
  // the file's, and once more about that scene's middle if it is far. (Not for skinned scenes,
  // whose skeletons stay in the file's frame.)
  static constexpr std::array<double, 3> kZero = {0, 0, 0};
  if (scene.skins.empty() && SceneOrigin(scene.bounds()) != kZero) {
    if (scene.origin != kZero) {
      ASSIGN_OR_RETURN(scene, convert(kZero));
    }
    if (const std::array<double, 3> o = SceneOrigin(scene.bounds()); o != kZero) {
      ASSIGN_OR_RETURN(scene, convert(o));
    }
  }
  RETURN_IF_ERROR(FinalizeScene(scene, options.limits));
  (void)name;
  return scene;
}

}  // namespace lodsmith
