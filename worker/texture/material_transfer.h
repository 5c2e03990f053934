// Materials for a new surface that is not baked: a voxel LOD (or any remesh) has no UVs and no
// material of its own, so it came back in glTF's default material (white, fully metallic) however
// the original looked. Here it takes the original's materials where it lies on them:
//  - every triangle takes the material of the original's point its centroid finds (SurfaceSource:
//    along the triangle's normal, else the nearest point facing the same way, within the reach);
//    a triangle that finds nothing takes the material of a neighbour that did (spread across
//    shared vertices, pass by pass), else the material covering most of the original's area;
//  - the surface is split into one primitive per material (vertices copied where materials meet;
//    every attribute comes along, so normals stay smooth across the split);
//  - COLOR_0, where the original has vertex colours: every vertex takes the interpolated COLOR_0 of
//    its own point (white where that primitive has none);
//  - the materials are the original's, without the textures the surface has no UVs for: each such
//    texture's mean (over its texels; sRGB decoded for colours) folds into its factor (base colour,
//    metallic and roughness, emissive; a cut-out, MASK with its pattern in that texture, becomes
//    opaque); normal and occlusion maps and the extensions' textures are dropped, the extensions'
//    factors kept.
// Deterministic: the result does not depend on the thread count.
#pragma once

#include "core/scene.h"
#include "texture/surface_source.h"

namespace lodsmith {

struct MaterialTransferOptions {
  unsigned threads = 0;  // 0 = all cores
  bool colors = true;    // COLOR_0 from the original's vertex colours, where it has any
};

struct MaterialTransferStats {
  size_t materials = 0;  // primitives (materials) the surface was split into
  size_t unmatched = 0;  // triangles whose centroid found no surface within the reach
  bool colors = false;   // COLOR_0 written
};

// Whether `original` has anything to transfer: a material on some primitive, or vertex colours.
bool HasMaterialsToTransfer(const Scene& original);

// Appends `surface` (one primitive of a new surface of `original`; its material and colours are
// ignored) to `out` as one primitive per material of `original` it lies on, with those materials
// (appended to `out.materials`, without textures, see above; `out`'s earlier materials are not
// reused). `source` is `original`'s SurfaceSource.
void TransferMaterials(const Scene& original, const SurfaceSource& source, const Primitive& surface, Scene& out,
                       const MaterialTransferOptions& options = {}, MaterialTransferStats* stats = nullptr);

// `material` without its textures: what TransferMaterials gives a surface without UVs (each
// colour or metallic-roughness texture's mean folded into its factor).
Material UntexturedMaterial(const Scene& scene, const Material& material);

}  // namespace lodsmith
