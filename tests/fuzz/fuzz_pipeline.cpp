// libFuzzer harness for the pipeline's algorithms on any geometry an importer lets through: the
// input bytes become one small textured triangle soup (finite positions on a coarse lattice, so
// coincident vertices, zero-area, repeated and non-manifold triangles, inconsistent winding and
// open borders all come up; sometimes doubled with every triangle reversed), which then runs
// through every LOD method (direct, voxel with open/close, meshopt), the material transfer of
// voxel LODs, the volumetric score and the texture bake (of the LOD, or of it with a vertex moved
// far outside the grid). Errors are fine; crashes, sanitizer reports, hangs and blown limits are
// not.
#include <cstdint>
#include <cstring>
#include <vector>

#include "core/scene.h"
#include "core/triangle_mesh.h"
#include "pipeline/lod_methods.h"
#include "texture/bake.h"
#include "texture/color_grid.h"
#include "volume/score.h"

namespace {

class Reader {
 public:
  Reader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  bool done() const { return pos_ >= size_; }
  uint8_t Byte() { return pos_ < size_ ? data_[pos_++] : 0; }

 private:
  const uint8_t* data_;
  size_t size_, pos_ = 0;
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 4) return 0;
  Reader in(data, size);
  using namespace lodsmith;
  // Header: vertex count, method, morphology, texture on/off.
  const size_t nv = 3 + in.Byte() % 61;
  const uint8_t method = in.Byte(), morph = in.Byte(), flags = in.Byte();
  Primitive p;
  p.name = "fuzz";
  for (size_t v = 0; v < nv; ++v) {
    // Coordinates on a 16-step lattice, sometimes squashed flat on one axis.
    Vec3 q;
    for (int k = 0; k < 3; ++k) q[k] = float(in.Byte() % 16) / 4.0f;
    if (flags & 1) q[2] = 0;
    p.positions.push_back(q);
    if (flags & 2) p.uv0.push_back({float(in.Byte()) / 255.0f, float(in.Byte()) / 255.0f});
    if ((flags & 2) && (flags & 16)) p.uv1.push_back({float(in.Byte()) / 255.0f, float(in.Byte()) / 255.0f});  // a second set
    if (flags & 128) p.colors.push_back({float(in.Byte()) / 255.0f, float(in.Byte()) / 255.0f, 1, 1});  // COLOR_0
    if (flags & 32) {  // normals and tangents, neither unit nor perpendicular, either sign
      auto component = [&] { return float(in.Byte()) / 127.5f - 1.0f; };
      p.normals.push_back({component(), component(), component()});
      p.tangents.push_back({component(), component(), component(), in.Byte() & 1 ? 1.0f : -1.0f});
    }
  }
  while (!in.done() && p.indices.size() < 3 * 256)
    for (int k = 0; k < 3; ++k) p.indices.push_back(uint32_t(in.Byte() % nv));
  p.indices.resize(p.indices.size() / 3 * 3);
  if (p.indices.empty()) return 0;
  // Sometimes every triangle again in the opposite order (a double-sided export), which the
  // voxelizer may count once (ReversedCopies::kAuto) and direct splits into two sheets.
  if (morph & 0x80)
    for (size_t i = 0, n = p.indices.size(); i < n; i += 3) {
      const uint32_t a = p.indices[i], b = p.indices[i + 1], c = p.indices[i + 2];
      p.indices.insert(p.indices.end(), {a, c, b});
    }

  Scene scene;
  if (flags & 2) {
    // A 4 x 4 checkerboard texture, so the colour grid and bake read real texels.
    Image img;
    img.width = img.height = 4;
    img.channels = 4;
    for (int i = 0; i < 16; ++i) {
      const uint8_t c = ((i / 4 + i % 4) % 2) ? 230 : 20;
      img.pixels.insert(img.pixels.end(), {c, uint8_t(255 - c), c, 255});
    }
    scene.images.push_back(std::move(img));
    scene.textures.push_back({0, -1});
    Material m;
    m.base_color.texture = 0;
    // The same texels as metallic-roughness and occlusion (on the second UV set where there is
    // one) and emission, so the bake's material maps read real texels too.
    m.metallic_roughness.texture = m.occlusion.texture = 0;
    m.metallic_roughness.uv_set = m.occlusion.uv_set = (flags & 16) ? 1 : 0;
    m.occlusion.scale = 0.5f;
    if (flags & 8) m.emissive.texture = 0, m.emissive_factor = {1, 0.5f, 0};
    if (flags & 4) m.alpha_mode = AlphaMode::kMask;
    scene.materials.push_back(m);
    p.material = 0;
  }
  scene.primitives.push_back(std::move(p));

  const size_t tris = scene.triangle_count();
  MethodOptions mo;
  mo.method = method % 3 == 0 ? LodMethod::kDirect : method % 3 == 1 ? LodMethod::kVoxel : LodMethod::kMeshopt;
  mo.voxel_grid = 8 + (method / 3) % 17;
  mo.open = morph & 3;
  mo.close = (morph >> 2) & 3;
  mo.threads = 1;
  mo.simplify.threads = 1;
  auto result = RunMethod(scene, {std::max<size_t>(1, tris / 2), std::max<size_t>(1, tris / 10)}, mo);
  if (!result.ok() || result->lods.empty()) return 0;
  Scene lod = LodScene(scene, result->lods[0], result->textured);
  if (lod.triangle_count() == 0) return 0;
  if (!result->textured && (flags & (2 | 128))) {
    // A voxel LOD takes the original's material and colours where it lies on them: every
    // triangle kept, in some primitive.
    auto source = SurfaceSource::Build(scene);
    if (source.ok() && LodScene(scene, result->lods[0], false, source->get()).triangle_count() != lod.triangle_count()) __builtin_trap();
  }

  // Sometimes a stray vertex far outside the original's grid (a broken candidate, as `score` and
  // `bake` accept from users): 1e4 to 3e38 away, where int64 and int conversions overflow.
  if (const int stray = (method / 51) % 5; stray > 0 && !lod.primitives.empty() && !lod.primitives[0].positions.empty()) {
    const float far = stray == 1 ? 1e4f : stray == 2 ? 3e7f : stray == 3 ? 1e20f : 3e38f;
    lod.primitives[0].positions[0] = {far, -far, 0.5f * far};
  }

  ScoreOptions so;
  so.grid = 16;
  so.threads = 1;
  (void)Score(FlattenScene(scene), FlattenScene(lod), so);

  if (flags & 2) {
    ColorGridOptions co;
    co.grid = 8 + (morph >> 4) % 9;
    co.threads = 1;
    auto colors = BuildColorGrid(scene, co);
    if (!colors.ok()) return 0;
    BakeOptions bo;
    bo.texture_size = 16 + 16 * ((flags >> 2) % 4);
    bo.threads = 1;
    bo.surface_colors = !(flags & 64);  // colours off the original's surface, or the grid's alone
    auto surface = SurfaceSource::Build(scene);  // the original's surface: a normal map too
    if (!surface.ok()) return 0;
    (void)BakeTexture(lod, *colors, bo, nullptr, surface->get());
  }
  return 0;
}
