// The report's software preview: the object is drawn where it should be, textures show.
#include "render/preview.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace lodsmith
