// Exact EDT against brute force, and morphology on shapes with known outcomes.
#include "volume/distance.h"

#include <random>

#include "test_util.h"
#include "volume/morphology.h"

namespace lodsmith {
namespace {

BitVolume Random(int n, double density, unsigned seed) {
  BitVolume v(n);
  std::mt19937 rng(seed);
  std::bernoulli_distribution d(density);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        if (d(rng)) v.set(x, y, z);
  return v;
}

TEST(DistanceTransform, EqualsBruteForceExactlyOnRandomVolumes) {
  for (auto [n, density, seed] : {std::tuple{9, 0.02, 1u}, std::tuple{16, 0.005, 2u}, std::tuple{13, 0.3, 3u}, std::tuple{20, 0.001, 4u}}) {
    BitVolume v = Random(n, density, seed);
    v.set(n / 2, 0, n - 1);  // never empty
    DistanceOptions o;
    o.nearest = true;
    auto df = DistanceTransform(v, false, o);
    ASSERT_TRUE(df.ok());
    std::vector<std::array<int, 3>> set;
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x)
          if (v.get(x, y, z)) set.push_back({x, y, z});
    size_t i = 0;
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x, ++i) {
          uint32_t best = UINT32_MAX;
          for (auto& s : set) best = std::min<uint32_t>(best, (x - s[0]) * (x - s[0]) + (y - s[1]) * (y - s[1]) + (z - s[2]) * (z - s[2]));
          ASSERT_EQ(df->squared[i], best) << "n=" << n << " at " << x << "," << y << "," << z;
          // The nearest feature is a set voxel at exactly that distance.
          const uint32_t f = df->nearest[i];
          ASSERT_LT(f, uint32_t(n * n * n));
          const int fx = f % n, fy = (f / n) % n, fz = f / (n * n);
          ASSERT_TRUE(v.get(fx, fy, fz));
          ASSERT_EQ(uint32_t((x - fx) * (x - fx) + (y - fy) * (y - fy) + (z - fz) * (z - fz)), best);
        }
  }
}

TEST(DistanceTransform, EmptyVolumeIsFarEverywhere) {
  BitVolume v(8);
  auto df = DistanceTransform(v);
  ASSERT_TRUE(df.ok());
  for (uint32_t d : df->squared) EXPECT_EQ(d, DistanceField::kFar);
}

BitVolume SolidBox(int n, int lo, int hi) {
  BitVolume v(n);
  for (int z = lo; z < hi; ++z)
    for (int y = lo; y < hi; ++y)
      for (int x = lo; x < hi; ++x) v.set(x, y, z);
  return v;
}

TEST(Morphology, CloseOneFillsAOneVoxelHoleAndCloseZeroDoesNot) {
  BitVolume v = SolidBox(16, 3, 13);
  v.clear(8, 8, 8);
  auto c0 = Close(v, 0);
  auto c1 = Close(v, 1);
  ASSERT_TRUE(c0.ok() && c1.ok());
  EXPECT_FALSE(c0->get(8, 8, 8));
  EXPECT_TRUE(c1->get(8, 8, 8));
  EXPECT_EQ(*c1, SolidBox(16, 3, 13));  // nothing else changes for a box
}

TEST(Morphology, OpenOneRemovesAOneVoxelSpike) {
  BitVolume v = SolidBox(20, 4, 14);
  for (int x = 14; x < 18; ++x) v.set(x, 9, 9);  // a 1-voxel-thin spike sticking out in +x
  auto o1 = Open(v, 1);
  ASSERT_TRUE(o1.ok());
  // The spike is gone but for its root voxel, which the box's face re-grows by dilation.
  for (int x = 15; x < 18; ++x) EXPECT_FALSE(o1->get(x, 9, 9)) << x;
  // The body's faces survive (its sharp edges are rounded, as a Euclidean opening does).
  EXPECT_TRUE(o1->get(4, 9, 9));
  EXPECT_TRUE(o1->get(9, 9, 13));
  auto o0 = Open(v, 0);
  EXPECT_EQ(*o0, v);
}

TEST(Morphology, DilateAndErodeUseEuclideanDistance) {
  BitVolume v(15);
  v.set(7, 7, 7);
  auto d = Dilate(v, 2.0);
  ASSERT_TRUE(d.ok());
  // Voxels within distance 2: 1 + 6 + 12 + 8 + 6 = 33 (distances 0, 1, sqrt2, sqrt3, 2).
  EXPECT_EQ(d->count(), 33u);
  auto e = Erode(*d, 1.0);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->count(), 7u);  // the centre and its 6 neighbours (at distance > 1 from outside)
  EXPECT_FALSE(Dilate(v, -1).ok());
}

}  // namespace
}  // namespace lodsmith
