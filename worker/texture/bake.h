// Texture transfer, steps 2-4 (METHOD.md step 6): a real unwrap of any mesh and a bake of the
// colour grid into one atlas.
//  - charts: triangles grown from a seed across shared edges while their normal stays within
//    `chart_angle_degrees` of the chart's mean normal (normal-cone growth);
//  - parametrization: each chart unfolded (its triangles laid flat across shared edges with
//    their true shapes: exact for developable pieces such as strips of a limb), else projected
//    onto the plane of its mean normal; kept only when one-to-one (no triangle turned over, no
//    fan wound twice, border not crossing itself) with bounded stretch (per triangle within 2,
//    the chart's RMS within 1.1);
//    otherwise the chart is grown again with half the cone angle. Turned to its minimal-area
//    bounding rectangle; one texel density everywhere;
//  - chart merging and cutting by packing cost: adjacent charts are merged (the union
//    parametrized afresh, same bounds) while the union's bounding rectangle with gutters costs
//    under 0.95 of the parts'; then a chart whose rectangle is mostly empty (a bent strip) is
//    cut across its long side where the two rectangles cost under 0.9 of the one;
//  - packing: bottom-left packing of the charts' texel footprints (not their rectangles, so small
//    charts fill the bays of big ones), four quarter turns and their mirror images tried per
//    chart, `gutter` texels between charts (none at the atlas edges: the sampler clamps); the
//    density is the largest that fits (searched), then two more chart orders try to beat it;
//    the atlas is `texture_size` wide and only as tall as the packing needs;
//  - bake: every texel covered by a triangle takes the colour at its 3D point: the original's
//    base colour where its surface is found from there (SurfaceSource: along the normal, else
//    the nearest point facing the same way, within a reach), else (and with `surface_colors`
//    false, or without a SurfaceSource: METHOD step 6 as written) the colour grid's trilinear
//    colour; colours are then dilated `dilate` texels into the gutters so mipmaps do not bleed.
//  - normal map (with a SurfaceSource, unless `normal_map` is false): at every covered texel the
//    original's shading normal at that same point, expressed in the tangent frame the atlas
//    gives each vertex (flat where nothing is found).
//  - material maps (with a SurfaceSource, unless `material_maps` is false): metallic, roughness and
//    occlusion (one ORM texture) and emission read at the same point, where they vary over the
//    original; the baked material otherwise takes their constant values, and the original's alpha
//    mode and double-sidedness.
// Output: the mesh with a new TEXCOORD_0 (vertices split only on chart borders and where its
// normals split), its NORMALs (made with WithVertexNormals where it has none) and one base
// colour texture (and a normal texture, an ORM and an emissive texture) in a fresh material.
#pragma once

#include <functional>

#include "core/scene.h"
#include "core/status.h"
#include "texture/color_grid.h"
#include "texture/surface_source.h"

namespace lodsmith {

struct BakeOptions {
  int texture_size = 1024;          // atlas width and largest height, 16..8192
  // Normal-cone half angle of a chart (charts whose parametrization stretches too much split).
  double chart_angle_degrees = 30;
  int gutter = 4;                   // texels between charts (half of it to the border)
  int dilate = 4;                   // texels of colour pushed into the gutters
  int pack_iterations = 8;          // packings tried while searching the largest texel density that fits
  unsigned threads = 0;             // packing and baking threads (0 = all cores); bytes do not depend on it
  // With a SurfaceSource: colours read off the original's surface (the grid only where nothing is
  // found), and a normal map. Either can be turned off.
  bool surface_colors = true;
  bool normal_map = true;
  // With a SurfaceSource: the original's other material values (SurfaceSource::Look): what varies
  // over its surface (metallic-roughness, occlusion: one ORM texture as glTF packs it; emission)
  // baked into textures on the same UVs, the rest its constant factors; its alpha mode (the base
  // colour's alpha is baked) and double-sidedness. Without (or false): a rough dielectric.
  bool material_maps = true;
  std::function<bool()> cancelled;
};

struct BakeStats {
  size_t charts = 0;
  double atlas_use = 0;   // texels covered by triangles / all texels
  size_t vertices = 0;    // after splitting on chart borders
  int width = 0, height = 0;     // atlas size: the texture size wide, as tall as the packing needs
  double texels_per_unit = 0;    // texel density (atlas texels per object-space unit)
  int packings = 0;              // packings tried while searching that density
  bool orm = false;              // an occlusion-roughness-metallic texture was baked
  bool emissive = false;         // an emissive texture was baked
};

// `mesh`'s geometry (positions, triangles and normals; its other attributes and materials are
// ignored and replaced) baked from `colors`, and from `surface` (the original's SurfaceSource)
// where given: its colours, and a normal map: the mesh gets TANGENTs from the atlas (xyz along
// +u, w so that cross(normal, xyz) * w runs up the image, glTF's +y) and the material a normal
// texture holding the original's shading normal in that frame, so a low-poly LOD shades like
// its original.
StatusOr<Scene> BakeTexture(const Scene& mesh, const ColorGrid& colors, const BakeOptions& options = {},
                            BakeStats* stats = nullptr, const SurfaceSource* surface = nullptr);

}  // namespace lodsmith
