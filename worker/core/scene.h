// The plain-data scene model every pipeline stage works on: a flattened list of indexed triangle
// primitives in world space (node transforms applied, instances expanded), plus the materials,
// textures, images and samplers the exporter needs to write them back.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace lodsmith {

using Vec2 = std::array<float, 2>;
using Vec3 = std::array<float, 3>;
using Vec4 = std::array<float, 4>;

// A decoded image. `pixels` is 8-bit, row-major, top row first, `channels` interleaved (1..4).
// `encoded`/`mime_type` keep the original PNG/JPEG bytes so export can embed them unchanged.
struct Image {
  std::string name;
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> pixels;
  std::string mime_type;  // "image/png" or "image/jpeg" when `encoded` is set
  std::vector<uint8_t> encoded;
};

// glTF sampler values (the GL enums glTF uses); 0 = unset / implementation default.
struct Sampler {
  int mag_filter = 0;
  int min_filter = 0;
  int wrap_s = 10497;  // REPEAT
  int wrap_t = 10497;
  bool operator==(const Sampler&) const = default;
};

struct Texture {
  int image = -1;    // index into Scene::images
  int sampler = -1;  // index into Scene::samplers, -1 = default sampler
};

// A reference from a material to a texture. KHR_texture_transform is applied to the
// primitive's UV sets on import, so references here use untransformed UVs.
struct TextureRef {
  int texture = -1;  // index into Scene::textures, -1 = none
  float scale = 1.0f;  // normalTexture.scale or occlusionTexture.strength
  int uv_set = 0;      // 0: the primitive's uv0 (TEXCOORD_0), 1: its uv1 (TEXCOORD_1)
};

enum class AlphaMode { kOpaque, kMask, kBlend };

struct Material {
  std::string name;
  Vec4 base_color_factor = {1, 1, 1, 1};
  TextureRef base_color;
  float metallic_factor = 1.0f;
  float roughness_factor = 1.0f;
  TextureRef metallic_roughness;
  TextureRef normal;
  TextureRef occlusion;
  TextureRef emissive;
  Vec3 emissive_factor = {0, 0, 0};
  AlphaMode alpha_mode = AlphaMode::kOpaque;
  float alpha_cutoff = 0.5f;
  bool double_sided = false;
};

// An indexed triangle list. Attribute arrays are either empty or have positions.size() entries.
struct Primitive {
  std::string name;  // "<mesh name>/<primitive index>" of the source
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;
  std::vector<Vec2> uv0;     // TEXCOORD_0, glTF convention (origin top-left)
  std::vector<Vec2> uv1;     // TEXCOORD_1: a second UV set (lightmaps, occlusion, detail maps)
  std::vector<Vec4> colors;  // COLOR_0 as linear RGBA
  std::vector<uint32_t> indices;  // 3 per triangle
  int material = -1;              // index into Scene::materials, -1 = default material

  size_t triangle_count() const { return indices.size() / 3; }
  size_t vertex_count() const { return positions.size(); }
};

struct Box {
  Vec3 min = {0, 0, 0};
  Vec3 max = {0, 0, 0};
  bool empty() const { return min[0] > max[0]; }
  float diagonal() const;
  float max_extent() const;
};

struct Scene {
  std::vector<Primitive> primitives;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<Image> images;
  std::vector<Sampler> samplers;
  std::vector<std::string> warnings;  // non-fatal import notes (skipped primitives, ...)

  size_t triangle_count() const;
  size_t vertex_count() const;
  Box bounds() const;  // empty box (min > max) when there are no vertices
};

// Box of a set of points; empty (min > max) when `points` is empty.
Box BoundsOf(const std::vector<Vec3>& points);

}  // namespace lodsmith
