// SweepJob: the entry point the CLI, the server's pool and remote workers share.
#include "job/job.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <set>

#include <nlohmann/json.hpp>

#include "io/bundle.h"
#include "io/export.h"
#include "io/import.h"
#include "core/triangle_mesh.h"
#include "metric/surface_distance.h"
#include "test_util.h"

namespace lodsmith {
namespace {

const std::filesystem::path kJaiqua = std::filesystem::path(LODSMITH_TEST_DATA) / "ogre" / "jaiqua.obj";

v1::SweepSpec Spec() {
  v1::SweepSpec s;
  s.add_methods(v1::DIRECT);
  s.add_methods(v1::VOXEL);
  s.mutable_voxel()->set_grid(48);
  s.mutable_voxel()->add_open(0);
  s.mutable_voxel()->add_open(1);
  s.add_lods()->set_ratio(0.5);
  auto* fewest = s.add_lods();
  fewest->set_ratio(0.3);
  fewest->set_min_score(0.9);
  fewest->set_selection(v1::FEWEST_TRIANGLES);
  s.set_score_grid(64);
  s.set_curve_points(3);
  s.set_adaptive(true);
  s.set_adaptive_keep(2);
  return s;
}

std::map<std::string, std::string> Artifacts(const JobOutput& out) {
  std::map<std::string, std::string> m;
  for (const JobArtifact& a : out.artifacts) {
    if (a.name == "report.html") continue;  // shows wall times
    if (a.name == "report.json") {
      nlohmann::json j = nlohmann::json::parse(a.bytes);
      j.erase("seconds");
      for (auto& c : j["candidates"]) c.erase("seconds");
      m[a.name] = j.dump();
    } else {
      m[a.name] = a.bytes;
    }
  }
  return m;
}

// `scene` written to `path` as a GLB without Draco (so the sweep reads exactly these values).
void WritePlainGlb(const Scene& scene, const std::filesystem::path& path) {
  ExportOptions eo;
  eo.draco = false;
  auto glb = ExportGlb(scene, eo);
  ASSERT_TRUE(glb.ok()) << glb.status().message();
  ASSERT_TRUE(WriteFileBytes(path, *glb).ok());
}

// A remote worker runs every task of a job to bytes; the server merges them into its own job:
// the artifacts are the ones of a job that ran everything itself. Returns the local job's output.
JobOutput ExpectMergedTasksGiveTheSameArtifacts(const std::filesystem::path& asset, const v1::SweepSpec& spec) {
  auto local = SweepJob::Create(asset, spec, {});
  auto worker = SweepJob::Create(asset, spec, {});
  auto server = SweepJob::Create(asset, spec, {});
  EXPECT_TRUE(local.ok() && worker.ok() && server.ok()) << local.status().message();
  if (!local.ok() || !worker.ok() || !server.ok()) return {};
  const size_t n = (*local)->setting_count();
  for (size_t si = 0; si < n; ++si) {
    EXPECT_TRUE((*local)->Rank(si, 1).ok());
    auto bytes = (*worker)->RunToBytes(si, /*ranking=*/true, 1);
    EXPECT_TRUE(bytes.ok()) << bytes.status().message();
    if (!bytes.ok()) return {};
    EXPECT_TRUE((*server)->Merge(*bytes).ok());
  }
  const std::vector<bool> run = (*local)->SettingsToRun();
  EXPECT_EQ((*server)->SettingsToRun(), run);
  for (size_t k = n; k-- > 0;) {  // results arrive in another order
    if (!run[k]) continue;
    auto cands = (*local)->Run(k, 1);
    EXPECT_TRUE(cands.ok()) << cands.status().message();
    auto bytes = (*worker)->RunToBytes(k, false, 2);
    EXPECT_TRUE(bytes.ok()) << bytes.status().message();
    if (!cands.ok() || !bytes.ok()) return {};
    auto merged = (*server)->Merge(*bytes);
    EXPECT_TRUE(merged.ok()) << merged.status().message();
    if (!merged.ok()) return {};
    EXPECT_EQ(merged->size(), cands->size());
    EXPECT_TRUE((*server)->Merge(*bytes).ok());  // a duplicate delivery counts once
  }
  auto a = (*local)->Finish();
  auto b = (*server)->Finish();
  EXPECT_TRUE(a.ok() && b.ok()) << b.status().message();
  if (!a.ok() || !b.ok()) return {};
  EXPECT_EQ(Artifacts(*a), Artifacts(*b));
  EXPECT_EQ(a->candidates, b->candidates);
  EXPECT_EQ(a->warnings, b->warnings);
  // A result that is not one is refused with a reason.
  EXPECT_FALSE((*server)->Merge("garbage").ok());
  v1::TaskResult bad;
  bad.set_setting(99);
  EXPECT_FALSE((*server)->Merge(bad.SerializeAsString()).ok());
  return std::move(*a);
}

TEST(SweepJob, TasksRunElsewhereAndMergedGiveTheSameArtifacts) {
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(kJaiqua, Spec());
  EXPECT_EQ(out.settings, 3u);
  ASSERT_EQ(out.selected.size(), 2u);
  for (const v1::LodSelected& s : out.selected) EXPECT_FALSE(s.by_surface());
  for (const JobArtifact& a : out.artifacts) {
    if (a.name == "report.html") {
      EXPECT_EQ(a.bytes.find("mean distance"), std::string::npos) << "nothing was measured";
    }
  }
}

// A card encloses nothing, so its voxel settings have nothing to remesh: each is named in a
// warning (with the reason), locally and through tasks, and direct still gives the LODs.
TEST(SweepJob, SettingsThatGiveNoCandidatesAreNamed) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("lodsmith-job-card-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path card = dir / "card.obj";
  {
    std::ofstream f(card);
    f << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n";
  }
  // Adaptive (Spec()): the empty settings are found by the first pass and not run; the CLI test
  // covers a full sweep.
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(card, Spec());
  EXPECT_EQ(out.selected.size(), 2u);
  std::vector<std::string> named;
  for (const std::string& w : out.warnings)
    if (w.find("gave no candidates") != std::string::npos) named.push_back(w);
  ASSERT_EQ(named.size(), 2u) << ::testing::PrintToString(out.warnings);
  EXPECT_NE(named[0].find("setting 'voxel g48 o0 c0' gave no candidates: its voxel remesh is empty"), std::string::npos) << named[0];
  EXPECT_NE(named[1].find("setting 'voxel g48 o1 c0'"), std::string::npos) << named[1];
  EXPECT_NE(named[1].find("or the opening removed all of it"), std::string::npos) << named[1];
  std::filesystem::remove_all(dir);
}

// A closed box (12 triangles) asked for 6, 3 and 1: meshopt flattens it to two triangles for 3
// and 1, which share no voxel with the box (score 0). Such a candidate is no LOD of the box: the
// pick is the best one that keeps something, even over the budget, and the job says which LODs
// are over their budgets (report.json: within_budget), locally and merged from tasks.
TEST(SweepJob, ACandidateKeepingNothingOfTheSolidIsNotSelectedAndOverBudgetLodsAreNamed) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("lodsmith-job-box-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path box = dir / "box.obj";
  {
    std::ofstream f(box);
    f << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
         "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\n"
         "f 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";
  }
  v1::SweepSpec spec;
  spec.add_methods(v1::DIRECT);
  spec.add_methods(v1::MESHOPT);
  for (uint64_t t : {6, 3, 1}) spec.add_lods()->set_triangles(t);
  spec.set_score_grid(64);
  spec.set_adaptive(true);  // what the merging helper drives (both settings are kept)
  spec.set_adaptive_keep(2);
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(box, spec);
  ASSERT_EQ(out.selected.size(), 3u);
  nlohmann::json report;
  for (const JobArtifact& a : out.artifacts)
    if (a.name == "report.json") report = nlohmann::json::parse(a.bytes);
  // The premise: meshopt's candidates for 3 and 1 are within the budgets and score 0.
  int empty_within = 0;
  for (const auto& c : report["candidates"])
    if (c["method"] == "meshopt" && c["target"].get<int>() <= 3 && c["triangles"].get<int>() <= c["target"].get<int>() &&
        c["score"].get<double>() == 0)
      ++empty_within;
  ASSERT_GE(empty_within, 1) << report["candidates"].dump();
  for (const v1::LodSelected& s : out.selected) EXPECT_GT(s.score(), 0) << "LOD " << s.lod() << ": " << s.label();
  ASSERT_EQ(report["selected"].size(), 3u);
  std::vector<std::string> over;
  for (const auto& s : report["selected"]) {
    EXPECT_EQ(s["within_budget"].get<bool>(), s["triangles"].get<int>() <= s["target"].get<int>());
    if (!s["within_budget"].get<bool>()) over.push_back("LOD " + std::to_string(s["lod"].get<int>() + 1) + " ");
  }
  EXPECT_FALSE(over.empty());
  for (const std::string& lod : over) {
    const bool named = std::any_of(out.warnings.begin(), out.warnings.end(), [&](const std::string& w) {
      return w.rfind(lod, 0) == 0 && w.find("no candidate came down to its budget") != std::string::npos;
    });
    EXPECT_TRUE(named) << lod << ::testing::PrintToString(out.warnings);
  }
  // meshopt alone has nothing but the flat quad for 3 triangles: it is selected, and said to score 0.
  v1::SweepSpec alone = spec;
  alone.clear_methods();
  alone.add_methods(v1::MESHOPT);
  alone.clear_lods();
  alone.add_lods()->set_triangles(3);
  const JobOutput flat = ExpectMergedTasksGiveTheSameArtifacts(box, alone);
  ASSERT_EQ(flat.selected.size(), 1u);
  EXPECT_EQ(flat.selected[0].score(), 0);
  const bool said = std::any_of(flat.warnings.begin(), flat.warnings.end(), [](const std::string& w) {
    return w.rfind("LOD 1 (lod1.glb): the selected one (meshopt, 2 triangles) scores 0: it shares no voxel", 0) == 0;
  });
  EXPECT_TRUE(said) << ::testing::PrintToString(flat.warnings);
  std::filesystem::remove_all(dir);
}

// A stray vertex (a triangle pulled 10^4 box sizes away, as broken exports leave them): the job
// says which and what it does to the grids, on remote workers' merge too.
TEST(SweepJob, AStrayVertexIsNamedInTheWarnings) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("lodsmith-job-stray-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path asset = dir / "stray.obj";
  {
    const TriangleMesh sphere = test::Sphere({0, 0, 0}, 1, 12, 24);
    std::ofstream f(asset);
    for (const Vec3& p : sphere.positions) f << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    f << "v 20000 0 0\n";
    for (size_t t = 0; t < sphere.indices.size(); t += 3)
      f << "f " << sphere.indices[t] + 1 << " " << sphere.indices[t + 1] + 1 << " " << sphere.indices[t + 2] + 1 << "\n";
    f << "f 1 2 " << sphere.positions.size() + 1 << "\n";
  }
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(asset, Spec());
  const bool said = std::any_of(out.warnings.begin(), out.warnings.end(), [](const std::string& w) {
    return w.rfind("1 vertex lies far outside the rest of the mesh (the farthest at (20000, 0, 0)", 0) == 0 &&
           w.find("remove them") != std::string::npos;
  });
  EXPECT_TRUE(said) << ::testing::PrintToString(out.warnings);
  std::filesystem::remove_all(dir);
}

// An open original (a heightfield: most scoring rays are dropped) is ranked by surface distance,
// on remote workers too (they carry the reference's counts back); the user is told, and a
// fewest-triangles budget is selected at its target.
TEST(SweepJob, AnOpenOriginalIsSelectedBySurfaceDistanceAndSaysSo) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("lodsmith-job-open-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path terrain = dir / "terrain.obj";
  {
    std::ofstream f(terrain);
    const int n = 32;
    for (int j = 0; j <= n; ++j)
      for (int i = 0; i <= n; ++i) {
        const double x = double(i) / n, y = double(j) / n;
        f << "v " << x << " " << 0.15 * std::sin(6 * x) * std::cos(5 * y) << " " << y << "\n";
      }
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const int a = j * (n + 1) + i + 1, b = a + 1, c = a + n + 1, d = c + 1;
        f << "f " << a << " " << c << " " << b << "\nf " << b << " " << c << " " << d << "\n";
      }
  }
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(terrain, Spec());
  ASSERT_EQ(out.selected.size(), 2u);
  for (const v1::LodSelected& s : out.selected) {
    EXPECT_TRUE(s.by_surface());
    EXPECT_TRUE(s.has_surface());
  }
  bool warned = false;
  for (const std::string& w : out.warnings)
    warned |= w.find("selected by mean surface distance") != std::string::npos && w.find("FEWEST_TRIANGLES") != std::string::npos;
  EXPECT_TRUE(warned) << ::testing::PrintToString(out.warnings);
  for (const JobArtifact& a : out.artifacts)
    if (a.name == "report.json") {
      const nlohmann::json j = nlohmann::json::parse(a.bytes);
      EXPECT_EQ(j["selection_metric"], "surface");
      for (const auto& c : j["candidates"]) {
        EXPECT_TRUE(c.contains("surface")) << c.dump();
        EXPECT_FALSE(c["probe"].get<bool>()) << "a bisection ran on a volumetric min_score";
      }
      for (const auto& s : j["selected"]) EXPECT_TRUE(s.contains("surface")) << s.dump();
    } else if (a.name == "report.html") {
      EXPECT_NE(a.bytes.find("Selected by mean surface distance"), std::string::npos);
      EXPECT_NE(a.bytes.find("<th>mean distance</th>"), std::string::npos);
    }
  std::filesystem::remove_all(dir);
}

// A closed shell exported double-sided (every face again with the opposite winding) encloses
// nothing counted both ways: its scores count one of each face, the voxel settings remesh it, the
// LODs are selected by score, and a warning says so, locally and through tasks (TaskResult
// carries the count).
TEST(SweepJob, AClosedShellExportedDoubleSidedIsScoredOnOneCopyOfEachFace) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("lodsmith-job-2s-" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::filesystem::path shell = dir / "two_sided.obj";
  const TriangleMesh m = test::Torus(1.0f, 0.4f, 48, 24);
  {
    std::ofstream f(shell);
    for (const Vec3& p : m.positions) f << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
    for (size_t t = 0; t < m.indices.size(); t += 3)
      f << "f " << m.indices[t] + 1 << " " << m.indices[t + 1] + 1 << " " << m.indices[t + 2] + 1 << "\nf "
        << m.indices[t] + 1 << " " << m.indices[t + 2] + 1 << " " << m.indices[t + 1] + 1 << "\n";
  }
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(shell, Spec());
  ASSERT_EQ(out.selected.size(), 2u);
  for (const v1::LodSelected& s : out.selected) {
    EXPECT_FALSE(s.by_surface());
    EXPECT_GT(s.score(), 0.9);
  }
  bool named = false, empty_voxel = false;
  for (const std::string& w : out.warnings) {
    named |= w.find(std::to_string(m.triangle_count()) + " triangles are reversed copies") != std::string::npos;
    empty_voxel |= w.find("remesh is empty") != std::string::npos || w.find("encloses no volume") != std::string::npos;
  }
  EXPECT_TRUE(named) << ::testing::PrintToString(out.warnings);
  EXPECT_FALSE(empty_voxel) << ::testing::PrintToString(out.warnings);
  for (const JobArtifact& a : out.artifacts)
    if (a.name == "report.json") {
      const nlohmann::json j = nlohmann::json::parse(a.bytes);
      EXPECT_EQ(j["input"]["score_reference"]["reversed_copies_skipped"], m.triangle_count());
      size_t voxel = 0;
      for (const auto& c : j["candidates"]) voxel += c["method"] == "voxel";
      EXPECT_GT(voxel, 0u) << "the voxel settings remesh one copy of each face";
    }
  std::filesystem::remove_all(dir);
}

// texture_format: a bad value is refused by name; JPEG embeds the baked atlas as JPEG and leaves
// the rest of the artifacts as they were.
TEST(SweepJob, TextureFormatIsValidatedAndJpegEmbedsTheAtlasAsJpeg) {
  v1::SweepSpec bad = Spec();
  bad.set_texture_format(static_cast<v1::TextureFormat>(7));
  const Status st = ValidateSpec(bad);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("texture_format"), std::string::npos) << st.message();

  v1::SweepSpec spec;
  spec.add_methods(v1::VOXEL);
  spec.mutable_voxel()->set_grid(48);
  spec.add_lods()->set_ratio(0.02);
  spec.set_score_grid(64);
  spec.set_texture_size(128);
  std::map<std::string, std::string> files[3];
  for (int jpeg = 0; jpeg < 3; ++jpeg) {
    if (jpeg) spec.set_texture_format(v1::TEXTURE_JPEG);
    if (jpeg == 2) spec.set_no_normal_map(true);  // the third run: colours only
    // (SweepJob::Create applies the defaults and validates.)
    auto job = SweepJob::Create(kJaiqua, spec, {});
    ASSERT_TRUE(job.ok()) << job.status().message();
    for (size_t si = 0; si < (*job)->setting_count(); ++si) ASSERT_TRUE((*job)->Run(si, 1).ok());
    auto out = (*job)->Finish();
    ASSERT_TRUE(out.ok()) << out.status().message();
    files[jpeg] = Artifacts(*out);
  }
  auto mime_of = [](const std::string& glb) {
    uint32_t n = 0;
    std::memcpy(&n, glb.data() + 12, 4);
    return nlohmann::json::parse(glb.substr(20, n))["images"][0]["mimeType"].get<std::string>();
  };
  EXPECT_EQ(mime_of(files[0].at("lod1.glb")), "image/png");
  EXPECT_EQ(mime_of(files[1].at("lod1.glb")), "image/jpeg");
  EXPECT_LT(files[1].at("lod1.glb").size(), files[0].at("lod1.glb").size());
  // The baked voxel LOD has a normal map on its atlas UVs (both images in the asked format) and
  // the tangents it is expressed in; no_normal_map leaves both out.
  auto json_of = [](const std::string& glb) {
    uint32_t n = 0;
    std::memcpy(&n, glb.data() + 12, 4);
    return nlohmann::json::parse(glb.substr(20, n));
  };
  for (int run = 0; run < 3; ++run) {
    const nlohmann::json j = json_of(files[run].at("lod1.glb"));
    const nlohmann::json& attributes = j["meshes"][0]["primitives"][0]["attributes"];
    EXPECT_TRUE(attributes.contains("NORMAL")) << run;
    EXPECT_EQ(j["images"].size(), run == 2 ? 1u : 2u) << run;
    EXPECT_EQ(j["materials"][0].contains("normalTexture"), run != 2) << run;
    EXPECT_EQ(attributes.contains("TANGENT"), run != 2) << run;
    for (const auto& img : j["images"]) EXPECT_EQ(img["mimeType"], run ? "image/jpeg" : "image/png") << run;
  }
}

// A UV sphere (radius 1, 24 x 48) with material 0 and a 4 x 4 texture 0 of `texel`'s colour
// (the attributes and the material's slots are the caller's).
Scene TexturedSphere(Primitive p, Material m, std::array<uint8_t, 4> texel) {
  const TriangleMesh sphere = test::Sphere({0, 0, 0}, 1, 24, 48);
  p.positions = sphere.positions;
  p.indices = sphere.indices;
  p.material = 0;
  Scene scene = test::SceneOf(std::move(p));
  Image img;
  img.width = img.height = 4;
  img.channels = 4;
  for (int i = 0; i < 16; ++i) img.pixels.insert(img.pixels.end(), texel.begin(), texel.end());
  scene.images.push_back(img);
  scene.textures.push_back({0, -1});
  scene.materials.push_back(m);
  return scene;
}

// Sweeps `scene` (direct and meshopt to a quarter, adaptive so the merge helper ranks first),
// checks that tasks run elsewhere and merged give the same artifacts, and returns lod1.glb.
std::string SweptLod1(const Scene& scene) {
  const auto dir = test::TempDir();
  EXPECT_NO_FATAL_FAILURE(WritePlainGlb(scene, dir / "sphere.glb"));
  v1::SweepSpec spec;
  spec.add_methods(v1::DIRECT);
  spec.add_methods(v1::MESHOPT);
  spec.add_lods()->set_ratio(0.25);
  spec.set_score_grid(48);
  spec.set_adaptive(true);
  spec.set_adaptive_keep(2);
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(dir / "sphere.glb", spec);
  std::filesystem::remove_all(dir);
  for (const JobArtifact& a : out.artifacts)
    if (a.name == "lod1.glb") return a.bytes;
  ADD_FAILURE() << "no lod1.glb";
  return {};
}

// A second UV set (here with an occlusion map on it) reaches the selected LODs, locally and
// through tasks run elsewhere (the task result carries it).
TEST(SweepJob, ASecondUvSetAndItsTexturesReachTheLods) {
  const TriangleMesh sphere = test::Sphere({0, 0, 0}, 1, 24, 48);
  Primitive p;
  for (const Vec3& q : sphere.positions) {
    p.uv0.push_back({0.5f + 0.5f * q[0], 0.5f + 0.5f * q[1]});
    p.uv1.push_back({0.5f + 0.5f * q[2], 0.5f + 0.25f * q[0]});
  }
  Material m;
  m.base_color.texture = 0;
  m.occlusion.texture = 0;
  m.occlusion.uv_set = 1;
  const Scene scene = TexturedSphere(p, m, {128, 128, 255, 255});
  const std::string lod1 = SweptLod1(scene);
  ASSERT_FALSE(lod1.empty());
  const auto j = test::GlbJson(Bytes(lod1.begin(), lod1.end()));
  EXPECT_EQ(j["materials"][0]["occlusionTexture"].value("texCoord", 0), 1) << j["materials"].dump();
  EXPECT_TRUE(j["meshes"][0]["primitives"][0]["attributes"].contains("TEXCOORD_1"));
  auto back = ImportScene("lod1.glb", Bytes(lod1.begin(), lod1.end()));
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->primitives.size(), 1u);
  const Primitive& lod = back->primitives[0];
  EXPECT_LT(lod.triangle_count(), scene.triangle_count() / 2);
  ASSERT_EQ(lod.uv1.size(), lod.positions.size());
  // uv1's v and uv0's u are one affine function of x: interpolation keeps their relation
  // exactly (up to Draco's steps), and uv1 still follows z near the surface.
  ASSERT_EQ(lod.uv0.size(), lod.positions.size());
  for (size_t i = 0; i < lod.positions.size(); ++i) {
    EXPECT_NEAR(lod.uv1[i][1], 0.25f + 0.5f * lod.uv0[i][0], 1e-3) << i;
    EXPECT_NEAR(lod.uv1[i][0], 0.5f + 0.5f * lod.positions[i][2], 0.05) << i;
  }
}

// A normal-mapped asset's LODs keep their tangents (TANGENT written, each still along the
// sphere's east direction), locally and merged from tasks (MeshData.tangents).
TEST(SweepJob, TangentsReachTheLods) {
  const TriangleMesh sphere = test::Sphere({0, 0, 0}, 1, 24, 48);
  Primitive p;
  for (const Vec3& q : sphere.positions) {
    const float r = std::hypot(q[0], q[1]);
    p.normals.push_back(q);
    p.uv0.push_back({0.5f + 0.5f * q[0], 0.5f + 0.5f * q[1]});
    p.tangents.push_back(r > 1e-6f ? Vec4{-q[1] / r, q[0] / r, 0, 1} : Vec4{1, 0, 0, 1});
  }
  Material m;
  m.normal.texture = 0;
  const Scene scene = TexturedSphere(p, m, {128, 128, 255, 255});
  const std::string lod1 = SweptLod1(scene);
  ASSERT_FALSE(lod1.empty());
  auto back = ImportScene("lod1.glb", Bytes(lod1.begin(), lod1.end()));
  ASSERT_TRUE(back.ok()) << back.status().message();
  ASSERT_EQ(back->primitives.size(), 1u);
  const Primitive& lod = back->primitives[0];
  EXPECT_LT(lod.triangle_count(), scene.triangle_count() / 2);
  ASSERT_EQ(lod.tangents.size(), lod.positions.size());
  EXPECT_GE(back->materials[lod.material].normal.texture, 0);
  for (size_t i = 0; i < lod.positions.size(); ++i) {
    const Vec3& q = lod.positions[i];
    const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]), r = std::hypot(q[0], q[1]);
    if (std::abs(q[2]) / len < 0.8) {
      EXPECT_GT((lod.tangents[i][0] * -q[1] + lod.tangents[i][1] * q[0]) / r, 0.9) << i;
    }
    EXPECT_EQ(lod.tangents[i][3], 1.0f);
  }
}

// A skinned asset's LODs are skinned whatever method made them (local run and merged tasks give
// the same bytes), and simplifier.skin_weight reaches the simplifier: with it the arm's LOD bends
// at the elbow like the original, without it (0) it folds.
TEST(SweepJob, SkinnedAssetsStaySkinnedAndSkinWeightReachesTheSimplifier) {
  Scene arm = test::SkinnedArm(61, 24);
  AnimationTrack bend;
  bend.node = 1;
  bend.path = AnimationTrack::Path::kRotation;
  bend.times = {0, 1};
  bend.values = {0, 0, 0, 1, 0, 0, 0.7071068f, 0.7071068f};
  arm.animations.push_back({"bend", {bend}});
  const auto dir = test::TempDir();
  ASSERT_NO_FATAL_FAILURE(WritePlainGlb(arm, dir / "arm.glb"));
  auto lod_of = [](const JobOutput& out, const std::string& name) -> Scene {
    for (const JobArtifact& a : out.artifacts)
      if (a.name == name) {
        auto back = ImportScene(name, Bytes(a.bytes.begin(), a.bytes.end()));
        EXPECT_TRUE(back.ok()) << back.status().message();
        return back.ok() ? *back : Scene{};
      }
    ADD_FAILURE() << "no " << name;
    return {};
  };
  v1::SweepSpec spec;
  for (v1::Method m : {v1::DIRECT, v1::VOXEL, v1::MESHOPT}) spec.add_methods(m);
  spec.mutable_voxel()->set_grid(64);
  spec.add_lods()->set_ratio(0.25);
  spec.add_lods()->set_ratio(0.1);
  spec.set_score_grid(48);
  spec.set_adaptive(true);  // (the merge helper ranks first; all three settings are kept)
  spec.set_adaptive_keep(3);
  const JobOutput out = ExpectMergedTasksGiveTheSameArtifacts(dir / "arm.glb", spec);
  nlohmann::json report;
  for (const JobArtifact& a : out.artifacts)
    if (a.name == "report.json") report = nlohmann::json::parse(a.bytes);
  EXPECT_EQ(report["input"]["warnings"], nlohmann::json::array());
  EXPECT_EQ(report["input"]["skins"], 1);
  EXPECT_EQ(report["input"]["skinned_primitives"], 1);
  EXPECT_EQ(report["input"]["animations"], 1);
  EXPECT_EQ(report["input"]["score_poses"], 2);
  for (const char* name : {"lod1.glb", "lod2.glb", "lods.glb"}) {
    const Scene lod = lod_of(out, name);
    EXPECT_EQ(lod.skins.size(), 1u) << name;
    EXPECT_EQ(lod.animations.size(), 1u) << name;
    ASSERT_FALSE(lod.primitives.empty()) << name;
    for (const Primitive& p : lod.primitives) EXPECT_EQ(p.skin, 0) << name;
  }
  // Every method's candidates are skinned: a voxel-only sweep's LOD too.
  v1::SweepSpec voxel = spec;
  voxel.clear_methods();
  voxel.add_methods(v1::VOXEL);
  const Scene remeshed = lod_of(ExpectMergedTasksGiveTheSameArtifacts(dir / "arm.glb", voxel), "lod2.glb");
  ASSERT_EQ(remeshed.primitives.size(), 1u);
  EXPECT_EQ(remeshed.primitives[0].skin, 0);

  v1::SweepSpec direct;
  direct.add_methods(v1::DIRECT);
  direct.add_lods()->set_ratio(0.05);
  direct.set_score_grid(48);
  direct.set_adaptive(true);
  const JobOutput aware_out = ExpectMergedTasksGiveTheSameArtifacts(dir / "arm.glb", direct);
  const Scene aware = lod_of(aware_out, "lod1.glb");
  direct.mutable_simplifier()->set_skin_weight(0);
  const JobOutput rigid_out = ExpectMergedTasksGiveTheSameArtifacts(dir / "arm.glb", direct);
  const Scene rigid = lod_of(rigid_out, "lod1.glb");
  // The candidates are scored in the animation's poses too: the LOD that folds at the elbow
  // scores lower, though in the bind pose alone it is the exact one (a straight tube).
  auto score_of = [](const JobOutput& result) {
    for (const JobArtifact& a : result.artifacts)
      if (a.name == "report.json") return nlohmann::json::parse(a.bytes)["candidates"][0]["score"].get<double>();
    return -1.0;
  };
  EXPECT_GT(score_of(aware_out), score_of(rigid_out) + 0.01) << score_of(aware_out) << " vs " << score_of(rigid_out);
  const std::array<double, 4> q = {0, 0, std::sin(M_PI / 4), std::cos(M_PI / 4)};
  auto posed_error = [&](const Scene& lod) {
    auto d = MeasureSurfaceDistance(test::Posed(arm, 1, q), test::Posed(lod, 1, q));
    EXPECT_TRUE(d.ok());
    return d.ok() ? d->hausdorff / d->diagonal : 1.0;
  };
  EXPECT_LT(posed_error(aware), 0.5 * posed_error(rigid));
  for (double bad : {-1.0, std::nan("")}) {
    direct.mutable_simplifier()->set_skin_weight(bad);
    auto job = SweepJob::Create(dir / "arm.glb", direct, {});
    ASSERT_FALSE(job.ok());
    EXPECT_NE(job.status().message().find("simplifier.skin_weight"), std::string::npos) << job.status().message();
  }
  direct.mutable_simplifier()->clear_skin_weight();
  for (double bad : {-1.0, 2e6, std::nan("")}) {
    direct.mutable_simplifier()->set_morph_weight(bad);
    auto job = SweepJob::Create(dir / "arm.glb", direct, {});
    ASSERT_FALSE(job.ok());
    EXPECT_NE(job.status().message().find("simplifier.morph_weight"), std::string::npos) << job.status().message();
  }
  std::filesystem::remove_all(dir);
}

// A morphed, animated asset (a ball whose "nose" target pushes a bump out of its side, animated
// from 0 to 1): every LOD carries the target and its animation (local run = merged tasks), the
// candidates are scored in the animation's poses, and simplifier.morph_weight reaches the
// simplifier.
TEST(SweepJob, MorphedAssetsKeepTheirTargetsAndArePosedForTheirScore) {
  Scene ball;
  ball.primitives.push_back(PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1.0f, 48, 96), "ball"));
  Primitive& p = ball.primitives[0];
  p.morph_set = 0;
  ball.morph_sets.push_back({"ball", {"nose"}, {0}});
  MorphTarget nose;
  for (const Vec3& q : p.positions) {
    const double d2 = (q[0] - 1) * (q[0] - 1) + q[1] * q[1] + q[2] * q[2];  // around (1, 0, 0)
    const float h = float(1.0 * std::exp(-d2 / 0.05));
    nose.positions.push_back({h * q[0], h * q[1], h * q[2]});
  }
  p.targets = {nose};
  AnimationTrack grow;
  grow.node = 0;
  grow.path = AnimationTrack::Path::kWeights;
  grow.times = {0, 1};
  grow.values = {0, 1};
  ball.animations.push_back({"grow", {grow}});
  const auto dir = test::TempDir();
  ASSERT_NO_FATAL_FAILURE(WritePlainGlb(ball, dir / "ball.glb"));
  v1::SweepSpec spec;
  spec.add_methods(v1::DIRECT);
  spec.add_lods()->set_ratio(0.02);
  spec.set_score_grid(64);
  spec.set_adaptive(true);  // (the merge helper ranks first)
  const JobOutput aware = ExpectMergedTasksGiveTheSameArtifacts(dir / "ball.glb", spec);
  spec.mutable_simplifier()->set_morph_weight(0);
  const JobOutput flat = ExpectMergedTasksGiveTheSameArtifacts(dir / "ball.glb", spec);
  auto report_of = [](const JobOutput& o) {
    for (const JobArtifact& a : o.artifacts)
      if (a.name == "report.json") return nlohmann::json::parse(a.bytes);
    return nlohmann::json();
  };
  const nlohmann::json ra = report_of(aware), rf = report_of(flat);
  EXPECT_EQ(ra["input"]["morph_sets"], 1);
  EXPECT_EQ(ra["input"]["morphed_primitives"], 1);
  EXPECT_EQ(ra["input"]["score_poses"], 2);
  EXPECT_EQ(ra["input"]["warnings"], nlohmann::json::array());
  for (const JobArtifact& a : aware.artifacts) {
    if (a.name.find(".glb") == std::string::npos) continue;
    auto lod = ImportScene(a.name, Bytes(a.bytes.begin(), a.bytes.end()));
    ASSERT_TRUE(lod.ok()) << lod.status().message();
    ASSERT_EQ(lod->morph_sets.size(), 1u) << a.name;
    EXPECT_EQ(lod->morph_sets[0].target_names, (std::vector<std::string>{"nose"})) << a.name;
    EXPECT_EQ(lod->animations.size(), 1u) << a.name;
    for (const Primitive& q : lod->primitives) EXPECT_EQ(q.targets.size(), 1u) << a.name;
  }
  // simplifier.morph_weight reaches the simplifier (other LODs), and both score well in the
  // poses: on a sphere the quadrics keep vertices where the nose grows anyway, so the term is
  // not what saves it here (the flat sheet of MorphTransfer.ABlendShapesBump... is where it is).
  auto lod1 = [](const JobOutput& o) {
    for (const JobArtifact& a : o.artifacts)
      if (a.name == "lod1.glb") return a.bytes;
    return std::string();
  };
  EXPECT_NE(lod1(aware), lod1(flat));
  EXPECT_EQ(rf["spec"]["simplifier"]["morphWeight"], 0);
  const double sa = ra["candidates"][0]["score"], sf = rf["candidates"][0]["score"];
  EXPECT_GT(sa, 0.95);
  EXPECT_GT(sf, 0.95);
  std::filesystem::remove_all(dir);
}

// simplifier.keep_parts and simplifier.lock_border reach the simplifiers of every setting. spider.obj
// (one body, its legs separate parts) at 5%: with parts removed direct reaches the target, with
// every part kept it stops at the parts' floors above it. An open sheet at 10%: with the border
// locked every border vertex is still in the LODs of direct and meshopt, where without it most
// go (a straight border collapses for free).
TEST(SweepJob, SimplifierSettingsKeepPartsAndLockTheBorder) {
  const std::filesystem::path models(LODSMITH_ASSIMP_MODELS);
  auto direct_triangles = [](const JobOutput& out) {
    nlohmann::json report;
    for (const JobArtifact& a : out.artifacts)
      if (a.name == "report.json") report = nlohmann::json::parse(a.bytes);
    return report["candidates"][0]["triangles"].get<size_t>();
  };
  auto run = [](const std::filesystem::path& asset, const v1::SweepSpec& spec) -> JobOutput {
    auto job = SweepJob::Create(asset, spec, {});
    EXPECT_TRUE(job.ok()) << job.status().message();
    if (!job.ok()) return {};
    for (size_t si = 0; si < (*job)->setting_count(); ++si) EXPECT_TRUE((*job)->Run(si, 1).ok());
    auto out = (*job)->Finish();
    EXPECT_TRUE(out.ok()) << out.status().message();
    return out.ok() ? std::move(*out) : JobOutput{};
  };
  v1::SweepSpec spec;
  spec.add_methods(v1::DIRECT);
  spec.add_lods()->set_ratio(0.02);
  spec.set_score_grid(64);
  const JobOutput removed = run(models / "OBJ" / "spider.obj", spec);
  spec.mutable_simplifier()->set_keep_parts(true);
  const JobOutput kept = run(models / "OBJ" / "spider.obj", spec);
  EXPECT_LE(direct_triangles(removed), 1368 / 20);
  EXPECT_GT(direct_triangles(kept), 1368 / 20 + 10);

  // An open sheet: a 16 x 16 grid of quads with a bump, written as a plain GLB; its border is the rim.
  Primitive grid = test::FlatGrid(16);
  std::set<std::array<float, 3>> rim;
  for (Vec3& q : grid.positions) {
    q[2] = 0.2f * std::exp(-20 * ((q[0] - 0.5f) * (q[0] - 0.5f) + (q[1] - 0.5f) * (q[1] - 0.5f)));
    if (q[0] == 0 || q[0] == 1 || q[1] == 0 || q[1] == 1) rim.insert({q[0], q[1], q[2]});
  }
  ASSERT_EQ(rim.size(), 64u);
  ExportOptions plain;
  plain.draco = false;
  auto glb = ExportGlb(test::SceneOf(grid), plain);
  ASSERT_TRUE(glb.ok()) << glb.status().message();
  const std::filesystem::path sheet = test::TempDir() / "sheet.glb";
  ASSERT_TRUE(WriteFileBytes(sheet, *glb).ok());
  auto rim_kept = [&](const JobOutput& out) {
    size_t found = 0;
    for (const JobArtifact& a : out.artifacts) {
      if (a.name != "lod1.glb") continue;
      auto lod = ImportScene("lod1.glb", Bytes(a.bytes.begin(), a.bytes.end()));
      EXPECT_TRUE(lod.ok()) << lod.status().message();
      if (!lod.ok()) return size_t(0);
      std::set<std::array<float, 3>> at;
      for (const Primitive& p : lod->primitives)
        for (const Vec3& q : p.positions) at.insert({q[0], q[1], q[2]});
      for (const auto& r : rim) found += at.count(r);
    }
    return found;
  };
  v1::SweepSpec open;
  open.add_lods()->set_ratio(0.1);
  open.set_score_grid(64);
  open.mutable_draco()->set_disabled(true);  // positions exactly as the simplifier left them
  for (v1::Method m : {v1::DIRECT, v1::MESHOPT}) {
    open.clear_methods();
    open.add_methods(m);
    open.mutable_simplifier()->set_lock_border(false);
    const size_t free_rim = rim_kept(run(sheet, open));
    open.mutable_simplifier()->set_lock_border(true);
    const size_t locked_rim = rim_kept(run(sheet, open));
    EXPECT_EQ(locked_rim, rim.size()) << v1::Method_Name(m);
    EXPECT_LT(free_rim, rim.size() / 2) << v1::Method_Name(m);
  }
  std::filesystem::remove_all(sheet.parent_path());
}

}  // namespace
}  // namespace lodsmith
