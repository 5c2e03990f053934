// The sweep: candidate bookkeeping, selection rules, determinism, spec validation.
#include "pipeline/sweep.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <thread>

#include "io/import.h"
#include "test_util.h"

namespace lodsmith {
namespace {

Scene TorusScene() {
  const TriangleMesh m = test::Torus(1.0f, 0.35f, 48, 24);
  Primitive p;
  p.positions = m.positions;
  p.indices = m.indices;
  return test::SceneOf(p);
}

SweepSpecPlain SmallSpec() {
  SweepSpecPlain s;
  s.methods = {LodMethod::kDirect, LodMethod::kVoxel, LodMethod::kMeshopt};
  s.voxel_grid = 48;
  s.open = {0, 1};
  s.close = {0};
  s.lods = {{.ratio = 0.5}, {.ratio = 0.1}};
  s.curve_points = 4;
  s.score_grid = 64;
  return s;
}

TEST(Sweep, EveryCandidateIsScoredAndTheBestIsSelected) {
  const Scene torus = TorusScene();
  auto r = RunSweep(torus, SmallSpec());
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r->settings.size(), 4u);  // direct, voxel o0 c0, voxel o1 c0, meshopt
  EXPECT_EQ(r->settings[1].Label(), "voxel g48 o0 c0");
  EXPECT_EQ(r->candidates.size(), 4u * 6u);  // 2 LOD + 4 curve targets per setting
  ASSERT_EQ(r->selected.size(), 2u);
  for (const SweepSelected& s : r->selected) {
    const SweepCandidate& chosen = r->candidates[s.candidate];
    EXPECT_EQ(chosen.lod, int(s.lod));
    for (const SweepCandidate& c : r->candidates) {
      EXPECT_GE(c.score, 0.0);
      EXPECT_LE(c.score, 1.0);
      if (c.lod == int(s.lod)) {
        EXPECT_GE(chosen.score, c.score) << "a better candidate was not selected";
      }
    }
    EXPECT_EQ(s.scene.triangle_count(), chosen.triangles);
  }
  // The curve reaches 100% (score ~1 for direct) and 1%.
  double best_full = 0;
  for (const SweepCandidate& c : r->candidates)
    if (c.target == torus.triangle_count()) best_full = std::max(best_full, c.score);
  EXPECT_GT(best_full, 0.99);
}

TEST(Sweep, SameInputAndSpecGiveTheSameLods) {
  const Scene torus = TorusScene();
  auto a = RunSweep(torus, SmallSpec());
  auto b = RunSweep(torus, SmallSpec());
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->selected.size(), b->selected.size());
  for (size_t i = 0; i < a->selected.size(); ++i) {
    EXPECT_EQ(a->selected[i].candidate, b->selected[i].candidate);
    ASSERT_EQ(a->selected[i].scene.primitives.size(), b->selected[i].scene.primitives.size());
    for (size_t p = 0; p < a->selected[i].scene.primitives.size(); ++p) {
      EXPECT_EQ(a->selected[i].scene.primitives[p].positions, b->selected[i].scene.primitives[p].positions);
      EXPECT_EQ(a->selected[i].scene.primitives[p].indices, b->selected[i].scene.primitives[p].indices);
    }
  }
  for (size_t i = 0; i < a->candidates.size(); ++i) EXPECT_EQ(a->candidates[i].score, b->candidates[i].score);
}

TEST(Sweep, FewestTrianglesReachingTheScore) {
  SweepSpecPlain s = SmallSpec();
  s.selection = SweepSelection::kFewestTriangles;
  s.lods = {{.ratio = 0.5, .min_score = 0.95}};
  s.curve_points = 10;
  auto r = RunSweep(TorusScene(), s);
  ASSERT_TRUE(r.ok()) << r.status().message();
  const SweepCandidate& chosen = r->candidates[r->selected[0].candidate];
  EXPECT_GE(chosen.score, 0.95);
  for (const SweepCandidate& c : r->candidates)
    if (c.score >= 0.95 && c.triangles <= r->original_triangles / 2) {
      EXPECT_GE(c.triangles, chosen.triangles);
    }
  EXPECT_EQ(r->selected[0].scene.triangle_count(), chosen.triangles);  // regenerated mesh matches
  // Found by bisection over a progressive sequence (a state between the planned targets), with a
  // logarithmic number of probes per setting (~2,000 collapses: about 12 each).
  EXPECT_TRUE(chosen.probe);
  size_t probes = 0;
  for (const SweepCandidate& c : r->candidates) probes += c.probe;
  EXPECT_LT(probes, 3u * 16u);
}

TEST(Sweep, BadSpecsAreRefusedNamingTheField) {
  const Scene torus = TorusScene();
  auto expect_error = [&](SweepSpecPlain s, const std::string& field) {
    auto r = RunSweep(torus, s);
    ASSERT_FALSE(r.ok()) << field;
    EXPECT_NE(r.status().message().find(field), std::string::npos) << r.status().message();
  };
  SweepSpecPlain s = SmallSpec();
  s.methods.clear();
  expect_error(s, "methods");
  s = SmallSpec();
  s.voxel_grid = 5000;
  expect_error(s, "voxel.grid");
  s = SmallSpec();
  s.lods.clear();
  expect_error(s, "lods");
  s = SmallSpec();
  s.lods = {{.ratio = 0.0}};
  expect_error(s, "lods[0]");
  s = SmallSpec();
  s.score_grid = 2;
  expect_error(s, "score_grid");
  s = SmallSpec();
  s.open = {100};
  expect_error(s, "voxel.open");
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(Sweep, TexturedAssetsKeepOrBakeTheirTexturesPerMode) {
  auto jaiqua = ImportScene(test::Data("ogre/jaiqua.obj"));
  ASSERT_TRUE(jaiqua.ok()) << jaiqua.status().message();
  SweepSpecPlain s = SmallSpec();
  s.lods = {{.ratio = 0.5}, {.ratio = 0.1}};
  s.close = {1};
  s.texture_size = 256;
  auto r = RunSweep(*jaiqua, s);  // AUTO
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_TRUE(r->original_textured);
  for (const SweepSelected& sel : r->selected) {
    const LodMethod m = r->settings[r->candidates[sel.candidate].setting].method;
    ASSERT_FALSE(sel.scene.textures.empty()) << "LOD " << sel.lod << " lost its texture";
    ASSERT_FALSE(sel.scene.primitives.empty());
    EXPECT_FALSE(sel.scene.primitives[0].uv0.empty());
    // Voxel LODs are baked (one fresh material); UV-keeping methods keep the original's.
    if (m == LodMethod::kVoxel) {
      EXPECT_EQ(sel.scene.materials.size(), 1u);
      EXPECT_EQ(sel.scene.materials[0].name, "baked");
    } else {
      EXPECT_EQ(sel.scene.materials.size(), jaiqua->materials.size());
    }
  }
  // Only voxel: still textured (baked). NONE: untextured.
  s.methods = {LodMethod::kVoxel};
  auto voxel = RunSweep(*jaiqua, s);
  ASSERT_TRUE(voxel.ok()) << voxel.status().message();
  EXPECT_FALSE(voxel->selected[0].scene.textures.empty());
  s.texture = SweepTexture::kNone;
  auto none = RunSweep(*jaiqua, s);
  ASSERT_TRUE(none.ok());
  EXPECT_TRUE(none->selected[0].scene.textures.empty());
  // ... in jaiqua's material, its texture's mean colour folded into the factor (not glTF's
  // default white metal).
  ASSERT_EQ(none->selected[0].scene.materials.size(), 1u);
  const Material& mean = none->selected[0].scene.materials[0];
  EXPECT_EQ(mean.name, jaiqua->materials[0].name);
  EXPECT_LT(mean.base_color_factor[0], 0.9f);
  EXPECT_EQ(mean.base_color.texture, -1);
  // BAKE bakes direct LODs too.
  s.methods = {LodMethod::kDirect};
  s.texture = SweepTexture::kBake;
  auto bake = RunSweep(*jaiqua, s);
  ASSERT_TRUE(bake.ok());
  EXPECT_EQ(bake->selected[0].scene.materials[0].name, "baked");
  // An untextured original (a sculpt): AUTO leaves its LODs untextured, BAKE gives them a colour
  // atlas and a normal map of its shading, with the tangents it is in.
  const Scene torus = TorusScene();
  s.texture = SweepTexture::kAuto;
  auto plain = RunSweep(torus, s);
  ASSERT_TRUE(plain.ok());
  EXPECT_TRUE(plain->selected[0].scene.textures.empty());
  s.texture = SweepTexture::kBake;
  auto sculpt = RunSweep(torus, s);
  ASSERT_TRUE(sculpt.ok()) << sculpt.status().message();
  for (const SweepSelected& sel : sculpt->selected) {
    ASSERT_EQ(sel.scene.images.size(), 2u) << "LOD " << sel.lod;
    EXPECT_EQ(sel.scene.materials.at(0).normal.texture, 1);
    const Primitive& p = sel.scene.primitives.at(0);
    EXPECT_EQ(p.uv0.size(), p.positions.size());
    EXPECT_EQ(p.tangents.size(), p.positions.size());
  }
}

TEST(Sweep, UntexturedVoxelLodsKeepTheOriginalsMaterials) {
  // A box whose top is one material and the rest another (a crate with a painted lid). Its voxel
  // LODs used to come back in glTF's default material (white metal).
  Scene box;
  const Primitive whole = test::BoxPrimitive({0, 0, 0}, {1, 1, 1});
  Primitive lid = whole, body = whole;
  lid.indices.clear(), body.indices.clear();
  for (size_t t = 0; t < whole.indices.size(); t += 3) {
    bool top = true;
    for (int k = 0; k < 3; ++k) top &= whole.positions[whole.indices[t + k]][2] == 1;
    (top ? lid : body).indices.insert((top ? lid : body).indices.end(), whole.indices.begin() + t, whole.indices.begin() + t + 3);
  }
  ASSERT_EQ(lid.triangle_count(), 2u);
  lid.material = 0, body.material = 1;
  box.primitives = {lid, body};
  box.materials.resize(2);
  box.materials[0].name = "lid", box.materials[0].base_color_factor = {1, 0, 0, 1};
  box.materials[1].name = "body", box.materials[1].base_color_factor = {0, 0, 1, 1}, box.materials[1].metallic_factor = 0;
  SweepSpecPlain s = SmallSpec();
  s.methods = {LodMethod::kVoxel};
  s.open = {0};
  s.curve_points = 0;
  s.lods = {{.triangles = 400}, {.triangles = 100}};
  for (SweepTexture mode : {SweepTexture::kAuto, SweepTexture::kNone}) {
    s.texture = mode;
    auto r = RunSweep(box, s);
    ASSERT_TRUE(r.ok()) << r.status().message();
    for (const SweepSelected& sel : r->selected) {
      ASSERT_EQ(sel.scene.primitives.size(), 2u) << "LOD " << sel.lod;
      ASSERT_EQ(sel.scene.materials.size(), 2u);
      EXPECT_TRUE(sel.scene.textures.empty());
      for (const Primitive& p : sel.scene.primitives) {
        const Material& m = sel.scene.materials.at(p.material);
        EXPECT_EQ(m, box.materials[m.name == "lid" ? 0 : 1]);
        // The lid's triangles face up; the body's are the rest.
        for (size_t t = 0; t < p.triangle_count(); ++t) {
          double z = 0;
          for (int k = 0; k < 3; ++k) z += p.positions[p.indices[3 * t + k]][2] / 3;
          if (m.name == "lid") {
            EXPECT_GT(z, 0.8) << "LOD " << sel.lod;
          } else {
            EXPECT_LT(z, 0.99) << "LOD " << sel.lod;
          }
        }
      }
    }
  }
  // BAKE still bakes them (one atlas in a fresh material).
  s.texture = SweepTexture::kBake;
  s.texture_size = 128;
  auto baked = RunSweep(box, s);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_EQ(baked->selected[0].scene.materials.at(0).name, "baked");
}

TEST(Sweep, VoxelAndBakedLodsAreShadedSmoothNotFlat) {
  // The voxel method's surface is new and has no normals: without them every viewer shades a LOD
  // flat. A sphere's voxel LODs get smooth ones: radial, and no vertex split (a closed genus-0
  // mesh of T triangles has T/2 + 2 vertices).
  const Scene sphere = test::SceneOf(PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 32, 64), "sphere"));
  SweepSpecPlain s = SmallSpec();
  s.methods = {LodMethod::kVoxel};
  s.open = {0};
  s.curve_points = 0;
  auto r = RunSweep(sphere, s);
  ASSERT_TRUE(r.ok()) << r.status().message();
  for (const SweepSelected& sel : r->selected) {
    ASSERT_EQ(sel.scene.primitives.size(), 1u);
    const Primitive& p = sel.scene.primitives[0];
    ASSERT_EQ(p.normals.size(), p.positions.size()) << "LOD " << sel.lod;
    EXPECT_EQ(p.positions.size(), p.triangle_count() / 2 + 2) << "LOD " << sel.lod;
    double worst = 0;
    for (size_t v = 0; v < p.positions.size(); ++v) {
      const Vec3 &q = p.positions[v], &n = p.normals[v];
      const double len = std::sqrt(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2]);
      worst = std::max(worst, std::acos(std::clamp((q[0] * n[0] + q[1] * n[1] + q[2] * n[2]) / len, -1.0, 1.0)) * 180 / M_PI);
    }
    EXPECT_LT(worst, 15.0) << "LOD " << sel.lod << ", " << p.triangle_count() << " triangles";
  }
  // Baked LODs keep the normals of the LOD they were baked onto: a direct LOD's are the
  // original's, interpolated (jaiqua has normals), never flat.
  auto jaiqua = ImportScene(test::Data("ogre/jaiqua.obj"));
  ASSERT_TRUE(jaiqua.ok());
  s.methods = {LodMethod::kDirect};
  s.lods = {{.ratio = 0.25}};
  s.texture_size = 256;
  auto keep = RunSweep(*jaiqua, s);
  s.texture = SweepTexture::kBake;
  auto bake = RunSweep(*jaiqua, s);
  ASSERT_TRUE(keep.ok() && bake.ok());
  const Primitive &kp = keep->selected[0].scene.primitives[0], &bp = bake->selected[0].scene.primitives[0];
  ASSERT_EQ(kp.normals.size(), kp.positions.size());
  ASSERT_EQ(bp.normals.size(), bp.positions.size());
  std::multimap<Vec3, Vec3> normals_at;
  for (size_t v = 0; v < kp.positions.size(); ++v) normals_at.emplace(kp.positions[v], kp.normals[v]);
  for (size_t v = 0; v < bp.positions.size(); ++v) {
    auto [lo, hi] = normals_at.equal_range(bp.positions[v]);
    EXPECT_TRUE(std::any_of(lo, hi, [&](const auto& e) { return e.second == bp.normals[v]; })) << "baked vertex " << v;
  }
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(Sweep, AdaptiveSearchSkipsSettingsAndKeepsTheWinners) {
  SweepSpecPlain s = SmallSpec();
  s.open = {0, 1, 2};
  s.close = {0, 1};
  s.curve_points = 6;
  auto full = RunSweep(TorusScene(), s);
  s.adaptive = true;
  s.adaptive_keep = 2;
  auto adaptive = RunSweep(TorusScene(), s);
  ASSERT_TRUE(full.ok() && adaptive.ok());
  EXPECT_EQ(full->skipped_candidates, 0u);
  EXPECT_GT(adaptive->skipped_candidates, 0u);
  EXPECT_EQ(adaptive->candidates.size() + adaptive->skipped_candidates, full->candidates.size());
  for (size_t l = 0; l < full->selected.size(); ++l) {
    const SweepCandidate& f = full->candidates[full->selected[l].candidate];
    const SweepCandidate& a = adaptive->candidates[adaptive->selected[l].candidate];
    EXPECT_EQ(full->settings[f.setting].Label(), adaptive->settings[a.setting].Label()) << "LOD " << l;
    EXPECT_EQ(f.score, a.score);
  }
  s.adaptive_keep = 0;
  EXPECT_FALSE(RunSweep(TorusScene(), s).ok());
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(Sweep, SurfaceMetricIsMeasuredPerCandidate) {
  SweepSpecPlain s = SmallSpec();
  s.methods = {LodMethod::kDirect};
  s.curve_points = 2;  // 1% and 100%
  s.surface_samples = 4000;
  auto r = RunSweep(TorusScene(), s);
  ASSERT_TRUE(r.ok()) << r.status().message();
  for (const SweepCandidate& c : r->candidates) {
    ASSERT_GE(c.hausdorff, 0.0);
    EXPECT_LE(c.mean_distance, c.hausdorff);
    if (c.triangles == r->original_triangles) {
      EXPECT_NEAR(c.hausdorff, 0.0, 1e-5);
    }
  }
  // Fewer triangles, farther surfaces.
  double h_full = -1, h_1 = -1;
  for (const SweepCandidate& c : r->candidates) {
    if (c.triangles == r->original_triangles) h_full = c.hausdorff;
    if (c.target == TargetsFromRatios(r->original_triangles, {0.01})[0]) h_1 = c.hausdorff;
  }
  EXPECT_GT(h_1, h_full);
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(Sweep, EachBudgetHasItsOwnRule) {
  SweepSpecPlain s = SmallSpec();
  s.curve_points = 8;
  s.lods = {{.ratio = 0.5}, {.ratio = 0.5, .min_score = 0.9, .selection = SweepSelection::kFewestTriangles}};
  auto r = RunSweep(TorusScene(), s);
  ASSERT_TRUE(r.ok()) << r.status().message();
  const SweepCandidate& highest = r->candidates[r->selected[0].candidate];
  const SweepCandidate& fewest = r->candidates[r->selected[1].candidate];
  EXPECT_EQ(highest.lod, 0);          // a planned target, the best score there
  EXPECT_GE(fewest.score, 0.9);
  EXPECT_LT(fewest.triangles, highest.triangles);  // reaching 0.9 takes far fewer than 50%
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// The service runs each setting as its own task, on its own thread, finishing in any order: the
// result must be RunSweep's, candidate for candidate and mesh for mesh.
TEST(Sweep, SettingsRunAsTasksInAnyOrderGiveRunSweepsResult) {
  SweepSpecPlain s = SmallSpec();
  s.lods = {{.ratio = 0.5}, {.ratio = 0.25, .min_score = 0.9, .selection = SweepSelection::kFewestTriangles}};
  const Scene torus = TorusScene();
  auto whole = RunSweep(torus, s);
  ASSERT_TRUE(whole.ok()) << whole.status().message();

  auto ctx = SweepContext::Create(torus, s);
  ASSERT_TRUE(ctx.ok()) << ctx.status().message();
  const size_t n = (*ctx)->plan().settings.size();
  std::vector<StatusOr<SettingOutcome>> outcomes(n, Status(StatusCode::kInternal, "not run"));
  std::vector<std::thread> threads;
  for (size_t si = 0; si < n; ++si)  // concurrently, one thread each (the remesh cache is shared)
    threads.emplace_back([&, si] { outcomes[si] = (*ctx)->RunSetting(si, 1); });
  for (auto& t : threads) t.join();
  SweepMerger merger(**ctx);
  for (size_t k = n; k-- > 0;) {  // last setting first
    ASSERT_TRUE(outcomes[k].ok()) << outcomes[k].status().message();
    merger.Add(std::move(*outcomes[k]));
  }
  auto parts = merger.Finish();
  ASSERT_TRUE(parts.ok()) << parts.status().message();
  ASSERT_EQ(parts->candidates.size(), whole->candidates.size());
  for (size_t i = 0; i < parts->candidates.size(); ++i) {
    EXPECT_EQ(parts->candidates[i].setting, whole->candidates[i].setting);
    EXPECT_EQ(parts->candidates[i].triangles, whole->candidates[i].triangles);
    EXPECT_EQ(parts->candidates[i].score, whole->candidates[i].score) << "candidate " << i;
    EXPECT_EQ(parts->candidates[i].probe, whole->candidates[i].probe);
  }
  ASSERT_EQ(parts->selected.size(), whole->selected.size());
  for (size_t l = 0; l < parts->selected.size(); ++l) {
    EXPECT_EQ(parts->selected[l].candidate, whole->selected[l].candidate);
    ASSERT_EQ(parts->selected[l].scene.primitives.size(), whole->selected[l].scene.primitives.size());
    for (size_t p = 0; p < parts->selected[l].scene.primitives.size(); ++p) {
      EXPECT_EQ(parts->selected[l].scene.primitives[p].positions, whole->selected[l].scene.primitives[p].positions);
      EXPECT_EQ(parts->selected[l].scene.primitives[p].indices, whole->selected[l].scene.primitives[p].indices);
    }
  }
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// An open, hilly heightfield (no inside: the scoring voxelizer drops most rays that meet it).
Scene TerrainScene(int n = 48) {
  Primitive p;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) {
      const float x = float(i) / float(n), y = float(j) / float(n);
      p.positions.push_back({x, 0.15f * std::sin(6 * x) * std::cos(5 * y) + 0.05f * std::sin(17 * x + 3 * y), y});
    }
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const uint32_t a = uint32_t(j * (n + 1) + i), b = a + 1, c = a + uint32_t(n + 1), d = c + 1;
      p.indices.insert(p.indices.end(), {a, c, b, b, c, d});
    }
  return test::SceneOf(p);
}

// Each selected LOD is its budget's closest candidate (mean, then Hausdorff distance).
void ExpectClosestSelected(const SweepResult& r) {
  for (const SweepSelected& s : r.selected) {
    const SweepCandidate& chosen = r.candidates[s.candidate];
    EXPECT_EQ(chosen.lod, int(s.lod));
    EXPECT_FALSE(chosen.probe);
    for (const SweepCandidate& c : r.candidates) {
      ASSERT_GE(c.mean_distance, 0.0) << "every candidate is measured when the distance ranks";
      if (c.lod == int(s.lod)) {
        EXPECT_LE(std::pair(chosen.mean_distance, chosen.hausdorff), std::pair(c.mean_distance, c.hausdorff))
            << "LOD " << s.lod << ": " << r.settings[c.setting].Label() << " is closer than the selected "
            << r.settings[chosen.setting].Label();
      }
    }
  }
}

TEST(Sweep, OpenOriginalsAreRankedBySurfaceDistance) {
  const Scene terrain = TerrainScene();
  SweepSpecPlain s = SmallSpec();
  s.curve_points = 0;
  auto r = RunSweep(terrain, s);  // kAuto, no surface samples asked
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_TRUE(r->reference.known);
  EXPECT_GT(double(r->reference.rays_discarded), 0.2 * double(r->reference.rays_hit));
  EXPECT_TRUE(r->surface_ranked);
  ExpectClosestSelected(*r);

  // Asked for the volumetric score, the same original is ranked by it and not measured.
  s.metric = SweepMetric::kVolume;
  auto v = RunSweep(terrain, s);
  ASSERT_TRUE(v.ok()) << v.status().message();
  EXPECT_FALSE(v->surface_ranked);
  for (const SweepSelected& sel : v->selected) {
    const SweepCandidate& chosen = v->candidates[sel.candidate];
    for (const SweepCandidate& c : v->candidates) {
      EXPECT_EQ(c.mean_distance, -1.0);
      if (c.lod == int(sel.lod)) {
        EXPECT_GE(chosen.score, c.score);
      }
    }
  }

  // A fewest-triangles budget cannot use its min_score here: it takes the budget's closest
  // candidate, and no bisection runs.
  s.metric = SweepMetric::kAuto;
  s.lods = {{.ratio = 0.5, .min_score = 0.99, .selection = SweepSelection::kFewestTriangles}, {.ratio = 0.1}};
  auto f = RunSweep(terrain, s);
  ASSERT_TRUE(f.ok()) << f.status().message();
  EXPECT_TRUE(f->surface_ranked);
  for (const SweepCandidate& c : f->candidates) EXPECT_FALSE(c.probe);
  ExpectClosestSelected(*f);
}

TEST(Sweep, ClosedOriginalsKeepTheVolumetricScoreUnlessTheDistanceIsAsked) {
  const Scene torus = TorusScene();
  SweepSpecPlain s = SmallSpec();
  s.curve_points = 0;
  auto a = RunSweep(torus, s);
  ASSERT_TRUE(a.ok()) << a.status().message();
  EXPECT_FALSE(a->surface_ranked);
  for (const SweepCandidate& c : a->candidates) EXPECT_EQ(c.hausdorff, -1.0) << "measured without being asked";

  s.metric = SweepMetric::kSurface;
  auto d = RunSweep(torus, s);
  ASSERT_TRUE(d.ok()) << d.status().message();
  EXPECT_TRUE(d->surface_ranked);
  ExpectClosestSelected(*d);

  // min_score is a volumetric score: asking for both is refused, naming the budget.
  s.lods = {{.ratio = 0.5}, {.ratio = 0.1, .min_score = 0.9, .selection = SweepSelection::kFewestTriangles}};
  const Status st = ValidateSweep(s);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("lods[1]"), std::string::npos) << st.message();
  EXPECT_FALSE(RunSweep(torus, s).ok());
}

// Ranked by distance, the tasks' merge in any order and the adaptive pass give the whole run's
// choices.
TEST(Sweep, SurfaceRankingIsTheSameInTasksAndInTheAdaptivePass) {
  const Scene terrain = TerrainScene();
  SweepSpecPlain s = SmallSpec();
  s.curve_points = 0;
  s.surface_samples = 4000;  // also measured when asked; the fallback is what ranks
  auto whole = RunSweep(terrain, s);
  ASSERT_TRUE(whole.ok()) << whole.status().message();
  ASSERT_TRUE(whole->surface_ranked);

  auto ctx = SweepContext::Create(terrain, s);
  ASSERT_TRUE(ctx.ok()) << ctx.status().message();
  const size_t n = (*ctx)->plan().settings.size();
  SweepMerger merger(**ctx);
  for (size_t k = n; k-- > 0;) {  // last setting first
    auto o = (*ctx)->RunSetting(k, 1);
    ASSERT_TRUE(o.ok()) << o.status().message();
    merger.Add(std::move(*o));
  }
  auto parts = merger.Finish();
  ASSERT_TRUE(parts.ok()) << parts.status().message();
  EXPECT_TRUE(parts->surface_ranked);
  for (size_t l = 0; l < whole->selected.size(); ++l) EXPECT_EQ(parts->selected[l].candidate, whole->selected[l].candidate);

  s.adaptive = true;
  s.adaptive_keep = 2;
  auto actx = SweepContext::Create(terrain, s);
  ASSERT_TRUE(actx.ok());
  for (size_t si = 0; si < n; ++si) {
    auto rank = (*actx)->RankSetting(si, 1);
    ASSERT_TRUE(rank.ok()) << rank.status().message();
    for (double x : *rank) {
      EXPECT_GT(x, 0.0);
      EXPECT_LE(x, 1.0);
    }
  }
  auto adaptive = RunSweep(terrain, s);
  ASSERT_TRUE(adaptive.ok()) << adaptive.status().message();
  EXPECT_GT(adaptive->skipped_candidates, 0u);
  for (size_t l = 0; l < whole->selected.size(); ++l) {
    const SweepCandidate& w = whole->candidates[whole->selected[l].candidate];
    const SweepCandidate& a = adaptive->candidates[adaptive->selected[l].candidate];
    EXPECT_EQ(whole->settings[w.setting].Label(), adaptive->settings[a.setting].Label()) << "LOD " << l;
    EXPECT_EQ(w.mean_distance, a.mean_distance);
  }
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// The merger's ranking on hand-made outcomes: setting 0 scores higher, setting 1 is closer.
// Feeds a merger one candidate per setting (setting si's from make(si), at LOD 0), in order or
// reversed, and returns the selected candidate of LOD 0.
template <typename Make>
size_t SelectedOfTwo(const SweepContext& ctx, const Scene& scene, const ReferenceStats& reference, bool reversed,
                     Make make, bool* by_surface = nullptr) {
  SweepMerger merger(ctx);
  for (size_t step = 0; step < 2; ++step) {
    const size_t si = reversed ? 1 - step : step;
    SettingOutcome o;
    o.setting = si;
    o.reference = reference;
    SweepCandidate c = make(si);
    c.setting = si;
    c.lod = 0;
    o.candidates = {c};
    o.best = {0};
    o.fewest = {-1};
    o.best_prims = {scene.primitives};
    o.fewest_prims.resize(1);
    merger.Add(std::move(o));
  }
  auto r = merger.Finish();
  EXPECT_TRUE(r.ok()) << r.status().message();
  if (!r.ok() || r->selected.size() != 1) return SIZE_MAX;
  if (by_surface) *by_surface = r->surface_ranked;
  return r->selected[0].candidate;
}

TEST(Sweep, TheMergerRanksByTheMetricTheReferenceCalls) {
  const Scene terrain = TerrainScene(8);
  struct Case {
    SweepMetric metric;
    ReferenceStats reference;
    double mean1, hausdorff1;  // setting 1's distances (setting 0: mean 0.1, Hausdorff 0.2)
    size_t expected;           // the selected candidate (= its setting)
    bool by_surface;
  };
  const ReferenceStats closed{true, 1000, 5000, 0}, card{true, 0, 5000, 0}, holed{true, 1000, 5000, 1500};
  const Case cases[] = {
      {SweepMetric::kAuto, closed, 0.01, 0.05, 0, false},   // the score ranks
      {SweepMetric::kAuto, card, 0.01, 0.05, 1, true},      // no inside: the distance ranks
      {SweepMetric::kAuto, holed, 0.01, 0.05, 1, true},     // 30% of the rays dropped
      {SweepMetric::kAuto, {}, 0.01, 0.05, 0, false},       // unknown reference (an old worker)
      {SweepMetric::kVolume, card, 0.01, 0.05, 0, false},
      {SweepMetric::kSurface, closed, 0.01, 0.05, 1, true},
      {SweepMetric::kSurface, closed, -1, -1, 0, true},     // unmeasured ranks last
      {SweepMetric::kSurface, closed, 0.1, 0.1, 1, true},   // equal means: the Hausdorff distance
      {SweepMetric::kSurface, closed, 0.1, 0.3, 0, true},
  };
  for (const Case& k : cases) {
    SweepSpecPlain s = SmallSpec();
    s.methods = {LodMethod::kDirect, LodMethod::kMeshopt};
    s.lods = {{.ratio = 0.5}};
    s.curve_points = 0;
    s.metric = k.metric;
    auto ctx = SweepContext::Create(terrain, s);
    ASSERT_TRUE(ctx.ok()) << ctx.status().message();
    for (bool reversed : {false, true}) {
      bool by_surface = !k.by_surface;
      const size_t selected = SelectedOfTwo(**ctx, terrain, k.reference, reversed, [&](size_t si) {
        SweepCandidate c;
        c.target = c.triangles = 100;
        c.score = si == 0 ? 0.9 : 0.8;
        c.mean_distance = si == 0 ? 0.1 : k.mean1;
        c.hausdorff = si == 0 ? 0.2 : k.hausdorff1;
        return c;
      }, &by_surface);
      EXPECT_EQ(by_surface, k.by_surface);
      EXPECT_EQ(selected, k.expected)
          << "metric " << int(k.metric) << ", filled " << k.reference.filled << ", setting 1 at " << k.mean1 << "/"
          << k.hausdorff1 << (reversed ? ", added last first" : "");
    }
  }
}

// A budget is a ceiling: a candidate that stopped above its target (a method that cannot go that
// low) loses to any within it, whatever their scores, and of two above it the one with fewer
// triangles wins; in any order of arrival.
TEST(Sweep, ACandidateOverTheBudgetLosesToOneWithinIt) {
  const Scene terrain = TerrainScene(8);
  struct Case {
    size_t triangles0, triangles1;  // at a target of 100; setting 0 scores 0.9, setting 1 0.8
    size_t expected;
  };
  const Case cases[] = {
      {100, 100, 0},  // both within: the score
      {150, 100, 1},  // 0 stopped above the target
      {100, 150, 0},
      {150, 120, 1},  // both above: the fewer triangles
      {120, 150, 0},
      {150, 150, 0},  // both above with as many: the score
  };
  for (const Case& k : cases) {
    SweepSpecPlain s = SmallSpec();
    s.methods = {LodMethod::kDirect, LodMethod::kMeshopt};
    s.lods = {{.ratio = 0.5}};
    s.curve_points = 0;
    auto ctx = SweepContext::Create(terrain, s);
    ASSERT_TRUE(ctx.ok()) << ctx.status().message();
    for (bool reversed : {false, true}) {
      const size_t selected = SelectedOfTwo(**ctx, terrain, {}, reversed, [&](size_t si) {
        SweepCandidate c;
        c.target = 100;
        c.triangles = si == 0 ? k.triangles0 : k.triangles1;
        c.score = si == 0 ? 0.9 : 0.8;
        return c;
      });
      EXPECT_EQ(selected, k.expected)
          << k.triangles0 << " / " << k.triangles1 << (reversed ? ", added last first" : "");
    }
  }
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// A fewest-triangles budget bounded by distance: the selected LOD is within the bound, has fewer
// triangles than the budget, and every state the search visited with fewer triangles breaks it.
void ExpectFewestWithin(const SweepResult& r, size_t lod, double max_distance, double diagonal, size_t budget) {
  const SweepCandidate& chosen = r.candidates[r.selected[lod].candidate];
  ASSERT_GE(chosen.hausdorff, 0.0);
  EXPECT_LE(chosen.hausdorff, max_distance * diagonal);
  EXPECT_LT(chosen.triangles, budget);
  size_t probes = 0;
  for (const SweepCandidate& c : r.candidates) {
    if (!c.probe) continue;
    ++probes;
    ASSERT_GE(c.hausdorff, 0.0) << "a probe was not measured";
    if (c.triangles < chosen.triangles) {
      EXPECT_GT(c.hausdorff, max_distance * diagonal) << r.settings[c.setting].Label() << " at " << c.triangles;
    }
  }
  EXPECT_GT(probes, 0u);
}

TEST(Sweep, FewestTrianglesWithinADistance) {
  const Scene torus = TorusScene();
  const double diagonal = double(torus.bounds().diagonal());
  SweepSpecPlain s = SmallSpec();
  s.curve_points = 0;
  s.surface_samples = 4000;
  s.lods = {{.ratio = 0.5, .max_distance = 0.01, .selection = SweepSelection::kFewestTriangles}, {.ratio = 0.1}};
  auto r = RunSweep(torus, s);
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_FALSE(r->surface_ranked);  // a closed original keeps its score; only the bound is a distance
  ExpectFewestWithin(*r, 0, 0.01, diagonal, r->original_triangles / 2);
  // A tighter bound keeps more triangles.
  s.lods[0].max_distance = 0.002;
  auto tight = RunSweep(torus, s);
  ASSERT_TRUE(tight.ok()) << tight.status().message();
  ExpectFewestWithin(*tight, 0, 0.002, diagonal, r->original_triangles / 2);
  EXPECT_GT(tight->candidates[tight->selected[0].candidate].triangles, r->candidates[r->selected[0].candidate].triangles);

  // Ranked by distance (asked, or an open original's fallback) the bound still applies and a
  // min_score does not.
  s.lods[0].max_distance = 0.01;
  s.metric = SweepMetric::kSurface;
  auto d = RunSweep(torus, s);
  ASSERT_TRUE(d.ok()) << d.status().message();
  ExpectFewestWithin(*d, 0, 0.01, diagonal, r->original_triangles / 2);
  const Scene terrain = TerrainScene();
  s.metric = SweepMetric::kAuto;
  s.lods[0].min_score = 0.9999;
  auto open = RunSweep(terrain, s);
  ASSERT_TRUE(open.ok()) << open.status().message();
  ASSERT_TRUE(open->surface_ranked);
  ExpectFewestWithin(*open, 0, 0.01, double(terrain.bounds().diagonal()), open->original_triangles / 2);
  EXPECT_LT(open->candidates[open->selected[0].candidate].score, 0.9999) << "the min_score was applied";

  // Bounds out of range, and METRIC_SURFACE searches without a distance bound, are refused.
  s.lods[0].max_distance = 1.5;
  EXPECT_NE(ValidateSweep(s).message().find("lods[0].max_distance"), std::string::npos) << ValidateSweep(s).message();
  s.lods[0].max_distance = 0;
  s.lods[0].min_score = 0;
  s.metric = SweepMetric::kSurface;
  EXPECT_NE(ValidateSweep(s).message().find("no max_distance"), std::string::npos) << ValidateSweep(s).message();
}

}  // namespace
}  // namespace lodsmith
