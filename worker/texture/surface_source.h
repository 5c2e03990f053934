// The original's surface as a bake reads it: at a point of a LOD, the original's point that the
// line along the LOD's normal there crosses nearest to it (a baker's ray, cast both ways: the
// original lies outside the LOD in places and inside it in others), else the original's nearest
// point; both only among the triangles that face the way the LOD faces there (so the two sides
// of a thin part, a card's back, closed lips are told apart), within a reach. The ray keeps
// detail where it projects: the nearest point slides sideways on a slope, so ridges spread and
// valleys shrink.
// At that point: the shading normal (the interpolated NORMAL, the face normal without one, bent
// by the material's normal texture where it has one, in its tangent frame: TANGENT, else the
// frame a renderer derives from the UVs, dP/du with handedness from dP/dv), and the base colour
// (the base colour texture sampled bilinearly at the interpolated TEXCOORD_0 with the sampler's
// wrap modes, x the material's base colour factor x COLOR_0; linear RGBA, as the colour grid).
// Exact at texel resolution, where a voxel grid (METHOD step 6's colour grid) blurs every detail
// finer than a voxel.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "core/triangle_grid.h"
#include "texture/color_grid.h"

namespace lodsmith {

struct SurfaceSourceOptions {
  // How far from a point its original surface may be, as a fraction of the original's box
  // diagonal (a voxel LOD's closing moves its surface by a few voxels; simplification by its
  // error). Past it a point finds nothing.
  double reach = 0.05;
  // false: the nearest facing point only, no ray.
  bool along_normal = true;
};

class SurfaceSource {
 public:
  // Keeps pointers into `original` (its primitives and images), which must outlive this and not
  // change.
  static StatusOr<std::unique_ptr<SurfaceSource>> Build(const Scene& original, const SurfaceSourceOptions& options = {});

  struct Point {
    uint32_t triangle = UINT32_MAX;  // UINT32_MAX: nothing within the reach
    std::array<double, 3> bary = {1, 0, 0};
    bool found() const { return triangle != UINT32_MAX; }
  };
  // The original's point for `p` on a LOD whose normal there is `facing` (see above).
  // Thread-safe, like the two readings below.
  Point Find(const P3& p, const P3& facing) const;
  // The unit shading normal there; false where it is degenerate.
  bool Normal(const Point& at, P3* normal) const;
  // The base colour there, linear RGBA.
  std::array<float, 4> BaseColor(const Point& at) const;
  // The material of the primitive there (an index into the original's materials, -1: the
  // default material).
  int MaterialIndex(const Point& at) const;
  // The interpolated COLOR_0 there (linear RGBA); false where that primitive has none.
  bool VertexColor(const Point& at, Vec4* color) const;

  // The material's other values there, linear: metallic and roughness (factor x the
  // metallic-roughness texture's B and G), occlusion (1 + strength x (the occlusion texture's R -
  // 1); 1 without one), emission (factor x the emissive texture, sRGB decoded), and whether the
  // material is opaque (its base colour's alpha is then not part of the look). glTF's defaults
  // (metallic 1, roughness 1, no emission, opaque) without a material.
  struct Pbr {
    float metallic = 1, roughness = 1, occlusion = 1;
    Vec3 emissive{0, 0, 0};
    bool opaque = true;
  };
  Pbr PbrAt(const Point& at) const;
  // What the original's materials have in common, for a bake's one material: whether metallic
  // and roughness (`orm`), occlusion or emission vary over the surface (a texture, or primitives
  // whose factors differ) and so need a texture of their own, else their one value (`constant`);
  // the alpha mode (MASK, with the first masked material's cutoff, where any material masks; BLEND
  // where every one blends; else OPAQUE), whether any material is double-sided, and the
  // extensions they share.
  struct Look {
    bool orm = false, occlusion = false, emissive = false;
    Pbr constant;
    AlphaMode alpha_mode = AlphaMode::kOpaque;
    float alpha_cutoff = 0.5f;
    bool double_sided = false;
    // The KHR_materials_* extensions every material has alike (same factors) and none with a
    // texture of its own (unlit, emissive strength, ior, ...): they hold for the whole surface.
    std::vector<std::pair<std::string, std::string>> extensions;
  };
  const Look& look() const { return look_; }

 private:
  SurfaceSource() = default;

  // What a primitive's normals and colours come from.
  struct Source {
    const Primitive* prim = nullptr;
    bool smooth = false;                   // NORMAL per vertex
    bool tangents = false;                 // TANGENT per vertex
    BaseColorSource base;                  // its material and base colour texture
    // A decoded texture of the material, with the UV set it reads (null image: none).
    struct Map {
      const Image* image = nullptr;
      Sampler sampler;
      const std::vector<Vec2>* uvs = nullptr;
    } normal, metallic_roughness, occlusion, emissive;
    float normal_scale = 1;
  };
  Look look_;
  std::vector<Source> sources_;
  TriangleMesh mesh_;                      // every primitive's triangles, indices rebased
  std::vector<uint32_t> source_of_;        // triangle -> its primitive (sources_)
  std::vector<uint32_t> local_;            // triangle -> its first index in that primitive
  std::unique_ptr<TriangleGrid> grid_;     // over mesh_
  double reach_ = 0, reach2_ = 0;
  bool along_normal_ = true;
};

}  // namespace lodsmith
