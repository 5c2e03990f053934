// Skin transfer: gives the primitives of a LOD the skeleton of the original they were made from
// (its nodes, skins and animations) and per-vertex joints and weights read off the original's
// skinned surface, and likewise the original's morph targets (blend shapes): per target, each LOD
// vertex's displacement read off the original's morphed surface, exact at an original vertex's
// position and interpolated barycentrically elsewhere (where a linear morph of the original's
// triangle puts that point). A LOD vertex at the position of an original vertex takes that vertex's four
// influences exactly; any other vertex (a simplifier's new position, a voxel remesh's surface)
// takes the influences of the nearest point of the original's skinned triangles, interpolated
// barycentrically: the three corners' weights summed per joint, the four largest kept and
// normalized. The method keeps no per-LOD state, so every LOD method and the baked LODs get
// skinned the same way, and the LODs need not carry joints through the simplifier.
#pragma once

#include <cstddef>
#include <memory>
#include <mutex>
#include <vector>

#include "core/scene.h"

namespace lodsmith {

struct SkinTransferOptions {
  unsigned threads = 0;  // 0 = all cores
  bool skeleton = true;  // also copy the original's nodes, skins and animations into the LOD
  bool morphs = true;    // also transfer morph targets (and copy the morph sets)
};

struct SkinTransferStats {
  size_t skinned_primitives = 0;
  size_t static_primitives = 0;  // left without a skin (their source is static, or ambiguous)
  size_t exact_vertices = 0;     // at an original vertex's position
  size_t nearest_vertices = 0;   // interpolated at the nearest point of the original
  size_t morphed_primitives = 0;  // given morph targets
};

// `source[i]` names the original primitive LOD primitive i was simplified from (direct and
// meshopt keep the input's primitives), -1 (or `source` empty) when there is none (a voxel
// remesh, a baked LOD): such a primitive is skinned from every skinned primitive of the original
// when they share one skin, and left static when there are several skins (morph targets alike:
// from every morphed primitive when they share one morph set, else none). Does nothing to a LOD
// of a static original without morph targets. Deterministic: the result does not depend on the thread count.
void TransferSkin(const Scene& original, Scene& lod, const std::vector<int>& source = {},
                  const SkinTransferOptions& options = {}, SkinTransferStats* stats = nullptr);

// The same, with the original's skinned surfaces (a nearest-point grid each) built once, on
// first use, for many LODs (a sweep's candidates); Apply may run on several threads at once.
// `original` must outlive it and not change.
class SkinTransfer {
 public:
  explicit SkinTransfer(const Scene& original);
  ~SkinTransfer();
  void Apply(Scene& lod, const std::vector<int>& source = {}, const SkinTransferOptions& options = {},
             SkinTransferStats* stats = nullptr) const;

 private:
  struct Source;
  // slot: a primitive; primitives.size() for all skinned ones, primitives.size() + 1 for all morphed ones
  const Source& SourceOf(size_t slot) const;
  const Scene& original_;
  std::vector<int> all_;  // every skinned primitive, when they share one skin
  int only_skin_ = -1;
  std::vector<int> morph_all_;  // every morphed primitive, when they share one morph set
  int only_morph_set_ = -1;
  mutable std::unique_ptr<std::once_flag[]> once_;
  mutable std::vector<std::unique_ptr<Source>> sources_;
};

}  // namespace lodsmith
