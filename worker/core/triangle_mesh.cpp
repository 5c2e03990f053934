#include "core/triangle_mesh.h"

namespace lodsmith {

TriangleMesh FlattenScene(const Scene& scene) { return FlattenPrimitives(scene.primitives); }

TriangleMesh FlattenPrimitives(const std::vector<Primitive>& primitives) {
  TriangleMesh m;
  size_t vertices = 0, indices = 0;
  for (const Primitive& p : primitives) vertices += p.positions.size(), indices += p.indices.size();
  m.positions.reserve(vertices);
  m.indices.reserve(indices);
  for (const Primitive& p : primitives) {
    const uint32_t base = uint32_t(m.positions.size());
    m.positions.insert(m.positions.end(), p.positions.begin(), p.positions.end());
    for (uint32_t i : p.indices) m.indices.push_back(base + i);
  }
  return m;
}

Primitive PrimitiveFromMesh(TriangleMesh mesh, std::string name) {
  Primitive p;
  p.name = std::move(name);
  p.positions = std::move(mesh.positions);
  p.indices = std::move(mesh.indices);
  return p;
}

Scene SceneFromMesh(TriangleMesh mesh) {
  Scene s;
  s.primitives.push_back(PrimitiveFromMesh(std::move(mesh), "mesh"));
  return s;
}

uint64_t HubFanWork(const std::vector<uint32_t>& ids, size_t vertex_count, uint32_t above) {
  std::vector<uint32_t> corners(vertex_count, 0);
  for (uint32_t i : ids)
    if (i < vertex_count) ++corners[i];
  uint64_t work = 0;
  for (uint32_t d : corners)
    if (d > above) work += uint64_t(d) * d;
  return work;
}

}  // namespace lodsmith
