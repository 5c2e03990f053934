// lodsmith: the command-line client. Local commands call the pipeline library directly.
// Exit codes follow gltfpack / glTF-Transform: 0 success, 1 bad input or failed work, 2 usage error.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include "core/triangle_mesh.h"
#include "core/vertex_normals.h"
#include "io/export.h"
#include "io/image_io.h"
#include "io/import.h"
#include "metric/surface_distance.h"
#include "client/remote.h"
#include "client/sweep_command.h"
#include "pipeline/lod_methods.h"
#include "pipeline/sweep.h"
#include "skin/skin_transfer.h"
#include "texture/bake.h"
#include "texture/color_grid.h"
#include "texture/material_transfer.h"
#include "volume/remesh.h"
#include "volume/score.h"
#include "volume/voxelize.h"

namespace fs = std::filesystem;
using namespace lodsmith;

namespace {

constexpr int kExitOk = 0, kExitBadInput = 1, kExitUsage = 2;

int Fail(const Status& st) {
  std::fprintf(stderr, "lodsmith: %s\n", st.message().c_str());
  return kExitBadInput;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

void AddDracoFlags(CLI::App* cmd, ExportOptions& options) {
  DracoOptions& d = options.draco_options;
  cmd->add_flag("--no-draco", [&options](int64_t) { options.draco = false; },
                "Write plain (uncompressed) accessors instead of KHR_draco_mesh_compression");
  cmd->add_option("--draco-position-bits", d.position_bits, "Draco quantization bits for POSITION")
      ->check(CLI::Range(1, 30))->capture_default_str();
  cmd->add_option("--draco-normal-bits", d.normal_bits, "Draco quantization bits for NORMAL")
      ->check(CLI::Range(1, 30))->capture_default_str();
  cmd->add_option("--draco-texcoord-bits", d.texcoord_bits, "Draco quantization bits for TEXCOORD_0")
      ->check(CLI::Range(1, 30))->capture_default_str();
  cmd->add_option("--draco-color-bits", d.color_bits, "Draco quantization bits for COLOR_0")
      ->check(CLI::Range(1, 30))->capture_default_str();
  cmd->add_option("--draco-level", d.level, "Draco compression level, 0 = fastest .. 10 = smallest")
      ->check(CLI::Range(0, 10))->capture_default_str();
}

int RunInfo(const std::string& input, bool as_json) {
  const auto start = std::chrono::steady_clock::now();
  auto scene = ImportScene(input);
  if (!scene.ok()) return Fail(scene.status());
  const Scene& s = *scene;
  const Box box = s.bounds();
  nlohmann::json j;
  j["file"] = input;
  j["primitives"] = s.primitives.size();
  j["triangles"] = s.triangle_count();
  j["vertices"] = s.vertex_count();
  // World coordinates: the positions are relative to the scene's origin (far assets, Scene::origin).
  std::array<double, 3> lo{}, hi{};
  for (int k = 0; k < 3; ++k) lo[k] = s.origin[k] + box.min[k], hi[k] = s.origin[k] + box.max[k];
  j["bounds"] = {{"min", lo}, {"max", hi}};
  const bool far = s.origin != std::array<double, 3>{0, 0, 0};
  if (far) j["origin"] = s.origin;
  // The textures a material reads besides its base color.
  auto maps_of = [](const Material& m) {
    return std::array<std::pair<const TextureRef*, const char*>, 4>{
        {{&m.metallic_roughness, "metallic-roughness"}, {&m.normal, "normal"}, {&m.occlusion, "occlusion"}, {&m.emissive, "emissive"}}};
  };
  j["materials"] = nlohmann::json::array();
  for (const Material& m : s.materials) {
    nlohmann::json maps = nlohmann::json::array();
    for (const auto& [ref, what] : maps_of(m))
      if (ref->texture >= 0) maps.push_back({{"map", what}, {"texture", ref->texture}, {"uv_set", ref->uv_set}});
    nlohmann::json exts = nlohmann::json::array();
    for (const auto& [ext, text] : m.extensions) {
      nlohmann::json e = {{"name", ext}, {"textures", nlohmann::json::array()}};
      for (const Material::ExtensionTexture& t : m.extension_textures)
        if (t.extension == ext) e["textures"].push_back({{"map", t.key}, {"texture", t.ref.texture}, {"uv_set", t.ref.uv_set}});
      exts.push_back(e);
    }
    j["materials"].push_back({{"name", m.name}, {"base_color_factor", m.base_color_factor},
                              {"base_color_texture", m.base_color.texture}, {"maps", maps}, {"extensions", exts}});
  }
  j["textures"] = nlohmann::json::array();
  for (const Texture& t : s.textures) {
    nlohmann::json jt = {{"image", t.image}};
    if (t.image >= 0) {
      const Image& im = s.images[t.image];
      jt.update({{"name", im.name}, {"width", im.width}, {"height", im.height}, {"channels", im.channels}});
    }
    j["textures"].push_back(jt);
  }
  size_t skinned = 0;
  for (const Primitive& p : s.primitives) skinned += p.skin >= 0;
  j["skins"] = nlohmann::json::array();
  for (const Skin& sk : s.skins) j["skins"].push_back({{"name", sk.name}, {"joints", sk.joints.size()}});
  j["skinned_primitives"] = skinned;
  j["animations"] = nlohmann::json::array();
  for (const Animation& a : s.animations) j["animations"].push_back({{"name", a.name}, {"tracks", a.tracks.size()}});
  j["morph_sets"] = nlohmann::json::array();
  for (const MorphSet& m : s.morph_sets)
    j["morph_sets"].push_back({{"name", m.name}, {"targets", m.weights.size()}, {"target_names", m.target_names}});
  j["warnings"] = s.warnings;
  j["seconds"] = Seconds(start);
  if (as_json) {
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
    return kExitOk;
  }
  std::printf("%s\n", input.c_str());
  std::printf("  primitives %zu, triangles %zu, vertices %zu\n", s.primitives.size(), s.triangle_count(), s.vertex_count());
  std::printf(far ? "  bounds min (%.12g, %.12g, %.12g) max (%.12g, %.12g, %.12g)\n" : "  bounds min (%g, %g, %g) max (%g, %g, %g)\n", lo[0],
              lo[1], lo[2], hi[0], hi[1], hi[2]);
  if (far)
    std::printf("  origin (%.17g, %.17g, %.17g): far from zero for its size, so positions are kept relative to it\n", s.origin[0],
                s.origin[1], s.origin[2]);
  for (size_t i = 0; i < s.primitives.size(); ++i) {
    const Primitive& p = s.primitives[i];
    std::printf("  primitive %zu '%s': %zu triangles, %zu vertices%s%s%s%s%s%s%s, material %d\n", i, p.name.c_str(),
                p.triangle_count(), p.vertex_count(), p.normals.empty() ? "" : ", normals", p.uv0.empty() ? "" : ", uv",
                p.uv1.empty() ? "" : ", uv1", p.colors.empty() ? "" : ", colors", p.tangents.empty() ? "" : ", tangents",
                p.skin < 0 ? "" : (", skin " + std::to_string(p.skin)).c_str(),
                p.targets.empty() ? "" : (", " + std::to_string(p.targets.size()) + " morph targets").c_str(), p.material);
    if (i == 19 && s.primitives.size() > 21) {
      std::printf("  ... %zu more primitives\n", s.primitives.size() - 20);
      break;
    }
  }
  for (size_t i = 0; i < s.materials.size(); ++i) {
    const Material& m = s.materials[i];
    // Every texture the material reads, and the UV set of those on the second one.
    std::string maps;
    for (const auto& [ref, what] : maps_of(m))
      if (ref->texture >= 0)
        maps += ", " + std::string(what) + " texture " + std::to_string(ref->texture) + (ref->uv_set ? " (uv1)" : "");
    // The KHR_materials_* it carries, each with its textures.
    for (const auto& [ext, text] : m.extensions) {
      std::string tex;
      for (const Material::ExtensionTexture& t : m.extension_textures)
        if (t.extension == ext)
          tex += (tex.empty() ? " (" : ", ") + t.key + " " + std::to_string(t.ref.texture) + (t.ref.uv_set ? " uv1" : "");
      maps += ", " + ext + (tex.empty() ? "" : tex + ")");
    }
    std::printf("  material %zu '%s': base color (%g, %g, %g, %g)%s%s\n", i, m.name.c_str(), m.base_color_factor[0],
                m.base_color_factor[1], m.base_color_factor[2], m.base_color_factor[3],
                m.base_color.texture >= 0 ? (", texture " + std::to_string(m.base_color.texture)).c_str() : "", maps.c_str());
  }
  for (size_t i = 0; i < s.textures.size(); ++i) {
    const Texture& t = s.textures[i];
    if (t.image < 0) continue;
    const Image& im = s.images[t.image];
    std::printf("  texture %zu: '%s' %dx%d, %d channels\n", i, im.name.c_str(), im.width, im.height, im.channels);
  }
  for (size_t i = 0; i < s.skins.size(); ++i)
    std::printf("  skin %zu '%s': %zu joints\n", i, s.skins[i].name.c_str(), s.skins[i].joints.size());
  for (size_t i = 0; i < s.animations.size(); ++i)
    std::printf("  animation %zu '%s': %zu tracks\n", i, s.animations[i].name.c_str(), s.animations[i].tracks.size());
  for (size_t i = 0; i < s.morph_sets.size(); ++i) {
    std::string names;
    for (const std::string& n : s.morph_sets[i].target_names) names += (names.empty() ? ": " : ", ") + n;
    std::printf("  morph set %zu '%s': %zu targets%s\n", i, s.morph_sets[i].name.c_str(), s.morph_sets[i].weights.size(), names.c_str());
  }
  for (const std::string& w : s.warnings) std::printf("  warning: %s\n", w.c_str());
  return kExitOk;
}

void PrintWarning(const std::string& input, const std::string& w) {
  std::fprintf(stderr, "lodsmith: %s: warning: %s\n", input.c_str(), w.c_str());
}

// The importer's warnings (textures dropped, skins, degenerate triangles, ...) on stderr.
void PrintImportWarnings(const std::string& input, const Scene& s) {
  for (const std::string& w : s.warnings) PrintWarning(input, w);
}

int RunConvert(const std::string& input, const std::string& output, const ExportOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  auto scene = ImportScene(input);
  if (!scene.ok()) return Fail(scene.status());
  PrintImportWarnings(input, *scene);
  auto glb = ExportGlb(*scene, options.Named(AssetName(input)));
  if (!glb.ok()) return Fail(glb.status().WithContext(output));
  Status st = WriteFileBytes(output, *glb);
  if (!st.ok()) return Fail(st);
  std::error_code ec;
  const auto in_size = fs::file_size(input, ec);
  std::printf("%s -> %s: %zu triangles, %zu vertices, %ju -> %zu bytes%s, %.3f s\n", input.c_str(), output.c_str(),
              scene->triangle_count(), scene->vertex_count(), uintmax_t(ec ? 0 : in_size), glb->size(),
              options.draco ? " (Draco)" : "", Seconds(start));
  return kExitOk;
}

// The file's geometry, relative to `frame` when given (so a candidate shares its original's
// frame), else to its own origin, which `origin` receives.
StatusOr<TriangleMesh> LoadGeometry(const std::string& path, std::array<double, 3>* origin,
                                    const std::array<double, 3>* frame = nullptr) {
  ImportOptions options;
  options.decode_images = false;
  auto scene = ImportScene(path, options);
  if (!scene.ok()) return scene.status();
  PrintImportWarnings(path, *scene);
  if (frame) MoveToOrigin(*scene, *frame);
  if (origin) *origin = scene->origin;
  return FlattenScene(*scene);
}

// The Nooruddin-Turk front half: voxelize, open/close, marching cubes on the exact hits.
int RunVoxelize(const std::string& input, const std::string& output, int grid_n, double open_d, double close_d,
                const ExportOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  // Images too: a texture's mean colours its material (TransferMaterials). A repair tool must
  // not fail on a broken texture, though: then the geometry alone, said so.
  auto scene = ImportScene(input);
  if (!scene.ok()) {
    ImportOptions geometry;
    geometry.decode_images = false;
    auto plain = ImportScene(input, geometry);
    if (!plain.ok()) return Fail(scene.status());
    PrintWarning(input, "textures not read (" + scene.status().message() + "): the remesh's materials are their factors alone");
    scene = std::move(plain);
  }
  PrintImportWarnings(input, *scene);
  TriangleMesh flat = FlattenScene(*scene);
  if (const std::string w = StrayVerticesNote(flat, "--grid"); !w.empty()) PrintWarning(input, w);
  auto remesher = VoxelRemesher::Create(std::move(flat), grid_n);
  if (!remesher.ok()) return Fail(remesher.status().WithContext(input));
  uint64_t filled = 0;
  auto mc = remesher->Remesh(open_d, close_d, &filled);
  if (!mc.ok()) return Fail(mc.status());
  if (mc->indices.empty()) return Fail(InvalidArgument(input + ": the voxelized solid is empty (is the mesh closed?)"));
  const VoxelizeResult& vox = remesher->voxels();
  if (vox.reversed_copies_skipped)
    PrintWarning(input, std::to_string(vox.reversed_copies) +
                            " triangles are reversed copies of others (a closed shell exported double-sided): voxelized on one "
                            "copy of each face, so the remesh is one-sided");
  const size_t tris = mc->triangle_count();
  Scene remesh = SceneFromMesh(std::move(mc).value());
  remesh.origin = scene->origin;
  remesh.primitives[0] = WithVertexNormals(remesh.primitives[0]);  // shaded smooth, not flat
  if (HasMaterialsToTransfer(*scene)) {  // the original's materials where the remesh lies on them
    auto source = SurfaceSource::Build(*scene);
    if (!source.ok()) return Fail(source.status().WithContext(input));
    Scene lit;
    TransferMaterials(*scene, **source, remesh.primitives[0], lit);
    remesh = std::move(lit);
  }
  const size_t verts = remesh.vertex_count();
  auto glb = ExportGlb(remesh, options.Named(AssetName(input)));
  if (!glb.ok()) return Fail(glb.status().WithContext(output));
  Status st = WriteFileBytes(output, *glb);
  if (!st.ok()) return Fail(st);
  std::printf("%s -> %s: grid %d^3, open %g, close %g, %llu voxels filled, %llu of %llu rays discarded, "
              "%zu triangles, %zu vertices, %.3f s\n",
              input.c_str(), output.c_str(), grid_n, open_d, close_d, (unsigned long long)filled,
              (unsigned long long)vox.rays_discarded, (unsigned long long)vox.rays, tris, verts, Seconds(start));
  return kExitOk;
}

// `surface_samples` > 0: also the symmetric surface distance (Hausdorff and mean), the measure
// for originals the volumetric score cannot rank (open surfaces, cards).
int RunScore(const std::string& original, const std::string& candidate, int grid_n, size_t surface_samples, bool as_json) {
  const auto start = std::chrono::steady_clock::now();
  std::array<double, 3> frame{};
  auto a = LoadGeometry(original, &frame);
  if (!a.ok()) return Fail(a.status());
  auto b = LoadGeometry(candidate, nullptr, &frame);
  if (!b.ok()) return Fail(b.status());
  ScoreOptions options;
  options.grid = grid_n;
  auto ref = MakeScoreReference(*a, options);
  if (!ref.ok()) return Fail(ref.status().WithContext(original));
  if (const std::string w = ScoreReferenceWarning(ref->filled, ref->rays_hit, ref->rays_discarded); !w.empty())
    PrintWarning(original, w + (surface_samples ? "" : " (--surface measures the surface distance)"));
  if (ref->reversed_copies) PrintWarning(original, ReversedCopiesNote(ref->reversed_copies));
  if (const std::string w = StrayVerticesNote(*a, "--grid"); !w.empty()) PrintWarning(original, w);
  auto r = ScoreAgainst(*ref, *b, options);
  if (!r.ok()) return Fail(r.status().WithContext(original));
  std::optional<SurfaceDistance> d;
  if (surface_samples) {
    SurfaceDistanceOptions so;
    so.samples = surface_samples;
    auto m = MeasureSurfaceDistance(*a, *b, so);
    if (!m.ok()) return Fail(m.status().WithContext(candidate));
    d = *m;
  }
  const double secs = Seconds(start);
  if (as_json) {
    nlohmann::json j = {{"score", r->score},
                        {"grid", r->grid},
                        {"both", r->both},
                        {"only_original", r->only_a},
                        {"only_candidate", r->only_b},
                        {"rays_hit_original", r->rays_hit_a},
                        {"rays_hit_candidate", r->rays_hit_b},
                        {"rays_discarded_original", r->rays_discarded_a},
                        {"rays_discarded_candidate", r->rays_discarded_b},
                        {"reversed_copies_skipped", ref->reversed_copies},
                        {"seconds", secs}};
    if (d) {
      const double diag = d->diagonal > 0 ? d->diagonal : 1;
      j["surface"] = {{"hausdorff", d->hausdorff}, {"mean", d->mean}, {"hausdorff_of_diagonal", d->hausdorff / diag},
                      {"mean_of_diagonal", d->mean / diag}, {"original_to_candidate_max", d->a_to_b_max},
                      {"candidate_to_original_max", d->b_to_a_max}};
    }
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  } else {
    std::printf("grid %d^3: %llu voxels in both, %llu only in %s, %llu only in %s; rays discarded %llu / %llu; %.3f s\n",
                r->grid, (unsigned long long)r->both, (unsigned long long)r->only_a, original.c_str(),
                (unsigned long long)r->only_b, candidate.c_str(), (unsigned long long)r->rays_discarded_a,
                (unsigned long long)r->rays_discarded_b, secs);
    if (d) {
      const double diag = d->diagonal > 0 ? d->diagonal : 1;
      std::printf("surface distance: Hausdorff %.6g (%.3g%% of the diagonal; original -> candidate %.6g, candidate -> original %.6g), mean %.6g (%.3g%%)\n",
                  d->hausdorff, 100 * d->hausdorff / diag, d->a_to_b_max, d->b_to_a_max, d->mean, 100 * d->mean / diag);
    }
    std::printf("%.6f\n", r->score);
  }
  return kExitOk;
}

// How `bake` and `simplify --texture bake` bake: atlas size, colour grid, the atlas's encoding.
struct BakeSettings {
  int texture_size = 1024, color_grid = 128;
  std::string format = "png";  // png | jpeg
  bool normal_map = true;      // and a normal map of the original's shading normals
  bool grid_colors = false;    // colours from the colour grid alone, not the original's surface
};

// What `bake` and `simplify --texture bake` bake from: the original's colour grid, and its
// surface (colours and shading normals) unless both --grid-colors and --no-normal-map.
struct BakeGrids {
  ColorGrid colors;
  std::unique_ptr<SurfaceSource> surface;  // refers to the original
};

StatusOr<BakeGrids> BuildBakeGrids(const Scene& original, const BakeSettings& settings) {
  ColorGridOptions co;
  co.grid = settings.color_grid;
  BakeGrids g;
  ASSIGN_OR_RETURN(g.colors, BuildColorGrid(original, co));
  ASSIGN_OR_RETURN(g.surface, SurfaceSource::Build(original));  // colours, normals, material maps
  return g;
}

StatusOr<Scene> BakeOnto(const BakeGrids& grids, const Scene& lod, const BakeSettings& settings, BakeStats* stats = nullptr) {
  BakeOptions bo;
  bo.texture_size = settings.texture_size;
  bo.normal_map = settings.normal_map;
  bo.surface_colors = !settings.grid_colors;
  ASSIGN_OR_RETURN(Scene baked, BakeTexture(lod, grids.colors, bo, stats, grids.surface.get()));  // reads the geometry only
  TransferSkin(lod, baked);  // a skinned LOD's influences at the same positions
  if (settings.format == "jpeg") RETURN_IF_ERROR(EncodeNewImages(&baked, ImageFormat::kJpeg));
  return baked;
}

int RunBake(const std::string& original, const std::string& simplified, const std::string& output, const BakeSettings& settings,
            const ExportOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  auto src = ImportScene(original);
  if (!src.ok()) return Fail(src.status());
  PrintImportWarnings(original, *src);
  ImportOptions io;
  io.decode_images = false;
  auto dst = ImportScene(simplified, io);
  if (!dst.ok()) return Fail(dst.status());
  PrintImportWarnings(simplified, *dst);
  MoveToOrigin(*dst, src->origin);  // one frame for both (each far asset has its own origin)
  auto grid = BuildBakeGrids(*src, settings);
  if (!grid.ok()) return Fail(grid.status().WithContext(original));
  BakeStats stats;
  auto baked = BakeOnto(*grid, *dst, settings, &stats);
  if (!baked.ok()) return Fail(baked.status().WithContext(simplified));
  // A static mesh made of a skinned original (by another tool, or `voxelize`) is skinned from it,
  // as every LOD method's output is.
  const bool skin_from_original = dst->skins.empty() && !src->skins.empty();
  if (skin_from_original) TransferSkin(*src, *baked);
  auto glb = ExportGlb(*baked, options.Named(AssetName(simplified)));
  if (!glb.ok()) return Fail(glb.status().WithContext(output));
  if (Status st = WriteFileBytes(output, *glb); !st.ok()) return Fail(st);
  std::vector<std::string> baked_maps = {"colours"};
  if (settings.normal_map) baked_maps.push_back("normals");
  if (stats.orm) baked_maps.push_back("occlusion-roughness-metallic");
  if (stats.emissive) baked_maps.push_back("emission");
  std::string maps;
  for (size_t i = 1; i < baked_maps.size(); ++i) maps += (i + 1 == baked_maps.size() ? " and " : ", ") + baked_maps[i];
  std::printf("%s -> %s: colours%s of %s baked into a %dx%d atlas (%zu charts, %.0f%% of its texels used; colours %s %d^3)%s, %zu triangles, %.3f s\n",
              simplified.c_str(), output.c_str(), maps.c_str(), original.c_str(), stats.width, stats.height,
              stats.charts, 100 * stats.atlas_use, settings.grid_colors ? "from the colour grid" : "read off its surface, where out of reach from the colour grid",
              settings.color_grid, skin_from_original ? ", skinned from the original" : "", baked->triangle_count(), Seconds(start));
  return kExitOk;
}

// OUT.glb for one target; OUT-lod1.glb, OUT-lod2.glb, ... for several.
std::string LodPath(const std::string& output, size_t i, size_t count) {
  if (count == 1) return output;
  fs::path p(output);
  const std::string stem = p.stem().string(), ext = p.has_extension() ? p.extension().string() : ".glb";
  return (p.parent_path() / (stem + "-lod" + std::to_string(i + 1) + ext)).string();
}

int RunSimplify(const std::string& input, const std::string& output, const std::vector<double>& ratios,
                const std::vector<size_t>& counts, const MethodOptions& method, bool as_json, const ExportOptions& options,
                bool bake, const BakeSettings& settings) {
  const auto start = std::chrono::steady_clock::now();
  auto scene = ImportScene(input);
  if (!scene.ok()) return Fail(scene.status());
  PrintImportWarnings(input, *scene);
  const size_t original = scene->triangle_count();
  if (original == 0) return Fail(InvalidArgument(input + ": no triangles to simplify"));
  std::vector<size_t> targets = counts.empty() ? TargetsFromRatios(original, ratios) : counts;
  auto run = RunMethod(*scene, targets, method);
  if (!run.ok()) return Fail(run.status().WithContext(input));
  std::optional<BakeGrids> grid;
  if (bake) {
    auto g = BuildBakeGrids(*scene, settings);
    if (!g.ok()) return Fail(g.status().WithContext(input));
    grid = std::move(*g);
  }
  // A voxel LOD that is not baked takes the original's materials where it lies on them.
  std::unique_ptr<SurfaceSource> surface;
  if (!grid && !run->textured && HasMaterialsToTransfer(*scene)) {
    auto s = SurfaceSource::Build(*scene);
    if (!s.ok()) return Fail(s.status().WithContext(input));
    surface = std::move(*s);
  }
  const double seconds = Seconds(start);
  nlohmann::json lods = nlohmann::json::array();
  for (size_t i = 0; i < run->lods.size(); ++i) {
    const Lod& lod = run->lods[i];
    const std::string path = LodPath(output, i, run->lods.size());
    Scene out = LodScene(*scene, lod, run->textured, surface.get());
    if (grid) {
      auto baked = BakeOnto(*grid, out, settings);
      if (!baked.ok()) return Fail(baked.status().WithContext(path));
      out = std::move(*baked);
    }
    auto glb = ExportGlb(out, options.Named(AssetName(input) + "_LOD" + std::to_string(i + 1)));
    if (!glb.ok()) return Fail(glb.status().WithContext(path));
    Status st = WriteFileBytes(path, *glb);
    if (!st.ok()) return Fail(st);
    lods.push_back({{"file", path}, {"target_triangles", lod.target_triangles}, {"triangles", lod.triangles},
                    {"vertices", out.vertex_count()}, {"error", lod.error}, {"bytes", glb->size()}});
    if (!as_json)
      std::printf("%s: %zu triangles (target %zu), %zu vertices, error %.6g, %zu bytes\n", path.c_str(), lod.triangles,
                  lod.target_triangles, out.vertex_count(), lod.error, glb->size());
  }
  // A LOD above its target says why: the simplifier found no collapse left that it may make.
  std::vector<std::string> warnings = scene->warnings;
  std::string why;
  if (method.method == LodMethod::kMeshopt) {
    why = "meshoptimizer found no further collapse (it keeps UV seams, open borders and normal creases in place)";
  } else {
    const SimplifyStats& st = run->stats;
    why = std::string(method.simplify.max_error >= 0 ? "the next collapse would exceed --max-error, or " : "") +
          "no collapse is left that keeps the topology, UV seams, open borders and non-manifold vertices in place (of " +
          std::to_string(st.vertices) + " vertices " + std::to_string(st.seam) + " on seams, " + std::to_string(st.border) +
          " on open borders, " + std::to_string(st.locked) + " locked)";
  }
  if (method.method != LodMethod::kVoxel) why += "; --method voxel (with --texture bake for textures) reaches lower counts";
  for (size_t i = 0; i < run->lods.size(); ++i) {
    const Lod& lod = run->lods[i];
    if (lod.triangles <= lod.target_triangles) continue;
    std::string w = "LOD " + std::to_string(i + 1) + ": " + std::to_string(lod.triangles) + " triangles, above its target of " +
                    std::to_string(lod.target_triangles) + ": " + why;
    if (!as_json) PrintWarning(input, w);
    warnings.push_back(std::move(w));
  }
  if (as_json) {
    nlohmann::json j = {{"input", input}, {"method", MethodName(method.method)}, {"input_triangles", original},
                        {"source_triangles", run->source_triangles}, {"lods", lods}, {"seconds", seconds},
                        {"warnings", warnings},
                        {"simplifier", {{"vertices", run->stats.vertices}, {"wedges", run->stats.wedges},
                                        {"free", run->stats.free}, {"border", run->stats.border},
                                        {"seam", run->stats.seam}, {"locked", run->stats.locked},
                                        {"collapses", run->stats.collapses}, {"rejected", run->stats.rejected},
                                        {"dropped_triangles", run->stats.dropped_triangles}, {"repeated_triangles", run->stats.repeated_triangles},
                                        {"back_triangles", run->stats.back_triangles}, {"hubs", run->stats.hubs},
                                        {"parts", run->stats.parts}, {"parts_removed", run->stats.parts_removed},
                                        {"heap_pushes", run->stats.heap_pushes}, {"stale_pops", run->stats.stale_pops},
                                        {"requeued", run->stats.requeued}, {"reused", run->stats.reused},
                                        {"partitioned_phases", run->stats.partitioned_phases},
                                        {"renumbered_vertices", run->stats.renumbered_vertices},
                                        {"renumbered_triangles", run->stats.renumbered_triangles}}}};
    std::cout << j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << "\n";
  } else {
    std::printf("%s: %s, %zu triangles in, %.3f s\n", input.c_str(), MethodName(method.method), original, seconds);
  }
  return kExitOk;
}

// The sweep's spec flags, shared by `sweep` (local) and `submit` (the service).
void AddSweepFlags(CLI::App* cmd, SweepFlags& f) {
  cmd->add_option("--spec", f.spec_file, "lodsmith.v1.SweepSpec as JSON (flags override it)");
  cmd->add_option("--lods", f.lods,
                  "LOD budgets: triangle ratios up to 1, or triangle counts (whole numbers above 1), e.g. 0.5,20000,5000 "
                  "(default 0.5,0.25,0.1)")
      ->delimiter(',')
      ->check(CLI::Validator(
          [](std::string& s) -> std::string {
            double v = 0;
            if (!CLI::detail::lexical_cast(s, v) || !std::isfinite(v) || v <= 0)
              return "a LOD budget is a ratio in (0, 1] or a triangle count above 1, not '" + s + "'";
            if (v > 1 && (v != std::floor(v) || v > 1e12))
              return "a triangle count is a whole number up to 10^12, not '" + s + "'";
            return {};
          },
          "RATIO|COUNT"));
  cmd->add_option("--methods", f.methods, "direct,voxel,meshopt (default all)")->delimiter(',');
  cmd->add_option("--open", f.open, "voxel: opening distances, e.g. 0,1,2,3")->delimiter(',');
  cmd->add_option("--close", f.close, "voxel: closing distances, e.g. 0,1,2,3")->delimiter(',');
  cmd->add_option("--voxel-grid", f.voxel_grid, "voxel: grid N^3 (default 128)");
  cmd->add_option("--score-grid", f.score_grid, "scoring grid N^3 (default 256)");
  cmd->add_option("--curve", f.curve, "extra targets per setting from 1% to 100%, scored for the report")
      ->each([&f](const std::string&) { f.curve_set = true; });
  cmd->add_option("--select", f.select, "highest (score at the budget) | fewest (triangles reaching --min-score)")
      ->check(CLI::IsMember({"highest", "fewest"}));
  cmd->add_option("--min-score", f.min_score, "with --select fewest: the score each LOD must reach")->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--max-distance", f.max_distance, "with --select fewest: the largest Hausdorff distance each LOD may have from the original, as a fraction of its box diagonal")
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--rank-by", f.rank_by, "auto (the volumetric score, or the mean surface distance when the original has no closed volume to score) | volume | surface")
      ->check(CLI::IsMember({"auto", "volume", "surface"}));
  cmd->add_flag("--surface-metric", f.surface_metric, "Also measure each candidate's symmetric Hausdorff and mean surface distance");
  cmd->add_option("--search", f.search, "full (every setting) | adaptive (a cheap first pass picks the settings worth the full run)")
      ->check(CLI::IsMember({"full", "adaptive"}));
  cmd->add_option("--texture", f.texture, "auto (direct/meshopt LODs keep the original's textures, voxel LODs are baked) | bake (every LOD baked) | none (voxel LODs untextured)")
      ->check(CLI::IsMember({"auto", "none", "bake"}));
  cmd->add_option("--texture-size", f.texture_size, "Baked atlases: width, and largest height (default 1024)")->check(CLI::Range(16, 8192));
  cmd->add_option("--color-grid", f.color_grid, "Baking: colour grid N^3 (default 128)")->check(CLI::Range(8, 512));
  cmd->add_option("--texture-format", f.texture_format, "Baked atlases: png (default) | jpeg")->check(CLI::IsMember({"png", "jpeg"}));
  cmd->add_flag("--no-normal-map", f.no_normal_map, "Baked LODs: colours only, no normal map of the original's shading");
  cmd->add_flag("--grid-colors", f.grid_colors,
                "Baked LODs: colours from the colour grid alone (METHOD step 6), not read off the original's surface");
  cmd->add_flag("--keep-parts", f.keep_parts, "direct, voxel: never remove a connected part whole");
  cmd->add_flag("--lock-border", f.lock_border, "direct, meshopt: never move open-border vertices (tiles, modular pieces)");
  cmd->add_option("--skin-weight", f.skin_weight, "direct, voxel, skinned assets: weight of the joint weights a collapse joins (0: ignore skinning)")
      ->check(CLI::Range(0.0, 1e6));
  cmd->add_option("--morph-weight", f.morph_weight,
                  "direct, voxel, morphed assets: weight of the morph displacements a collapse joins (0: ignore morph targets)")
      ->check(CLI::Range(0.0, 1e6));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lodsmith: level-of-detail meshes for game assets, chosen by volumetric comparison"};
  app.set_version_flag("--version", std::string("lodsmith ") + "0.1.0");
  app.require_subcommand(1);

  std::string input, output;
  bool as_json = false;
  ExportOptions export_options;

  auto* info = app.add_subcommand("info", "Print meshes, primitives, triangles, vertices, bounds, materials and textures");
  info->add_option("FILE", input, "Asset to read (.glb, .gltf, .obj)")->required();
  info->add_flag("--json", as_json, "Print one JSON object instead of text");

  auto* convert = app.add_subcommand("convert", "Convert an asset to a (Draco-compressed) GLB");
  convert->add_option("IN", input, "Asset to read (.glb, .gltf, .obj)")->required();
  convert->add_option("-o,--output", output, "GLB file to write")->required();
  AddDracoFlags(convert, export_options);

  int grid_n = 128;
  double open_d = 0, close_d = 0;
  auto* voxelize = app.add_subcommand("voxelize", "Remesh through a voxel grid (voxelize, open/close, marching cubes)");
  voxelize->add_option("IN", input, "Asset to read")->required();
  voxelize->add_option("-o,--output", output, "GLB file to write")->required();
  voxelize->add_option("--grid", grid_n, "Voxels along the longest side (N of N^3)")->check(CLI::Range(2, kMaxGrid))->capture_default_str();
  voxelize->add_option("--open", open_d, "Opening distance in voxels (removes details thinner than ~2d)")->check(CLI::Range(0.0, 64.0))->capture_default_str();
  voxelize->add_option("--close", close_d, "Closing distance in voxels (fills holes and gaps narrower than ~2d)")->check(CLI::Range(0.0, 64.0))->capture_default_str();
  AddDracoFlags(voxelize, export_options);

  std::string candidate;
  int score_grid = 256;
  auto* score = app.add_subcommand("score", "Volumetric score (Jaccard index of the solids) of CANDIDATE against ORIGINAL; the last line printed is the score");
  score->add_option("ORIGINAL", input, "Reference asset (its box defines the grid)")->required();
  score->add_option("CANDIDATE", candidate, "Asset to score")->required();
  score->add_option("--grid", score_grid, "Voxels along the longest side of the original")->check(CLI::Range(2, kMaxGrid))->capture_default_str();
  score->add_flag("--json", as_json, "Print one JSON object with the score, grid, counts, discarded rays and time");
  bool score_surface = false;
  size_t score_surface_samples = kDefaultSurfaceSamples;
  score->add_flag("--surface", score_surface, "Also measure the symmetric surface distance (Hausdorff and mean), for originals the volumetric score cannot rank");
  score->add_option("--surface-samples", score_surface_samples, "Sample points per surface for --surface")->check(CLI::Range(size_t(1), size_t(10000000)))->capture_default_str();

  std::vector<double> ratios;
  std::vector<size_t> counts;
  std::string method_name = "direct";
  MethodOptions method;
  auto* simplify = app.add_subcommand("simplify", "Simplify to one or several LODs (one progressive run for all targets)");
  simplify->add_option("IN", input, "Asset to read")->required();
  simplify->add_option("-o,--output", output, "GLB to write; with several targets OUT-lod1.glb, OUT-lod2.glb, ...")->required();
  auto* ratio_opt = simplify->add_option("--ratio", ratios, "Triangle ratios of the input, comma separated (0.5,0.25,0.1)")
                        ->delimiter(',')->check(CLI::Range(0.0, 1.0));
  auto* count_opt = simplify->add_option("--triangles", counts, "Triangle counts, comma separated")->delimiter(',')->check(CLI::PositiveNumber);
  ratio_opt->excludes(count_opt);
  simplify->add_option("--method", method_name, "direct | voxel | meshopt")->check(CLI::IsMember({"direct", "voxel", "meshopt"}))->capture_default_str();
  simplify->add_option("--voxel-grid", method.voxel_grid, "voxel: grid N^3")->check(CLI::Range(8, kMaxGrid))->capture_default_str();
  simplify->add_option("--open", method.open, "voxel: opening distance in voxels")->check(CLI::Range(0.0, 64.0))->capture_default_str();
  simplify->add_option("--close", method.close, "voxel: closing distance in voxels")->check(CLI::Range(0.0, 64.0))->capture_default_str();
  simplify->add_option("--max-error", method.simplify.max_error, "Stop before exceeding this object-space error (direct, voxel)");
  simplify->add_option("--uv-weight", method.simplify.uv_weight, "Attribute weight of TEXCOORD_0")->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--normal-weight", method.simplify.normal_weight, "Attribute weight of normals")->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--color-weight", method.simplify.color_weight, "Attribute weight of COLOR_0")->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--boundary-weight", method.simplify.boundary_weight, "Weight of the planes that hold borders and seams in place")->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--volume-weight", method.simplify.volume_weight, "Weight of the volume a collapse changes")->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--skin-weight", method.simplify.skin_weight,
                       "Skinned meshes: weight of the joint weights a collapse joins (0: ignore skinning; direct, voxel)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--morph-weight", method.simplify.morph_weight,
                       "Morphed meshes: weight of the morph displacements a collapse joins (0: ignore morph targets; direct, voxel)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  simplify->add_option("--crease-angle", method.simplify.crease_angle_degrees, "Normals further apart than this (degrees) are hard edges and kept")->check(CLI::Range(0.0, 180.0))->capture_default_str();
  simplify->add_flag("--lock-border", method.simplify.lock_border, "Never move open-border vertices (direct, meshopt)");
  simplify->add_flag("--keep-parts", [&](int64_t) { method.simplify.remove_parts = false; },
                     "Never remove a connected part whole (by default a small part goes when that is the cheapest step)");
  simplify->add_option("--partition-triangles", method.simplify.partition_triangles, "Meshes of this many triangles or more are collapsed slab by slab in parallel phases (0: one queue)")->capture_default_str();
  simplify->add_option("--threads", method.simplify.threads, "Threads (0: all cores); the LODs are the same on any count")->capture_default_str();
  simplify->add_option("--slab-triangles", method.simplify.slab_triangles, "Partitioned phases: the least triangles per slab (they go on while two slabs' worth remain)")->capture_default_str();
  std::string texture_mode = "keep";
  BakeSettings bake_settings;
  simplify->add_option("--texture", texture_mode, "keep (direct/meshopt keep the original's UVs; voxel is untextured) | bake (every LOD gets a baked texture)")
      ->check(CLI::IsMember({"keep", "bake"}))->capture_default_str();
  simplify->add_option("--texture-size", bake_settings.texture_size, "--texture bake: atlas width (its height: what the charts need, at most this)")->check(CLI::Range(16, 8192))->capture_default_str();
  simplify->add_option("--color-grid", bake_settings.color_grid, "--texture bake: colour grid N^3")->check(CLI::Range(8, 512))->capture_default_str();
  simplify->add_option("--texture-format", bake_settings.format, "--texture bake: atlas encoding, png | jpeg")->check(CLI::IsMember({"png", "jpeg"}))->capture_default_str();
  simplify->add_flag("--no-normal-map", [&](int64_t) { bake_settings.normal_map = false; }, "--texture bake: colours only, no normal map of the original's shading");
  simplify->add_flag("--grid-colors", [&](int64_t) { bake_settings.grid_colors = true; },
                     "--texture bake: colours from the colour grid alone (METHOD step 6), not read off the original's surface");
  simplify->add_flag("--json", as_json, "Print one JSON object with every LOD");

  std::string bake_target;
  auto* bake = app.add_subcommand("bake", "Bake ORIGINAL's colours onto SIMPLIFIED (any mesh, whatever made it): new unwrap, one atlas");
  bake->add_option("ORIGINAL", input, "Textured asset whose look is transferred")->required();
  bake->add_option("SIMPLIFIED", bake_target, "Mesh to texture")->required();
  bake->add_option("-o,--output", output, "GLB to write")->required();
  bake->add_option("--texture-size", bake_settings.texture_size, "Atlas width (its height: what the charts need, at most this)")->check(CLI::Range(16, 8192))->capture_default_str();
  bake->add_option("--color-grid", bake_settings.color_grid, "Colour grid N^3")->check(CLI::Range(8, 512))->capture_default_str();
  bake->add_option("--texture-format", bake_settings.format, "Atlas encoding, png | jpeg")->check(CLI::IsMember({"png", "jpeg"}))->capture_default_str();
  bake->add_flag("--no-normal-map", [&](int64_t) { bake_settings.normal_map = false; }, "Colours only, no normal map of the original's shading");
  bake->add_flag("--grid-colors", [&](int64_t) { bake_settings.grid_colors = true; },
                 "Colours from the colour grid alone (METHOD step 6), not read off the original's surface");
  AddDracoFlags(bake, export_options);
  AddDracoFlags(simplify, export_options);

  SweepFlags sweep_flags;
  auto* sweep = app.add_subcommand("sweep", "Run every method and setting, score every candidate, write the best LOD per budget and report.json");
  sweep->add_option("IN", sweep_flags.input, "Asset to read")->required();
  sweep->add_option("-o,--output", sweep_flags.output_dir, "Folder for lod1.glb, lod2.glb, ... and report.json")->required();
  AddSweepFlags(sweep, sweep_flags);
  sweep->add_flag("--json", sweep_flags.json, "Print report.json on stdout instead of the table");
  AddDracoFlags(sweep, export_options);

  // The service (lodsmith-server): submit, watch, fetch, cancel, jobs.
  RemoteFlags remote;
  auto add_remote = [&remote](CLI::App* cmd) {
    cmd->add_option("--server", remote.server, "lodsmith-server address host:port (default $LODSMITH_SERVER, else 127.0.0.1:50051)");
    cmd->add_option("--token", remote.token, "Bearer token (default $LODSMITH_TOKEN)");
    cmd->add_option("--tls-ca", remote.tls_ca, "PEM CA certificate(s): connect with TLS, verifying the server against them");
    cmd->add_flag("--tls", remote.tls, "Connect with TLS, verifying the server against the system's roots");
    cmd->add_flag("--json", remote.json, "Events and jobs as JSON lines on stdout");
  };
  SweepFlags submit_flags;
  SubmitFlags submit_opts;
  auto* submit = app.add_subcommand("submit", "Upload an asset to lodsmith-server, run a sweep there, show candidates as they are scored, download the LODs");
  submit->add_option("IN", submit_flags.input, "Asset to upload (.glb, .gltf/.obj with their side files, .ply, .stl)")->required();
  submit->add_option("-o,--output", submit_flags.output_dir, "Folder for the results (lodN.glb, lods.glb, report.json, report.html)");
  AddSweepFlags(submit, submit_flags);
  AddDracoFlags(submit, export_options);
  add_remote(submit);
  submit->add_flag("--detach", submit_opts.detach, "Print the job id and return once it is submitted (Ctrl-C otherwise cancels the job)");
  submit->add_flag("--recompute", submit_opts.recompute, "Run even when a finished job has the same asset and spec");
  submit->add_option("--request-id", submit_opts.request_id, "Idempotency key: submitting the same id again returns the same job");
  submit->add_option("--retry-busy", submit_opts.retry_busy,
                     "Seconds to keep asking a busy server (its queue full, or this client at its job limit) to take the job, backing off (default 0: exit 4 at once)")
      ->check(CLI::NonNegativeNumber);
  std::string job_id;
  uint64_t after_sequence = 0;
  auto* watch = app.add_subcommand("watch", "Follow a job's events until it ends (Ctrl-C stops watching, the job goes on)");
  watch->add_option("JOB", job_id, "Job id")->required();
  watch->add_option("--after", after_sequence, "Only events after this sequence number");
  add_remote(watch);
  auto* fetch = app.add_subcommand("fetch", "Download a finished job's results");
  fetch->add_option("JOB", job_id, "Job id")->required();
  fetch->add_option("-o,--output", output, "Folder to write into")->required();
  add_remote(fetch);
  auto* cancel = app.add_subcommand("cancel", "Cancel a queued or running job");
  cancel->add_option("JOB", job_id, "Job id")->required();
  add_remote(cancel);
  unsigned jobs_limit = 50;
  auto* jobs = app.add_subcommand("jobs", "List the server's most recent jobs");
  jobs->add_option("--limit", jobs_limit, "How many")->check(CLI::Range(1, 1000))->capture_default_str();
  add_remote(jobs);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitUsage;
  }
  if (submit->parsed()) {
    if (submit_flags.output_dir.empty() && !submit_opts.detach) {
      std::fprintf(stderr, "lodsmith submit: give -o DIR (or --detach)\n");
      return kExitUsage;
    }
    return RunSubmit(submit_flags, export_options, remote, submit_opts);
  }
  if (watch->parsed()) return RunWatch(remote, job_id, after_sequence);
  if (fetch->parsed()) return RunFetch(remote, job_id, output);
  if (cancel->parsed()) return RunCancel(remote, job_id);
  if (jobs->parsed()) return RunJobs(remote, jobs_limit);
  if (info->parsed()) return RunInfo(input, as_json);
  if (convert->parsed()) return RunConvert(input, output, export_options);
  if (voxelize->parsed()) return RunVoxelize(input, output, grid_n, open_d, close_d, export_options);
  if (score->parsed()) return RunScore(input, candidate, score_grid, score_surface ? score_surface_samples : 0, as_json);
  if (sweep->parsed()) return RunSweepCommand(sweep_flags, export_options);
  if (bake->parsed()) return RunBake(input, bake_target, output, bake_settings, export_options);
  if (simplify->parsed()) {
    if (ratios.empty() && counts.empty()) {
      std::fprintf(stderr, "lodsmith simplify: give --ratio or --triangles\n");
      return kExitUsage;
    }
    method.method = *ParseMethod(method_name);
    return RunSimplify(input, output, ratios, counts, method, as_json, export_options, texture_mode == "bake", bake_settings);
  }
  return kExitUsage;
}
