// Shading normals for meshes without them: analytic shapes with known normals.
#include "core/vertex_normals.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "test_util.h"

namespace lodsmith {
namespace {

double AngleDegrees(const Vec3& a, const std::array<double, 3>& b) {
  const double la = std::sqrt(double(a[0]) * a[0] + double(a[1]) * a[1] + double(a[2]) * a[2]);
  const double lb = std::sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
  const double c = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (la * lb);
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180 / M_PI;
}

void ExpectUnit(const Primitive& p) {
  ASSERT_EQ(p.normals.size(), p.positions.size());
  for (const Vec3& n : p.normals) {
    ASSERT_TRUE(std::isfinite(n[0]) && std::isfinite(n[1]) && std::isfinite(n[2]));
    EXPECT_NEAR(n[0] * n[0] + n[1] * n[1] + n[2] * n[2], 1.0, 1e-5);
  }
}

// The same triangles, corner by corner, at the same positions.
void ExpectSameTriangles(const Primitive& in, const Primitive& out) {
  ASSERT_EQ(in.indices.size(), out.indices.size());
  for (size_t c = 0; c < in.indices.size(); ++c) EXPECT_EQ(in.positions[in.indices[c]], out.positions[out.indices[c]]) << c;
}

TEST(VertexNormals, ASphereIsSmoothAndItsNormalsPointAwayFromTheCentre) {
  const Primitive in = PrimitiveFromMesh(test::Sphere({1, 2, 3}, 2, 24, 48), "sphere");
  const Primitive out = WithVertexNormals(in);
  ExpectUnit(out);
  ExpectSameTriangles(in, out);
  EXPECT_EQ(out.positions.size(), in.positions.size());  // no crease: no vertex is split
  double worst = 0;
  for (size_t v = 0; v < out.positions.size(); ++v) {
    const Vec3& q = out.positions[v];
    worst = std::max(worst, AngleDegrees(out.normals[v], {q[0] - 1.0, q[1] - 2.0, q[2] - 3.0}));
  }
  EXPECT_LT(worst, 1.0);  // a 48-gon's faces are 7.5 degrees apart; the fan average is radial
}

TEST(VertexNormals, ABoxCornerIsSplitAtItsCreasesAndSmoothAboveThem) {
  const Primitive in = test::BoxPrimitive({0, 0, 0}, {1, 1, 1});
  // Creases of 90 degrees under a 60-degree crease angle: a vertex per face corner, each normal
  // exactly its face's.
  const Primitive hard = WithVertexNormals(in);
  ExpectUnit(hard);
  ExpectSameTriangles(in, hard);
  EXPECT_EQ(hard.positions.size(), 24u);
  for (size_t t = 0; t < hard.indices.size(); t += 3) {
    const Vec3 &a = hard.positions[hard.indices[t]], &b = hard.positions[hard.indices[t + 1]], &c = hard.positions[hard.indices[t + 2]];
    const std::array<double, 3> e1{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const std::array<double, 3> face{e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (int k = 0; k < 3; ++k) EXPECT_LT(AngleDegrees(hard.normals[hard.indices[t + k]], face), 1e-3);
  }
  // Above 90 degrees the box is one smoothing group: 8 vertices, each along its diagonal (three
  // faces of equal corner angles at every corner).
  VertexNormalOptions o;
  o.crease_angle_degrees = 100;
  const Primitive soft = WithVertexNormals(in, o);
  ExpectUnit(soft);
  EXPECT_EQ(soft.positions.size(), 8u);
  for (size_t v = 0; v < 8; ++v) {
    const Vec3& q = soft.positions[v];
    EXPECT_LT(AngleDegrees(soft.normals[v], {q[0] - 0.5, q[1] - 0.5, q[2] - 0.5}), 1e-3) << v;
  }
  // A crease angle of 0 is flat shading: a vertex per triangle corner except where two triangles
  // of one face are coplanar (0 degrees apart): 4 per face.
  o.crease_angle_degrees = 0;
  EXPECT_EQ(WithVertexNormals(in, o).positions.size(), 24u);
}

TEST(VertexNormals, AUvSeamIsSmoothAcrossAndKeepsItsTextureCoordinates) {
  // A sphere cut open along a meridian for its UVs: the seam's vertices are duplicated with
  // different u. The normals on both sides must be equal (adjacency is by position).
  const TriangleMesh m = test::Sphere({0, 0, 0}, 1, 16, 32);
  Primitive in;
  std::map<std::pair<uint32_t, int>, uint32_t> made;
  for (size_t t = 0; t < m.indices.size(); t += 3) {
    // A triangle on the seam's far side (x > 0, y < 0 near y = 0) takes the seam's u = 1 copies.
    bool far = false;
    for (int k = 0; k < 3; ++k) far |= m.positions[m.indices[t + k]][1] < -1e-6f;
    for (int k = 0; k < 3; ++k) {
      const uint32_t v = m.indices[t + k];
      const Vec3& q = m.positions[v];
      const bool on_seam = std::fabs(q[1]) < 1e-6f && q[0] > 1e-6f;
      const int copy = on_seam && far ? 1 : 0;
      auto [it, fresh] = made.emplace(std::make_pair(v, copy), uint32_t(in.positions.size()));
      if (fresh) {
        in.positions.push_back(q);
        double u = std::atan2(q[1], q[0]) / (2 * M_PI);
        if (u < 0) u += 1;
        if (copy) u = 1;
        in.uv0.push_back({float(u), float(std::acos(std::clamp(double(q[2]), -1.0, 1.0)) / M_PI)});
      }
      in.indices.push_back(it->second);
    }
  }
  ASSERT_GT(in.positions.size(), m.positions.size());  // the seam is split
  const Primitive out = WithVertexNormals(in);
  ExpectUnit(out);
  ExpectSameTriangles(in, out);
  EXPECT_EQ(out.positions.size(), in.positions.size());
  ASSERT_EQ(out.uv0.size(), out.positions.size());
  for (size_t c = 0; c < in.indices.size(); ++c) EXPECT_EQ(in.uv0[in.indices[c]], out.uv0[out.indices[c]]);
  std::map<Vec3, Vec3> normal_at;
  for (size_t v = 0; v < out.positions.size(); ++v) {
    const Vec3& q = out.positions[v];
    EXPECT_LT(AngleDegrees(out.normals[v], {q[0], q[1], q[2]}), 1.5) << v;
    auto [it, fresh] = normal_at.emplace(q, out.normals[v]);
    if (!fresh) {
      EXPECT_EQ(it->second, out.normals[v]) << "seam vertex " << v;
    }
  }
}

TEST(VertexNormals, AttributesFollowTheSplitCopies) {
  Primitive in = test::BoxPrimitive({0, 0, 0}, {2, 1, 1});
  for (size_t v = 0; v < in.positions.size(); ++v) {
    in.colors.push_back({float(v) / 8, 0.5f, 1, 1});
    in.uv1.push_back({float(v), 1});
  }
  in.skin = 0;
  in.joints.assign(8, Joints{1, 0, 0, 0});
  in.weights.assign(8, Vec4{1, 0, 0, 0});
  in.material = 3;
  const Primitive out = WithVertexNormals(in);
  EXPECT_EQ(out.positions.size(), 24u);
  EXPECT_EQ(out.material, 3);
  EXPECT_EQ(out.skin, 0);
  ASSERT_EQ(out.colors.size(), 24u);
  ASSERT_EQ(out.uv1.size(), 24u);
  ASSERT_EQ(out.joints.size(), 24u);
  ASSERT_EQ(out.weights.size(), 24u);
  for (size_t c = 0; c < in.indices.size(); ++c) {
    EXPECT_EQ(in.colors[in.indices[c]], out.colors[out.indices[c]]);
    EXPECT_EQ(in.uv1[in.indices[c]], out.uv1[out.indices[c]]);
  }
  EXPECT_TRUE(out.uv0.empty());
}

TEST(VertexNormals, DegenerateAndNonManifoldMeshesGetFiniteUnitNormals) {
  // Three triangles on one edge (a fin), a zero-area triangle, a repeated index, a bow tie (two
  // fans meeting at one vertex) and a vertex no triangle uses.
  Primitive p;
  p.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {2, 0, 0}, {3, 0, 0},
                 {5, 5, 5}, {6, 5, 5}, {5, 6, 5}, {4, 5, 5}, {5, 4, 5}, {9, 9, 9}};
  p.indices = {0, 1, 2, 1, 0, 3, 0, 1, 4,  // fin
               1, 5, 6,                    // collinear: zero area
               5, 5, 6,                    // repeated index
               7, 8, 9, 7, 10, 11};        // bow tie at 7
  const Primitive out = WithVertexNormals(p);
  ExpectUnit(out);
  ExpectSameTriangles(p, out);
  // The bow tie's two triangles both face +z but share no edge: vertex 7 is
  // split into one copy per fan.
  std::set<uint32_t> copies_of_7;
  for (size_t c = 15; c < 21; ++c)
    if (p.indices[c] == 7) copies_of_7.insert(out.indices[c]);
  EXPECT_EQ(copies_of_7.size(), 2u);
  // The unused vertex is kept.
  EXPECT_EQ(out.positions.back(), (Vec3{9, 9, 9}));
  // An empty primitive stays empty.
  EXPECT_TRUE(WithVertexNormals(Primitive{}).indices.empty());
}

TEST(VertexNormals, TheResultDoesNotDependOnTriangleStartCorners) {
  // Rotating each triangle's corners changes neither the groups nor the normals at a position.
  const Primitive in = PrimitiveFromMesh(test::Torus(2, 0.5f, 24, 12), "torus");
  Primitive rotated = in;
  for (size_t t = 0; t < rotated.indices.size(); t += 3)
    std::rotate(rotated.indices.begin() + t, rotated.indices.begin() + t + (t / 3) % 3, rotated.indices.begin() + t + 3);
  const Primitive a = WithVertexNormals(in), b = WithVertexNormals(rotated);
  ASSERT_EQ(a.positions.size(), b.positions.size());
  std::map<Vec3, Vec3> na;
  for (size_t v = 0; v < a.positions.size(); ++v) na[a.positions[v]] = a.normals[v];
  for (size_t v = 0; v < b.positions.size(); ++v) {
    const Vec3& n = na.at(b.positions[v]);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(n[k], b.normals[v][k], 1e-6);
  }
}

}  // namespace
}  // namespace lodsmith
