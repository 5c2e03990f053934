#include "render/preview.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "core/color.h"
#include "texture/color_grid.h"

namespace lodsmith {

namespace {

using F3 = std::array<float, 3>;

// The camera: an orthonormal basis (right, up, towards the viewer) and the frame's centre and
// radius.
struct Camera {
  F3 right, up, forward;
  float cx, cy, cz, radius;
};

Image Render(const Scene& scene, const Camera& cam, int width, int height, bool lit, const uint8_t background[4]) {
  Image out;
  out.name = "view";
  out.width = std::max(1, width);
  out.height = std::max(1, height);
  out.channels = 4;
  out.pixels.resize(size_t(out.width) * out.height * 4);
  for (size_t i = 0; i < out.pixels.size(); i += 4) std::copy(background, background + 4, &out.pixels[i]);
  const float cx = cam.cx, cy = cam.cy, cz = cam.cz, radius = std::max(1e-6f, cam.radius);
  auto view = [&](const Vec3& p) -> std::array<float, 3> {
    const float x = p[0] - cx, y = p[1] - cy, z = p[2] - cz;
    return {cam.right[0] * x + cam.right[1] * y + cam.right[2] * z, cam.up[0] * x + cam.up[1] * y + cam.up[2] * z,
            cam.forward[0] * x + cam.forward[1] * y + cam.forward[2] * z};
  };
  const float scale = 0.5f * std::min(out.width, out.height) / radius * 0.95f;
  std::vector<float> depth(size_t(out.width) * out.height, -std::numeric_limits<float>::infinity());
  const std::array<float, 3> light = [] {
    std::array<float, 3> l{-0.4f, 0.7f, 0.6f};
    const float n = std::sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
    for (float& c : l) c /= n;
    return l;
  }();
  for (const Primitive& prim : scene.primitives) {
    const BaseColorSource src = BaseColorOf(scene, prim);
    const Material* mat = src.material;
    const Image* tex = src.image;
    const Sampler& sampler = src.sampler;
    const bool textured = tex && prim.uv0.size() == prim.positions.size();
    for (size_t t = 0; t + 2 < prim.indices.size(); t += 3) {
      const uint32_t i0 = prim.indices[t], i1 = prim.indices[t + 1], i2 = prim.indices[t + 2];
      if (i0 >= prim.positions.size() || i1 >= prim.positions.size() || i2 >= prim.positions.size()) continue;
      const auto a = view(prim.positions[i0]), b = view(prim.positions[i1]), c = view(prim.positions[i2]);
      // Face normal in view space (two-sided lighting).
      const float ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2], vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
      float nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
      const float nl = std::sqrt(nx * nx + ny * ny + nz * nz);
      if (!(nl > 0)) continue;
      nx /= nl, ny /= nl, nz /= nl;
      if (nz < 0) nx = -nx, ny = -ny, nz = -nz;
      const float shade = lit ? 0.25f + 0.75f * std::max(0.0f, nx * light[0] + ny * light[1] + nz * light[2]) : 1.0f;
      // Screen space (y down).
      const float sx[3] = {out.width * 0.5f + a[0] * scale, out.width * 0.5f + b[0] * scale, out.width * 0.5f + c[0] * scale};
      const float sy[3] = {out.height * 0.5f - a[1] * scale, out.height * 0.5f - b[1] * scale, out.height * 0.5f - c[1] * scale};
      const float sz[3] = {a[2], b[2], c[2]};
      const float area = (sx[1] - sx[0]) * (sy[2] - sy[0]) - (sx[2] - sx[0]) * (sy[1] - sy[0]);
      if (std::fabs(area) < 1e-12f) continue;
      // Clamped to the image in float first: a vertex far off screen does not fit an int.
      auto px_lo = [](float v, int size) { return int(std::clamp(std::floor(v), 0.0f, float(size))); };
      auto px_hi = [](float v, int size) { return int(std::clamp(std::ceil(v), -1.0f, float(size - 1))); };
      const int x0 = px_lo(std::min({sx[0], sx[1], sx[2]}), out.width), x1 = px_hi(std::max({sx[0], sx[1], sx[2]}), out.width);
      const int y0 = px_lo(std::min({sy[0], sy[1], sy[2]}), out.height), y1 = px_hi(std::max({sy[0], sy[1], sy[2]}), out.height);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const float px = x + 0.5f, py = y + 0.5f;
          const float w0 = ((sx[1] - px) * (sy[2] - py) - (sx[2] - px) * (sy[1] - py)) / area;
          const float w1 = ((sx[2] - px) * (sy[0] - py) - (sx[0] - px) * (sy[2] - py)) / area;
          const float w2 = 1 - w0 - w1;
          if (w0 < 0 || w1 < 0 || w2 < 0) continue;
          const float z = w0 * sz[0] + w1 * sz[1] + w2 * sz[2];
          float& d = depth[size_t(y) * out.width + x];
          if (z <= d) continue;
          d = z;
          std::array<float, 4> base{1, 1, 1, 1};
          if (mat)
            for (int k = 0; k < 4; ++k) base[k] = mat->base_color_factor[k];
          if (textured) {
            const float u = w0 * prim.uv0[i0][0] + w1 * prim.uv0[i1][0] + w2 * prim.uv0[i2][0];
            const float v = w0 * prim.uv0[i0][1] + w1 * prim.uv0[i1][1] + w2 * prim.uv0[i2][1];
            const auto tc = SampleBaseColor(*tex, sampler, u, v);
            for (int k = 0; k < 3; ++k) base[k] *= tc[k];
          }
          if (prim.colors.size() == prim.positions.size())
            for (int k = 0; k < 3; ++k) base[k] *= w0 * prim.colors[i0][k] + w1 * prim.colors[i1][k] + w2 * prim.colors[i2][k];
          uint8_t* p = &out.pixels[(size_t(y) * out.width + x) * 4];
          for (int k = 0; k < 3; ++k) {
            p[k] = uint8_t(std::lround(LinearToSrgb(base[k] * shade) * 255));
          }
          p[3] = 255;
        }
    }
  }
  return out;
}

F3 Normalize(F3 v) {
  const float l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  return l > 0 ? F3{v[0] / l, v[1] / l, v[2] / l} : F3{0, 0, 1};
}
F3 CrossF(const F3& a, const F3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }

Camera FrameBox(const Box& box) {
  Camera c{};
  c.cx = 0.5f * (box.min[0] + box.max[0]), c.cy = 0.5f * (box.min[1] + box.max[1]), c.cz = 0.5f * (box.min[2] + box.max[2]);
  c.radius = 0.5f * box.diagonal();
  return c;
}

}  // namespace

Image RenderView(const Scene& scene, const ViewOptions& o) {
  const Box box = o.frame ? *o.frame : scene.bounds();
  if (box.empty()) return Render(Scene{}, Camera{}, o.width, o.height, o.lit, o.background);
  Camera cam = FrameBox(box);
  cam.forward = Normalize(o.direction);
  // Up is +Y unless looking along Y, then -Z (towards +Y) or +Z (towards -Y).
  const F3 hint = std::fabs(cam.forward[1]) > 0.99f ? F3{0, 0, cam.forward[1] > 0 ? -1.0f : 1.0f} : F3{0, 1, 0};
  cam.right = Normalize(CrossF(hint, cam.forward));
  cam.up = CrossF(cam.forward, cam.right);
  return Render(scene, cam, o.width, o.height, o.lit, o.background);
}

std::array<std::array<float, 3>, 14> ComparisonViews() {
  std::array<std::array<float, 3>, 14> v{};
  int n = 0;
  for (int axis = 0; axis < 3; ++axis)
    for (float s : {1.0f, -1.0f}) {
      v[n] = {0, 0, 0};
      v[n++][axis] = s;
    }
  for (float x : {1.0f, -1.0f})
    for (float y : {1.0f, -1.0f})
      for (float z : {1.0f, -1.0f}) v[n++] = {x, y, z};
  return v;
}

Image RenderPreview(const Scene& scene, const PreviewOptions& o) {
  const Box box = scene.bounds();
  if (box.empty()) return Render(Scene{}, Camera{}, o.width, o.height, true, o.background);
  Camera cam = FrameBox(box);
  // Yaw around Y, then pitch around X; +Z of the view towards the viewer.
  const float yaw = o.yaw_degrees * float(M_PI) / 180, pitch = o.pitch_degrees * float(M_PI) / 180;
  const float cyw = std::cos(yaw), syw = std::sin(yaw), cp = std::cos(pitch), sp = std::sin(pitch);
  cam.right = {cyw, 0, syw};
  cam.up = {sp * syw, cp, -sp * cyw};
  cam.forward = {-cp * syw, sp, cp * cyw};
  Image img = Render(scene, cam, o.width, o.height, true, o.background);
  img.name = "preview";
  return img;
}

}  // namespace lodsmith
