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
