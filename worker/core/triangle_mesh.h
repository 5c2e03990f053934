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

}  // namespace lodsmith
