// Metro-style surface distance on shapes with known answers.
#include "metric/surface_distance.h"

#include <gtest/gtest.h>

#include "test_util.h"

namespace lodsmith {
namespace {

TEST(SurfaceDistance, AMeshIsAtZeroFromItself) {
  const TriangleMesh s = test::Sphere({0, 0, 0}, 1, 24, 48);
  auto d = MeasureSurfaceDistance(s, s);
  ASSERT_TRUE(d.ok());
  EXPECT_NEAR(d->hausdorff, 0, 1e-6);
  EXPECT_NEAR(d->mean, 0, 1e-7);
}

TEST(SurfaceDistance, ConcentricSpheresAreTheirRadiusDifferenceApart) {
  const TriangleMesh a = test::Sphere({0, 0, 0}, 1.0f, 64, 128), b = test::Sphere({0, 0, 0}, 1.2f, 64, 128);
  auto d = MeasureSurfaceDistance(a, b);
  ASSERT_TRUE(d.ok());
  // Tessellation moves facet interiors inward by at most r (1 - cos(pi / 64)) ~ 0.0015.
  EXPECT_NEAR(d->hausdorff, 0.2, 0.005);
  EXPECT_NEAR(d->mean, 0.2, 0.005);
  EXPECT_NEAR(d->diagonal, 2 * std::sqrt(3.0), 0.01);
}

TEST(SurfaceDistance, ShiftedBoxAndMissingPart) {
  const TriangleMesh a = test::BoxMesh({0, 0, 0}, {1, 1, 1}), b = test::BoxMesh({0.1f, 0, 0}, {1.1f, 1, 1});
  auto d = MeasureSurfaceDistance(a, b);
  ASSERT_TRUE(d.ok());
  EXPECT_NEAR(d->hausdorff, 0.1, 1e-4);  // the x = 0 face of a is 0.1 from b
  EXPECT_LT(d->mean, d->hausdorff);
  // A second box far away in B only: B -> A sees it, A -> B does not.
  TriangleMesh two = a;
  const TriangleMesh far = test::BoxMesh({3, 0, 0}, {4, 1, 1});
  const uint32_t base = uint32_t(two.positions.size());
  two.positions.insert(two.positions.end(), far.positions.begin(), far.positions.end());
  for (uint32_t i : far.indices) two.indices.push_back(base + i);
  auto e = MeasureSurfaceDistance(a, two);
  ASSERT_TRUE(e.ok());
  EXPECT_NEAR(e->a_to_b_max, 0, 1e-6);
  EXPECT_NEAR(e->b_to_a_max, 3.0, 1e-3);  // the far box's far corner region: x = 4 is 3 from x = 1
  EXPECT_NEAR(e->hausdorff, 3.0, 1e-3);
  EXPECT_FALSE(MeasureSurfaceDistance(a, TriangleMesh{}).ok());
}

}  // namespace
}  // namespace lodsmith
