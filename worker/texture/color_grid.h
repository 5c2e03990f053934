// Texture transfer, step 1 (METHOD.md step 6): the original's surface colour in an N^3 grid over
// its box. Points are sampled on every triangle at half-voxel spacing; each gets the base colour
// (texture sampled bilinearly at the interpolated TEXCOORD_0 with the sampler's wrap modes, x the
// material's base colour factor x COLOR_0) and is averaged into its voxel; voxels without a
// sample take the colour of the nearest coloured voxel (nearest-feature distance transform).
// Colours are linear RGBA. A simplified mesh of any origin then reads its colour with Sample().
#pragma once

#include <array>
#include <functional>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "volume/grid.h"

namespace lodsmith {

struct ColorGridOptions {
  int grid = 128;        // N of N^3, 8..512
  unsigned threads = 0;  // 0 = all cores
  std::function<bool()> cancelled;
};

struct ColorGrid {
  VoxelGrid grid;
  // Per voxel (index (z * n + y) * n + x) the entry of `colors` it shows: its own average when
  // it was sampled, else its nearest sampled voxel's (4 bytes a voxel: 512 MiB at 512^3).
  std::vector<uint32_t> slot;
  std::vector<std::array<float, 4>> colors;  // linear RGBA, one per sampled voxel
  size_t sampled_voxels() const { return colors.size(); }
  std::array<float, 4> at(int x, int y, int z) const { return colors[slot[(size_t(z) * grid.n + y) * grid.n + x]]; }

  // Trilinear between voxel centres, clamped to the grid.
  std::array<float, 4> Sample(const Vec3& p) const;
};

StatusOr<ColorGrid> BuildColorGrid(const Scene& original, const ColorGridOptions& options = {});

// The decoded image a texture shows and its sampler (null image: no such texture, or not decoded).
struct TextureSource {
  const Image* image = nullptr;
  Sampler sampler;
};
TextureSource TextureOf(const Scene& scene, int texture);

// Where a primitive's base colour comes from: its material (null: none), and the decoded base
// colour texture with its sampler when the material has one (null image: untextured).
struct BaseColorSource {
  const Material* material = nullptr;
  const Image* image = nullptr;
  Sampler sampler;
};
BaseColorSource BaseColorOf(const Scene& scene, const Primitive& primitive);

// The base colour of a texture at (u, v) (glTF convention, origin top-left): bilinear, with the
// sampler's wrap modes (REPEAT, MIRRORED_REPEAT, CLAMP_TO_EDGE), sRGB texels decoded to linear.
std::array<float, 4> SampleBaseColor(const Image& image, const Sampler& sampler, float u, float v);

// The base colour of `prim` (whose BaseColorOf is `src`) at barycentric `w` of its triangle with
// vertex ids `id`: the material's factor (white without one) x the texture at the interpolated
// TEXCOORD_0 (where the primitive has one per vertex) x the interpolated COLOR_0 (likewise);
// linear RGBA. The interpolation runs in W (the colour grid's float lattice, a bake's double
// barycentrics). What the colour grid averages per voxel and a bake reads off the surface.
template <typename W>
std::array<float, 4> BaseColorAt(const BaseColorSource& src, const Primitive& prim, const uint32_t id[3], const W w[3]) {
  std::array<float, 4> col{1, 1, 1, 1};
  if (src.material)
    for (int k = 0; k < 4; ++k) col[k] = src.material->base_color_factor[k];
  if (src.image && prim.uv0.size() == prim.positions.size()) {
    const W u = w[0] * prim.uv0[id[0]][0] + w[1] * prim.uv0[id[1]][0] + w[2] * prim.uv0[id[2]][0];
    const W v = w[0] * prim.uv0[id[0]][1] + w[1] * prim.uv0[id[1]][1] + w[2] * prim.uv0[id[2]][1];
    const auto tc = SampleBaseColor(*src.image, src.sampler, float(u), float(v));
    for (int k = 0; k < 4; ++k) col[k] *= tc[k];
  }
  if (prim.colors.size() == prim.positions.size())
    for (int k = 0; k < 4; ++k) col[k] *= float(w[0] * prim.colors[id[0]][k] + w[1] * prim.colors[id[1]][k] + w[2] * prim.colors[id[2]][k]);
  return col;
}
// The same, with the texels read as sRGB (decoded to linear) or as plain values in [0, 1] (normal
// maps, data textures).
std::array<float, 4> SampleTexture(const Image& image, const Sampler& sampler, float u, float v, bool srgb);

}  // namespace lodsmith
