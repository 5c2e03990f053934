// Parity-count voxelization (step 1 of docs METHOD; Nooruddin & Turk 2003, three-axis variant).
//
// For each axis, one ray runs through every column of voxel centres. Each triangle is
// rasterized onto the ray grid of each axis (no ray-against-every-triangle loop): ray centres
// inside its projection get a hit at the interpolated depth. Projected coordinates are snapped to
// a fixed-point lattice (2^-16 voxel) and tested with exact integer edge functions and a top-left
// fill rule, so a ray through a shared edge or vertex hits exactly one of the triangles that meet
// there, whatever the triangle order or winding. Per ray the hits are sorted; a ray with an odd
// count is discarded (the mesh is not closed along it), otherwise voxels whose centres lie
// between hits 1-2, 3-4, ... are inside for that axis. A voxel is inside if any axis says so.
//
// The sorted hits are kept (SurfaceHits): marching cubes places its vertices on them.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "core/status.h"
#include "core/triangle_mesh.h"
#include "volume/grid.h"

namespace lodsmith {

// Surface hits along the rays of one axis. Ray (u, v) (the two other axes in cyclic order:
// x-rays are indexed by (y, z), y-rays by (z, x), z-rays by (x, y)) owns
// depth[offsets[v * n + u] .. offsets[v * n + u + 1]), sorted ascending, in voxel units along the
// axis: voxel k's centre is at depth k + 0.5.
struct AxisHits {
  std::vector<uint32_t> offsets;
  std::vector<float> depth;
};

struct SurfaceHits {
  int n = 0;
  AxisHits axis[3];
  // The first hit strictly between the centres of voxels c and c + 1 along `axis` on ray (u, v),
  // as a depth in voxel units, or a negative value when there is none.
  float EdgeHit(int axis, int u, int v, int c) const;
};

// How a copy of a triangle with its corners in the opposite order (FindFaceCopies' `reversed`:
// a double-sided export's back face, the face two touching solids share) is counted.
enum class ReversedCopies {
  kKeep,  // counted: a shared face cancels and touching solids voxelize as one (the default)
  kSkip,  // not counted: one triangle of every face, so a closed shell exported double-sided
          // (every face and its back) encloses its inside; touching solids lose their seam
  kAuto,  // both tried; kSkip wins when it fills more voxels and the rays it drops beyond kKeep's
          // are at most a fifth of those that meet the mesh (VoxelizeResult::reversed_copies_skipped)
};

struct VoxelizeOptions {
  // Axes whose rays vote (bit 0 = x, 1 = y, 2 = z); a voxel is inside if any voting axis says so.
  unsigned axes = 7;
  bool keep_hits = true;   // false saves memory when only the solid is needed (scoring)
  unsigned threads = 0;    // 0 = all cores
  std::function<bool()> cancelled;  // polled once per axis pass and per slab; true stops with kCancelled
  // Skip every repeat of a triangle (RepeatedTriangles: about 60 ns a triangle). Only a caller
  // that knows its mesh has none (a simplifier's output) turns this off.
  bool skip_repeats = true;
  ReversedCopies reversed_copies = ReversedCopies::kKeep;
  // Surface crossings per ray, averaged over an axis's n^2 rays, past which voxelization stops
  // with kResourceExhausted before storing any hit (the budget is at least 2^20 hits an axis).
  // Closed real assets cross 1-5 times (the assimp and OGRE models at 256^3: at most 4.1); a
  // soup of 2 M random triangles crosses thousands of times and would need tens of GB.
  double max_mean_crossings = 256;
};

struct VoxelizeResult {
  BitVolume solid;
  SurfaceHits hits;              // empty when !keep_hits
  uint64_t rays = 0;             // rays cast, over all voting axes
  uint64_t rays_hit = 0;         // rays with at least one hit
  uint64_t rays_discarded = 0;   // rays with an odd hit count
  uint64_t hits_total = 0;
  uint64_t repeated_triangles = 0;  // skipped as repeats of an earlier triangle (RepeatedTriangles)
  uint64_t reversed_copies = 0;     // reversed copies found (0 unless looked for: skip_repeats or not kKeep)
  bool reversed_copies_skipped = false;  // whether they were left out (kSkip, or kAuto's choice)
};

// Voxelizes `mesh` into `grid`. Geometry outside the grid is clipped (rays exist only inside the
// grid, but hits beyond its ends still count for parity). Triangles with repeated indices or
// non-finite positions are skipped, and (skip_repeats) so is every repeat of a triangle (the same
// corners in the same order, RepeatedTriangles): counted twice, a surface would cancel itself out.
// Reversed copies are counted or not by `reversed_copies`.
StatusOr<VoxelizeResult> Voxelize(const TriangleMesh& mesh, const VoxelGrid& grid, const VoxelizeOptions& options = {});

}  // namespace lodsmith
