#include "core/triangle_mesh.h"

namespace lodsmith {

TriangleMesh FlattenScene(const Scene& scene) {
  TriangleMesh m;
  m.positions.reserve(scene.vertex_count());
  m.indices.reserve(scene.triangle_count() * 3);
  for (const Primitive& p : scene.primitives) {
    const uint32_t base = uint32_t(m.positions.size());
    m.positions.insert(m.positions.end(), p.positions.begin(), p.positions.end());
    for (uint32_t i : p.indices) m.indices.push_back(base + i);
  }
  return m;
}

Scene SceneFromMesh(TriangleMesh mesh) {
  Scene s;
  Primitive p;
  p.name = "mesh";
  p.positions = std::move(mesh.positions);
  p.indices = std::move(mesh.indices);
  s.primitives.push_back(std::move(p));
  return s;
}

}  // namespace lodsmith
