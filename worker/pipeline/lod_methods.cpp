#include "pipeline/lod_methods.h"

#include "core/triangle_mesh.h"
#include "simplify/meshopt_method.h"
#include "volume/marching_cubes.h"
#include "volume/morphology.h"
#include "volume/voxelize.h"

namespace lodsmith {

const char* MethodName(LodMethod m) {
  switch (m) {
    case LodMethod::kDirect: return "direct";
    case LodMethod::kVoxel: return "voxel";
    case LodMethod::kMeshopt: return "meshopt";
  }
  return "?";
}

StatusOr<LodMethod> ParseMethod(const std::string& name) {
  if (name == "direct") return LodMethod::kDirect;
  if (name == "voxel") return LodMethod::kVoxel;
  if (name == "meshopt") return LodMethod::kMeshopt;
  return InvalidArgument("unknown method '" + name + "' (direct, voxel or meshopt)");
}

StatusOr<MethodResult> RunMethod(const Scene& original, const std::vector<size_t>& targets, const MethodOptions& options) {
  MethodResult r;
  SimplifyOptions so = options.simplify;
  if (so.threads == 0) so.threads = options.threads;
  switch (options.method) {
    case LodMethod::kDirect: {
      r.source_triangles = original.triangle_count();
      ASSIGN_OR_RETURN(r.lods, Simplify(original.primitives, targets, so, &r.stats));
      r.textured = true;
      return r;
    }
    case LodMethod::kMeshopt: {
      r.source_triangles = original.triangle_count();
      ASSIGN_OR_RETURN(r.lods, MeshoptSimplify(original.primitives, targets));
      r.textured = true;
      return r;
    }
    case LodMethod::kVoxel: {
      const TriangleMesh mesh = FlattenScene(original);
      ASSIGN_OR_RETURN(VoxelGrid grid, MakeGrid(BoundsOf(mesh.positions), options.voxel_grid));
      VoxelizeOptions vo;
      vo.threads = options.threads;
      vo.cancelled = options.simplify.cancelled;
      ASSIGN_OR_RETURN(VoxelizeResult vox, Voxelize(mesh, grid, vo));
      MorphologyOptions mo;
      mo.threads = options.threads;
      mo.cancelled = options.simplify.cancelled;
      ASSIGN_OR_RETURN(BitVolume solid, OpenClose(vox.solid, options.open, options.close, mo));
      ASSIGN_OR_RETURN(TriangleMesh remesh, MarchingCubes(solid, grid, &vox.hits));
      if (remesh.indices.empty()) return InvalidArgument("the voxel remesh is empty (the model encloses no volume at this grid)");
      r.source_triangles = remesh.triangle_count();
      Primitive p;
      p.name = "voxel";
      p.positions = std::move(remesh.positions);
      p.indices = std::move(remesh.indices);
      ASSIGN_OR_RETURN(r.lods, Simplify({p}, targets, so, &r.stats));
      return r;
    }
  }
  return InvalidArgument("unknown method");
}

Scene LodScene(const Scene& original, const Lod& lod, bool textured) {
  Scene s;
  if (textured) {
    s.materials = original.materials;
    s.textures = original.textures;
    s.images = original.images;
    s.samplers = original.samplers;
  }
  for (const Primitive& p : lod.primitives) {
    if (p.indices.empty()) continue;
    s.primitives.push_back(p);
    if (!textured) s.primitives.back().material = -1;
  }
  return s;
}

}  // namespace lodsmith
