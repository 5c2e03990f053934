// The LOD methods a sweep runs, over a Scene: `direct` (the simplifier on the original),
// `voxel` (voxelize -> open/close -> marching cubes -> the simplifier; Nooruddin-Turk) and
// `meshopt` (meshoptimizer on the welded original). Targets are triangle counts of the output.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "core/triangle_mesh.h"
#include "simplify/simplify.h"
#include "texture/surface_source.h"

namespace lodsmith {

enum class LodMethod { kDirect, kVoxel, kMeshopt };

const char* MethodName(LodMethod m);
StatusOr<LodMethod> ParseMethod(const std::string& name);

struct MethodOptions {
  LodMethod method = LodMethod::kDirect;
  int voxel_grid = 256;     // voxel: grid N^3 over the original's box
  double open = 0, close = 0;  // voxel: morphology distances in voxels
  SimplifyOptions simplify;
  unsigned threads = 0;     // volumetric steps; 0 = all cores
};

struct MethodResult {
  std::vector<Lod> lods;      // one per target, in the order given
  size_t source_triangles = 0;  // what the simplifier started from (the remesh for voxel)
  bool textured = false;      // materials and UVs carried over (direct, meshopt)
  SimplifyStats stats;        // direct and voxel
};

StatusOr<MethodResult> RunMethod(const Scene& original, const std::vector<size_t>& targets, const MethodOptions& options);

// The voxel method's simplifier input: the remesh as one untextured primitive, with joints and
// weights read off a skinned original and morph displacements off a morphed one (TransferSkin),
// so the simplifier's skinning and morph terms keep the vertices its joints bend and its blend
// shapes move on there too.
// Displacements are carried up to `max_morph_values` components (3 per vertex and target; the
// default 2^25 is 128 MiB), past which the simplifier goes without its morph term there.
inline constexpr uint64_t kMaxVoxelMorphValues = uint64_t(1) << 25;
Primitive VoxelSimplifierInput(const Scene& original, TriangleMesh remesh, unsigned threads = 0,
                               uint64_t max_morph_values = kMaxVoxelMorphValues);

// The LOD as a Scene: with `textured`, the original's materials, textures, images and samplers;
// otherwise (a new surface) its primitives with normals made (WithVertexNormals) where they have
// none, and, given the original's SurfaceSource, the original's materials where they lie on them
// (TransferMaterials: split by material, textures folded into factors, vertex colours; without
// it, or an original without materials or colours, glTF's default material). A skinned original's
// skeleton and animations come along, and the primitives get joints and weights (TransferSkin).
Scene LodScene(const Scene& original, const Lod& lod, bool textured, const SurfaceSource* surface = nullptr);

}  // namespace lodsmith
