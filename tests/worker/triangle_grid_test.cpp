// Nearest-triangle and ray queries against brute force: every distance exact, facing and reach
// obeyed.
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

// A torus and a small sphere inside its hole, in one mesh.
TriangleMesh TorusAndSphere() {
  TriangleMesh m = test::Torus(2, 0.5f, 32, 16);
  const TriangleMesh s = test::Sphere({0, 0, 0.2f}, 0.6f, 10, 20);
  const uint32_t base = uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), s.positions.begin(), s.positions.end());
  for (uint32_t i : s.indices) m.indices.push_back(base + i);
  return m;
}

// Query point i of a test: every third near a vertex of `m` (where a search stops in the first
// cells), the others anywhere in the torus's box, half of those often outside it (|z| up to 1.4
// against 0.5).
P3 QueryPoint(const TriangleMesh& m, int i, std::mt19937& rng) {
  std::uniform_real_distribution<double> box(-3.5, 3.5), jitter(-0.05, 0.05);
  if (i % 3 == 0) {
    const Vec3& v = m.positions[rng() % m.positions.size()];
    return {v[0] + jitter(rng), v[1] + jitter(rng), v[2] + jitter(rng)};
  }
  P3 p{box(rng), box(rng), 0.4 * box(rng)};
  if (i % 3 == 2) p[2] *= 4;
  return p;
}

TEST(TriangleGrid, NearestAndNearestFacingAgreeWithBruteForce) {
  // A torus and a small sphere inside its hole, points near the surfaces (where the search stops
  // in the first cells), inside cells far from any triangle, and outside the box.
  const TriangleMesh m = TorusAndSphere();
  const TriangleGrid grid(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> dir(-1, 1);
  for (int i = 0; i < 3000; ++i) {
    const P3 p = QueryPoint(m, i, rng);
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

// The crossing of the line p + t d nearest p (|t| <= reach) among triangles facing d, by every
// triangle (the same Moeller-Trumbore arithmetic as the grid's: the two must agree exactly).
double BruteAlong(const TriangleMesh& m, const P3& p, const P3& d, double reach) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t t = 0; t < m.triangle_count(); ++t) {
    P3 v[3];
    for (int k = 0; k < 3; ++k)
      for (int c = 0; c < 3; ++c) v[k][c] = m.positions[m.indices[3 * t + k]][c];
    const P3 e1{v[1][0] - v[0][0], v[1][1] - v[0][1], v[1][2] - v[0][2]}, e2{v[2][0] - v[0][0], v[2][1] - v[0][1], v[2][2] - v[0][2]};
    auto cross = [](const P3& a, const P3& b) { return P3{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; };
    auto dot = [](const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    if (dot(cross(e1, e2), d) <= 0) continue;
    const P3 q = cross(d, e2);
    const double det = dot(e1, q);
    if (det == 0) continue;
    const P3 s0{p[0] - v[0][0], p[1] - v[0][1], p[2] - v[0][2]};
    const double u = dot(s0, q) / det;
    if (u < 0 || u > 1) continue;
    const P3 r = cross(s0, e1);
    const double w = dot(d, r) / det;
    if (w < 0 || u + w > 1) continue;
    const double along = std::abs(dot(e2, r) / det);
    if (along <= reach) best = std::min(best, along);
  }
  return best;
}

TEST(TriangleGrid, AlongFindsTheNearestCrossingBothWaysLikeBruteForce) {
  // The torus and sphere again; lines from points near the surfaces (the crossing in the first
  // cells, in front or behind), from anywhere in and outside the box, along random and axis
  // directions (a walk that stays in one row of cells), short and long reaches.
  const TriangleMesh m = TorusAndSphere();
  const TriangleGrid grid(m);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> dir(-1, 1);
  int crossed = 0, behind = 0;
  for (int i = 0; i < 3000; ++i) {
    const P3 p = QueryPoint(m, i, rng);
    P3 d{dir(rng), dir(rng), dir(rng)};
    if (i % 7 == 0) d = {0, 0, 0}, d[size_t(i / 7) % 3] = (i / 21) % 2 ? 1 : -1;
    const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (double& x : d) x /= len;
    const double reach = i % 2 ? 0.2 : 8.0;
    const TriangleGrid::Hit hit = grid.Along(p, d, reach);
    const double want = BruteAlong(m, p, d, reach);
    if (want == std::numeric_limits<double>::infinity()) {
      EXPECT_EQ(hit.triangle, UINT32_MAX) << i;
      continue;
    }
    ASSERT_NE(hit.triangle, UINT32_MAX) << i;
    EXPECT_EQ(std::sqrt(hit.distance2), want) << i;
    // The crossing lies on the line at that distance, inside the triangle it names.
    P3 x{0, 0, 0};
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(hit.bary[k], -1e-12) << i;
      for (int c = 0; c < 3; ++c) x[c] += hit.bary[k] * m.positions[m.indices[3 * hit.triangle + k]][c];
    }
    const double t = (x[0] - p[0]) * d[0] + (x[1] - p[1]) * d[1] + (x[2] - p[2]) * d[2];
    EXPECT_NEAR(std::abs(t), want, 1e-9) << i;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(x[c], p[c] + t * d[c], 1e-9) << i;
    ++crossed;
    behind += t < 0;
  }
  EXPECT_GT(crossed, 600);  // the cases are not vacuous: many lines cross, both ways
  EXPECT_GT(behind, 200);
}

// Points far outside the grid (a candidate's stray vertex can sit anywhere float reaches) find
// what brute force finds; their cell index is clamped before it is an int (UBSan caught the
// conversion of 1e30 / cell size).
TEST(TriangleGrid, PointsFarOutsideTheGridFindTheNearestLikeBruteForce) {
  const TriangleMesh m = TorusAndSphere();
  const TriangleGrid grid(m);
  for (double far : {1e6, 1e15, 1e30, 3e38}) {
    for (const P3& p : {P3{far, 0.5, 0.25}, P3{-far, -far, far}, P3{0.1, -far, 0.2}}) {
      const TriangleGrid::Hit hit = grid.Nearest(p);
      ASSERT_NE(hit.triangle, UINT32_MAX) << far;
      EXPECT_NEAR(hit.distance2, BruteNearest(m, p, nullptr, std::numeric_limits<double>::infinity()).distance2,
                  1e-12 * hit.distance2)
          << far;
      const double len = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
      const P3 towards{-p[0] / len, -p[1] / len, -p[2] / len};
      EXPECT_EQ(grid.Along(p, towards, 10.0).triangle, UINT32_MAX) << far;  // out of reach
    }
  }
}

}  // namespace
}  // namespace lodsmith
