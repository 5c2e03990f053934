#include "volume/grid.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace lodsmith {

StatusOr<VoxelGrid> MakeGrid(const Box& box, int n, BoxConvention convention) {
  if (n < 2 || n > kMaxGrid)
    return InvalidArgument("grid size " + std::to_string(n) + " is outside 2.." + std::to_string(kMaxGrid));
  if (box.empty()) return InvalidArgument("cannot build a grid over an empty box");
  for (int k = 0; k < 3; ++k)
    if (!std::isfinite(box.min[k]) || !std::isfinite(box.max[k])) return InvalidArgument("the box is not finite");
  double extent = 0;
  for (int k = 0; k < 3; ++k) extent = std::max(extent, double(box.max[k]) - double(box.min[k]));
  if (extent <= 0) extent = 1e-6;  // a single point or a flat sheet still gets a grid
  const int inner = convention == BoxConvention::kCubicWithBorder ? std::max(1, n - 2) : n;
  VoxelGrid g;
  g.n = n;
  g.voxel_size = extent / inner;
  for (int k = 0; k < 3; ++k) {
    const double c = 0.5 * (double(box.min[k]) + double(box.max[k]));
    g.origin[k] = c - 0.5 * n * g.voxel_size;
  }
  return g;
}

void BitVolume::set_run(int x0, int x1, int y, int z) {
  if (x0 >= x1) return;
  uint64_t* row = words_.data() + row_offset(y, z);
  int w0 = x0 >> 6, w1 = (x1 - 1) >> 6;
  const uint64_t first = ~uint64_t(0) << (x0 & 63);
  const uint64_t last = ~uint64_t(0) >> (63 - ((x1 - 1) & 63));
  if (w0 == w1) {
    row[w0] |= first & last;
    return;
  }
  row[w0] |= first;
  for (int w = w0 + 1; w < w1; ++w) row[w] = ~uint64_t(0);
  row[w1] |= last;
}

uint64_t BitVolume::count() const {
  uint64_t c = 0;
  for (uint64_t w : words_) c += std::popcount(w);
  return c;
}

}  // namespace lodsmith
