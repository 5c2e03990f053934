#include "volume/remesh.h"

#include "volume/marching_cubes.h"
#include "volume/morphology.h"

namespace lodsmith {

StatusOr<VoxelRemesher> VoxelRemesher::Create(const TriangleMesh& mesh, int n, const RemeshOptions& options) {
  ASSIGN_OR_RETURN(VoxelGrid grid, MakeGrid(BoundsOf(mesh.positions), n));
  VoxelizeOptions vo;
  vo.threads = options.threads;
  vo.cancelled = options.cancelled;
  vo.reversed_copies = ReversedCopies::kAuto;  // a closed shell exported double-sided has an inside
  ASSIGN_OR_RETURN(VoxelizeResult voxels, Voxelize(mesh, grid, vo));
  return VoxelRemesher(grid, std::move(voxels), options);
}

StatusOr<TriangleMesh> VoxelRemesher::Remesh(double open, double close, uint64_t* filled) {
  MorphologyOptions mo;
  mo.threads = options_.threads;
  mo.cancelled = options_.cancelled;
  auto it = opened_.find(open);
  if (it == opened_.end()) {
    ASSIGN_OR_RETURN(BitVolume o, Open(voxels_.solid, open, mo));
    it = opened_.emplace(open, std::move(o)).first;
  }
  ASSIGN_OR_RETURN(BitVolume solid, Close(it->second, close, mo));
  if (filled) *filled = solid.count();
  return MarchingCubes(solid, grid_, &voxels_.hits);
}

}  // namespace lodsmith
