#include "pipeline/lod_methods.h"

#include <algorithm>

#include "core/triangle_mesh.h"
#include "core/vertex_normals.h"
#include "simplify/meshopt_method.h"
#include "skin/skin_transfer.h"
#include "texture/material_transfer.h"
#include "volume/remesh.h"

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
      MeshoptOptions mo;
      mo.lock_border = so.lock_border;
      ASSIGN_OR_RETURN(r.lods, MeshoptSimplify(original.primitives, targets, mo));
      r.textured = true;
      return r;
    }
    case LodMethod::kVoxel: {
      RemeshOptions ro;
      ro.threads = options.threads;
      ro.cancelled = options.simplify.cancelled;
      ASSIGN_OR_RETURN(VoxelRemesher remesher, VoxelRemesher::Create(FlattenScene(original), options.voxel_grid, ro));
      ASSIGN_OR_RETURN(TriangleMesh remesh, remesher.Remesh(options.open, options.close));
      if (remesh.indices.empty()) return InvalidArgument("the voxel remesh is empty (the model encloses no volume at this grid)");
      r.source_triangles = remesh.triangle_count();
      const Primitive p = VoxelSimplifierInput(original, std::move(remesh), options.threads);
      ASSIGN_OR_RETURN(r.lods, Simplify({p}, targets, so, &r.stats));
      return r;
    }
  }
  return InvalidArgument("unknown method");
}

Primitive VoxelSimplifierInput(const Scene& original, TriangleMesh remesh, unsigned threads, uint64_t max_morph_values) {
  Scene s;
  s.primitives.push_back(PrimitiveFromMesh(std::move(remesh), "voxel"));
  if (!original.skins.empty() || !original.morph_sets.empty()) {  // influences and displacements for the simplifier's cost
    SkinTransferOptions o;
    o.threads = threads;
    // The displacements cost the remesh's vertices x its targets x 12 bytes, held as long as a
    // sweep keeps the remesh: past `max_morph_values` the voxel simplifier goes without the
    // morph term (its LODs still get their targets, LodScene).
    size_t targets = 0;
    for (const MorphSet& m : original.morph_sets) targets = std::max(targets, m.weights.size());
    o.morphs = uint64_t(s.primitives[0].positions.size()) * targets * 3 <= max_morph_values;
    TransferSkin(original, s, {}, o);
  }
  return std::move(s.primitives[0]);
}

Scene LodScene(const Scene& original, const Lod& lod, bool textured, const SurfaceSource* surface) {
  Scene s;
  s.origin = original.origin;
  if (textured) {
    s.materials = original.materials;
    s.textures = original.textures;
    s.images = original.images;
    s.samplers = original.samplers;
  }
  std::vector<int> source;  // direct and meshopt keep the input's primitives, in order
  const bool transfer = !textured && surface && HasMaterialsToTransfer(original);
  for (size_t i = 0; i < lod.primitives.size(); ++i) {
    const Primitive& p = lod.primitives[i];
    if (p.indices.empty()) continue;
    // A new surface (the voxel method's) has no normals: it gets smooth ones with creases, not
    // the flat shading a viewer gives a primitive without NORMAL.
    if (transfer) {
      TransferMaterials(original, *surface, p.normals.size() == p.positions.size() ? p : WithVertexNormals(p), s);
      source.resize(s.primitives.size(), -1);
      continue;
    }
    s.primitives.push_back(textured || p.normals.size() == p.positions.size() ? p : WithVertexNormals(p));
    source.push_back(textured && i < original.primitives.size() ? int(i) : -1);
    if (!textured) s.primitives.back().material = -1;
  }
  TransferSkin(original, s, source);
  return s;
}

}  // namespace lodsmith
