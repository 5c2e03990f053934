// The report's software preview: the object is drawn where it should be, textures show.
#include "render/preview.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/color.h"
#include "io/import.h"
#include "test_util.h"

namespace lodsmith {
namespace {

const uint8_t* Pixel(const Image& img, int x, int y) { return &img.pixels[(size_t(y) * img.width + x) * 4]; }

TEST(Preview, DrawsTheObjectCentredOnTheBackground) {
  const Image img = RenderPreview(test::SceneOf(test::BoxPrimitive({0, 0, 0}, {1, 1, 1})));
  ASSERT_EQ(img.width, 192);
  ASSERT_EQ(img.pixels.size(), size_t(192 * 192 * 4));
  const uint8_t* corner = Pixel(img, 0, 0);
  const uint8_t* centre = Pixel(img, 96, 96);
  EXPECT_EQ(corner[0], 246);  // background
  EXPECT_NE(centre[0], 246);  // the box
  // The box covers a good part of the frame but not all of it.
  size_t covered = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) covered += Pixel(img, x, y)[0] != 246;
  EXPECT_GT(covered, size_t(192 * 192 / 5));
  EXPECT_LT(covered, size_t(192 * 192));
}

TEST(Preview, TexturesAreSampled) {
  auto box = ImportScene(test::Assimp("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb"));
  ASSERT_TRUE(box.ok());
  const Image textured = RenderPreview(*box);
  Scene plain = *box;
  for (Primitive& p : plain.primitives) p.material = -1;
  const Image untextured = RenderPreview(plain);
  size_t differ = 0;
  for (size_t i = 0; i < textured.pixels.size(); i += 4) differ += textured.pixels[i] != untextured.pixels[i];
  EXPECT_GT(differ, textured.pixels.size() / 4 / 10);
  EXPECT_EQ(RenderPreview(Scene{}).pixels[0], 246);  // an empty scene is just background
}

TEST(View, AnUnlitCubeShowsItsColourAndItsProjectedArea) {
  // A unit cube with a plain base colour: unlit, every covered pixel is that colour; along an
  // axis the silhouette is one face (area 1), along a diagonal a hexagon of area sqrt(3).
  Scene cube = test::SceneOf(test::BoxPrimitive({0, 0, 0}, {1, 1, 1}));
  Material m;
  m.base_color_factor = {0.5f, 0.25f, 1.0f, 1.0f};
  cube.materials.push_back(m);
  cube.primitives[0].material = 0;
  const int size = 256;
  const Box frame = cube.bounds();
  const float scale = 0.5f * size / (0.5f * frame.diagonal()) * 0.95f;  // pixels per unit
  const auto views = ComparisonViews();
  ASSERT_EQ(views.size(), 14u);
  for (size_t v = 0; v < views.size(); ++v) {
    ViewOptions vo;
    vo.width = vo.height = size;
    vo.direction = views[v];
    vo.frame = frame;
    const Image img = RenderView(cube, vo);
    size_t covered = 0;
    for (size_t i = 0; i < img.pixels.size(); i += 4) {
      if (img.pixels[i + 3] == 0) continue;  // background is transparent
      ++covered;
      ASSERT_EQ(img.pixels[i + 0], uint8_t(std::lround(LinearToSrgb(0.5f) * 255)));
      ASSERT_EQ(img.pixels[i + 1], uint8_t(std::lround(LinearToSrgb(0.25f) * 255)));
      ASSERT_EQ(img.pixels[i + 2], 255);
    }
    const double expected = (v < 6 ? 1.0 : std::sqrt(3.0)) * scale * scale;
    EXPECT_NEAR(double(covered), expected, 0.03 * expected) << "view " << v;
  }
}

}  // namespace
}  // namespace lodsmith
