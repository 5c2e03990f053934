#include "volume/morphology.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "volume/distance.h"

namespace lodsmith {
namespace {

Status CheckDistance(double d) {
  if (!std::isfinite(d) || d < 0 || d > 64) return InvalidArgument("morphology distance must be in 0..64 voxels, got " + std::to_string(d));
  return Status::Ok();
}

// Threshold on squared distance: integer squared distances <= d^2.
uint32_t Threshold(double d) { return uint32_t(std::floor(d * d + 1e-9)); }

// The volume of voxels (x, y, z, linear index) for which keep() is true.
template <typename Keep>
BitVolume Select(int n, Keep&& keep) {
  BitVolume out(n);
  size_t i = 0;
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x, ++i)
        if (keep(x, y, z, i)) out.set(x, y, z);
  return out;
}

}  // namespace

StatusOr<BitVolume> Dilate(const BitVolume& v, double d, const MorphologyOptions& options) {
  RETURN_IF_ERROR(CheckDistance(d));
  if (d < 1) return v;
  DistanceOptions dopt{false, options.threads, options.cancelled};
  ASSIGN_OR_RETURN(DistanceField df, DistanceTransform(v, false, dopt));
  const uint32_t t = Threshold(d);
  return Select(v.n(), [&](int, int, int, size_t i) { return df.squared[i] <= t; });
}

StatusOr<BitVolume> Erode(const BitVolume& v, double d, const MorphologyOptions& options) {
  RETURN_IF_ERROR(CheckDistance(d));
  if (d < 1) return v;
  // Voxels outside the grid count as unset: the distance to them is the distance to the border.
  DistanceOptions dopt{false, options.threads, options.cancelled};
  ASSIGN_OR_RETURN(DistanceField df, DistanceTransform(v, true, dopt));
  const uint32_t t = Threshold(d);
  const int n = v.n();
  return Select(n, [&](int x, int y, int z, size_t i) {
    if (!v.get(x, y, z)) return false;
    // Distance to the nearest voxel just outside the grid.
    const int64_t border = std::min({x + 1, y + 1, z + 1, n - x, n - y, n - z});
    return df.squared[i] > t && uint64_t(border) * uint64_t(border) > t;
  });
}

StatusOr<BitVolume> Open(const BitVolume& v, double d, const MorphologyOptions& options) {
  ASSIGN_OR_RETURN(BitVolume e, Erode(v, d, options));
  return Dilate(e, d, options);
}

StatusOr<BitVolume> Close(const BitVolume& v, double d, const MorphologyOptions& options) {
  ASSIGN_OR_RETURN(BitVolume e, Dilate(v, d, options));
  return Erode(e, d, options);
}

StatusOr<BitVolume> OpenClose(const BitVolume& v, double open_d, double close_d, const MorphologyOptions& options) {
  ASSIGN_OR_RETURN(BitVolume a, Open(v, open_d, options));
  return Close(a, close_d, options);
}

}  // namespace lodsmith
