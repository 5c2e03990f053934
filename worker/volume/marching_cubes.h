// Marching cubes on a binary volume (step 3 of docs METHOD; Lorensen & Cline 1987), with corners
// at voxel centres and a zero layer around the grid so the surface always closes.
//
// Topological consistency: the case table is generated, not typed in. On each cube face the
// crossing edges are joined into segments, with the ambiguous face (two diagonal inside corners)
// always resolved the same way: the inside corners are separated (set voxels are 6-connected).
// Because the choice depends only on the face, the two cubes sharing a face agree on its
// segments, so the output has no cracks. The segments of a cube chain into closed loops that are
// fanned into triangles, oriented with the outward normal. Vertices are shared per grid edge
// (no triangle soup): the output is a closed, consistently oriented 2-manifold.
//
// Each vertex sits on the exact surface hit recorded on its grid edge by the voxelizer, or on
// the edge midpoint when there is none (voxels changed by morphology).
#pragma once

#include <functional>

#include "core/status.h"
#include "core/triangle_mesh.h"
#include "volume/grid.h"
#include "volume/voxelize.h"

namespace lodsmith {

struct MarchingCubesOptions {
  // Keep vertices at least this fraction of a voxel away from the edge's corners, so that no
  // triangle collapses to zero area when a hit lies on a voxel centre.
  float min_fraction = 0.01f;
  std::function<bool()> cancelled;
};

// `hits` may be null or empty (all vertices at midpoints); when given it must come from the
// voxelization of the same grid.
StatusOr<TriangleMesh> MarchingCubes(const BitVolume& volume, const VoxelGrid& grid, const SurfaceHits* hits,
                                     const MarchingCubesOptions& options = {});

}  // namespace lodsmith
