// Texture transfer, steps 2-4 (METHOD.md step 6): a real unwrap of any mesh and a bake of the
// colour grid into one atlas.
//  - charts: triangles grown from a seed across shared edges while their normal stays within
//    `chart_angle_degrees` of the chart's mean normal (normal-cone growth);
//  - parametrization: each chart projected onto the plane of its mean normal (fine for charts
//    that near-planar growth produces), scaled so texel density is the same everywhere;
//  - packing: charts sorted by height on shelves with `gutter` texels around each, the scale
//    shrunk until everything fits;
//  - bake: every texel covered by a triangle takes the colour grid's trilinear colour at its 3D
//    point; colours are then dilated `dilate` texels into the gutters so mipmaps do not bleed.
// Output: the mesh with a new TEXCOORD_0 (vertices split only on chart borders) and one base
// colour texture in a fresh material.
#pragma once

#include "core/scene.h"
#include "core/status.h"
#include "texture/color_grid.h"

namespace lodsmith {

struct BakeOptions {
  int texture_size = 1024;          // width = height, 16..8192
  double chart_angle_degrees = 60;  // normal-cone half angle of a chart
  int gutter = 4;                   // texels between charts (and to the border)
  int dilate = 4;                   // texels of colour pushed into the gutters
};

struct BakeStats {
  size_t charts = 0;
  double atlas_use = 0;   // texels covered by triangles / all texels
  size_t vertices = 0;    // after splitting on chart borders
};

// `mesh`'s geometry (positions and triangles; its attributes and materials are ignored and
// replaced) baked from `colors`.
StatusOr<Scene> BakeTexture(const Scene& mesh, const ColorGrid& colors, const BakeOptions& options = {},
                            BakeStats* stats = nullptr);

}  // namespace lodsmith
