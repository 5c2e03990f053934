#include "texture/color_grid.h"

#include <algorithm>
#include <cmath>

#include "core/color.h"
#include "core/parallel.h"
#include "volume/distance.h"

namespace lodsmith {
namespace {

constexpr int kRepeat = 10497, kMirroredRepeat = 33648, kClampToEdge = 33071;

int Wrap(int i, int n, int mode) {
  if (mode == kClampToEdge) return std::clamp(i, 0, n - 1);
  if (mode == kMirroredRepeat) {
    const int period = 2 * n;
    int m = ((i % period) + period) % period;
    return m < n ? m : period - 1 - m;
  }
  return ((i % n) + n) % n;  // REPEAT (and unset)
}

}  // namespace

TextureSource TextureOf(const Scene& scene, int texture) {
  TextureSource src;
  if (texture < 0 || texture >= int(scene.textures.size())) return src;
  const Texture& t = scene.textures[texture];
  if (t.image >= 0 && t.image < int(scene.images.size()) && !scene.images[t.image].pixels.empty()) src.image = &scene.images[t.image];
  if (t.sampler >= 0 && t.sampler < int(scene.samplers.size())) src.sampler = scene.samplers[t.sampler];
  return src;
}

BaseColorSource BaseColorOf(const Scene& scene, const Primitive& prim) {
  BaseColorSource src;
  if (prim.material < 0 || prim.material >= int(scene.materials.size())) return src;
  src.material = &scene.materials[prim.material];
  const TextureSource tex = TextureOf(scene, src.material->base_color.texture);
  src.image = tex.image;
  src.sampler = tex.sampler;
  return src;
}

std::array<float, 4> SampleBaseColor(const Image& img, const Sampler& s, float u, float v) { return SampleTexture(img, s, u, v, true); }

std::array<float, 4> SampleTexture(const Image& img, const Sampler& s, float u, float v, bool srgb) {
  if (img.width <= 0 || img.height <= 0 || img.channels <= 0 ||
      img.pixels.size() < size_t(img.width) * img.height * img.channels || !std::isfinite(u) || !std::isfinite(v))
    return {1, 1, 1, 1};
  const float fx = u * img.width - 0.5f, fy = v * img.height - 0.5f;
  const float x0f = std::floor(fx), y0f = std::floor(fy);
  const float tx = fx - x0f, ty = fy - y0f;
  // Far-out UVs: reduce before the int conversion (REPEAT and MIRRORED are periodic).
  const auto reduce = [](float f, int n, int mode) {
    if (mode == kClampToEdge) return int(std::clamp(f, -1.0f, float(n)));
    const float period = mode == kMirroredRepeat ? 2.0f * n : float(n);
    return int(f - period * std::floor(f / period));
  };
  const int wrap_s = s.wrap_s ? s.wrap_s : kRepeat, wrap_t = s.wrap_t ? s.wrap_t : kRepeat;
  const int x0 = reduce(x0f, img.width, wrap_s), y0 = reduce(y0f, img.height, wrap_t);
  std::array<float, 4> out{0, 0, 0, 0};
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int x = Wrap(x0 + dx, img.width, wrap_s), y = Wrap(y0 + dy, img.height, wrap_t);
      const float w = (dx ? tx : 1 - tx) * (dy ? ty : 1 - ty);
      const uint8_t* p = &img.pixels[(size_t(y) * img.width + x) * img.channels];
      std::array<float, 4> c{1, 1, 1, 1};
      auto decode = [srgb](uint8_t b) { return srgb ? SrgbToLinear(b / 255.0f) : b / 255.0f; };
      if (img.channels >= 3) {
        for (int k = 0; k < 3; ++k) c[k] = decode(p[k]);
        if (img.channels >= 4) c[3] = p[3] / 255.0f;
      } else {
        c[0] = c[1] = c[2] = decode(p[0]);
        if (img.channels == 2) c[3] = p[1] / 255.0f;
      }
      for (int k = 0; k < 4; ++k) out[k] += w * c[k];
    }
  return out;
}

std::array<float, 4> ColorGrid::Sample(const Vec3& p) const {
  const int n = grid.n;
  if (n <= 0 || slot.empty()) return {1, 1, 1, 1};
  float f[3];
  int i0[3];
  for (int c = 0; c < 3; ++c) {
    const double g = (p[c] - grid.origin[c]) / grid.voxel_size - 0.5;
    const double cl = std::clamp(g, 0.0, double(n - 1));
    i0[c] = std::min(n - 2 < 0 ? 0 : n - 2, int(std::floor(cl)));
    f[c] = float(cl - i0[c]);
  }
  std::array<float, 4> out{0, 0, 0, 0};
  for (int dz = 0; dz < 2; ++dz)
    for (int dy = 0; dy < 2; ++dy)
      for (int dx = 0; dx < 2; ++dx) {
        const int x = std::min(n - 1, i0[0] + dx), y = std::min(n - 1, i0[1] + dy), z = std::min(n - 1, i0[2] + dz);
        const float w = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]);
        const auto& c = colors[slot[(size_t(z) * n + y) * n + x]];
        for (int k = 0; k < 4; ++k) out[k] += w * c[k];
      }
  return out;
}

StatusOr<ColorGrid> BuildColorGrid(const Scene& scene, const ColorGridOptions& options) {
  if (options.grid < 8 || options.grid > 512) return InvalidArgument("color grid " + std::to_string(options.grid) + " is outside 8..512");
  std::vector<Vec3> all;
  for (const Primitive& p : scene.primitives) all.insert(all.end(), p.positions.begin(), p.positions.end());
  if (all.empty()) return InvalidArgument("color grid: the scene has no vertices");
  ASSIGN_OR_RETURN(VoxelGrid grid, MakeGrid(BoundsOf(all), options.grid));
  const int n = grid.n;
  const size_t total = size_t(n) * n * n;
  ColorGrid out;
  out.grid = grid;
  // Sparse sums: slot_of maps a voxel to its accumulator (RGBA sums and the sample count).
  std::vector<uint32_t> slot_of(total, UINT32_MAX);
  std::vector<std::array<float, 5>> acc;
  const double step = 0.5 * grid.voxel_size;
  for (const Primitive& prim : scene.primitives) {
    if (options.cancelled && options.cancelled()) return Cancelled("color grid cancelled");
    const BaseColorSource src = BaseColorOf(scene, prim);
    for (size_t t = 0; t + 2 < prim.indices.size(); t += 3) {
      const uint32_t id[3] = {prim.indices[t], prim.indices[t + 1], prim.indices[t + 2]};
      if (id[0] >= prim.positions.size() || id[1] >= prim.positions.size() || id[2] >= prim.positions.size()) continue;
      const Vec3 &a = prim.positions[id[0]], &b = prim.positions[id[1]], &c = prim.positions[id[2]];
      double len = 0;
      for (const auto& [p, q] : {std::pair(&a, &b), std::pair(&b, &c), std::pair(&c, &a)}) {
        double d2 = 0;
        for (int k = 0; k < 3; ++k) d2 += double((*p)[k] - (*q)[k]) * ((*p)[k] - (*q)[k]);
        len = std::max(len, std::sqrt(d2));
      }
      // Samples on a barycentric lattice with steps of at most half a voxel (capped per triangle).
      const int m = std::clamp(int(std::ceil(len / step)), 1, 2048);
      for (int i = 0; i <= m; ++i)
        for (int j = 0; i + j <= m; ++j) {
          const float w1 = float(i) / m, w2 = float(j) / m, w0 = 1 - w1 - w2;
          Vec3 p;
          for (int k = 0; k < 3; ++k) p[k] = w0 * a[k] + w1 * b[k] + w2 * c[k];
          const float w[3] = {w0, w1, w2};
          const std::array<float, 4> col = BaseColorAt(src, prim, id, w);
          int v3[3];
          for (int k = 0; k < 3; ++k) v3[k] = std::clamp(int((p[k] - grid.origin[k]) / grid.voxel_size), 0, n - 1);
          uint32_t& sl = slot_of[(size_t(v3[2]) * n + v3[1]) * n + v3[0]];
          if (sl == UINT32_MAX) sl = uint32_t(acc.size()), acc.push_back({0, 0, 0, 0, 0});
          auto& s = acc[sl];
          for (int k = 0; k < 4; ++k) s[k] += col[k];
          s[4] += 1;
        }
    }
  }
  if (acc.empty()) return InvalidArgument("color grid: no surface sample landed in the grid");
  BitVolume colored(n);
  for (int z = 0; z < n; ++z)
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x)
        if (slot_of[(size_t(z) * n + y) * n + x] != UINT32_MAX) colored.set(x, y, z);
  out.colors.resize(acc.size());
  for (size_t i = 0; i < acc.size(); ++i)
    for (int k = 0; k < 4; ++k) out.colors[i][k] = acc[i][k] / acc[i][4];
  acc = {};
  DistanceOptions dopt;
  dopt.nearest = true;
  dopt.threads = options.threads;
  dopt.cancelled = options.cancelled;
  ASSIGN_OR_RETURN(DistanceField df, DistanceTransform(colored, false, dopt));
  df.squared = {};
  // Every voxel shows its nearest sampled voxel's colour (itself when sampled), in place.
  ParallelFor(total, options.threads, [&](size_t b, size_t e, unsigned) {
    for (size_t i = b; i < e; ++i) df.nearest[i] = slot_of[df.nearest[i]];
  });
  out.slot = std::move(df.nearest);
  return out;
}

}  // namespace lodsmith
