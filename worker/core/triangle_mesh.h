// TriangleMesh: positions and a triangle index list, the geometry-only view the volumetric
// algorithms and the simplifier work on.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/scene.h"

namespace lodsmith {

struct TriangleMesh {
  std::vector<Vec3> positions;
  std::vector<uint32_t> indices;  // 3 per triangle

  size_t triangle_count() const { return indices.size() / 3; }
};

// All primitives of a scene in one mesh (indices rebased), attributes dropped.
TriangleMesh FlattenScene(const Scene& scene);
TriangleMesh FlattenPrimitives(const std::vector<Primitive>& primitives);

// The mesh as one untextured primitive.
Primitive PrimitiveFromMesh(TriangleMesh mesh, std::string name);

// A scene with one untextured primitive holding `mesh` (for export of volumetric results).
Scene SceneFromMesh(TriangleMesh mesh);

// Hub vertices: `ids` names each corner's vertex (in [0, vertex_count)). The sum of d^2 over the
// vertices in d > `above` triangles, which is what libraries whose work around a vertex grows
// with its fan size on every change there (Draco's edgebreaker, meshoptimizer's simplifier)
// spend, up to a constant; 0 for ordinary meshes.
uint64_t HubFanWork(const std::vector<uint32_t>& ids, size_t vertex_count, uint32_t above = 1024);

}  // namespace lodsmith
