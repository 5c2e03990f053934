// Nearest-triangle queries against brute force: every distance exact, facing and reach obeyed.
#include "core/triangle_grid.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "test_util.h"

namespace lodsmith {
namespace {

struct Brute {
  double distance2 = std::numeric_limits<double>::infinity();
};

Brute BruteNearest(const TriangleMesh& m, const P3& p, const P3* facing, double within2) {
  Brute b;
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    P3 v[3];
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c) v[k][c] = m.positions[m.indices[3 * t + k]][c];
    if (facing) {
      const P3 u{v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]}, w{v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]};
      const P3 n{u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
      if (n[0] * (*facing)[0] + n[1] * (*facing)[1] + n[2] * (*facing)[2] < 0) continue;
    }
    const TrianglePoint q = ClosestOnTriangle(p, v[0], v[1], v[2]);
    const double d2 = (p[0] - q.point[0]) * (p[0] - q.point[0]) + (p[1] - q.point[1]) * (p[1] - q.point[1]) + (p[2] - q.point[2]) * (p[2] - q.point[2]);
    if (d2 <= within2) b.distance2 = std::min(b.distance2, d2);
  }
  return b;
}

TEST(TriangleGrid, NearestAndNearestFacingAgreeWithBruteForce) {
  // A torus and a small sphere inside its hole, points near the surfaces (where the search stops
  // in the first cells), inside cells far from any triangle, and outside the box.
  TriangleMesh m = test::Torus(2, 0.5f, 32, 16);
  const TriangleMesh s = test::Sphere({0, 0, 0.2f}, 0.6f, 10, 20);
  const uint32_t base = uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), s.positions.begin(), s.positions.end());
  for (uint32_t i : s.indices) m.indices.push_back(base + i);
  const TriangleGrid grid(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> box(-3.5, 3.5), jitter(-0.05, 0.05), dir(-1, 1);
  for (int i = 0; i < 3000; ++i) {
    P3 p;
    if (i % 3 == 0) {  // near a vertex
      const Vec3& v = m.positions[rng() % m.positions.size()];
      p = {v[0] + jitter(rng), v[1] + jitter(rng), v[2] + jitter(rng)};
    } else {
      p = {box(rng), box(rng), 0.4 * box(rng)};
      if (i % 3 == 2) p[2] *= 4;  // often outside the box (|z| up to 1.4 against 0.5)
    }
    const TriangleGrid::Hit hit = grid.Nearest(p);
    const Brute want = BruteNearest(m, p, nullptr, std::numeric_limits<double>::infinity());
    ASSERT_NE(hit.triangle, UINT32_MAX);
    EXPECT_EQ(hit.distance2, want.distance2) << i;
    const P3 facing{dir(rng), dir(rng), dir(rng)};
    const double within2 = i % 2 ? 0.01 : 0.5;
    const TriangleGrid::Hit f = grid.NearestFacing(p, facing, within2);
    const Brute wf = BruteNearest(m, p, &facing, within2);
    if (wf.distance2 == std::numeric_limits<double>::infinity()) {
      EXPECT_EQ(f.triangle, UINT32_MAX) << i;
    } else {
      ASSERT_NE(f.triangle, UINT32_MAX) << i;
      EXPECT_EQ(f.distance2, wf.distance2) << i;
    }
  }
}

}  // namespace
}  // namespace lodsmith
