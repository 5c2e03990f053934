// The Nooruddin-Turk front half (voxelize -> open/close -> marching cubes on the exact hits) with
// its intermediate results kept: the mesh is voxelized once, opened once per open distance, and
// each (open, close) setting only closes and remeshes. Used by `lodsmith voxelize`, the voxel LOD
// method and the sweep.
#pragma once

#include <functional>
#include <map>
#include <memory>

#include "core/status.h"
#include "core/triangle_mesh.h"
#include "volume/grid.h"
#include "volume/voxelize.h"

namespace lodsmith {

struct RemeshOptions {
  unsigned threads = 0;  // 0 = all cores
  std::function<bool()> cancelled;
};

class VoxelRemesher {
 public:
  // Voxelizes `mesh` into an N^3 grid over its box.
  static StatusOr<VoxelRemesher> Create(const TriangleMesh& mesh, int grid, const RemeshOptions& options = {});

  // The closed, oriented remesh of the solid opened by `open` and closed by `close` (voxels);
  // empty when nothing survives. `filled` receives the solid's voxel count.
  StatusOr<TriangleMesh> Remesh(double open, double close, uint64_t* filled = nullptr);

  const VoxelGrid& grid() const { return grid_; }
  const VoxelizeResult& voxels() const { return voxels_; }

 private:
  VoxelRemesher(VoxelGrid grid, VoxelizeResult voxels, RemeshOptions options)
      : grid_(grid), voxels_(std::move(voxels)), options_(std::move(options)) {}
  VoxelGrid grid_;
  VoxelizeResult voxels_;
  RemeshOptions options_;
  std::map<double, BitVolume> opened_;  // by open distance
};

}  // namespace lodsmith
