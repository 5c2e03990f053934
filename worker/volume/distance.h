// Exact Euclidean distance transform of a binary volume (Felzenszwalb & Huttenlocher 2012:
// separable lower envelopes of parabolas, linear time per axis), in squared voxel units between
// voxel centres, with the optional nearest-feature form (the linear index of a nearest set voxel),
// which texture transfer uses to fill the colour grid.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "core/status.h"
#include "volume/grid.h"

namespace lodsmith {

struct DistanceOptions {
  bool nearest = false;  // also fill DistanceField::nearest
  unsigned threads = 0;  // 0 = all cores
  std::function<bool()> cancelled;
};

struct DistanceField {
  int n = 0;
  // Squared distance from each voxel centre to the nearest centre of a set voxel (0 on set
  // voxels); kFar when the volume has no set voxel. Index (z * n + y) * n + x.
  std::vector<uint32_t> squared;
  // With DistanceOptions::nearest: the linear index of one nearest set voxel (ties broken
  // deterministically), or UINT32_MAX when there is none.
  std::vector<uint32_t> nearest;
  static constexpr uint32_t kFar = UINT32_MAX;
};

// Distance to the nearest set voxel of `volume`; with `invert`, to the nearest unset voxel.
StatusOr<DistanceField> DistanceTransform(const BitVolume& volume, bool invert = false, const DistanceOptions& options = {});

}  // namespace lodsmith
