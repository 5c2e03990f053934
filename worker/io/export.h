// glTF 2.0 binary (GLB) export, Draco-compressed (KHR_draco_mesh_compression, listed in
// extensionsRequired) by default. Textures are embedded as PNG or JPEG; materials are carried
// over. Only the materials, textures, images and samplers the primitives use are written.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "io/bundle.h"

namespace lodsmith {

// Quantization bits per attribute and the compression level, with glTF-Transform's defaults.
struct DracoOptions {
  int position_bits = 14;  // 1..30
  int normal_bits = 10;    // 1..30
  int texcoord_bits = 12;  // 1..30
  int color_bits = 8;      // 1..30
  int level = 7;           // 0 (fastest) .. 10 (smallest); Draco speed = 10 - level
};

struct ExportOptions {
  bool draco = true;  // false: plain float/uint accessors
  DracoOptions draco_options;
  std::string generator = "lodsmith";
  // The asset's name for its mesh nodes and meshes: ExportGlb's are called `name`, the chain's
  // LOD nodes `name`_LOD0, `name`_LOD1, ... (LOD0 the most detailed: the suffix engines' and DCC
  // tools' importers group LODs by). Empty: "lodsmith", and lod0, lod1, ...
  std::string name;

  // These options with `name` as the asset's name.
  ExportOptions Named(std::string asset_name) const {
    ExportOptions o = *this;
    o.name = std::move(asset_name);
    return o;
  }
};

// An asset's name for ExportOptions::name, from its file name (the stem: "crate" of
// "props/crate.glb"); "lodsmith" when that is empty.
std::string AssetName(const std::string& file);

Status ValidateDracoOptions(const DracoOptions& options);

// The Draco library version the exporter was built with (for reports).
std::string DracoVersion();

StatusOr<Bytes> ExportGlb(const Scene& scene, const ExportOptions& options = {});

// The GLB container (12-byte header, JSON chunk padded with spaces, BIN chunk padded with zeros)
// around `json` and, when `bin` is not null, `bin_length` bytes of binary buffer.
Bytes GlbContainer(std::string_view json, const uint8_t* bin, size_t bin_length);

// The whole LOD chain in one GLB: one node per LOD (lod0 = the most detailed), the first carrying
// MSFT_lod with the others' node ids and MSFT_screencoverage thresholds in its extras (one value
// per LOD, decreasing). Equal materials, textures and images are written once.
StatusOr<Bytes> ExportLodChainGlb(const std::vector<const Scene*>& lods, const std::vector<double>& screen_coverage,
                                  const ExportOptions& options = {});

}  // namespace lodsmith
