// The voxel grid shared by every volumetric step: N^3 cubic voxels. Voxel (i, j, k) has its
// centre at origin + (i + 0.5, j + 0.5, k + 0.5) * voxel_size. BitVolume stores one bit per
// voxel, x fastest, packed in 64-bit words (a row of N voxels is N/64 words when N % 64 == 0).
#pragma once

#include <array>
#include <bit>
#include <cstdint>
#include <vector>

#include "core/scene.h"
#include "core/status.h"

namespace lodsmith {

using Vec3d = std::array<double, 3>;

struct VoxelGrid {
  Vec3d origin = {0, 0, 0};
  double voxel_size = 1.0;
  int n = 0;

  Vec3d center(int i, int j, int k) const {
    return {origin[0] + (i + 0.5) * voxel_size, origin[1] + (j + 0.5) * voxel_size, origin[2] + (k + 0.5) * voxel_size};
  }
  bool operator==(const VoxelGrid&) const = default;
};

enum class BoxConvention {
  kCubicWithBorder,  // cube around the box's centre, side = max extent, one empty voxel each side
  kCubicTight,       // cube around the box's centre, side = max extent, no border
};

constexpr int kMaxGrid = 1024;

// A grid of n^3 voxels (2 <= n <= kMaxGrid) over `box`. Fails on an empty or non-finite box.
StatusOr<VoxelGrid> MakeGrid(const Box& box, int n, BoxConvention convention = BoxConvention::kCubicWithBorder);

class BitVolume {
 public:
  BitVolume() = default;
  explicit BitVolume(int n) : n_(n), row_words_((n + 63) / 64), words_(size_t(row_words_) * n * n, 0) {}

  int n() const { return n_; }
  int row_words() const { return row_words_; }
  size_t row_offset(int y, int z) const { return (size_t(z) * n_ + y) * row_words_; }

  bool get(int x, int y, int z) const { return (words_[row_offset(y, z) + (x >> 6)] >> (x & 63)) & 1; }
  void set(int x, int y, int z) { words_[row_offset(y, z) + (x >> 6)] |= uint64_t(1) << (x & 63); }
  void clear(int x, int y, int z) { words_[row_offset(y, z) + (x >> 6)] &= ~(uint64_t(1) << (x & 63)); }
  // Sets voxels [x0, x1) of row (y, z).
  void set_run(int x0, int x1, int y, int z);

  uint64_t count() const;
  std::vector<uint64_t>& words() { return words_; }
  const std::vector<uint64_t>& words() const { return words_; }
  bool operator==(const BitVolume&) const = default;

 private:
  int n_ = 0;
  int row_words_ = 0;
  std::vector<uint64_t> words_;
};

}  // namespace lodsmith
