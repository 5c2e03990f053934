// Morphological operations on binary volumes by Euclidean distance thresholds (step 2 of docs
// METHOD): dilate(d) sets every voxel whose centre is within distance d (<= d, in voxels) of a set
// voxel's centre; erode(d) clears every set voxel within distance d of an unset voxel (voxels
// outside the grid count as unset); open(d) = erode then dilate removes details thinner than
// about 2d; close(d) = dilate then erode fills holes and gaps narrower than about 2d. Distances
// are compared squared, from the exact distance transform. d = 0 leaves the volume unchanged.
#pragma once

#include <functional>

#include "core/status.h"
#include "volume/grid.h"

namespace lodsmith {

struct MorphologyOptions {
  unsigned threads = 0;
  std::function<bool()> cancelled;
};

StatusOr<BitVolume> Dilate(const BitVolume& v, double d, const MorphologyOptions& options = {});
StatusOr<BitVolume> Erode(const BitVolume& v, double d, const MorphologyOptions& options = {});
StatusOr<BitVolume> Open(const BitVolume& v, double d, const MorphologyOptions& options = {});
StatusOr<BitVolume> Close(const BitVolume& v, double d, const MorphologyOptions& options = {});
// open(open_d) then close(close_d), the Nooruddin-Turk order; either may be 0.
StatusOr<BitVolume> OpenClose(const BitVolume& v, double open_d, double close_d, const MorphologyOptions& options = {});

}  // namespace lodsmith
