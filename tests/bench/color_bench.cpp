// Colour quality of texture transfer (issue 5), and the bake's time and memory.
//
// For every textured asset: simplify (direct at 50/25/10%, and the voxel method at the same
// targets), then render the original and the LOD from the 14 comparison views (6 axes, 8
// diagonals; orthographic, unlit base colour, framed by the original's box) and report the PSNR
// over the pixels both cover and the silhouette IoU. Three LODs per target:
//   keep  - direct with the original's UVs and textures (the reference: geometry error only),
//   bake  - the same mesh with a fresh unwrap and a baked atlas (what --texture bake ships),
//   voxel - the voxel remesh simplified and baked (voxel LODs always bake);
// bake and voxel each with colours read off the original's surface (the default) and from the
// colour grid alone (--grid-colors, METHOD step 6 as written).
// Then untextured originals' voxel LODs: default material, transferred materials, baked.
// Then the bake's wall time and peak memory (VmHWM reset before each run) at 1024^2 and 2048^2.
//
// Usage: color_bench [view size, default 384] [colour grid, default 128] [atlas size, default 1024]
//                    [asset filter: substring of the path; "timing": only the bake timings; "none": no timings]
#include <malloc.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "io/import.h"
#include "pipeline/lod_methods.h"
#include "render/preview.h"
#include "simplify/simplify.h"
#include "texture/bake.h"
#include "texture/color_grid.h"
#include "texture/surface_source.h"

namespace lodsmith {
namespace {

struct Comparison {
  double psnr = 0, iou = 0, worst_view_psnr = 1e9;
};

// PSNR over the pixels both images cover (squared errors pooled over all views, 8-bit sRGB),
// silhouette IoU averaged over the views.
Comparison Compare(const Scene& original, const Scene& lod, int size) {
  double sq = 0;
  size_t both_px = 0;
  double iou_sum = 0;
  Comparison c;
  const auto views = ComparisonViews();
  for (const auto& dir : views) {
    ViewOptions vo;
    vo.width = vo.height = size;
    vo.direction = dir;
    vo.frame = original.bounds();
    const Image a = RenderView(original, vo), b = RenderView(lod, vo);
    size_t both = 0, either = 0;
    double view_sq = 0;
    for (size_t i = 0; i < a.pixels.size(); i += 4) {
      const bool ca = a.pixels[i + 3] != 0, cb = b.pixels[i + 3] != 0;
      either += ca || cb;
      if (!(ca && cb)) continue;
      ++both;
      for (int k = 0; k < 3; ++k) {
        const double d = double(a.pixels[i + k]) - b.pixels[i + k];
        view_sq += d * d;
      }
    }
    sq += view_sq;
    both_px += both;
    iou_sum += either ? double(both) / either : 1.0;
    if (both) c.worst_view_psnr = std::min(c.worst_view_psnr, 10 * std::log10(255.0 * 255.0 / std::max(view_sq / (3.0 * both), 1e-12)));
  }
  c.psnr = both_px ? 10 * std::log10(255.0 * 255.0 / std::max(sq / (3.0 * both_px), 1e-12)) : 0;
  c.iou = iou_sum / views.size();
  return c;
}

size_t ReadKb(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind(key, 0) == 0) return std::stoul(line.substr(std::string(key).size()));
  return 0;
}
// Free heap goes back to the system first, so the peak counts what the bake itself touches.
void ResetPeak() {
  malloc_trim(0);
  std::ofstream("/proc/self/clear_refs") << "5";
}

Scene Geometry(const Lod& lod) {
  Scene s;
  for (const Primitive& p : lod.primitives) {
    Primitive q;
    q.positions = p.positions;
    q.indices = p.indices;
    s.primitives.push_back(std::move(q));
  }
  return s;
}

int Run(int size, int color_grid, int atlas, const std::string& only) {
  const std::string data = LODSMITH_TEST_DATA, assimp = LODSMITH_ASSIMP_MODELS;
  const std::vector<std::string> assets = {data + "/ogre/jaiqua.obj", data + "/ogre/fish.obj", data + "/ogre/penguin.obj",
                                           assimp + "/OBJ/spider.obj", assimp + "/glTF2/BoxTextured-glTF-Binary/BoxTextured.glb"};
  const std::vector<double> ratios = {0.5, 0.25, 0.1};
  std::printf("views: 14 (6 axes, 8 diagonals), %d x %d, orthographic, unlit base colour; colour grid %d^3, atlas %d\n\n", size, size,
              color_grid, atlas);
  std::printf("| asset | ratio | triangles | keep PSNR | bake PSNR surface / grid | bake worst view | bake IoU | atlas use | voxel tris | voxel PSNR surface / grid | voxel IoU |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const std::string& path : assets) {
    if (only == "timing" || (only != "none" && path.find(only) == std::string::npos)) continue;
    auto original = ImportScene(path);
    if (!original.ok()) {
      std::fprintf(stderr, "%s: %s\n", path.c_str(), original.status().message().c_str());
      return 1;
    }
    ColorGridOptions co;
    co.grid = color_grid;
    auto grid = BuildColorGrid(*original, co);
    auto surface = SurfaceSource::Build(*original);
    if (!grid.ok() || !surface.ok()) return 1;
    const size_t tris = original->triangle_count();
    const auto targets = TargetsFromRatios(tris, ratios);
    MethodOptions direct;
    auto d = RunMethod(*original, targets, direct);
    MethodOptions voxel;
    voxel.method = LodMethod::kVoxel;
    voxel.voxel_grid = 128;
    voxel.close = 1;
    auto v = RunMethod(*original, targets, voxel);
    if (!d.ok() || !v.ok()) return 1;
    const std::string name = path.substr(path.find_last_of('/') + 1);
    for (size_t i = 0; i < ratios.size(); ++i) {
      const Lod& lod = d->lods[i];
      const Scene keep = LodScene(*original, lod, true);
      BakeStats stats;
      BakeOptions bo;
      bo.texture_size = atlas;
      bo.normal_map = false;  // unlit views: colours only
      auto baked = BakeTexture(Geometry(lod), *grid, bo, &stats, surface->get());
      auto vbaked = BakeTexture(Geometry(v->lods[i]), *grid, bo, nullptr, surface->get());
      auto gbaked = BakeTexture(Geometry(lod), *grid, bo), gvbaked = BakeTexture(Geometry(v->lods[i]), *grid, bo);
      if (!baked.ok() || !vbaked.ok() || !gbaked.ok() || !gvbaked.ok()) return 1;
      const Comparison ck = Compare(*original, keep, size), cb = Compare(*original, *baked, size), cv = Compare(*original, *vbaked, size);
      const Comparison gb = Compare(*original, *gbaked, size), gv = Compare(*original, *gvbaked, size);
      std::printf("| %s | %.2f | %zu | %.1f | %.1f / %.1f | %.1f | %.3f | %.3f | %zu | %.1f / %.1f | %.3f |\n", name.c_str(), ratios[i],
                  lod.triangles, ck.psnr, cb.psnr, gb.psnr, cb.worst_view_psnr, cb.iou, stats.atlas_use, v->lods[i].triangles, cv.psnr,
                  gv.psnr, cv.iou);
      std::fflush(stdout);
    }
  }
  // Untextured originals whose look is their materials (CAD, kitbashed props): a voxel LOD that
  // is not baked, in glTF's default material (as before material transfer) and in the original's
  // materials where it lies on them (TransferMaterials), against the same LOD baked.
  std::printf("\n| untextured asset | ratio | voxel tris | default material PSNR | materials PSNR | primitives | baked PSNR |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|\n");
  for (const std::string& path : {assimp + "/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb", assimp + "/OBJ/regr01.obj"}) {
    if (only == "timing" || (only != "none" && path.find(only) == std::string::npos)) continue;
    auto original = ImportScene(path);
    if (!original.ok()) return 1;
    auto grid = BuildColorGrid(*original);
    auto surface = SurfaceSource::Build(*original);
    if (!grid.ok() || !surface.ok()) return 1;
    MethodOptions voxel;
    voxel.method = LodMethod::kVoxel;
    voxel.voxel_grid = 128;
    voxel.close = 1;
    auto v = RunMethod(*original, TargetsFromRatios(original->triangle_count(), ratios), voxel);
    if (!v.ok()) return 1;
    for (size_t i = 0; i < ratios.size(); ++i) {
      const Scene plain = LodScene(*original, v->lods[i], false), lit = LodScene(*original, v->lods[i], false, surface->get());
      BakeOptions bo;
      bo.texture_size = atlas;
      bo.normal_map = false;
      auto baked = BakeTexture(Geometry(v->lods[i]), *grid, bo, nullptr, surface->get());
      if (!baked.ok()) return 1;
      std::printf("| %s | %.2f | %zu | %.1f | %.1f | %zu | %.1f |\n", path.substr(path.find_last_of('/') + 1).c_str(), ratios[i],
                  v->lods[i].triangles, Compare(*original, plain, size).psnr, Compare(*original, lit, size).psnr, lit.primitives.size(),
                  Compare(*original, *baked, size).psnr);
      std::fflush(stdout);
    }
  }
  if (only == "none") return 0;
  // Time and memory of the bake (colour grid excluded: it is built once per original).
  std::printf("\n| bake of | triangles | texture | charts | atlas use | packings | time (s) | peak memory above the inputs (MiB) |\n|---|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const std::string& path : {data + "/ogre/jaiqua.obj", assimp + "/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"}) {
    auto original = ImportScene(path);
    if (!original.ok()) return 1;
    auto grid = BuildColorGrid(*original);
    if (!grid.ok()) return 1;
    auto lods = Simplify(original->primitives, TargetsFromRatios(original->triangle_count(), {0.5}));
    if (!lods.ok()) return 1;
    const Scene geometry = Geometry((*lods)[0]);
    for (int texture : {1024, 2048}) {
      BakeOptions bo;
      bo.texture_size = texture;
      BakeStats stats;
      ResetPeak();
      const size_t before = ReadKb("VmRSS:");
      const auto t0 = std::chrono::steady_clock::now();
      auto baked = BakeTexture(geometry, *grid, bo, &stats);
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const size_t peak = ReadKb("VmHWM:");
      if (!baked.ok()) return 1;
      std::printf("| %s 50%% | %zu | %d x %d | %zu | %.3f | %d | %.2f | %.0f |\n", path.substr(path.find_last_of('/') + 1).c_str(),
                  (*lods)[0].triangles, stats.width, stats.height, stats.charts, stats.atlas_use, stats.packings, secs,
                  (double(peak) - double(before)) / 1024);
    }
  }
  return 0;
}

}  // namespace
}  // namespace lodsmith

int main(int argc, char** argv) {
  return lodsmith::Run(argc > 1 ? std::atoi(argv[1]) : 384, argc > 2 ? std::atoi(argv[2]) : 128, argc > 3 ? std::atoi(argv[3]) : 1024,
                       argc > 4 ? argv[4] : "");
}
