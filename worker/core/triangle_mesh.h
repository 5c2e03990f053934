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

// Copies of a face: triangles with the same three corner positions (compared by value) as an
// earlier triangle, wherever their indices point (a triangle listed twice, a mesh placed twice at
// one spot, duplicated vertices, a double-sided export's back faces). `repeats`: copies in the
// same cyclic order (the same winding) as an earlier one. `reversed`: copies in the opposite
// order, with no earlier triangle of their own winding (a double-sided card's back, the face two
// touching solids share). Skipping both keeps exactly one triangle of every face; a repeat adds no
// surface but doubles the surface for parity counting (two hits at one depth cancel) and makes
// every edge of it non-manifold. Triangles with a repeated index, a non-finite corner or two
// corners at one point (no area) are never reported. With `group` (one value per triangle, e.g.
// its material), only triangles of one group copy each other. Both lists ascend. About linear
// time: a hash per triangle and small bitmaps find the few candidates, which are then compared
// exactly; the result does not depend on `threads`.
struct FaceCopies {
  std::vector<uint32_t> repeats;
  std::vector<uint32_t> reversed;
};
FaceCopies FindFaceCopies(const Vec3* positions, size_t vertex_count, const uint32_t* indices, size_t index_count,
                          unsigned threads = 1, const uint32_t* group = nullptr);
inline FaceCopies FindFaceCopies(const TriangleMesh& mesh, unsigned threads = 1) {
  return FindFaceCopies(mesh.positions.data(), mesh.positions.size(), mesh.indices.data(), mesh.indices.size(), threads);
}

// Repeated triangles (FindFaceCopies' `repeats`): every copy after the first of a face in one
// winding.
inline std::vector<uint32_t> RepeatedTriangles(const Vec3* positions, size_t vertex_count, const uint32_t* indices,
                                               size_t index_count, unsigned threads = 1, const uint32_t* group = nullptr) {
  return FindFaceCopies(positions, vertex_count, indices, index_count, threads, group).repeats;
}
inline std::vector<uint32_t> RepeatedTriangles(const TriangleMesh& mesh, unsigned threads = 1) {
  return FindFaceCopies(mesh, threads).repeats;
}

// Stray vertices: the few a triangle uses far outside where the rest lie (a vertex left at the
// origin or at 1e30 by a broken export). The core box holds all but the outermost 0.1% of the
// used vertices on each side of each axis (at least three: a whole stray triangle); a stray lies
// more than the core box's diagonal outside it, and they count when they make the whole box
// `min_spread` times the core box's diagonal or more. Grids over the whole box (scoring, voxel
// remesh) then give the rest of the mesh few voxels. `farthest` is the stray farthest from the
// core box.
struct StrayVertices {
  size_t count = 0;
  Vec3 farthest{0, 0, 0};
  double spread = 0;  // the whole box's diagonal over the core box's
};
StrayVertices FindStrayVertices(const TriangleMesh& mesh, double min_spread = 100);

}  // namespace lodsmith
