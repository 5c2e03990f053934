// Marching cubes: closed, manifold, consistently oriented, on exact hits.
#include "volume/marching_cubes.h"

#include <map>
#include <random>
#include <set>

#include "test_util.h"
#include "volume/morphology.h"
#include "volume/score.h"

namespace lodsmith {
namespace {

struct Topology {
  size_t boundary_or_nonmanifold_edges = 0;  // edges not used by exactly one triangle each way
  size_t degenerate = 0;
  long euler = 0;
};

Topology Check(const TriangleMesh& m) {
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  Topology t;
  std::set<uint32_t> used;
  for (size_t i = 0; i < m.indices.size(); i += 3) {
    const uint32_t a = m.indices[i], b = m.indices[i + 1], c = m.indices[i + 2];
    if (a == b || b == c || a == c) ++t.degenerate;
    for (auto [p, q] : {std::pair{a, b}, std::pair{b, c}, std::pair{c, a}}) directed[{p, q}]++;
    used.insert({a, b, c});
  }
  size_t edges = 0;
  for (auto& [e, count] : directed) {
    // Consistent orientation: each directed edge once, and its reverse once.
    auto rev = directed.find({e.second, e.first});
    if (count != 1 || rev == directed.end() || rev->second != 1) ++t.boundary_or_nonmanifold_edges;
    if (e.first < e.second) ++edges;
  }
  t.euler = long(used.size()) - long(edges) + long(m.indices.size() / 3);
  return t;
}

// Voxelizes `mesh` in an n^3 grid over its box and runs marching cubes on the exact hits.
StatusOr<TriangleMesh> Remesh(const TriangleMesh& mesh, int n, VoxelGrid* grid_out = nullptr) {
  ASSIGN_OR_RETURN(VoxelGrid grid, MakeGrid(BoundsOf(mesh.positions), n));
  ASSIGN_OR_RETURN(VoxelizeResult v, Voxelize(mesh, grid));
  if (grid_out) *grid_out = grid;
  return MarchingCubes(v.solid, grid, &v.hits);
}

TEST(MarchingCubes, SphereIsClosedManifoldWithEulerTwo) {
  TriangleMesh s = test::Sphere({0, 0, 0}, 1.0f, 64, 128);
  VoxelGrid grid;
  auto mc = Remesh(s, 64, &grid);
  ASSERT_TRUE(mc.ok());
  const Topology t = Check(*mc);
  EXPECT_EQ(t.boundary_or_nonmanifold_edges, 0u);
  EXPECT_EQ(t.degenerate, 0u);
  EXPECT_EQ(t.euler, 2);
  // Vertices on exact hits: every vertex lies on the sphere to well within a voxel.
  double worst = 0;
  for (const Vec3& p : mc->positions) worst = std::max(worst, std::abs(std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) - 1.0));
  EXPECT_LT(worst, 0.1 * grid.voxel_size + 1e-3);
}

TEST(MarchingCubes, TorusHasEulerZero) {
  auto mc = Remesh(test::Torus(1.0f, 0.35f), 64);
  ASSERT_TRUE(mc.ok());
  const Topology top = Check(*mc);
  EXPECT_EQ(top.boundary_or_nonmanifold_edges, 0u);
  EXPECT_EQ(top.euler, 0);
}

TEST(MarchingCubes, RandomVolumesAreAlwaysClosedAndManifoldEdged) {
  // Every ambiguous configuration occurs in random noise; the surface must still close.
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const int n = 12;
    BitVolume v(n);
    std::mt19937 rng(seed);
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x)
          if (rng() % 2) v.set(x, y, z);
    VoxelGrid g;
    g.n = n;
    auto mc = MarchingCubes(v, g, nullptr);
    ASSERT_TRUE(mc.ok());
    const Topology t = Check(*mc);
    EXPECT_EQ(t.boundary_or_nonmanifold_edges, 0u) << seed;
    EXPECT_EQ(t.degenerate, 0u) << seed;
  }
}

TEST(MarchingCubes, SolidTouchingTheGridBorderStillCloses) {
  // A completely full 64^3 volume: the surface lies against the zero padding on all six sides.
  BitVolume v(64);
  for (auto& w : v.words()) w = ~uint64_t(0);
  VoxelGrid g;
  g.n = 64;
  auto mc = MarchingCubes(v, g, nullptr);
  ASSERT_TRUE(mc.ok());
  const Topology t = Check(*mc);
  EXPECT_EQ(t.boundary_or_nonmanifold_edges, 0u);
  EXPECT_EQ(t.euler, 2);
}

TEST(MarchingCubes, VoxelizeMcVoxelizeRoundTripKeepsIou) {
  TriangleMesh t = test::Torus(1.0f, 0.4f);
  auto grid = MakeGrid(BoundsOf(t.positions), 96);
  auto v = Voxelize(t, *grid);
  ASSERT_TRUE(v.ok());
  auto mc = MarchingCubes(v->solid, *grid, &v->hits);
  ASSERT_TRUE(mc.ok());
  auto again = Voxelize(*mc, *grid);
  ASSERT_TRUE(again.ok());
  EXPECT_GE(CompareVolumes(v->solid, again->solid).score, 0.99);
  EXPECT_EQ(again->rays_discarded, 0u);
}

TEST(MarchingCubes, AfterMorphologyStillClosed) {
  TriangleMesh t = test::Torus(1.0f, 0.3f);
  auto grid = MakeGrid(BoundsOf(t.positions), 48);
  auto v = Voxelize(t, *grid);
  auto closed = Close(v->solid, 2.0);
  ASSERT_TRUE(closed.ok());
  auto mc = MarchingCubes(*closed, *grid, &v->hits);
  ASSERT_TRUE(mc.ok());
  EXPECT_EQ(Check(*mc).boundary_or_nonmanifold_edges, 0u);
}

}  // namespace
}  // namespace lodsmith
