// Materials and vertex colours for new surfaces (voxel LODs) that are not baked.
#include "texture/material_transfer.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/color.h"
#include "pipeline/lod_methods.h"
#include "test_util.h"

namespace lodsmith {
namespace {

// The unit cube with each face its own primitive and material: face f (axis f / 2, side f % 2)
// is "face f", with a colour, metallic, roughness and emissive factor of its own.
Scene SixMaterialCube() {
  const Primitive cube = test::FacetedCube([](Primitive&, int, int, int) {});
  Scene s;
  for (int f = 0; f < 6; ++f) {
    Primitive p;
    p.name = "face" + std::to_string(f);
    p.positions.assign(cube.positions.begin() + 4 * f, cube.positions.begin() + 4 * f + 4);
    for (int k = 0; k < 6; ++k) p.indices.push_back(cube.indices[6 * f + k] - 4 * f);
    p.material = f;
    s.primitives.push_back(std::move(p));
    Material m;
    m.name = "face " + std::to_string(f);
    m.base_color_factor = {float(f) / 5, 1 - float(f) / 5, 0.5f, 1};
    m.metallic_factor = float(f) / 5;
    m.roughness_factor = 1 - float(f) / 10;
    m.emissive_factor = {0, float(f) / 10, 0};
    s.materials.push_back(m);
  }
  return s;
}

Lod VoxelLod(const Scene& original, size_t target, int grid = 64) {
  MethodOptions o;
  o.method = LodMethod::kVoxel;
  o.voxel_grid = grid;
  auto r = RunMethod(original, {target}, o);
  EXPECT_TRUE(r.ok()) << r.status().message();
  EXPECT_FALSE(r->textured);
  return r->lods.at(0);
}

std::array<double, 3> FaceNormal(const Primitive& p, size_t t) {
  const Vec3 &a = p.positions[p.indices[3 * t]], &b = p.positions[p.indices[3 * t + 1]], &c = p.positions[p.indices[3 * t + 2]];
  const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
  const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  std::array<double, 3> n{e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
  const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
  for (double& x : n) x /= len > 0 ? len : 1;
  return n;
}

TEST(MaterialTransfer, AVoxelLodTakesEachFacesMaterial) {
  const Scene cube = SixMaterialCube();
  const Lod lod = VoxelLod(cube, 600);
  auto source = SurfaceSource::Build(cube);
  ASSERT_TRUE(source.ok());
  // Without the original's surface: one primitive in glTF's default material (white metal).
  const Scene plain = LodScene(cube, lod, false);
  ASSERT_EQ(plain.primitives.size(), 1u);
  EXPECT_EQ(plain.primitives[0].material, -1);
  const Scene lit = LodScene(cube, lod, false, source->get());
  ASSERT_EQ(lit.primitives.size(), 6u);
  ASSERT_EQ(lit.materials.size(), 6u);
  EXPECT_TRUE(lit.textures.empty());
  size_t axis_triangles = 0, triangles = 0;
  for (const Primitive& p : lit.primitives) {
    ASSERT_GE(p.material, 0);
    const Material& m = lit.materials[p.material];
    // The original's material, named and valued as it was.
    const int f = m.name.back() - '0';
    ASSERT_TRUE(f >= 0 && f < 6) << m.name;
    EXPECT_EQ(m, cube.materials[f]);
    ASSERT_EQ(p.normals.size(), p.positions.size()) << "smooth normals, as every voxel LOD";
    triangles += p.triangle_count();
    for (size_t t = 0; t < p.triangle_count(); ++t) {
      const auto n = FaceNormal(p, t);
      // A triangle facing along an axis lies on that axis's face (the remesh rounds the edges):
      // it must carry that face's material.
      for (int axis = 0; axis < 3; ++axis)
        if (std::abs(n[axis]) > 0.95) {
          ++axis_triangles;
          EXPECT_EQ(f, 2 * axis + (n[axis] > 0)) << "triangle " << t << " of " << m.name << " faces axis " << axis;
        }
    }
  }
  EXPECT_EQ(triangles, lod.triangles);
  EXPECT_GT(axis_triangles, triangles / 2);
}

TEST(MaterialTransfer, SameResultOnAnyThreadCount) {
  const Scene cube = SixMaterialCube();
  const Lod lod = VoxelLod(cube, 400);
  auto source = SurfaceSource::Build(cube);
  ASSERT_TRUE(source.ok());
  const Primitive surface = lod.primitives.at(0);
  Scene one, three;
  MaterialTransferOptions o;
  o.threads = 1;
  TransferMaterials(cube, **source, surface, one, o);
  o.threads = 3;
  TransferMaterials(cube, **source, surface, three, o);
  ASSERT_EQ(one.primitives.size(), three.primitives.size());
  for (size_t i = 0; i < one.primitives.size(); ++i) {
    EXPECT_EQ(one.primitives[i].indices, three.primitives[i].indices);
    EXPECT_EQ(one.primitives[i].positions, three.primitives[i].positions);
    EXPECT_EQ(one.primitives[i].material, three.primitives[i].material);
  }
  EXPECT_EQ(one.materials, three.materials);
}

TEST(MaterialTransfer, VertexColoursFollowTheOriginal) {
  // A unit sphere coloured by position: COLOR_0 = ((x + 1) / 2, (y + 1) / 2, (z + 1) / 2, 1), no
  // material. Its voxel LOD's vertices take the colour of the sphere where they lie.
  Primitive p = PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 48, 96), "ball");
  for (const Vec3& q : p.positions) p.colors.push_back({(q[0] + 1) / 2, (q[1] + 1) / 2, (q[2] + 1) / 2, 1});
  const Scene ball = test::SceneOf(p);
  ASSERT_TRUE(HasMaterialsToTransfer(ball));
  const Lod lod = VoxelLod(ball, 2000);
  auto source = SurfaceSource::Build(ball);
  ASSERT_TRUE(source.ok());
  const Scene lit = LodScene(ball, lod, false, source->get());
  ASSERT_EQ(lit.primitives.size(), 1u);
  const Primitive& q = lit.primitives[0];
  EXPECT_EQ(q.material, -1);
  EXPECT_TRUE(lit.materials.empty());
  ASSERT_EQ(q.colors.size(), q.positions.size());
  double worst = 0;
  for (size_t v = 0; v < q.positions.size(); ++v) {
    const Vec3& x = q.positions[v];
    const double len = std::sqrt(double(x[0]) * x[0] + double(x[1]) * x[1] + double(x[2]) * x[2]);
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(q.colors[v][k] - (x[k] / len + 1) / 2));
    EXPECT_EQ(q.colors[v][3], 1.0f);
  }
  EXPECT_LT(worst, 0.03) << "the colour of the sphere's point nearest each vertex";
  // Without colours or materials there is nothing to transfer: the LOD is as before.
  EXPECT_FALSE(HasMaterialsToTransfer(test::SceneOf(PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 8, 16), "plain"))));
}

TEST(MaterialTransfer, TexturesTheSurfaceCannotMapFoldIntoTheirFactors) {
  Scene s;
  auto image = [&](int w, std::vector<uint8_t> px, int channels) {
    Image im;
    im.width = w, im.height = 1, im.channels = channels;
    im.pixels = std::move(px);
    s.images.push_back(im);
    s.textures.push_back({int(s.images.size()) - 1, -1});
    return int(s.textures.size()) - 1;
  };
  Material m;
  m.name = "painted";
  m.base_color_factor = {0.5f, 1, 1, 1};
  m.base_color.texture = image(2, {255, 0, 0, 255, 0, 0, 255, 127}, 4);  // red, and half-transparent blue
  m.metallic_factor = 0.8f;
  m.roughness_factor = 1;
  m.metallic_roughness.texture = image(1, {0, 51, 255}, 3);  // roughness 0.2 (G), metallic 1 (B)
  m.emissive_factor = {1, 1, 1};
  m.emissive.texture = image(1, {188, 188, 188}, 3);  // sRGB 188: linear 0.5
  m.normal.texture = image(1, {128, 128, 255}, 3);
  m.occlusion.texture = image(1, {200}, 1);
  m.extensions = {{"KHR_materials_emissive_strength", "{\"emissiveStrength\":2}"}};
  m.extension_textures = {{"KHR_materials_clearcoat", "clearcoatTexture", TextureRef{0}}};
  const Material u = UntexturedMaterial(s, m);
  EXPECT_EQ(u.name, "painted");
  EXPECT_NEAR(u.base_color_factor[0], 0.5 * 0.5, 1e-6);
  EXPECT_NEAR(u.base_color_factor[1], 0, 1e-6);
  EXPECT_NEAR(u.base_color_factor[2], 0.5, 1e-6);
  EXPECT_NEAR(u.base_color_factor[3], (1 + 127 / 255.0) / 2, 1e-6);  // alpha is linear
  EXPECT_NEAR(u.roughness_factor, 0.2, 1e-6);
  EXPECT_NEAR(u.metallic_factor, 0.8, 1e-6);
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(u.emissive_factor[k], SrgbToLinear(188 / 255.0f), 1e-6);
  for (const TextureRef* r : {&u.base_color, &u.metallic_roughness, &u.normal, &u.occlusion, &u.emissive}) EXPECT_EQ(r->texture, -1);
  EXPECT_TRUE(u.extension_textures.empty());
  EXPECT_EQ(u.extensions, m.extensions);
  EXPECT_EQ(u.alpha_mode, AlphaMode::kOpaque);
  // A cut-out (leaves on a card) whose pattern is its texture's alpha: with the texture gone the
  // part is kept whole, not cut at its mean alpha (here 0.25 under a 0.5 cutoff: all of it).
  Material leaf;
  leaf.alpha_mode = AlphaMode::kMask;
  leaf.base_color.texture = image(4, {0, 255, 0, 255, 0, 255, 0, 0, 0, 255, 0, 0, 0, 255, 0, 0}, 4);
  EXPECT_EQ(UntexturedMaterial(s, leaf).alpha_mode, AlphaMode::kOpaque);
  leaf.base_color.texture = -1;  // a factor alone cuts the same with or without a texture to drop
  leaf.base_color_factor[3] = 0.25f;
  EXPECT_EQ(UntexturedMaterial(s, leaf).alpha_mode, AlphaMode::kMask);
}

TEST(MaterialTransfer, TrianglesThatFindNothingTakeANeighboursMaterialElseTheMostCommon) {
  // The original: a unit square (material "small") and, far away, a 2 x 2 one (material "large",
  // the most area). The surface: a strip starting over the small square and running out of reach
  // (its triangles past the reach find nothing), and a lone triangle far from both.
  Scene original;
  auto square = [&](float x0, float y0, float size, int material) {
    Primitive p;
    p.positions = {{x0, y0, 0}, {x0 + size, y0, 0}, {x0 + size, y0 + size, 0}, {x0, y0 + size, 0}};
    p.indices = {0, 1, 2, 0, 2, 3};
    p.material = material;
    original.primitives.push_back(p);
  };
  square(0, 0, 1, 0);
  square(10, 10, 2, 1);
  original.materials.resize(2);
  original.materials[0].name = "small";
  original.materials[1].name = "large";
  auto source = SurfaceSource::Build(original);  // reach: 5% of the diagonal, about 0.85
  ASSERT_TRUE(source.ok());
  Primitive surface;
  for (int i = 0; i <= 10; ++i) surface.positions.push_back({0.5f * i, 0.2f, 0.1f}), surface.positions.push_back({0.5f * i, 0.8f, 0.1f});
  for (uint32_t i = 0; i < 10; ++i) surface.indices.insert(surface.indices.end(), {2 * i, 2 * i + 2, 2 * i + 3, 2 * i, 2 * i + 3, 2 * i + 1});
  const uint32_t lone = uint32_t(surface.positions.size());
  surface.positions.insert(surface.positions.end(), {{2, 8, 0.1f}, {3, 8, 0.1f}, {2, 9, 0.1f}});
  surface.indices.insert(surface.indices.end(), {lone, lone + 1, lone + 2});
  Scene out;
  MaterialTransferStats stats;
  TransferMaterials(original, **source, surface, out, {}, &stats);
  EXPECT_GT(stats.unmatched, 10u);
  ASSERT_EQ(out.primitives.size(), 2u);
  ASSERT_EQ(out.materials.size(), 2u);
  EXPECT_EQ(out.materials[out.primitives[0].material].name, "small");
  EXPECT_EQ(out.primitives[0].triangle_count(), 20u) << "the whole strip, spread from the part over the square";
  EXPECT_EQ(out.materials[out.primitives[1].material].name, "large");
  EXPECT_EQ(out.primitives[1].triangle_count(), 1u) << "the lone triangle: the material with the most area";
  EXPECT_EQ(out.primitives[1].positions.size(), 3u);
}

TEST(MaterialTransfer, EqualMaterialsBecomeOnePrimitive) {
  // CAD exports repeat one material per part (2CylinderEngine has three equal "Material_17"s):
  // a LOD should not draw them as separate primitives.
  Scene cube = SixMaterialCube();
  for (int f : {2, 4}) cube.materials[f] = cube.materials[0];
  const Lod lod = VoxelLod(cube, 400);
  auto source = SurfaceSource::Build(cube);
  ASSERT_TRUE(source.ok());
  const Scene lit = LodScene(cube, lod, false, source->get());
  EXPECT_EQ(lit.primitives.size(), 4u);
  ASSERT_EQ(lit.materials.size(), 4u);
  size_t triangles = 0;
  for (const Primitive& p : lit.primitives) triangles += p.triangle_count();
  EXPECT_EQ(triangles, lod.triangles);
}

}  // namespace
}  // namespace lodsmith
