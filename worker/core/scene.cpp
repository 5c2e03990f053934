#include "core/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lodsmith {

float Box::diagonal() const {
  if (empty()) return 0.0f;
  const float dx = max[0] - min[0], dy = max[1] - min[1], dz = max[2] - min[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

float Box::max_extent() const {
  if (empty()) return 0.0f;
  return std::max({max[0] - min[0], max[1] - min[1], max[2] - min[2]});
}

std::array<double, 3> SceneOrigin(const std::array<double, 3>& lo, const std::array<double, 3>& hi) {
  double extent = 0, farthest = 0;
  for (int k = 0; k < 3; ++k) {
    if (!std::isfinite(lo[k]) || !std::isfinite(hi[k]) || lo[k] > hi[k]) return {0, 0, 0};
    extent = std::max(extent, hi[k] - lo[k]);
    farthest = std::max({farthest, std::abs(lo[k]), std::abs(hi[k])});
  }
  if (farthest <= 256 * extent || farthest == 0) return {0, 0, 0};
  // Rounded to a power-of-two step of about a sixteenth of the size (exact in binary, short in
  // the file's JSON: 4500000.25, not 4500000.2500000019), which moves it by too little to matter.
  const double step = extent > 0 ? std::exp2(std::floor(std::log2(extent)) - 4) : 0;
  std::array<double, 3> o;
  for (int k = 0; k < 3; ++k) {
    o[k] = 0.5 * (lo[k] + hi[k]);
    if (step > 0) o[k] = std::round(o[k] / step) * step;
  }
  return o;
}

std::array<double, 3> SceneOrigin(const Box& b) {
  if (b.empty()) return {0, 0, 0};
  return SceneOrigin({b.min[0], b.min[1], b.min[2]}, {b.max[0], b.max[1], b.max[2]});
}

std::array<double, 3> SceneOriginOfPoints(const double* xyz, size_t count) {
  const double inf = std::numeric_limits<double>::infinity();
  std::array<double, 3> lo = {inf, inf, inf}, hi = {-inf, -inf, -inf};
  for (size_t i = 0; i < count; ++i) {
    const double* p = xyz + 3 * i;
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) continue;
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], p[k]), hi[k] = std::max(hi[k], p[k]);
  }
  return SceneOrigin(lo, hi);
}

void MoveToOrigin(Scene& scene, const std::array<double, 3>& origin) {
  const std::array<double, 3> d = {scene.origin[0] - origin[0], scene.origin[1] - origin[1], scene.origin[2] - origin[2]};
  scene.origin = origin;
  if (d == std::array<double, 3>{0, 0, 0}) return;
  for (Primitive& p : scene.primitives)
    for (Vec3& v : p.positions)
      for (int k = 0; k < 3; ++k) v[k] = float(double(v[k]) + d[k]);
  // A skeleton moves with its mesh: its roots (and their animated translations) by d, each
  // inverse bind matrix by -d, so joint x inverse bind still maps every position to its place.
  if (scene.skins.empty()) return;
  for (Skin& skin : scene.skins)
    for (std::array<float, 16>& m : skin.inverse_bind)
      for (int r = 0; r < 3; ++r) m[12 + r] = float(m[12 + r] - (m[r] * d[0] + m[4 + r] * d[1] + m[8 + r] * d[2]));
  for (Node& n : scene.nodes) {
    if (n.parent >= 0) continue;
    for (int k = 0; k < 3; ++k) (n.has_matrix ? n.matrix[12 + k] : n.translation[k]) += d[k];
  }
  for (Animation& a : scene.animations)
    for (AnimationTrack& t : a.tracks) {
      if (t.path != AnimationTrack::Path::kTranslation || t.node < 0 || size_t(t.node) >= scene.nodes.size() ||
          scene.nodes[size_t(t.node)].parent >= 0)
        continue;
      const size_t stride = t.interpolation == AnimationTrack::Interpolation::kCubicSpline ? 9 : 3;
      const size_t first = t.interpolation == AnimationTrack::Interpolation::kCubicSpline ? 3 : 0;  // the value, not the tangents
      for (size_t i = first; i + 3 <= t.values.size(); i += stride)
        for (int k = 0; k < 3; ++k) t.values[i + k] = float(t.values[i + k] + d[k]);
    }
}

Box BoundsOf(const std::vector<Vec3>& points) {
  Box b;
  const float inf = std::numeric_limits<float>::infinity();
  b.min = {inf, inf, inf};
  b.max = {-inf, -inf, -inf};
  for (const Vec3& p : points) {
    for (int k = 0; k < 3; ++k) {
      b.min[k] = std::min(b.min[k], p[k]);
      b.max[k] = std::max(b.max[k], p[k]);
    }
  }
  return b;
}

Vec4 OrthonormalTangent(const Vec3& n, const Vec4& t) {
  const double d = double(n[0]) * t[0] + double(n[1]) * t[1] + double(n[2]) * t[2];
  double x[3] = {t[0] - d * n[0], t[1] - d * n[1], t[2] - d * n[2]};
  double len = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
  if (!(len > 1e-6) || !std::isfinite(len)) {
    // Perpendicular to n: the cross product with the axis n is least aligned with.
    const int a = std::fabs(n[0]) <= std::fabs(n[1]) && std::fabs(n[0]) <= std::fabs(n[2]) ? 0 : std::fabs(n[1]) <= std::fabs(n[2]) ? 1 : 2;
    double e[3] = {0, 0, 0};
    e[a] = 1;
    x[0] = double(n[1]) * e[2] - double(n[2]) * e[1];
    x[1] = double(n[2]) * e[0] - double(n[0]) * e[2];
    x[2] = double(n[0]) * e[1] - double(n[1]) * e[0];
    len = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
    if (!(len > 0)) return {1, 0, 0, 1};
  }
  return {float(x[0] / len), float(x[1] / len), float(x[2] / len), t[3] < 0 ? -1.0f : 1.0f};
}

size_t Scene::triangle_count() const {
  size_t n = 0;
  for (const Primitive& p : primitives) n += p.triangle_count();
  return n;
}

size_t Scene::vertex_count() const {
  size_t n = 0;
  for (const Primitive& p : primitives) n += p.vertex_count();
  return n;
}

Box Scene::bounds() const {
  Box b = BoundsOf({});
  for (const Primitive& p : primitives) {
    const Box pb = BoundsOf(p.positions);
    for (int k = 0; k < 3; ++k) {
      b.min[k] = std::min(b.min[k], pb.min[k]);
      b.max[k] = std::max(b.max[k], pb.max[k]);
    }
  }
  return b;
}

}  // namespace lodsmith
