// Quadric simplifier: analytic shapes with known answers, topology and orientation guarantees,
// seams and borders, progressive equivalence, determinism and bad input.
#include "simplify/simplify.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "core/triangle_mesh.h"
#include "io/import.h"
#include "metric/surface_distance.h"
#include "reorder.h"
#include "simplify/meshopt_method.h"
#include "test_util.h"

namespace lodsmith {
namespace {

using test::FlatGrid;

Primitive FromMesh(const TriangleMesh& m) {
  Primitive p;
  p.positions = m.positions;
  p.indices = m.indices;
  return p;
}

// A cube [0,1]^3 with each face an n x n grid; per-face UVs (each face its own chart, so its
// edges are seams) when `uv`, else positions shared across faces.
Primitive TessellatedCube(int n, bool uv) {
  Primitive p;
  std::map<std::array<int, 3>, uint32_t> shared;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int u_ax = (axis + 1) % 3, v_ax = (axis + 2) % 3;
      std::vector<uint32_t> ids((n + 1) * (n + 1));
      for (int j = 0; j <= n; ++j)
        for (int i = 0; i <= n; ++i) {
          std::array<int, 3> g{};
          g[axis] = side * n, g[u_ax] = i, g[v_ax] = j;
          uint32_t id;
          if (!uv && shared.count(g)) {
            id = shared[g];
          } else {
            id = uint32_t(p.positions.size());
            p.positions.push_back({float(g[0]) / n, float(g[1]) / n, float(g[2]) / n});
            // Each face its own tile of a 3 x 2 atlas, with gutters (no UV shared by two faces).
            const int face = axis * 2 + side;
            if (uv) p.uv0.push_back({0.34f * (face % 3) + 0.3f * i / n, 0.5f * (face / 3) + 0.45f * j / n});
            shared[g] = id;
          }
          ids[j * (n + 1) + i] = id;
        }
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
          uint32_t a = ids[j * (n + 1) + i], b = ids[j * (n + 1) + i + 1], c = ids[(j + 1) * (n + 1) + i],
                   d = ids[(j + 1) * (n + 1) + i + 1];
          // (u x v) = +axis; flip for the low side so every face points outward.
          if (side == 1) p.indices.insert(p.indices.end(), {a, b, d, a, d, c});
          else p.indices.insert(p.indices.end(), {a, d, b, a, c, d});
        }
    }
  return p;
}

size_t Triangles(const Lod& l) {
  size_t t = 0;
  for (const Primitive& p : l.primitives) t += p.indices.size() / 3;
  return t;
}

Lod SimplifyOne(const Primitive& p, size_t target, const SimplifyOptions& o = {}, SimplifyStats* stats = nullptr) {
  auto r = Simplify({p}, {target}, o, stats);
  EXPECT_TRUE(r.ok()) << r.status().message();
  return r.ok() ? (*r)[0] : Lod{};
}

// Undirected edge -> number of triangles using it, and whether directed edges are consistent.
struct EdgeCheck {
  bool manifold = true, oriented = true;
  size_t border_edges = 0;
};
EdgeCheck CheckEdges(const Primitive& p) {
  // Weld by position so attribute splits do not look like borders.
  std::map<Vec3, uint32_t> id;
  auto vid = [&](uint32_t i) { return id.emplace(p.positions[i], uint32_t(id.size())).first->second; };
  std::map<std::pair<uint32_t, uint32_t>, int> directed;
  for (size_t t = 0; t < p.indices.size(); t += 3)
    for (int c = 0; c < 3; ++c) ++directed[{vid(p.indices[t + c]), vid(p.indices[t + (c + 1) % 3])}];
  EdgeCheck r;
  for (const auto& [e, n] : directed) {
    if (n > 1) r.oriented = false;
    const auto back = directed.find({e.second, e.first});
    const int other = back == directed.end() ? 0 : back->second;
    if (other == 0) ++r.border_edges;
    if (n + other > 2) r.manifold = false;
  }
  return r;
}

std::array<double, 3> TriNormal(const Primitive& p, size_t t) {
  const Vec3 &a = p.positions[p.indices[t]], &b = p.positions[p.indices[t + 1]], &c = p.positions[p.indices[t + 2]];
  const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  return {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
}

// A closed manifold, consistently oriented, every triangle facing away from the origin (for a
// convex shape around it): what a simplified sphere or ellipsoid must stay.
void ExpectClosedAndOutward(const Primitive& p, size_t lod) {
  const EdgeCheck e = CheckEdges(p);
  EXPECT_TRUE(e.manifold && e.oriented) << lod;
  EXPECT_EQ(e.border_edges, 0u) << lod;
  for (size_t t = 0; t < p.indices.size(); t += 3) {
    const Vec3 &a = p.positions[p.indices[t]], &b = p.positions[p.indices[t + 1]], &c = p.positions[p.indices[t + 2]];
    const auto nrm = TriNormal(p, t);
    EXPECT_GT(nrm[0] * (a[0] + b[0] + c[0]) + nrm[1] * (a[1] + b[1] + c[1]) + nrm[2] * (a[2] + b[2] + c[2]), 0) << lod;
  }
}

TEST(Simplify, FlatGridBecomesTwoTrianglesWithZeroError) {
  const Lod l = SimplifyOne(FlatGrid(10), 2);
  EXPECT_EQ(Triangles(l), 2u);
  EXPECT_EQ(l.primitives[0].positions.size(), 4u);
  EXPECT_NEAR(l.error, 0.0, 1e-6);
  for (const Vec3& q : l.primitives[0].positions) {  // the four corners survive
    EXPECT_TRUE(q[0] == 0 || q[0] == 1) << q[0];
    EXPECT_TRUE(q[1] == 0 || q[1] == 1) << q[1];
  }
  for (size_t t = 0; t < 6; t += 3) EXPECT_GT(TriNormal(l.primitives[0], t)[2], 0);
}

TEST(Simplify, TessellatedCubeReducesToTwelveExactTriangles) {
  for (bool uv : {false, true}) {
    const Lod l = SimplifyOne(TessellatedCube(6, uv), 12);
    EXPECT_EQ(Triangles(l), 12u) << "uv " << uv;
    EXPECT_NEAR(l.error, 0.0, 1e-6);
    for (const Vec3& q : l.primitives[0].positions)
      for (float c : q) EXPECT_TRUE(c == 0 || c == 1) << "uv " << uv << ": vertex off a cube corner";
    EXPECT_TRUE(CheckEdges(l.primitives[0]).manifold);
    EXPECT_EQ(CheckEdges(l.primitives[0]).border_edges, 0u);
  }
}

// On flat faces every collapse costs exactly 0; they come shortest edge first. In index order one
// vertex absorbed its neighbours one after another (fans of hundreds of triangles, every collapse
// there re-keying them all): a box's 190 k-triangle remesh took 24 s instead of 0.6 s.
TEST(Simplify, FlatFacesComeDownEvenly) {
  const Primitive cube = TessellatedCube(60, false);  // 43,200 triangles on six flat faces
  SimplifyStats stats;
  auto lods = Simplify({cube}, {21600, 4320}, {}, &stats);
  ASSERT_TRUE(lods.ok()) << lods.status().message();
  for (const Lod& l : *lods) {
    const Primitive& p = l.primitives[0];
    std::vector<uint32_t> valence(p.positions.size(), 0);
    for (uint32_t i : p.indices) ++valence[i];
    EXPECT_LE(*std::max_element(valence.begin(), valence.end()), 24u) << Triangles(l) << " triangles, valence " << *std::max_element(valence.begin(), valence.end());
    EXPECT_NEAR(l.error, 0.0, 1e-6);
    EXPECT_TRUE(CheckEdges(p).manifold);
  }
  EXPECT_LT(stats.heap_pushes, 30 * stats.collapses) << stats.heap_pushes << " pushes for " << stats.collapses << " collapses";
}

TEST(Simplify, BoxKeepsItsTwelveTrianglesUnderAnErrorBound) {
  SimplifyOptions o;
  o.max_error = 1e-4;
  const Lod l = SimplifyOne(test::BoxPrimitive({0, 0, 0}, {1, 1, 1}), 2, o);
  EXPECT_EQ(Triangles(l), 12u);
}

TEST(Simplify, TetrahedronStopsAtFourTriangles) {
  Primitive p;
  p.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  p.indices = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
  const Lod l = SimplifyOne(p, 1);
  EXPECT_EQ(Triangles(l), 4u);
  EXPECT_EQ(l.triangles, 4u);
}

// A vertex where two closed surfaces touch (a bowtie: two separate fans, welded by position)
// stays exactly where it is and keeps the surfaces apart; so does a fin (an edge of three
// triangles). Small fans (12 and 3 triangles) go through Classify's fast path and must be
// turned away there.
TEST(Simplify, NonManifoldVerticesStayAndKeepTheirSurfacesApart) {
  TriangleMesh a = test::Sphere({0, 0, 1}, 1, 12, 12), b = test::Sphere({0, 0, -1}, 1, 12, 12);
  Primitive p = FromMesh(a);
  const uint32_t off = uint32_t(p.positions.size());
  for (const Vec3& x : b.positions) p.positions.push_back(x);
  for (uint32_t i : b.indices) p.indices.push_back(i + off);
  // A fin: one more triangle on an edge of the upper sphere's equator band.
  const uint32_t fin = uint32_t(p.positions.size());
  p.positions.push_back({3, 3, 1});
  p.indices.insert(p.indices.end(), {a.indices[3 * 40], a.indices[3 * 40 + 1], fin});
  const Lod l = SimplifyOne(p, p.indices.size() / 3 / 5);
  ASSERT_EQ(l.primitives.size(), 1u);
  const Primitive& o = l.primitives[0];
  EXPECT_LT(Triangles(l), p.indices.size() / 3 / 2);
  // The touching point survives exactly, and the spheres stay two surfaces: linked through any
  // vertex but that point, the triangles fall into two groups.
  const Vec3 touch{0, 0, 0};
  EXPECT_NE(std::find(o.positions.begin(), o.positions.end(), touch), o.positions.end());
  std::map<Vec3, uint32_t> id;
  for (const Vec3& x : o.positions) id.emplace(x, uint32_t(id.size()));
  std::vector<uint32_t> parent(id.size());
  for (uint32_t i = 0; i < parent.size(); ++i) parent[i] = i;
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  for (size_t t = 0; t < o.indices.size(); t += 3) {
    std::vector<uint32_t> c;
    for (int k = 0; k < 3; ++k)
      if (o.positions[o.indices[t + k]] != touch) c.push_back(id[o.positions[o.indices[t + k]]]);
    for (size_t k = 1; k < c.size(); ++k) parent[find(c[k])] = find(c[0]);
  }
  std::set<uint32_t> groups;
  for (const auto& [x, i] : id)
    if (x != touch) groups.insert(find(i));
  EXPECT_EQ(groups.size(), 2u);
  // The fin's apex and the edge it stands on are still there.
  EXPECT_NE(std::find(o.positions.begin(), o.positions.end(), Vec3{3, 3, 1}), o.positions.end());
  for (uint32_t i : {a.indices[3 * 40], a.indices[3 * 40 + 1]})
    EXPECT_NE(std::find(o.positions.begin(), o.positions.end(), a.positions[i]), o.positions.end());
}

TEST(Simplify, SphereErrorGrowsAsTargetShrinksAndStaysManifoldAndOutward) {
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 48, 96));
  const size_t n = sphere.indices.size() / 3;
  const std::vector<double> ratios{0.5, 0.25, 0.1, 0.05, 0.02, 0.01};
  auto lods = Simplify({sphere}, TargetsFromRatios(n, ratios));
  ASSERT_TRUE(lods.ok());
  double prev = 0;
  for (size_t i = 0; i < lods->size(); ++i) {
    const Lod& l = (*lods)[i];
    EXPECT_LE(l.triangles, size_t(std::llround(ratios[i] * n))) << i;
    EXPECT_GE(l.error, prev) << i;
    EXPECT_GT(l.error, 0.0) << i;
    prev = l.error;
    const Primitive& p = l.primitives[0];
    ExpectClosedAndOutward(p, i);  // outward: each normal agrees with the radial direction
    // Vertices stay near the sphere.
    for (const Vec3& q : p.positions) EXPECT_NEAR(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), 1.0, 0.25);
  }
}

TEST(Simplify, TorusStaysManifoldWithGenusKept) {
  const Primitive torus = FromMesh(test::Torus(1.0f, 0.35f, 96, 48));
  const Lod l = SimplifyOne(torus, 400);
  const Primitive& p = l.primitives[0];
  EXPECT_LE(Triangles(l), 400u);
  const EdgeCheck e = CheckEdges(p);
  EXPECT_TRUE(e.manifold && e.oriented);
  // Euler characteristic V - E + F = 0 for a torus (E = 3F/2 on a closed mesh).
  const long f = long(p.indices.size() / 3), v = long(p.positions.size());
  EXPECT_EQ(v - 3 * f / 2 + f, 0);
}

TEST(Simplify, BorderVerticesStayOnTheBorder) {
  // A wavy open sheet: interior vertices can move, border ones only along the square's outline.
  Primitive p = FlatGrid(24);
  for (Vec3& q : p.positions) q[2] = 0.05f * std::sin(7 * q[0]) * std::cos(5 * q[1]);
  const Lod l = SimplifyOne(p, 150);
  const Primitive& o = l.primitives[0];
  EXPECT_LE(Triangles(l), 150u);
  EXPECT_TRUE(CheckEdges(o).manifold);
  // Every endpoint of an output border edge lies on the input's outline x or y in {0, 1}.
  std::map<std::pair<uint32_t, uint32_t>, int> count;
  for (size_t t = 0; t < o.indices.size(); t += 3)
    for (int c = 0; c < 3; ++c) {
      uint32_t a = o.indices[t + c], b = o.indices[t + (c + 1) % 3];
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  size_t border = 0;
  for (const auto& [e, n] : count) {
    if (n != 1) continue;
    ++border;
    for (uint32_t v : {e.first, e.second}) {
      const Vec3& q = o.positions[v];
      EXPECT_TRUE(q[0] == 0 || q[0] == 1 || q[1] == 0 || q[1] == 1) << q[0] << "," << q[1];
    }
  }
  EXPECT_GE(border, 4u);
}

// An L-shaped flat pillow: a front and a back sheet joined along their outline, the back's inner
// vertices a hair behind the front's (a zero-thickness fin or a card closed at its rim, as in
// WusonOBJ). All faces lie in nearly one plane, so only the fold along the outline says where it
// ends: the outline must keep its corners and the notch stay empty.
TEST(Simplify, FlatPillowsKeepTheirOutline) {
  const int n = 16;
  Primitive p;
  std::map<std::pair<int, int>, uint32_t> front, back;
  auto inside = [&](int i, int j) { return !(2 * i > n && 2 * j > n); };  // [0,1]^2 minus (0.5,1]^2
  auto rim = [&](int i, int j) {
    return i == 0 || j == 0 || i == n || j == n || (2 * i == n && 2 * j >= n) || (2 * j == n && 2 * i >= n);
  };
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      if (inside(i, j)) {
        front[{i, j}] = uint32_t(p.positions.size());
        p.positions.push_back({float(i) / n, float(j) / n, 0});
        if (rim(i, j)) {
          back[{i, j}] = front[{i, j}];
        } else {
          back[{i, j}] = uint32_t(p.positions.size());
          p.positions.push_back({float(i) / n, float(j) / n, -1e-4f});
        }
      }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      if (!front.count({i + 1, j + 1}) || !front.count({i, j}) || !front.count({i + 1, j}) || !front.count({i, j + 1})) continue;
      // The diagonal avoids joining two rim vertices (the sheets would share that triangle).
      const bool flip = rim(i, j) && rim(i + 1, j + 1);
      for (auto* m : {&front, &back}) {
        const uint32_t a = (*m)[{i, j}], b = (*m)[{i + 1, j}], c = (*m)[{i, j + 1}], d = (*m)[{i + 1, j + 1}];
        std::array<uint32_t, 6> t = flip ? std::array<uint32_t, 6>{a, b, c, b, d, c} : std::array<uint32_t, 6>{a, b, d, a, d, c};
        if (m == &back) std::swap(t[1], t[2]), std::swap(t[4], t[5]);  // -z
        p.indices.insert(p.indices.end(), t.begin(), t.end());
      }
    }
  ASSERT_TRUE(CheckEdges(p).manifold) << CheckEdges(p).border_edges;
  // Every target down to 18 triangles keeps the outline (below that the L's two sheets run out of
  // distinct triangulations of the hexagon and a corner has to give). Without the fold planes the
  // outline goes at 18: a corner slides off and a triangle covers the notch, at zero quadric cost.
  for (size_t target : {76, 40, 24, 18}) {
    SCOPED_TRACE(target);
    const Lod l = SimplifyOne(p, target);
    const Primitive& o = l.primitives[0];
    EXPECT_EQ(Triangles(l), target);
    const EdgeCheck e = CheckEdges(o);
    EXPECT_TRUE(e.manifold && e.oriented);
    EXPECT_EQ(e.border_edges, 0u);
    for (const Vec2 corner : {Vec2{0, 0}, Vec2{1, 0}, Vec2{1, 0.5f}, Vec2{0.5f, 0.5f}, Vec2{0.5f, 1}, Vec2{0, 1}}) {
      const bool kept = std::any_of(o.positions.begin(), o.positions.end(), [&](const Vec3& q) {
        return std::fabs(q[0] - corner[0]) < 1e-6f && std::fabs(q[1] - corner[1]) < 1e-6f && std::fabs(q[2]) < 1e-6f;
      });
      EXPECT_TRUE(kept) << "outline corner (" << corner[0] << ", " << corner[1] << ") moved";
    }
    // No part of any triangle (corners, edge midpoints, centroid) lies in the notch or off the card.
    for (size_t t = 0; t < o.indices.size(); t += 3) {
      const Vec3 &a = o.positions[o.indices[t]], &b = o.positions[o.indices[t + 1]], &c = o.positions[o.indices[t + 2]];
      for (const auto& w : {std::array<float, 3>{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.5f, 0.5f, 0}, {0, 0.5f, 0.5f},
                            {0.5f, 0, 0.5f}, {1 / 3.f, 1 / 3.f, 1 / 3.f}}) {
        const float x = w[0] * a[0] + w[1] * b[0] + w[2] * c[0], y = w[0] * a[1] + w[1] * b[1] + w[2] * c[1];
        EXPECT_FALSE(x > 0.5f + 1e-4f && y > 0.5f + 1e-4f) << "a triangle covers the notch at " << x << ", " << y;
        EXPECT_TRUE(x >= -1e-5f && x <= 1 + 1e-5f && y >= -1e-5f && y <= 1 + 1e-5f) << x << ", " << y;
      }
    }
  }
}

// A double-sided card as foliage and cloth are modelled: the n x n grid and its twin in the
// opposite order, on the same vertices or (`own_back`) on duplicates at the same positions with
// their normals turned back (both weld into one vertex). Every inner edge is in four triangles.
Primitive DoubleSidedCard(int n, bool own_back, float wave) {
  Primitive p = FlatGrid(n);
  for (Vec3& q : p.positions) q[2] = wave * std::sin(7 * q[0]) * std::cos(5 * q[1]);
  const size_t nv = p.positions.size(), front = p.indices.size();
  p.normals.assign(nv, Vec3{0, 0, 1});
  p.uv0.resize(nv);
  for (size_t v = 0; v < nv; ++v) p.uv0[v] = {p.positions[v][0], p.positions[v][1]};
  const uint32_t base = own_back ? uint32_t(nv) : 0;
  if (own_back)
    for (size_t v = 0; v < nv; ++v) {
      p.positions.push_back(p.positions[v]);
      p.normals.push_back({0, 0, -1});
      p.uv0.push_back(p.uv0[v]);
    }
  for (size_t t = 0; t < front; t += 3) p.indices.insert(p.indices.end(), {base + p.indices[t], base + p.indices[t + 2], base + p.indices[t + 1]});
  return p;
}

// Every edge of the output (by vertex index: each side of a card has its own) is in one or two
// triangles, and those in one lie on the outline of the unit square.
void ExpectBordersOnTheUnitSquaresOutline(const Primitive& w) {
  std::map<std::pair<uint32_t, uint32_t>, int> count;
  for (size_t t = 0; t < w.indices.size(); t += 3)
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = w.indices[t + c], b = w.indices[t + (c + 1) % 3];
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  for (const auto& [e, n] : count) {
    EXPECT_LE(n, 2);
    if (n == 1)
      for (uint32_t v : {e.first, e.second}) {
        const Vec3& q = w.positions[v];
        EXPECT_TRUE(q[0] == 0 || q[0] == 1 || q[1] == 0 || q[1] == 1) << q[0] << "," << q[1];
      }
  }
}

// A triangle listed twice (the same vertices in the same order) made each of its edges one of
// four triangles, so every vertex locked and nothing simplified (collapses 0). Repeats are
// dropped: the run is the run on the mesh listed once, under direct and meshopt, whether the
// copies are in the same primitive (corners rotated) or a second one (a mesh placed twice).
TEST(Simplify, RepeatedTrianglesAreDroppedAndTheRestSimplifiesAsIfListedOnce) {
  const Primitive once = PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 24, 48), "sphere");
  const size_t nt = once.triangle_count();
  Primitive twice = once;
  for (size_t t = 0; t < nt; ++t)
    for (int c = 0; c < 3; ++c) twice.indices.push_back(once.indices[3 * t + (c + t) % 3]);
  SimplifyStats base_stats, stats, placed_stats;
  auto base = Simplify({once}, {400, 100}, {}, &base_stats);
  auto run = Simplify({twice}, {400, 100}, {}, &stats);
  ASSERT_TRUE(base.ok() && run.ok());
  EXPECT_EQ(stats.repeated_triangles, nt);
  EXPECT_EQ(stats.locked, 0u);
  EXPECT_EQ(stats.collapses, base_stats.collapses);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(Triangles((*run)[i]), Triangles((*base)[i]));
    EXPECT_EQ((*run)[i].primitives[0].indices, (*base)[i].primitives[0].indices) << i;
    EXPECT_EQ((*run)[i].primitives[0].positions, (*base)[i].primitives[0].positions) << i;
  }
  auto placed = Simplify({once, once}, {400}, {}, &placed_stats);
  ASSERT_TRUE(placed.ok());
  EXPECT_EQ(placed_stats.repeated_triangles, nt);
  EXPECT_EQ((*placed)[0].primitives[0].indices, (*base)[0].primitives[0].indices);
  EXPECT_EQ((*placed)[0].primitives[0].positions, (*base)[0].primitives[0].positions);
  EXPECT_TRUE((*placed)[0].primitives[1].indices.empty());
  // In another material the copy may be a layer drawn over the first (a decal, dirt): it stays.
  Primitive layer = once;
  layer.material = 1;
  SimplifyStats layer_stats;
  auto layered = Simplify({once, layer}, {nt}, {}, &layer_stats);
  ASSERT_TRUE(layered.ok());
  EXPECT_EQ(layer_stats.repeated_triangles, 0u);
  EXPECT_EQ((*layered)[0].primitives[1].indices.size(), once.indices.size());
  auto m_base = MeshoptSimplify({once}, {400});
  auto m_run = MeshoptSimplify({twice}, {400});
  ASSERT_TRUE(m_base.ok() && m_run.ok());
  EXPECT_EQ(Triangles((*m_run)[0]), Triangles((*m_base)[0]));
  EXPECT_EQ((*m_run)[0].primitives[0].indices, (*m_base)[0].primitives[0].indices);
  EXPECT_EQ((*m_run)[0].primitives[0].positions, (*m_base)[0].primitives[0].positions);
  // A target above what is left once the repeats are gone (and above the input) is a LOD of all
  // of it: meshopt_simplify aborted the process on it.
  for (size_t target : {2 * nt - 1, 4 * nt}) {
    auto all = MeshoptSimplify({twice}, {target});
    ASSERT_TRUE(all.ok());
    EXPECT_EQ(Triangles((*all)[0]), nt) << target;
    auto direct_all = Simplify({twice}, {target});
    ASSERT_TRUE(direct_all.ok());
    EXPECT_EQ(Triangles((*direct_all)[0]), nt) << target;
  }
}

// A lone triangle listed twice has no edge of three or more triangles (each of its edges is in
// its two copies), so the search for repeats used to miss it and both copies stayed in every LOD.
// Its copies share all three corners, which marks it now: the run is the run with it listed once.
// A lone double-sided triangle (the same corners reversed) is split into its two sides the same
// way, each an open sheet of one triangle.
TEST(Simplify, ALoneTriangleListedTwiceOrDoubleSidedIsFound) {
  Primitive once = PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 12, 24), "sphere");
  const uint32_t base = uint32_t(once.positions.size());
  for (const Vec3& q : {Vec3{3, 0, 0}, Vec3{4, 0, 0}, Vec3{3, 1, 0}}) once.positions.push_back(q);
  for (uint32_t c : {0u, 1u, 2u}) once.indices.push_back(base + c);
  const size_t nt = once.triangle_count();
  Primitive twice = once, twin = once;
  for (uint32_t c : {1u, 2u, 0u}) twice.indices.push_back(base + c);
  for (uint32_t c : {0u, 2u, 1u}) twin.indices.push_back(base + c);
  SimplifyStats base_stats, stats, twin_stats;
  auto lods = Simplify({once}, {nt / 2, nt / 10}, {}, &base_stats);
  auto run = Simplify({twice}, {nt / 2, nt / 10}, {}, &stats);
  ASSERT_TRUE(lods.ok() && run.ok()) << lods.status().message() << run.status().message();
  EXPECT_EQ(stats.repeated_triangles, 1u);
  EXPECT_EQ(stats.collapses, base_stats.collapses);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ((*run)[i].primitives[0].indices, (*lods)[i].primitives[0].indices) << i;
    EXPECT_EQ((*run)[i].primitives[0].positions, (*lods)[i].primitives[0].positions) << i;
  }
  auto sides = Simplify({twin}, {nt / 10}, {}, &twin_stats);
  ASSERT_TRUE(sides.ok());
  EXPECT_EQ(twin_stats.back_triangles, 1u);
  EXPECT_EQ(twin_stats.repeated_triangles, 0u);
  // Both sides stay whole, each facing its own way, as the sphere goes down to a tenth.
  const Primitive& o = (*sides)[0].primitives[0];
  int front = 0, back = 0;
  for (size_t t = 0; t < o.indices.size(); t += 3)
    if (o.positions[o.indices[t]][0] >= 3) ++(TriNormal(o, t)[2] > 0 ? front : back);
  EXPECT_EQ(front, 1);
  EXPECT_EQ(back, 1);
}

// Both sides of a double-sided card simplify (before, its four-triangle edges locked every
// vertex and the card stayed as it was), each as an open sheet: the flat one down to two
// triangles a side with zero error, every triangle facing its own side with its own normals, the
// outline on original vertices, both sides covering the whole card.
TEST(Simplify, DoubleSidedCardsSimplifyOnBothSides) {
  for (bool own_back : {false, true}) {
    SCOPED_TRACE(own_back ? "back on its own vertices" : "back on the front's vertices");
    SimplifyStats stats;
    auto flat = Simplify({DoubleSidedCard(10, own_back, 0)}, {4}, {}, &stats);
    ASSERT_TRUE(flat.ok()) << flat.status().message();
    EXPECT_EQ(stats.back_triangles, 200u);
    const Primitive& o = (*flat)[0].primitives[0];
    ASSERT_EQ(Triangles((*flat)[0]), 4u);
    EXPECT_NEAR((*flat)[0].error, 0.0, 1e-6);
    double area[2] = {0, 0};
    for (size_t t = 0; t < o.indices.size(); t += 3) {
      const double nz = TriNormal(o, t)[2];
      area[nz < 0] += std::fabs(nz) / 2;
      for (int c = 0; c < 3; ++c) {
        const Vec3& q = o.positions[o.indices[t + c]];
        EXPECT_TRUE((q[0] == 0 || q[0] == 1) && (q[1] == 0 || q[1] == 1)) << q[0] << "," << q[1];
        if (own_back) {
          EXPECT_EQ(o.normals[o.indices[t + c]][2], nz > 0 ? 1.f : -1.f);
        }
        EXPECT_EQ(o.uv0[o.indices[t + c]][0], q[0]);
      }
    }
    EXPECT_NEAR(area[0], 1.0, 1e-6) << "the front";
    EXPECT_NEAR(area[1], 1.0, 1e-6) << "the back";

    // A wavy card: both sides come down to the target together, their outlines stay on the
    // card's, and the LOD stays close to it.
    const Primitive wavy = DoubleSidedCard(24, own_back, 0.05f);
    const Lod l = SimplifyOne(wavy, 300);
    const Primitive& w = l.primitives[0];
    EXPECT_EQ(Triangles(l), 300u);
    size_t back = 0;
    for (size_t t = 0; t < w.indices.size(); t += 3) back += TriNormal(w, t)[2] < 0;
    EXPECT_NEAR(double(back), 150.0, 10.0);
    ExpectBordersOnTheUnitSquaresOutline(w);
    SurfaceDistanceOptions so;
    so.samples = 50000;
    TriangleMesh a, b;
    a.positions = wavy.positions, a.indices = wavy.indices;
    b.positions = w.positions, b.indices = w.indices;
    auto d = MeasureSurfaceDistance(a, b, so);
    ASSERT_TRUE(d.ok()) << d.status().message();
    EXPECT_LT(d->b_to_a_max, 0.01 * d->diagonal);
    EXPECT_LT(d->a_to_b_max, 0.01 * d->diagonal);
  }
}

// Parts: a body (sphere r = 1, 960 triangles) and eight small spheres around it (r = 0.1, 224
// triangles each: bolts, eyes, leg segments).
void Append(TriangleMesh& m, const TriangleMesh& part) {
  const uint32_t base = uint32_t(m.positions.size());
  m.positions.insert(m.positions.end(), part.positions.begin(), part.positions.end());
  for (uint32_t i : part.indices) m.indices.push_back(base + i);
}

Primitive BodyWithSmallParts() {
  TriangleMesh m = test::Sphere({0, 0, 0}, 1, 16, 32);
  for (int k = 0; k < 8; ++k) {
    const float a = float(2 * M_PI * k / 8);
    Append(m, test::Sphere({2 * std::cos(a), 2 * std::sin(a), 0}, 0.1f, 8, 16));
  }
  return FromMesh(m);
}

// `runs` (the same targets) match runs to each target alone and the first `record` entries up to
// each target, replayed.
void ExpectProgressiveAndReplayed(const Primitive& p, const std::vector<size_t>& targets, const std::vector<Lod>& run,
                                  const std::vector<CollapseRecord>& record, const SimplifyOptions& o) {
  for (size_t i = 0; i < targets.size(); ++i) {
    auto one = Simplify({p}, {targets[i]}, o);
    ASSERT_TRUE(one.ok());
    EXPECT_EQ((*one)[0].primitives[0].indices, run[i].primitives[0].indices) << i;
    EXPECT_EQ((*one)[0].primitives[0].positions, run[i].primitives[0].positions) << i;
    EXPECT_EQ((*one)[0].error, run[i].error) << i;
    size_t k = 0;
    while (k < record.size() && record[k].triangles > targets[i]) ++k;
    auto replay = ReplayCollapses({p}, record, std::min(k + 1, record.size()), o);  // all of it where the run stopped above
    ASSERT_TRUE(replay.ok()) << replay.status().message();
    EXPECT_EQ(replay->triangles, run[i].triangles) << i;
    EXPECT_EQ(replay->primitives[0].indices, run[i].primitives[0].indices) << i;
    EXPECT_EQ(replay->primitives[0].positions, run[i].primitives[0].positions) << i;
  }
}

TEST(Simplify, SmallPartsGoWholeWhereCollapsesCostMore) {
  const Primitive p = BodyWithSmallParts();
  SimplifyStats half_stats, low_stats, kept_stats;
  auto half = Simplify({p}, {p.indices.size() / 6}, {}, &half_stats);
  ASSERT_TRUE(half.ok());
  EXPECT_EQ(half_stats.parts, 9u);
  EXPECT_EQ(half_stats.parts_removed, 0u);  // cheap collapses everywhere: every part stays
  auto low = Simplify({p}, {40}, {}, &low_stats);
  ASSERT_TRUE(low.ok());
  EXPECT_EQ(low_stats.parts_removed, 8u);
  const Primitive& body = (*low)[0].primitives[0];
  EXPECT_GE(body.indices.size() / 3, 36u);
  EXPECT_LE(body.indices.size() / 3, 40u);
  ExpectClosedAndOutward(body, 0);
  for (const Vec3& q : body.positions) EXPECT_LT(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), 1.25f);
  // Kept, the eight parts take 32 of the 40 triangles at their floor (tetrahedra) and the body
  // gets what is left: it strays much further from the sphere.
  SimplifyOptions keep;
  keep.remove_parts = false;
  auto kept = Simplify({p}, {40}, keep, &kept_stats);
  ASSERT_TRUE(kept.ok());
  EXPECT_EQ(kept_stats.parts_removed, 0u);
  const Primitive& kept_all = (*kept)[0].primitives[0];
  Primitive kept_body;
  for (size_t t = 0; t < kept_all.indices.size(); t += 3) {
    const Vec3& a = kept_all.positions[kept_all.indices[t]];
    if (a[0] * a[0] + a[1] * a[1] > 2.25f) continue;  // a small part's tetrahedron
    for (int c = 0; c < 3; ++c) {
      kept_body.indices.push_back(uint32_t(kept_body.positions.size()));
      kept_body.positions.push_back(kept_all.positions[kept_all.indices[t + c]]);
    }
  }
  EXPECT_LE(kept_body.indices.size() / 3, 8u);
  TriangleMesh sphere = test::Sphere({0, 0, 0}, 1, 16, 32), with_mesh, without_mesh;
  with_mesh.positions = body.positions, with_mesh.indices = body.indices;
  without_mesh.positions = kept_body.positions, without_mesh.indices = kept_body.indices;
  SurfaceDistanceOptions so;
  so.samples = 20000;
  auto with = MeasureSurfaceDistance(sphere, with_mesh, so), without = MeasureSurfaceDistance(sphere, without_mesh, so);
  ASSERT_TRUE(with.ok() && without.ok());
  EXPECT_LT(with->hausdorff, 0.25) << with->hausdorff;
  EXPECT_GT(without->hausdorff, 2 * with->hausdorff) << without->hausdorff;
}

TEST(Simplify, TheCostliestPartAlwaysStays) {
  TriangleMesh m = test::Sphere({0, 0, 0}, 1, 8, 16);
  Append(m, test::Sphere({3, 0, 0}, 0.9f, 8, 16));
  SimplifyStats stats;
  const Lod lod = SimplifyOne(FromMesh(m), 1, {}, &stats);
  EXPECT_EQ(Triangles(lod), 4u);
  EXPECT_EQ(stats.parts_removed, 1u);
  for (const Vec3& q : lod.primitives[0].positions) EXPECT_LT(q[0], 1.5f);  // the larger sphere's
}

// A house on its ground plate: the plate (a large open sheet of 8 triangles) costs more to remove
// than the finely tessellated body (a sphere of 960 triangles). Asked for less than the body's
// floor, the body must not go whole: that would leave the plate alone, far below the target
// (regr01.obj at 10% went from 369 triangles to its 22-triangle ground plate). A part holding
// more than half of the live triangles stays; the run stops above the target instead.
TEST(Simplify, APartHoldingMostOfWhatIsLeftIsNotRemoved) {
  TriangleMesh m = test::Sphere({0, 0, 1.2f}, 1, 16, 32);
  const Primitive plate = FlatGrid(2);
  TriangleMesh ground;
  for (const Vec3& q : plate.positions) ground.positions.push_back({40 * q[0] - 20, 40 * q[1] - 20, 0});
  ground.indices = plate.indices;
  Append(m, ground);
  const Primitive body_on_plate = FromMesh(m);
  SimplifyStats stats;
  auto lods = Simplify({body_on_plate}, {200, 20, 4}, {}, &stats);
  ASSERT_TRUE(lods.ok());
  EXPECT_EQ(stats.parts, 2u);
  EXPECT_EQ(stats.parts_removed, 0u);
  auto body_of = [](const Lod& lod) {  // the sphere's triangles
    size_t body = 0;
    const Primitive& q = lod.primitives[0];
    for (size_t t = 0; t < q.indices.size(); t += 3) body += q.positions[q.indices[t]][2] > 0.05f;
    return body;
  };
  for (const Lod& lod : *lods) {
    EXPECT_GE(body_of(lod), 4u) << lod.target_triangles;
    EXPECT_LE(Triangles(lod), std::max<size_t>(lod.target_triangles, 4 + 2)) << lod.target_triangles;
  }
  // A part down to half of what is left still goes: with the plate's border locked (its floor is
  // then 6 triangles), the body is collapsed to its floor (4) first and then goes whole.
  SimplifyOptions lock;
  lock.lock_border = true;
  SimplifyStats lock_stats;
  const std::vector<size_t> targets{100, 20, 12, 10, 4};
  std::vector<CollapseRecord> record;
  SimplifyOptions recorded = lock;
  recorded.record = &record;
  auto down = Simplify({body_on_plate}, targets, recorded, &lock_stats);
  ASSERT_TRUE(down.ok());
  for (size_t i = 0; i + 1 < targets.size(); ++i) {  // on target, the body there
    EXPECT_GT(body_of((*down)[i]), 0u) << targets[i];
    EXPECT_EQ(Triangles((*down)[i]), targets[i]);
  }
  EXPECT_EQ(body_of(down->back()), 0u);  // then it went, the plate at its floor
  EXPECT_EQ(Triangles(down->back()), 6u);
  EXPECT_EQ(lock_stats.parts_removed, 1u);
  ExpectProgressiveAndReplayed(body_on_plate, targets, *down, record, lock);
}

TEST(Simplify, PartRemovalsAreProgressiveAndReplayed) {
  const Primitive p = BodyWithSmallParts();
  const std::vector<size_t> targets{800, 200, 60, 40, 20};
  std::vector<CollapseRecord> record;
  SimplifyOptions o;
  o.record = &record;
  auto all = Simplify({p}, targets, o);
  ASSERT_TRUE(all.ok());
  const size_t removals = size_t(std::count_if(record.begin(), record.end(), [](const CollapseRecord& r) { return r.mode == 3; }));
  EXPECT_EQ(removals, 8u);
  ExpectProgressiveAndReplayed(p, targets, *all, record, {});
}

TEST(Simplify, ADoubleSidedCardIsOnePart) {
  // A card far from a sphere: whatever goes, both of its sides go together.
  TriangleMesh m = test::Sphere({0.5f, 0.5f, 4}, 2, 12, 24);
  const Primitive card = DoubleSidedCard(8, false, 0);
  SimplifyStats stats;
  auto lods = Simplify({FromMesh(m), card}, {300, 40, 10, 8, 6, 4}, {}, &stats);
  ASSERT_TRUE(lods.ok());
  EXPECT_EQ(stats.parts, 2u);
  EXPECT_EQ(stats.parts_removed, 1u);
  for (const Lod& lod : *lods) {
    const Primitive& c = lod.primitives[1];
    size_t up = 0, down = 0;
    for (size_t t = 0; t < c.indices.size(); t += 3) (TriNormal(c, t)[2] > 0 ? up : down) += 1;
    EXPECT_EQ(up, down) << lod.target_triangles;
  }
  EXPECT_TRUE((*lods).back().primitives[1].indices.empty());
}

// Hubs (vertices in more than 1024 triangles) are in no pair: around them every step costs time
// in their triangle count, so a 100,000-page book (triangles sharing one edge) ran for hours.
// The rest simplifies as before: a bicone's rim comes down with its apexes fixed.
TEST(Simplify, HubVerticesStayAndTheRestSimplifies) {
  SimplifyStats stats;
  auto cone = Simplify({test::Bicone(3000)}, {600}, {}, &stats);
  ASSERT_TRUE(cone.ok()) << cone.status().message();
  EXPECT_EQ(stats.hubs, 2u);
  const Primitive& o = (*cone)[0].primitives[0];
  EXPECT_EQ(Triangles((*cone)[0]), 600u);
  ExpectClosedAndOutward(o, 0);
  for (const Vec3 apex : {Vec3{0, 0, 1}, Vec3{0, 0, -1}})
    EXPECT_NE(std::find(o.positions.begin(), o.positions.end(), apex), o.positions.end()) << "an apex moved";

  Primitive book;  // 5000 pages on the spine (0,0,0)-(0,0,1): every page tip's edges lead to a hub
  book.positions = {{0, 0, 0}, {0, 0, 1}};
  for (uint32_t i = 0; i < 5000; ++i) {
    const double a = 2 * M_PI * i / 5000;
    book.positions.push_back({float(std::cos(a)), float(std::sin(a)), 0.5f});
    book.indices.insert(book.indices.end(), {0, 1, 2 + i});
  }
  SimplifyStats bs;
  auto pages = Simplify({book}, {100}, {}, &bs);
  ASSERT_TRUE(pages.ok()) << pages.status().message();
  EXPECT_EQ(bs.hubs, 2u);
  EXPECT_EQ(bs.heap_pushes, 0u);
  EXPECT_EQ(Triangles((*pages)[0]), 5000u);
}

// The meshopt method refuses hubs that would take meshoptimizer quadratic time (a bicone of
// 100,000 slices took it 41 s), by name and with kUnimplemented (a sweep then skips the setting
// and says why); ordinary fans pass.
TEST(Meshopt, HubsAreRefusedWithTheReason) {
  auto refused = MeshoptSimplify({test::Bicone(40000)}, {8000});
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), StatusCode::kUnimplemented);
  EXPECT_NE(refused.status().message().find("quadratic time"), std::string::npos) << refused.status().message();
  // The apexes split by UV (a copy per triangle, as texture atlases do) are still one position.
  Primitive split = test::Bicone(40000);
  split.uv0.assign(split.positions.size(), Vec2{0.5f, 0.5f});
  for (size_t c = 0; c < split.indices.size(); c += 3) {
    const uint32_t apex = split.indices[c];
    split.indices[c] = uint32_t(split.positions.size());
    split.positions.push_back(split.positions[apex]);
    split.uv0.push_back({float(c) / float(split.indices.size()), float(apex)});
  }
  auto split_refused = MeshoptSimplify({split}, {8000});
  ASSERT_FALSE(split_refused.ok());
  EXPECT_EQ(split_refused.status().code(), StatusCode::kUnimplemented);
  auto fine = MeshoptSimplify({test::Bicone(3000)}, {600});
  ASSERT_TRUE(fine.ok()) << fine.status().message();
  EXPECT_LE(Triangles((*fine)[0]), 600u);
}

// meshoptimizer collapses a closed box to nothing when asked for one triangle; the method asks
// again for more, so no LOD is empty (a sweep selected the empty one for a 10% budget of a
// 12-triangle box and then failed to write it), and targets it reaches are kept exactly.
TEST(Meshopt, NoLodIsEmpty) {
  const Primitive box = test::BoxPrimitive({-1, -1, -1}, {1, 1, 1});
  auto lods = MeshoptSimplify({box}, {12, 6, 3, 1, 0});
  ASSERT_TRUE(lods.ok()) << lods.status().message();
  ASSERT_EQ(lods->size(), 5u);
  for (const Lod& l : *lods) {
    EXPECT_GT(Triangles(l), 0u) << "target " << l.target_triangles;
    EXPECT_LE(Triangles(l), 12u);
  }
  EXPECT_EQ(Triangles((*lods)[0]), 12u);
  EXPECT_EQ((*lods)[4].target_triangles, 0u);
  auto single = MeshoptSimplify({box}, {1});
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(Triangles((*single)[0]), Triangles((*lods)[3]));
}

// WusonOBJ has such a fin on its midline (56 faces in the plane x = 0, both sides): before the
// fold planes its first collapses, all nearly free, bridged the fin's outline 7.7 cm (2.1% of the
// diagonal) off the original surface at 50%. Now the farthest point of the LOD is 0.4%.
TEST(Simplify, WusonObjsMidlineFinKeepsItsOutline) {
  ImportOptions io;
  io.decode_images = false;
  auto scene = ImportScene(test::Assimp("OBJ/WusonOBJ.obj"), io);
  ASSERT_TRUE(scene.ok()) << scene.status().message();
  const TriangleMesh original = FlattenScene(*scene);
  auto lods = Simplify(scene->primitives, TargetsFromRatios(original.triangle_count(), {0.5}));
  ASSERT_TRUE(lods.ok()) << lods.status().message();
  SurfaceDistanceOptions so;
  so.samples = 200000;
  auto d = MeasureSurfaceDistance(original, FlattenPrimitives((*lods)[0].primitives), so);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_LT(d->b_to_a_max, 0.01 * d->diagonal) << "the LOD strays " << d->b_to_a_max << " from the original";
}

TEST(Simplify, TexturedCubeKeepsItsCornerUvs) {
  const Primitive cube = TessellatedCube(8, true);
  std::set<std::pair<Vec3, Vec2>> input;
  for (size_t i = 0; i < cube.positions.size(); ++i) input.insert({cube.positions[i], cube.uv0[i]});
  const Lod l = SimplifyOne(cube, 60);
  const Primitive& o = l.primitives[0];
  ASSERT_EQ(o.uv0.size(), o.positions.size());
  size_t corners = 0;
  for (size_t i = 0; i < o.positions.size(); ++i) {
    const Vec3& q = o.positions[i];
    if ((q[0] == 0 || q[0] == 1) && (q[1] == 0 || q[1] == 1) && (q[2] == 0 || q[2] == 1)) {
      ++corners;
      EXPECT_TRUE(input.count({q, o.uv0[i]})) << "corner UV changed at " << q[0] << "," << q[1] << "," << q[2] << " uv " << o.uv0[i][0] << "," << o.uv0[i][1];
    }
    for (float c : o.uv0[i]) EXPECT_TRUE(c >= 0 && c <= 1);
  }
  EXPECT_EQ(corners, 24u);  // 8 corners x 3 face charts
  EXPECT_LT(Triangles(l), 200u);
}

// A second UV set (lightmaps, occlusion) is a wedge attribute like the first: its seams split
// vertices and stay, its values are interpolated, under direct and meshopt alike.
TEST(Simplify, SecondUvSetKeepsItsSeamsAndValues) {
  Primitive cube = TessellatedCube(8, true);
  // uv1: an affine map of uv0 on every face chart, so interpolation must keep the relation.
  for (const Vec2& t : cube.uv0) cube.uv1.push_back({0.5f * t[0] + 0.25f, 0.5f * t[1]});
  auto check = [&](const Primitive& o, bool with_uv0, const char* what) {
    ASSERT_EQ(o.uv1.size(), o.positions.size()) << what;
    ASSERT_EQ(o.uv0.size(), with_uv0 ? o.positions.size() : 0u) << what;
    std::set<std::pair<Vec3, Vec2>> input;
    for (size_t i = 0; i < cube.positions.size(); ++i) input.insert({cube.positions[i], cube.uv1[i]});
    size_t corners = 0;
    for (size_t i = 0; i < o.positions.size(); ++i) {
      const Vec3& q = o.positions[i];
      if ((q[0] == 0 || q[0] == 1) && (q[1] == 0 || q[1] == 1) && (q[2] == 0 || q[2] == 1)) {
        ++corners;
        EXPECT_TRUE(input.count({q, o.uv1[i]})) << what << ": corner uv1 changed at " << q[0] << "," << q[1] << "," << q[2];
      }
      if (with_uv0) {
        EXPECT_NEAR(o.uv1[i][0], 0.5f * o.uv0[i][0] + 0.25f, 1e-5) << what;
        EXPECT_NEAR(o.uv1[i][1], 0.5f * o.uv0[i][1], 1e-5) << what;
      }
    }
    EXPECT_EQ(corners, 24u) << what;  // 8 corners x 3 face charts: the uv1 seams split them
  };
  const Lod both = SimplifyOne(cube, 60);
  EXPECT_LT(Triangles(both), 200u);
  check(both.primitives[0], true, "direct");
  auto m = MeshoptSimplify({cube}, {60});
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_LT((*m)[0].triangles, 200u);
  check((*m)[0].primitives[0], true, "meshopt");
  // uv1 alone splits the faces' vertices too (without it the cube's positions weld into 8 wedges).
  Primitive only = cube;
  only.uv0.clear();
  const Lod alone = SimplifyOne(only, 60);
  check(alone.primitives[0], false, "direct, uv1 alone");
  auto ma = MeshoptSimplify({only}, {60});
  ASSERT_TRUE(ma.ok());
  check((*ma)[0].primitives[0], false, "meshopt, uv1 alone");
}

TEST(Simplify, MaterialBoundaryIsKept) {
  // Two primitives sharing a border: the shared edge line must stay closed (no cracks).
  Primitive a = FlatGrid(12), b = FlatGrid(12);
  for (Vec3& q : b.positions) q[0] += 1;  // b is the unit square to the right of a
  auto lods = Simplify({a, b}, {40});
  ASSERT_TRUE(lods.ok());
  const Lod& l = (*lods)[0];
  ASSERT_EQ(l.primitives.size(), 2u);
  std::set<Vec3> on_line_a, on_line_b;
  for (const Vec3& q : l.primitives[0].positions)
    if (q[0] == 1) on_line_a.insert(q);
  for (const Vec3& q : l.primitives[1].positions)
    if (q[0] == 1) on_line_b.insert(q);
  EXPECT_EQ(on_line_a, on_line_b);
  EXPECT_GE(on_line_a.size(), 2u);
}

TEST(Simplify, ProgressiveRunEqualsOneTargetRuns) {
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 32, 64));
  const size_t n = sphere.indices.size() / 3;
  const auto targets = TargetsFromRatios(n, {0.5, 0.25, 0.1});
  auto all = Simplify({sphere}, targets);
  ASSERT_TRUE(all.ok());
  for (size_t i = 0; i < targets.size(); ++i) {
    auto one = Simplify({sphere}, {targets[i]});
    ASSERT_TRUE(one.ok());
    const Primitive &p = (*all)[i].primitives[0], &q = (*one)[0].primitives[0];
    EXPECT_EQ(p.indices, q.indices) << i;
    EXPECT_EQ(p.positions, q.positions) << i;
    EXPECT_EQ((*all)[i].error, (*one)[0].error) << i;
  }
  // Targets in any order give the same LODs in the caller's order.
  auto reversed = Simplify({sphere}, {targets[2], targets[0]});
  ASSERT_TRUE(reversed.ok());
  EXPECT_EQ((*reversed)[0].primitives[0].indices, (*all)[2].primitives[0].indices);
  EXPECT_EQ((*reversed)[1].primitives[0].indices, (*all)[0].primitives[0].indices);
}

// Every run in `runs` did the same work (stats) and emitted the same LODs as the first.
void ExpectSameRuns(const std::vector<std::vector<Lod>>& runs, const std::vector<SimplifyStats>& stats) {
  for (const SimplifyStats& st : stats) {
    EXPECT_EQ(st.collapses, stats[0].collapses);
    EXPECT_EQ(st.reused, stats[0].reused);
    EXPECT_EQ(st.heap_pushes, stats[0].heap_pushes);
  }
  for (size_t k = 1; k < runs.size(); ++k)
    for (size_t i = 0; i < runs[0].size(); ++i) {
      const Primitive &a = runs[0][i].primitives[0], &b = runs[k][i].primitives[0];
      EXPECT_EQ(a.indices, b.indices) << k << "/" << i;
      EXPECT_EQ(a.positions, b.positions) << k << "/" << i;
      EXPECT_EQ(a.uv0, b.uv0) << k << "/" << i;
    }
}

TEST(Simplify, SameResultOnAnyThreadCountAndRun) {
  Primitive p = FromMesh(test::Torus(1.0f, 0.35f, 64, 32));
  for (const Vec3& q : p.positions) p.uv0.push_back({q[0] * 0.5f + 0.5f, q[1] * 0.5f + 0.5f});
  std::vector<std::vector<Lod>> runs;
  std::vector<SimplifyStats> stats;
  for (unsigned threads : {1u, 2u, 3u, 2u}) {
    SimplifyOptions o;
    o.threads = threads;
    SimplifyStats st;
    auto r = Simplify({p}, {2000, 500, 100}, o, &st);
    ASSERT_TRUE(r.ok());
    runs.push_back(std::move(*r));
    stats.push_back(st);
  }
  // The same work too, re-used evaluations of re-queued pairs included (they are in play here).
  EXPECT_GT(stats[0].reused, 0u);
  ExpectSameRuns(runs, stats);
}

double SignedVolume(const Primitive& p) {
  double v = 0;
  for (size_t t = 0; t < p.indices.size(); t += 3) {
    const Vec3 &a = p.positions[p.indices[t]], &b = p.positions[p.indices[t + 1]], &c = p.positions[p.indices[t + 2]];
    v += (double(a[0]) * (double(b[1]) * c[2] - double(b[2]) * c[1]) - double(a[1]) * (double(b[0]) * c[2] - double(b[2]) * c[0]) +
          double(a[2]) * (double(b[0]) * c[1] - double(b[1]) * c[0])) / 6;
  }
  return v;
}

TEST(Simplify, VolumeIsPreservedOnTheWayDown) {
  // Plain edge collapse shrinks convex shapes (vertices move inward to the planes' meeting
  // point); the volume term and volume-preserving placement keep a sphere's volume.
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 48, 96));
  const double v0 = SignedVolume(sphere);
  auto lods = Simplify({sphere}, TargetsFromRatios(sphere.indices.size() / 3, {0.25, 0.05, 0.01}));
  ASSERT_TRUE(lods.ok());
  // Measured: 1.0000, 0.9999, 0.9998 of the volume; without the volume term 0.9939 at 1%.
  const double tolerance[3] = {0.0005, 0.001, 0.002};
  for (size_t i = 0; i < 3; ++i) {
    const double v = SignedVolume((*lods)[i].primitives[0]);
    EXPECT_NEAR(v / v0, 1.0, tolerance[i]) << "LOD " << i << " with " << (*lods)[i].triangles << " triangles";
  }
}

TEST(Simplify, HardNormalEdgesKeepTheirNormalsButDoNotBlock) {
  // A faceted sphere (one normal per triangle corner, as STL/PLY exports are): every edge is a
  // normal discontinuity. It still simplifies to the target, and vertices keep several normals
  // where the facets meet at a wide angle.
  const TriangleMesh smooth = test::Sphere({0, 0, 0}, 1, 16, 32);
  Primitive p;
  for (size_t t = 0; t < smooth.indices.size(); t += 3) {
    const Vec3 &a = smooth.positions[smooth.indices[t]], &b = smooth.positions[smooth.indices[t + 1]],
               &c = smooth.positions[smooth.indices[t + 2]];
    const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    const double l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(l > 0)) continue;
    for (const Vec3* q : {&a, &b, &c}) {
      p.indices.push_back(uint32_t(p.positions.size()));
      p.positions.push_back(*q);
      p.normals.push_back({float(n[0] / l), float(n[1] / l), float(n[2] / l)});
    }
  }
  SimplifyOptions o;
  o.crease_angle_degrees = 5;  // every facet edge is a hard edge
  SimplifyStats stats;
  auto r = Simplify({p}, {100}, o, &stats);
  ASSERT_TRUE(r.ok());
  EXPECT_LE((*r)[0].triangles, 100u);
  EXPECT_EQ(stats.seam, 0u);  // hard normal edges are not topological seams
  const Primitive& out = (*r)[0].primitives[0];
  ASSERT_EQ(out.normals.size(), out.positions.size());
  EXPECT_GT(out.positions.size(), std::set<Vec3>(out.positions.begin(), out.positions.end()).size());
  EXPECT_TRUE(CheckEdges(out).manifold);
}

TEST(Simplify, ReplayOfTheRecordGivesTheSameLods) {
  Primitive p = FromMesh(test::Sphere({0, 0, 0}, 1, 24, 48));
  for (const Vec3& q : p.positions) p.uv0.push_back({q[0] * 0.5f + 0.5f, q[2] * 0.5f + 0.5f});
  std::vector<CollapseRecord> record;
  SimplifyOptions o;
  o.record = &record;
  auto run = Simplify({p}, {1000, 200}, o);
  ASSERT_TRUE(run.ok());
  ASSERT_FALSE(record.empty());
  for (size_t i = 0; i < 2; ++i) {
    const size_t target = i == 0 ? 1000 : 200;
    size_t k = 0;
    while (k < record.size() && record[k].triangles > target) ++k;
    auto replay = ReplayCollapses({p}, record, k + 1);
    ASSERT_TRUE(replay.ok()) << replay.status().message();
    EXPECT_EQ(replay->triangles, (*run)[i].triangles);
    EXPECT_EQ(replay->primitives[0].indices, (*run)[i].primitives[0].indices);
    EXPECT_EQ(replay->primitives[0].positions, (*run)[i].primitives[0].positions);
    EXPECT_EQ(replay->primitives[0].uv0, (*run)[i].primitives[0].uv0);
  }
  EXPECT_FALSE(ReplayCollapses({p}, record, record.size() + 1).ok());
  EXPECT_FALSE(ReplayCollapses({FromMesh(test::Torus(1, 0.3f, 16, 8))}, record, record.size()).ok());
}

TEST(Simplify, AttributesAreInterpolatedNotDropped) {
  Primitive p = FromMesh(test::Sphere({0, 0, 0}, 1, 24, 48));
  for (const Vec3& q : p.positions) {
    p.normals.push_back(q);
    p.colors.push_back({0.5f + 0.5f * q[2], 0.2f, 0.1f, 1});
  }
  const Lod l = SimplifyOne(p, 300);
  const Primitive& o = l.primitives[0];
  ASSERT_EQ(o.normals.size(), o.positions.size());
  ASSERT_EQ(o.colors.size(), o.positions.size());
  for (size_t i = 0; i < o.positions.size(); ++i) {
    const Vec3& q = o.positions[i];
    const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    EXPECT_GT((o.normals[i][0] * q[0] + o.normals[i][1] * q[1] + o.normals[i][2] * q[2]) / len, 0.95);
    EXPECT_NEAR(o.colors[i][0], 0.5 + 0.5 * q[2] / len, 0.08);
  }
}

// A UV sphere as modelling tools write it: one seam meridian (u = 0 and 1 on its two sides) and
// each pole split into a vertex per triangle (its own u), so every edge at a pole has two pole
// wedges and the rings next to the poles touch a seam only at its far end. Those ring vertices
// have one wedge and move like any other (they used to be locked as seam end points, and the
// sphere stopped at 190 triangles, a wreck scoring 0.31 at 128^3); the poles and the seam stay.
TEST(Simplify, UvSpherePoleRingsSimplifyAndTheUvsFollow) {
  const int stacks = 24, slices = 48;
  Primitive p;
  for (int i = 0; i <= stacks; ++i)
    for (int k = 0; k <= slices; ++k) {
      const double t = M_PI * i / stacks, a = k == slices ? 0 : 2 * M_PI * k / slices;
      Vec3 q = {float(std::sin(t) * std::cos(a)), float(std::cos(t)), float(std::sin(t) * std::sin(a))};
      if (i == 0 || i == stacks) q = {0, i == 0 ? 1.0f : -1.0f, 0};  // the poles weld exactly
      p.positions.push_back(q);
      p.normals.push_back(q);
      p.uv0.push_back({float(k) / slices, float(i) / stacks});
    }
  for (int i = 0; i < stacks; ++i)
    for (int k = 0; k < slices; ++k) {
      const uint32_t a = i * (slices + 1) + k, b = a + 1, c = a + slices + 1, d = c + 1;
      if (i != 0) p.indices.insert(p.indices.end(), {a, b, c});  // outward
      if (i != stacks - 1) p.indices.insert(p.indices.end(), {b, d, c});
    }
  SimplifyStats stats;
  const Lod l = SimplifyOne(p, 100, {}, &stats);
  EXPECT_EQ(stats.locked, 2u);  // the poles
  const Primitive& o = l.primitives[0];
  EXPECT_LE(o.indices.size() / 3, 100u);
  ExpectClosedAndOutward(o, 100);
  size_t poles = 0;
  for (size_t i = 0; i < o.positions.size(); ++i) {
    const Vec3& q = o.positions[i];
    const double r = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    EXPECT_GT(r, 0.85) << i;
    EXPECT_LT(r, 1.15) << i;
    if (q[0] == 0 && q[2] == 0) {
      ++poles;
      continue;
    }
    // The UVs still map latitude and longitude (away from the seam, where u is 0 or 1).
    const double lat = std::acos(std::clamp(q[1] / r, -1.0, 1.0)) / M_PI, lon = std::atan2(q[2], q[0]) / (2 * M_PI);
    const double u = lon < 0 ? lon + 1 : lon;
    EXPECT_NEAR(o.uv0[i][1], lat, 0.05) << i;
    if (u > 0.05 && u < 0.95) EXPECT_NEAR(o.uv0[i][0], u, 0.05) << i;
  }
  EXPECT_GE(poles, 2u);
}

// Tangents are wedge attributes: interpolated at new positions, made unit and perpendicular to
// the normal, and their sign splits wedges, so a mirrored UV layout (seam vertices that differ
// in the tangent alone) keeps each side's tangents and its seam.
TEST(Simplify, TangentsAreInterpolatedAndAMirrorSeamKeepsEachSidesSign) {
  // A sphere with the east direction as tangent: after 90% of it is gone, every tangent is still
  // close to east at the vertex's new position.
  Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 24, 48));
  for (const Vec3& q : sphere.positions) {
    const double r = std::hypot(q[0], q[1]);
    sphere.normals.push_back(q);
    sphere.tangents.push_back(r > 1e-6 ? Vec4{float(-q[1] / r), float(q[0] / r), 0, 1} : Vec4{1, 0, 0, 1});
  }
  for (bool meshopt : {false, true}) {
    Primitive o;
    if (meshopt) {
      auto m = MeshoptSimplify({sphere}, {300});
      ASSERT_TRUE(m.ok());
      o = (*m)[0].primitives[0];
    } else {
      o = SimplifyOne(sphere, 300).primitives[0];
    }
    ASSERT_EQ(o.tangents.size(), o.positions.size()) << meshopt;
    for (size_t i = 0; i < o.positions.size(); ++i) {
      const Vec3 &q = o.positions[i], &n = o.normals[i];
      const Vec4& t = o.tangents[i];
      EXPECT_NEAR(t[0] * t[0] + t[1] * t[1] + t[2] * t[2], 1.0, 1e-5);
      EXPECT_NEAR(t[0] * n[0] + t[1] * n[1] + t[2] * n[2], 0.0, 1e-5);
      EXPECT_EQ(t[3], 1.0f);
      const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), r = std::hypot(q[0], q[1]);
      if (std::abs(q[2]) / len < 0.8) EXPECT_GT((t[0] * -q[1] + t[1] * q[0]) / r, 0.9) << meshopt << " vertex " << i;
    }
  }
  // The mirrored sheet: every triangle lies on one side of the seam and has that side's tangent.
  const Primitive sheet = test::MirroredTangentSheet(16);
  auto check = [](const Primitive& o, const char* what) {
    ASSERT_EQ(o.tangents.size(), o.positions.size()) << what;
    EXPECT_LE(o.indices.size() / 3, 40u) << what;
    size_t sides[2] = {0, 0};
    for (size_t t = 0; t < o.indices.size(); t += 3) {
      const Vec3 &a = o.positions[o.indices[t]], &b = o.positions[o.indices[t + 1]], &c = o.positions[o.indices[t + 2]];
      const bool right = a[0] + b[0] + c[0] > 1.5f;
      ++sides[right];
      for (int k = 0; k < 3; ++k) {
        const uint32_t v = o.indices[t + k];
        EXPECT_TRUE(right ? o.positions[v][0] >= 0.5f : o.positions[v][0] <= 0.5f) << what << ": triangle " << t / 3 << " crosses the seam";
        const Vec4 want = right ? Vec4{1, 0, 0, 1} : Vec4{-1, 0, 0, -1};
        for (int c = 0; c < 4; ++c) EXPECT_NEAR(o.tangents[v][c], want[c], 1e-6) << what << ": triangle " << t / 3 << " corner " << k;
      }
    }
    EXPECT_GT(sides[0], 0u) << what;
    EXPECT_GT(sides[1], 0u) << what;
  };
  check(SimplifyOne(sheet, 40).primitives[0], "direct");
  auto m = MeshoptSimplify({sheet}, {40});
  ASSERT_TRUE(m.ok());
  check((*m)[0].primitives[0], "meshopt");
  // Tangents without normals are refused (glTF ignores them; the importer drops them).
  Primitive bad = sheet;
  bad.normals.clear();
  EXPECT_EQ(Simplify({bad}, {40}).status().code(), StatusCode::kInvalidArgument);
}

TEST(Simplify, CancelAndProgress) {
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));
  SimplifyOptions o;
  double last = -1;
  bool monotone = true;
  o.progress = [&](double f) {
    monotone = monotone && f >= last;
    last = f;
  };
  ASSERT_TRUE(Simplify({sphere}, {100}, o).ok());
  EXPECT_TRUE(monotone);
  EXPECT_DOUBLE_EQ(last, 1.0);
  int polls = 0;
  o.cancelled = [&] { return ++polls > 2; };
  auto r = Simplify({sphere}, {100}, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kCancelled);
}

// Partitioned phases (slab_triangles): forced on small meshes with small slabs. The result is
// defined as the slabs' collapses merged in key order, so it must not depend on threads or
// targets, and it must keep every guarantee of the single queue.
SimplifyOptions Slabs(size_t triangles, unsigned threads = 0) {
  SimplifyOptions o;
  o.slab_triangles = triangles;
  o.partition_triangles = 2 * triangles;
  o.threads = threads;
  return o;
}

TEST(SimplifyPartitioned, SphereStaysManifoldOutwardAndCloseToTheSingleQueue) {
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));
  const size_t n = sphere.indices.size() / 3;
  const std::vector<double> ratios{0.5, 0.25, 0.1, 0.02};
  SimplifyStats st, serial_st;
  auto lods = Simplify({sphere}, TargetsFromRatios(n, ratios), Slabs(2048), &st);
  auto serial = Simplify({sphere}, TargetsFromRatios(n, ratios), Slabs(0), &serial_st);
  ASSERT_TRUE(lods.ok() && serial.ok());
  EXPECT_EQ(st.partitioned_phases, 4u);  // 36480 -> 18240 -> 9120 -> 4560 -> 2280, then one queue
  EXPECT_EQ(serial_st.partitioned_phases, 0u);
  const double v0 = SignedVolume(sphere);
  for (size_t i = 0; i < ratios.size(); ++i) {
    const Lod& l = (*lods)[i];
    EXPECT_EQ(l.triangles, (*serial)[i].triangles) << i;
    // Frozen cuts cost little: the error reached stays near the single queue's (measured
    // 1.00-1.24x here, where the cuts hold 5-10% of the vertices; on a 1.1 M-triangle remesh the
    // same errors to 6 digits).
    EXPECT_LE(l.error, 1.5 * (*serial)[i].error) << i;
    const Primitive& p = l.primitives[0];
    ExpectClosedAndOutward(p, i);
    EXPECT_NEAR(SignedVolume(p) / v0, 1.0, 0.003) << i;
  }
}

TEST(SimplifyPartitioned, CubeStillReducesToTwelveExactTriangles) {
  for (bool uv : {false, true}) {
    const Primitive cube = TessellatedCube(24, uv);  // 6912 triangles
    SimplifyStats st;
    auto r = Simplify({cube}, {12}, Slabs(512), &st);
    ASSERT_TRUE(r.ok());
    EXPECT_GE(st.partitioned_phases, 2u) << "uv " << uv;
    const Lod& l = (*r)[0];
    EXPECT_EQ(Triangles(l), 12u) << "uv " << uv;
    EXPECT_NEAR(l.error, 0.0, 1e-6);
    for (const Vec3& q : l.primitives[0].positions)
      for (float c : q) EXPECT_TRUE(c == 0 || c == 1) << "uv " << uv << ": vertex off a cube corner";
    if (uv) {
      ASSERT_EQ(l.primitives[0].uv0.size(), l.primitives[0].positions.size());
    }
  }
}

TEST(SimplifyPartitioned, SameBytesOnAnyThreadCount) {
  // Big enough for several chunks per phase (a chunk is at least 2048 collapses).
  Primitive p = FromMesh(test::Torus(1.0f, 0.35f, 320, 160));  // 102400 triangles
  for (const Vec3& q : p.positions) p.uv0.push_back({q[0] * 0.5f + 0.5f, q[1] * 0.5f + 0.5f});
  std::vector<std::vector<Lod>> runs;
  std::vector<SimplifyStats> stats;
  for (unsigned threads : {1u, 2u, 3u, 8u}) {
    SimplifyStats st;
    auto r = Simplify({p}, {70001, 30000, 10000, 200}, Slabs(6000, threads), &st);
    ASSERT_TRUE(r.ok());
    runs.push_back(std::move(*r));
    stats.push_back(st);
  }
  EXPECT_EQ(stats[0].partitioned_phases, 4u) << "phases end near half the count: 102400, 51200, 25600, 12800, then one queue";
  ExpectSameRuns(runs, stats);
  for (size_t k = 1; k < runs.size(); ++k)
    for (size_t i = 0; i < 4; ++i) EXPECT_EQ(runs[0][i].error, runs[k][i].error) << k << "/" << i;
}

// Double-sided cards split into sheets before the slabs are cut: the same bytes on any thread
// count and with one queue's guarantees (both sides simplified, each outline on the card's).
TEST(SimplifyPartitioned, DoubleSidedCardsGiveTheSameBytesOnAnyThreadCount) {
  const Primitive card = DoubleSidedCard(100, true, 0.05f);  // 40000 triangles
  std::vector<std::vector<Lod>> runs;
  std::vector<SimplifyStats> stats;
  for (unsigned threads : {1u, 2u, 3u}) {
    SimplifyStats st;
    auto r = Simplify({card}, {20000, 4000, 400}, Slabs(4000, threads), &st);
    ASSERT_TRUE(r.ok()) << r.status().message();
    runs.push_back(std::move(*r));
    stats.push_back(st);
  }
  EXPECT_EQ(stats[0].back_triangles, 20000u);
  EXPECT_GE(stats[0].partitioned_phases, 1u);
  ExpectSameRuns(runs, stats);
  for (const Lod& l : runs[0]) {
    SCOPED_TRACE(l.target_triangles);
    EXPECT_EQ(Triangles(l), l.target_triangles);
    size_t back = 0;
    const Primitive& o = l.primitives[0];
    for (size_t t = 0; t < o.indices.size(); t += 3) back += TriNormal(o, t)[2] < 0;
    EXPECT_NEAR(double(back) / double(Triangles(l)), 0.5, 0.05);
    ExpectBordersOnTheUnitSquaresOutline(o);
  }
}

TEST(SimplifyPartitioned, PartsGoOnTheLastQueueWithTheSameGuarantees) {
  // 2,752 triangles in 256-triangle slabs: phases down to under 512, then the last queue, where
  // the small parts are found and removed. Same bytes on any thread count, progressive runs equal
  // single ones, and the record replays.
  const Primitive p = BodyWithSmallParts();
  const std::vector<size_t> targets{1200, 400, 60, 40, 20};
  std::vector<std::vector<Lod>> runs;
  std::vector<SimplifyStats> stats;
  std::vector<CollapseRecord> record;
  for (unsigned threads : {1u, 2u, 3u}) {
    SimplifyOptions o = Slabs(256, threads);
    if (threads == 2) o.record = &record;
    SimplifyStats st;
    auto r = Simplify({p}, targets, o, &st);
    ASSERT_TRUE(r.ok());
    EXPECT_GT(st.partitioned_phases, 0u);
    EXPECT_EQ(st.parts, 9u);
    EXPECT_EQ(st.parts_removed, 8u);
    runs.push_back(std::move(*r));
    stats.push_back(st);
  }
  ExpectSameRuns(runs, stats);
  ExpectProgressiveAndReplayed(p, targets, runs[0], record, Slabs(256));
  ExpectClosedAndOutward(runs[0].back().primitives[0], 0);
}

TEST(SimplifyPartitioned, ProgressiveRunEqualsOneTargetRuns) {
  // Targets inside a phase's chunks (several per phase at this size), at half of 36480 (where
  // the first phase's last chunk ends), just past it, and in the single-queue tail.
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));
  const std::vector<size_t> targets{30001, 18240, 18237, 9000, 5555, 1500, 37};
  auto all = Simplify({sphere}, targets, Slabs(1024));
  ASSERT_TRUE(all.ok());
  for (size_t i = 0; i < targets.size(); ++i) {
    auto one = Simplify({sphere}, {targets[i]}, Slabs(1024));
    ASSERT_TRUE(one.ok());
    EXPECT_LE((*all)[i].triangles, targets[i]) << i;
    EXPECT_GE((*all)[i].triangles + 2, targets[i]) << i;  // a collapse removes two
    const Primitive &p = (*all)[i].primitives[0], &q = (*one)[0].primitives[0];
    EXPECT_EQ(p.indices, q.indices) << i;
    EXPECT_EQ(p.positions, q.positions) << i;
    EXPECT_EQ((*all)[i].error, (*one)[0].error) << i;
  }
}

TEST(SimplifyPartitioned, AHighLastTargetStopsTheLanesSoonAfterIt) {
  // 36480 triangles, chunks of thousands of collapses: a run to 36000 (240 collapses) used to
  // run its first chunk to the end and step back. Now the lanes stop soon after the last target,
  // with the LOD a longer run (whose chunks run to their ends) passes through on its way down.
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));
  SimplifyStats high, low;
  auto one = Simplify({sphere}, {36000}, Slabs(1024), &high);
  auto all = Simplify({sphere}, {36000, 1500}, Slabs(1024), &low);
  ASSERT_TRUE(one.ok() && all.ok());
  EXPECT_EQ((*one)[0].triangles, 36000u);
  EXPECT_EQ((*one)[0].primitives[0].indices, (*all)[0].primitives[0].indices);
  EXPECT_EQ((*one)[0].primitives[0].positions, (*all)[0].primitives[0].positions);
  EXPECT_EQ((*one)[0].error, (*all)[0].error);
  // The loop's work counters (stale pops, re-queues, rejections, reused evaluations; they keep
  // what was stepped back): a few per kept collapse, not a whole chunk's worth.
  auto pops = [](const SimplifyStats& s) { return s.stale_pops + s.requeued + s.rejected + s.reused; };
  EXPECT_LT(pops(high), 10 * high.collapses) << pops(high) << " pops for " << high.collapses;
}

TEST(SimplifyPartitioned, ReplayOfTheRecordGivesTheSameLods) {
  Primitive p = FromMesh(test::Sphere({0, 0, 0}, 1, 48, 96));
  for (const Vec3& q : p.positions) p.uv0.push_back({q[0] * 0.5f + 0.5f, q[2] * 0.5f + 0.5f});
  std::vector<CollapseRecord> record;
  SimplifyOptions o = Slabs(512);
  o.record = &record;
  const std::vector<size_t> targets{5000, 2304, 800};
  auto run = Simplify({p}, targets, o);
  ASSERT_TRUE(run.ok());
  // The record counts down one collapse at a time, in the merged order.
  for (size_t k = 1; k < record.size(); ++k) ASSERT_LT(record[k].triangles, record[k - 1].triangles) << k;
  for (size_t i = 0; i < targets.size(); ++i) {
    size_t k = 0;
    while (k < record.size() && record[k].triangles > targets[i]) ++k;
    auto replay = ReplayCollapses({p}, record, k + 1, o);  // the run's options: the same numbering
    ASSERT_TRUE(replay.ok()) << replay.status().message();
    EXPECT_EQ(replay->triangles, (*run)[i].triangles);
    EXPECT_EQ(replay->primitives[0].indices, (*run)[i].primitives[0].indices);
    EXPECT_EQ(replay->primitives[0].positions, (*run)[i].primitives[0].positions);
    EXPECT_EQ(replay->primitives[0].uv0, (*run)[i].primitives[0].uv0);
  }
}

TEST(SimplifyPartitioned, ErrorBoundStopsEveryTargetAtTheSamePlace) {
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 48, 96));
  auto free_run = Simplify({sphere}, {500}, Slabs(512));
  ASSERT_TRUE(free_run.ok());
  SimplifyOptions o = Slabs(512);
  o.max_error = (*free_run)[0].error / 8;  // reached inside the partitioned phases
  auto bounded = Simplify({sphere}, {6000, 1000, 500}, o);
  ASSERT_TRUE(bounded.ok());
  const Lod& last = (*bounded)[2];
  EXPECT_GT(last.triangles, 500u);
  EXPECT_LE(last.error, o.max_error);
  EXPECT_EQ((*bounded)[1].primitives[0].indices, last.primitives[0].indices);
  auto one = Simplify({sphere}, {500}, o);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ((*one)[0].primitives[0].indices, last.primitives[0].indices);
  EXPECT_EQ((*one)[0].primitives[0].positions, last.primitives[0].positions);
}

TEST(SimplifyPartitioned, InputInNoSpatialOrderIsRenumberedWithTheSameGuarantees) {
  // An ellipsoid (longest side x, where the slabs cut) with UVs, once in x order (vertices
  // sorted by x, triangles by their lowest vertex) and once shuffled (vertices and triangles).
  Primitive base = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));  // 36480 triangles
  for (Vec3& q : base.positions) q[0] *= 2, base.uv0.push_back({q[0] * 0.25f + 0.5f, q[1] * 0.5f + 0.5f});
  const size_t nv = base.positions.size(), nt = base.indices.size() / 3;
  std::vector<uint32_t> by_x = test::Iota(nv);
  std::stable_sort(by_x.begin(), by_x.end(), [&](uint32_t a, uint32_t b) { return base.positions[a][0] < base.positions[b][0]; });
  const Primitive x_sorted = test::Renumbered(base, by_x, test::Iota(nt));
  auto low = [&](uint32_t t) { return std::min({x_sorted.indices[3 * t], x_sorted.indices[3 * t + 1], x_sorted.indices[3 * t + 2]}); };
  std::vector<uint32_t> by_low = test::Iota(nt);
  std::stable_sort(by_low.begin(), by_low.end(), [&](uint32_t a, uint32_t b) { return low(a) < low(b); });
  const Primitive ordered = test::Renumbered(x_sorted, test::Iota(nv), by_low);
  const Primitive shuffled = test::Renumbered(base, test::Shuffled(nv, 1), test::Shuffled(nt, 2));

  const std::vector<size_t> targets = TargetsFromRatios(nt, {0.5, 0.1, 0.02});
  SimplifyStats ost;
  auto o = Simplify({ordered}, targets, Slabs(2048), &ost);
  ASSERT_TRUE(o.ok());
  EXPECT_FALSE(ost.renumbered_vertices);
  EXPECT_FALSE(ost.renumbered_triangles);
  // Below partition_triangles nothing is renumbered, whatever the order.
  SimplifyStats small_st;
  ASSERT_TRUE(Simplify({shuffled}, targets, SimplifyOptions{}, &small_st).ok());
  EXPECT_FALSE(small_st.renumbered_vertices || small_st.renumbered_triangles);

  std::vector<std::vector<Lod>> runs;
  std::vector<SimplifyStats> stats;
  for (unsigned threads : {1u, 2u}) {
    SimplifyStats st;
    auto r = Simplify({shuffled}, targets, Slabs(2048, threads), &st);
    ASSERT_TRUE(r.ok());
    EXPECT_TRUE(st.renumbered_vertices);
    EXPECT_TRUE(st.renumbered_triangles);
    EXPECT_GE(st.partitioned_phases, 3u);
    runs.push_back(std::move(*r));
    stats.push_back(st);
  }
  ExpectSameRuns(runs, stats);
  auto one = Simplify({shuffled}, {targets[1]}, Slabs(2048));
  ASSERT_TRUE(one.ok());
  EXPECT_EQ((*one)[0].primitives[0].indices, runs[0][1].primitives[0].indices);
  EXPECT_EQ((*one)[0].primitives[0].positions, runs[0][1].primitives[0].positions);

  const double v0 = SignedVolume(base);
  for (size_t i = 0; i < targets.size(); ++i) {
    const Lod& l = runs[0][i];
    EXPECT_EQ(l.triangles, (*o)[i].triangles) << i;
    // Renumbering changes only which of equal-cost collapses goes first.
    EXPECT_LE(l.error, 1.25 * (*o)[i].error) << i;
    EXPECT_GE(l.error, (*o)[i].error / 1.25) << i;
    const Primitive& p = l.primitives[0];
    ASSERT_EQ(p.uv0.size(), p.positions.size());
    for (size_t k = 0; k < p.positions.size(); ++k)  // UVs follow their positions (linear here)
      EXPECT_NEAR(p.uv0[k][0], p.positions[k][0] * 0.25f + 0.5f, 0.02) << i;
    ExpectClosedAndOutward(p, i);
    EXPECT_NEAR(SignedVolume(p) / v0, 1.0, 0.005) << i;
  }
}

TEST(SimplifyPartitioned, PhasesEndAtHalfWhereAttributesDominateTheCost) {
  // UVs far from linear and heavily weighted: the quadric lower bounds that key new pairs are
  // far below their costs, so a lane keeps finding keys under its threshold; each lane's share
  // of what is left must still end the phase near half the count.
  Primitive p = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));  // 36480 triangles
  for (const Vec3& q : p.positions) p.uv0.push_back({0.5f + 0.5f * std::sin(7 * q[0]), 0.5f + 0.5f * std::cos(7 * q[1])});
  SimplifyOptions o = Slabs(2048);
  o.uv_weight = 1;
  SimplifyStats st;
  auto r = Simplify({p}, {500}, o, &st);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(st.partitioned_phases, 4u);  // 36480 -> 18240 -> 9120 -> 4560 -> 2280, then one queue
  EXPECT_EQ((*r)[0].triangles, 500u);
  EXPECT_TRUE(CheckEdges((*r)[0].primitives[0]).manifold);
}

TEST(SimplifyPartitioned, CancelAndProgress) {
  const Primitive sphere = FromMesh(test::Sphere({0, 0, 0}, 1, 96, 192));
  SimplifyOptions o = Slabs(2048);
  double last = -1;
  bool monotone = true;
  o.progress = [&](double f) {
    monotone = monotone && f >= last;
    last = f;
  };
  SimplifyStats st;
  ASSERT_TRUE(Simplify({sphere}, {100}, o, &st).ok());
  EXPECT_GE(st.partitioned_phases, 1u);
  EXPECT_TRUE(monotone);
  EXPECT_DOUBLE_EQ(last, 1.0);
  int polls = 0;
  o.cancelled = [&] { return ++polls > 2; };
  auto r = Simplify({sphere}, {100}, o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kCancelled);
}

TEST(Simplify, BadInputIsRejectedWithAReason) {
  Primitive p = FlatGrid(2);
  p.indices.push_back(999);
  p.indices.push_back(0);
  p.indices.push_back(1);
  auto r = Simplify({p}, {1});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("out of range"), std::string::npos);
  Primitive q = FlatGrid(2);
  q.positions[0][0] = std::nanf("");
  EXPECT_FALSE(Simplify({q}, {1}).ok());
  EXPECT_FALSE(Simplify({FlatGrid(2)}, {}).ok());
  // Degenerate triangles (repeated vertices) are dropped, not fatal.
  Primitive d = FlatGrid(2);
  d.indices.insert(d.indices.end(), {0, 0, 1});
  SimplifyStats s;
  auto ok = Simplify({d}, {4}, {}, &s);
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(s.dropped_triangles, 1u);
}

}  // namespace
}  // namespace lodsmith
