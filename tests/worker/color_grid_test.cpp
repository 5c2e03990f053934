// Texture transfer step 1: the colour grid and the texture sampler it uses.
#include "texture/color_grid.h"

#include <gtest/gtest.h>

#include <cmath>

#include "test_util.h"

namespace lodsmith {
namespace {

float Linear(int srgb8) {
  const float c = srgb8 / 255.0f;
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

Image Solid(std::vector<std::array<uint8_t, 3>> texels, int w, int h) {
  Image img;
  img.width = w, img.height = h, img.channels = 3;
  for (const auto& t : texels) img.pixels.insert(img.pixels.end(), t.begin(), t.end());
  return img;
}

TEST(ColorGrid, TextureSamplerHonoursWrapModesAndFilters) {
  const Image img = Solid({{255, 0, 0}, {0, 0, 255}}, 2, 1);  // red | blue
  Sampler repeat, clamp, mirror;
  clamp.wrap_s = clamp.wrap_t = 33071;
  mirror.wrap_s = mirror.wrap_t = 33648;
  EXPECT_NEAR(SampleBaseColor(img, repeat, 0.25f, 0.5f)[0], 1.0f, 1e-6);   // red texel centre
  EXPECT_NEAR(SampleBaseColor(img, repeat, 0.75f, 0.5f)[2], 1.0f, 1e-6);   // blue texel centre
  EXPECT_NEAR(SampleBaseColor(img, repeat, 1.25f, 0.5f)[0], 1.0f, 1e-6);   // wraps to red
  EXPECT_NEAR(SampleBaseColor(img, repeat, -0.75f, 0.5f)[0], 1.0f, 1e-6);
  EXPECT_NEAR(SampleBaseColor(img, clamp, 1.75f, 0.5f)[2], 1.0f, 1e-6);    // clamps to blue
  EXPECT_NEAR(SampleBaseColor(img, mirror, 1.25f, 0.5f)[2], 1.0f, 1e-6);   // mirrors to blue
  const auto mid = SampleBaseColor(img, repeat, 0.5f, 0.5f);                // halfway: linear blend
  EXPECT_NEAR(mid[0], 0.5f, 1e-6);
  EXPECT_NEAR(mid[2], 0.5f, 1e-6);
  EXPECT_NEAR(SampleBaseColor(Solid({{128, 128, 128}}, 1, 1), repeat, 0.3f, 0.6f)[1], Linear(128), 1e-6);  // sRGB decoded
  EXPECT_EQ(SampleBaseColor(Image{}, repeat, 0, 0)[0], 1.0f);  // no pixels: white
  EXPECT_EQ(SampleBaseColor(img, repeat, NAN, 0)[0], 1.0f);
}

// A unit cube whose six faces show six colours from a 3 x 2 atlas (each face's UVs inside the
// middle of its tile, so no bilinear footprint crosses tiles).
Scene AtlasCube(const std::vector<std::array<uint8_t, 3>>& colors) {
  Scene s;
  Image img;
  img.width = 48, img.height = 32, img.channels = 3;
  img.pixels.resize(48 * 32 * 3);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 48; ++x) {
      const auto& c = colors[(y / 16) * 3 + x / 16];
      std::copy(c.begin(), c.end(), &img.pixels[(size_t(y) * 48 + x) * 3]);
    }
  s.images.push_back(img);
  s.textures.push_back({0, -1});
  Material m;
  m.base_color.texture = 0;
  s.materials.push_back(m);
  Primitive p = test::FacetedCube([](Primitive& q, int face, int i, int j) {
    const float u0 = (face % 3) / 3.0f + 0.1f, v0 = (face / 3) / 2.0f + 0.15f;
    q.uv0.push_back({u0 + i * 0.13f, v0 + j * 0.2f});
  });
  p.material = 0;
  s.primitives.push_back(p);
  return s;
}

TEST(ColorGrid, FaceCentresShowTheirTextureColour) {
  const std::vector<std::array<uint8_t, 3>> colors = {{200, 30, 30}, {30, 200, 30}, {30, 30, 200},
                                                      {220, 220, 40}, {40, 200, 200}, {180, 60, 200}};
  const Scene cube = AtlasCube(colors);
  ColorGridOptions o;
  o.grid = 64;
  auto g = BuildColorGrid(cube, o);
  ASSERT_TRUE(g.ok()) << g.status().message();
  EXPECT_GT(g->sampled_voxels(), 1000u);
  for (int face = 0; face < 6; ++face) {
    const int axis = face / 2, side = face % 2;
    Vec3 p{0.5f, 0.5f, 0.5f};
    p[axis] = float(side);
    const auto c = g->Sample(p);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c[k], Linear(colors[face][k]), 2.0 / 255) << "face " << face << " channel " << k;
  }
  // Every voxel, inside and out, has a colour (nearest-feature fill).
  for (uint32_t s : g->slot) ASSERT_LT(s, g->colors.size());
  // Just inside a face, the fill gives the face's colour too.
  const auto inside = g->Sample({0.5f, 0.5f, 0.97f});
  EXPECT_NEAR(inside[2], Linear(colors[5][2]), 2.0 / 255);
}

TEST(ColorGrid, FactorsAndVertexColoursWithoutTexture) {
  Primitive box = test::BoxPrimitive({0, 0, 0}, {1, 1, 1});
  for (size_t i = 0; i < box.positions.size(); ++i) box.colors.push_back({0.5f, 0.5f, 0.5f, 1});
  Scene s = test::SceneOf(box);
  Material m;
  m.base_color_factor = {0.8f, 0.4f, 0.2f, 1};
  s.materials = {m};
  s.primitives[0].material = 0;
  ColorGridOptions o;
  o.grid = 32;
  auto g = BuildColorGrid(s, o);
  ASSERT_TRUE(g.ok());
  const auto c = g->Sample({0.5f, 0.5f, 1.0f});
  EXPECT_NEAR(c[0], 0.4f, 1e-4);
  EXPECT_NEAR(c[1], 0.2f, 1e-4);
  EXPECT_NEAR(c[2], 0.1f, 1e-4);
  o.grid = 4;
  EXPECT_FALSE(BuildColorGrid(s, o).ok());
  EXPECT_FALSE(BuildColorGrid(Scene{}).ok());
}

}  // namespace
}  // namespace lodsmith
