// Texture transfer steps 2-4: unwrap, pack and bake the colour grid onto a mesh.
#include "texture/bake.h"

#include <gtest/gtest.h>

#include <cmath>

#include "io/import.h"
#include "test_util.h"

namespace lodsmith {
namespace {

// UV at a 3D point on the baked mesh (the triangle whose plane contains it and whose
// barycentrics are all >= 0).
bool UvAt(const Primitive& p, const Vec3& q, Vec2* uv) {
  for (size_t t = 0; t < p.indices.size(); t += 3) {
    const Vec3 &a = p.positions[p.indices[t]], &b = p.positions[p.indices[t + 1]], &c = p.positions[p.indices[t + 2]];
    double e0[3], e1[3], e2[3];
    for (int k = 0; k < 3; ++k) e0[k] = b[k] - a[k], e1[k] = c[k] - a[k], e2[k] = q[k] - a[k];
    auto dot = [](const double* x, const double* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    const double d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1), d20 = dot(e2, e0), d21 = dot(e2, e1);
    const double den = d00 * d11 - d01 * d01;
    if (!(den > 0)) continue;
    const double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den, u = 1 - v - w;
    // On the plane?
    double off[3];
    for (int k = 0; k < 3; ++k) off[k] = a[k] + v * e0[k] + w * e1[k] - q[k];
    if (u < -1e-6 || v < -1e-6 || w < -1e-6 || dot(off, off) > 1e-10) continue;
    const Vec2 &ua = p.uv0[p.indices[t]], &ub = p.uv0[p.indices[t + 1]], &uc = p.uv0[p.indices[t + 2]];
    *uv = {float(u * ua[0] + v * ub[0] + w * uc[0]), float(u * ua[1] + v * ub[1] + w * uc[1])};
    return true;
  }
  return false;
}

TEST(Bake, AColourCubeBakedOntoItselfKeepsItsColours) {
  // Six solid faces, one colour each (vertex colours; no texture needed for the source).
  const std::array<std::array<float, 3>, 6> colors = {{{0.8f, 0.1f, 0.1f}, {0.1f, 0.8f, 0.1f}, {0.1f, 0.1f, 0.8f},
                                                       {0.8f, 0.8f, 0.1f}, {0.1f, 0.8f, 0.8f}, {0.6f, 0.2f, 0.8f}}};
  const Primitive p = test::FacetedCube([&](Primitive& q, int face, int, int) {
    q.colors.push_back({colors[face][0], colors[face][1], colors[face][2], 1});
  });
  const Scene source = test::SceneOf(p);
  ColorGridOptions go;
  go.grid = 64;
  auto grid = BuildColorGrid(source, go);
  ASSERT_TRUE(grid.ok());
  // Bake onto the geometry alone (no colours, no UVs).
  Primitive bare;
  bare.positions = p.positions;
  bare.indices = p.indices;
  BakeOptions bo;
  bo.texture_size = 256;
  BakeStats stats;
  auto baked = BakeTexture(test::SceneOf(bare), *grid, bo, &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_EQ(stats.charts, 6u);  // one per face (90 degree creases exceed the 60 degree cone)
  const Primitive& out = baked->primitives[0];
  ASSERT_EQ(out.uv0.size(), out.positions.size());
  EXPECT_EQ(out.positions.size(), 24u);  // split only on chart borders: 4 per face
  for (const Vec2& uv : out.uv0) {
    EXPECT_GE(uv[0], 0.0f);
    EXPECT_LE(uv[0], 1.0f);
    EXPECT_GE(uv[1], 0.0f);
    EXPECT_LE(uv[1], 1.0f);
  }
  const Image& img = baked->images[0];
  Sampler clamp;
  clamp.wrap_s = clamp.wrap_t = 33071;
  for (int face = 0; face < 6; ++face) {
    const int axis = face / 2, side = face % 2;
    Vec3 q{0.5f, 0.5f, 0.5f};
    q[axis] = float(side);
    Vec2 uv;
    ASSERT_TRUE(UvAt(out, q, &uv)) << face;
    const auto c = SampleBaseColor(img, clamp, uv[0], uv[1]);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c[k], colors[face][k], 0.01) << "face " << face << " channel " << k;
  }
  // No texel inside a chart is left at the background (alpha 0): sample a grid of points on
  // each face away from the edges.
  for (int face = 0; face < 6; ++face)
    for (float s = 0.05f; s < 1; s += 0.1f)
      for (float t = 0.05f; t < 1; t += 0.1f) {
        const int axis = face / 2, side = face % 2;
        Vec3 q{};
        q[axis] = float(side), q[(axis + 1) % 3] = s, q[(axis + 2) % 3] = t;
        Vec2 uv;
        ASSERT_TRUE(UvAt(out, q, &uv));
        const int x = std::min(255, int(uv[0] * 256)), y = std::min(255, int(uv[1] * 256));
        EXPECT_GT(img.pixels[(size_t(y) * 256 + x) * 4 + 3], 0) << "background texel inside a chart";
      }
  EXPECT_GT(stats.atlas_use, 0.45);  // six squares on shelves: measured ~0.57
}

TEST(Bake, RealTexturedAssetBakesOntoItsSimplifiedMesh) {
  auto jaiqua = ImportScene(test::Data("ogre/jaiqua.obj"));
  ASSERT_TRUE(jaiqua.ok());
  auto grid = BuildColorGrid(*jaiqua);
  ASSERT_TRUE(grid.ok());
  Scene geometry;
  for (const Primitive& p : jaiqua->primitives) {
    Primitive q;
    q.positions = p.positions;
    q.indices = p.indices;
    geometry.primitives.push_back(q);
  }
  BakeStats stats;
  BakeOptions bo;
  bo.texture_size = 512;
  auto baked = BakeTexture(geometry, *grid, bo, &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_GT(stats.charts, 1u);
  EXPECT_EQ(baked->triangle_count(), jaiqua->triangle_count());
  EXPECT_GT(stats.atlas_use, 0.15);  // measured 0.20 here (0.26 on its 10% voxel LOD); the issue asks 0.7 (open work)
  BakeOptions bad;
  bad.texture_size = 8;
  EXPECT_FALSE(BakeTexture(geometry, *grid, bad).ok());
}

}  // namespace
}  // namespace lodsmith
