// RepeatedTriangles and FindFaceCopies: exact copies of a face found wherever their indices
// point, split by winding, nothing else. FindStrayVertices: the few used vertices far from the
// rest.
#include "core/triangle_mesh.h"

#include <random>

#include "test_util.h"

namespace lodsmith {
namespace {

TEST(RepeatedTriangles, CopiesInTheSameOrderAreFoundOppositeWindingIsNot) {
  const TriangleMesh s = test::Sphere({0, 0, 0}, 1, 12, 24);
  EXPECT_TRUE(RepeatedTriangles(s).empty());
  const size_t nt = s.triangle_count();
  // Copies listed again: rotated corners, and on vertices of their own (equal positions).
  TriangleMesh m = s;
  const uint32_t base = uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), s.positions.begin(), s.positions.end());
  std::vector<uint32_t> expected;
  for (size_t t = 0; t < nt; t += 3) {
    const uint32_t* c = &s.indices[3 * t];
    if (t % 2) m.indices.insert(m.indices.end(), {c[1], c[2], c[0]});
    else m.indices.insert(m.indices.end(), {base + c[2], base + c[0], base + c[1]});
    expected.push_back(uint32_t(nt + t / 3));
  }
  // Twins in the opposite order and a triangle sharing only two corners are not repeats.
  for (size_t t = 1; t < nt; t += 7) {
    const uint32_t* c = &s.indices[3 * t];
    m.indices.insert(m.indices.end(), {c[0], c[2], c[1]});
  }
  m.indices.insert(m.indices.end(), {s.indices[0], s.indices[1], s.indices[5]});
  // A degenerate triangle twice is not reported (it is skipped as degenerate), nor is one whose
  // distinct vertices put two corners at one point (a fan collapsed into a point).
  m.indices.insert(m.indices.end(), {3, 3, 4, 3, 3, 4, 3, base + 3, 4, 3, base + 3, 4});
  for (unsigned threads : {1u, 2u, 3u}) EXPECT_EQ(RepeatedTriangles(m, threads), expected) << threads;
  // A third copy is a repeat too; -0 equals +0.
  TriangleMesh z;
  z.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {-0.0f, 0, -0.0f}};
  z.indices = {0, 1, 2, 3, 1, 2, 1, 2, 0, 2, 1, 0};
  EXPECT_EQ(RepeatedTriangles(z), (std::vector<uint32_t>{1, 2}));
  // Groups (materials): only copies in one group repeat each other.
  const uint32_t group[4] = {7, 8, 7, 7};
  EXPECT_EQ(RepeatedTriangles(z.positions.data(), z.positions.size(), z.indices.data(), z.indices.size(), 1, group),
            (std::vector<uint32_t>{2}));
}

TEST(FindFaceCopies, ReversedCopiesAreTheFirstOfTheOtherWindingLaterOnesAreRepeats) {
  const TriangleMesh s = test::Sphere({0, 0, 0}, 1, 10, 20);
  const FaceCopies none = FindFaceCopies(s);
  EXPECT_TRUE(none.repeats.empty() && none.reversed.empty());
  const uint32_t nt = uint32_t(s.triangle_count());
  TriangleMesh m = s;
  const uint32_t base = uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), s.positions.begin(), s.positions.end());
  // Every third triangle again in the opposite order: rotated, or on vertices of its own.
  std::vector<uint32_t> reversed, repeats;
  for (uint32_t t = 0; t < nt; t += 3) {
    const uint32_t* c = &s.indices[3 * t];
    if (t % 2) m.indices.insert(m.indices.end(), {c[1], c[0], c[2]});
    else m.indices.insert(m.indices.end(), {base + c[0], base + c[2], base + c[1]});
    reversed.push_back(m.triangle_count() - 1);
  }
  // A third copy in either winding is a repeat (its winding is there already).
  const uint32_t* c0 = &s.indices[0];
  m.indices.insert(m.indices.end(), {c0[2], c0[1], c0[0]});
  repeats.push_back(m.triangle_count() - 1);
  m.indices.insert(m.indices.end(), {c0[1], c0[2], c0[0]});
  repeats.push_back(m.triangle_count() - 1);
  // Sharing two corners is no copy; neither are degenerate triangles in both orders.
  m.indices.insert(m.indices.end(), {c0[1], c0[0], s.indices[5], 3, 3, 4, 4, 3, 3});
  for (unsigned threads : {1u, 2u, 3u}) {
    const FaceCopies f = FindFaceCopies(m, threads);
    EXPECT_EQ(f.reversed, reversed) << threads;
    EXPECT_EQ(f.repeats, repeats) << threads;
    EXPECT_EQ(RepeatedTriangles(m, threads), repeats) << threads;
  }
  // Which copy is the reversed one is decided by the order: the back listed first makes the
  // front the reversed copy. In another group a reversed triangle is no copy.
  TriangleMesh z;
  z.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  z.indices = {0, 2, 1, 0, 1, 2, 1, 2, 0};
  const FaceCopies zf = FindFaceCopies(z);
  EXPECT_EQ(zf.reversed, (std::vector<uint32_t>{1}));
  EXPECT_EQ(zf.repeats, (std::vector<uint32_t>{2}));
  const uint32_t group[3] = {1, 2, 2};
  const FaceCopies zg = FindFaceCopies(z.positions.data(), z.positions.size(), z.indices.data(), z.indices.size(), 1, group);
  EXPECT_TRUE(zg.reversed.empty());
  EXPECT_EQ(zg.repeats, (std::vector<uint32_t>{2}));
}

TEST(RepeatedTriangles, ManyTrianglesAndShuffledCopies) {
  // A large mesh (many hash collisions in the bitmap) with a random tenth repeated in random order.
  const TriangleMesh s = test::Torus(1.0f, 0.3f, 400, 200);
  EXPECT_TRUE(RepeatedTriangles(s, 2).empty());
  TriangleMesh m = s;
  std::mt19937 rng(3);
  std::vector<uint32_t> expected;
  const size_t nt = s.triangle_count();
  for (size_t i = 0; i < nt / 10; ++i) {
    const size_t t = rng() % nt;
    const uint32_t* c = &s.indices[3 * t];
    m.indices.insert(m.indices.end(), {c[i % 3], c[(i + 1) % 3], c[(i + 2) % 3]});
    expected.push_back(uint32_t(nt + i));
  }
  EXPECT_EQ(RepeatedTriangles(m, 2), expected);
}

TEST(FindStrayVertices, AFewFarVerticesAreFoundAndOrdinaryShapesHaveNone) {
  // A sphere has none, nor a sphere beside a long thin box (many vertices make the far end), nor
  // a tetrahedron, nor a sphere with an unused vertex far away.
  TriangleMesh sphere = test::Sphere({0, 0, 0}, 1, 24, 48);
  EXPECT_EQ(FindStrayVertices(sphere).count, 0u);
  TriangleMesh with_box = sphere;
  const TriangleMesh box = test::BoxMesh({2, -0.1f, -0.1f}, {500, 0.1f, 0.1f});
  const uint32_t base = uint32_t(with_box.positions.size());
  with_box.positions.insert(with_box.positions.end(), box.positions.begin(), box.positions.end());
  for (uint32_t i : box.indices) with_box.indices.push_back(base + i);
  EXPECT_EQ(FindStrayVertices(with_box).count, 0u) << "the box's far end is 4 vertices, more than a stray triangle";
  TriangleMesh tetra;
  tetra.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  tetra.indices = {0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2};
  EXPECT_EQ(FindStrayVertices(tetra).count, 0u);
  TriangleMesh unused = sphere;
  unused.positions.push_back({1e30f, 0, 0});
  EXPECT_EQ(FindStrayVertices(unused).count, 0u);
  // One triangle of the sphere pulled to a vertex 1e6 away, and a second one at -3e38: found,
  // the farthest named, the spread measured against the sphere's box (diagonal 2 sqrt 3).
  TriangleMesh stray = sphere;
  stray.positions.push_back({1e6f, 2, 3});
  stray.indices.insert(stray.indices.end(), {0, 1, uint32_t(stray.positions.size() - 1)});
  StrayVertices s = FindStrayVertices(stray);
  EXPECT_EQ(s.count, 1u);
  EXPECT_EQ(s.farthest, (Vec3{1e6f, 2, 3}));
  EXPECT_NEAR(s.spread, 1e6 / (2 * std::sqrt(3.0)), 0.01 * s.spread);
  stray.positions.push_back({0, -3e38f, 0});
  stray.indices.insert(stray.indices.end(), {2, 3, uint32_t(stray.positions.size() - 1)});
  s = FindStrayVertices(stray);
  EXPECT_EQ(s.count, 2u);
  EXPECT_EQ(s.farthest, (Vec3{0, -3e38f, 0}));
  // A whole triangle far away (its three corners) is found too.
  TriangleMesh far_triangle = sphere;
  for (float y : {0.f, 1.f, 2.f}) far_triangle.positions.push_back({-5e4f, y, 0});
  const uint32_t f0 = uint32_t(far_triangle.positions.size() - 3);
  far_triangle.indices.insert(far_triangle.indices.end(), {f0, f0 + 1, f0 + 2});
  EXPECT_EQ(FindStrayVertices(far_triangle).count, 3u);
  // Not far enough: a vertex 50 sphere sizes away spreads the box 50 times, under the default 100.
  TriangleMesh near = sphere;
  near.positions.push_back({100, 0, 0});
  near.indices.insert(near.indices.end(), {0, 1, uint32_t(near.positions.size() - 1)});
  EXPECT_EQ(FindStrayVertices(near).count, 0u);
  EXPECT_EQ(FindStrayVertices(near, 10).count, 1u);
}

}  // namespace
}  // namespace lodsmith
