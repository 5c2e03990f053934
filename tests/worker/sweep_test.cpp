// The sweep: candidate bookkeeping, selection rules, determinism, spec validation.
#include "pipeline/sweep.h"

#include <gtest/gtest.h>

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
  // BAKE bakes direct LODs too.
  s.methods = {LodMethod::kDirect};
  s.texture = SweepTexture::kBake;
  auto bake = RunSweep(*jaiqua, s);
  ASSERT_TRUE(bake.ok());
  EXPECT_EQ(bake->selected[0].scene.materials[0].name, "baked");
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
