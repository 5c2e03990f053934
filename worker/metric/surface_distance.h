// Metro-style surface distance (Cignoni et al. 1998) between two triangle meshes: points sampled
// on each surface (area-weighted, deterministic), each point's distance to the nearest point of
// the other surface (uniform-grid search), both directions. The symmetric Hausdorff distance is
// the largest of those distances, the mean the area-weighted average over both samplings.
#pragma once

#include <cstddef>
#include <memory>

#include "core/status.h"
#include "core/triangle_mesh.h"

namespace lodsmith {

struct SurfaceDistanceOptions {
  size_t samples = 50000;  // per surface, spread by area (plus every vertex)
  unsigned threads = 0;    // 0 = all cores
};

struct SurfaceDistance {
  double hausdorff = 0;       // symmetric: max over both directions, object space
  double mean = 0;            // mean over both samplings, object space
  double a_to_b_max = 0, b_to_a_max = 0;
  double diagonal = 0;        // of A's bounding box: divide by it for a relative figure
};

// One side prepared once (its triangle grid and its samples), to measure many candidates.
class SurfaceReference {
 public:
  static StatusOr<SurfaceReference> Make(const TriangleMesh& a, const SurfaceDistanceOptions& options = {});
  struct Impl;
  std::shared_ptr<const Impl> impl;
};

StatusOr<SurfaceDistance> MeasureSurfaceDistance(const SurfaceReference& a, const TriangleMesh& b,
                                                 const SurfaceDistanceOptions& options = {});
StatusOr<SurfaceDistance> MeasureSurfaceDistance(const TriangleMesh& a, const TriangleMesh& b,
                                                 const SurfaceDistanceOptions& options = {});

}  // namespace lodsmith
