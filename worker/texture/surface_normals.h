// The original's shading normals at points near its surface, the source of a baked LOD's normal
// map: a point takes the normal at the original's nearest point among the triangles that face
// the way the LOD faces there (so the two sides of a thin part, a card's back, closed lips are
// told apart), within a reach. The shading normal is the interpolated NORMAL (the face normal
// without one), bent by the material's normal texture where it has one, in its tangent frame
// (TANGENT, else the frame a renderer derives from the UVs: dP/du, handedness from dP/dv).
// Exact at texel resolution, where a voxel grid (the colour grid's way) would blur every detail
// finer than a voxel.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "core/triangle_grid.h"

namespace lodsmith {

struct SurfaceNormalsOptions {
  // How far from a point its original surface may be, as a fraction of the original's box
  // diagonal (a voxel LOD's closing moves its surface by a few voxels; simplification by its
  // error). Past it a point has no normal and the map is flat there.
  double reach = 0.05;
};

class SurfaceNormals {
 public:
  // Keeps a reference to `original`, which must outlive this and not change.
  static StatusOr<std::unique_ptr<SurfaceNormals>> Build(const Scene& original, const SurfaceNormalsOptions& options = {});

  // The unit shading normal at the original's point nearest to `p` among triangles facing
  // `facing`, within the reach; false when there is none. Thread-safe.
  bool At(const P3& p, const P3& facing, P3* normal) const;

 private:
  SurfaceNormals(const Scene& original) : scene_(original) {}

  // What a primitive's normals come from.
  struct Source {
    const Primitive* prim = nullptr;
    bool smooth = false;                   // NORMAL per vertex
    const Image* map = nullptr;            // decoded normal texture, with the UV set it reads
    Sampler sampler;
    float scale = 1;
    const std::vector<Vec2>* uvs = nullptr;
    bool tangents = false;                 // TANGENT per vertex
  };
  const Scene& scene_;
  std::vector<Source> sources_;
  TriangleMesh mesh_;                      // every primitive's triangles, indices rebased
  std::vector<uint32_t> source_of_;        // triangle -> its primitive (sources_)
  std::vector<uint32_t> local_;            // triangle -> its first index in that primitive
  std::unique_ptr<TriangleGrid> grid_;     // over mesh_
  double reach2_ = 0;
};

}  // namespace lodsmith
