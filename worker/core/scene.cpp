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
