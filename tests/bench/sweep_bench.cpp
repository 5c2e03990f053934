// The sweep's shared plan against running every candidate on its own (a simplify to that one
// target plus a score with its own reference), on the same settings and targets, side by side.
// Thesis-style sweep on spider.obj (direct + voxel open/close in {0,1}^2, grid 128, 3 LODs +
// 10 curve points, score grid 256). Run: build/bin/sweep_bench; the ratio line is for NOTES.
#include "bench_main.h"
#include "core/triangle_mesh.h"
#include "io/import.h"
#include "pipeline/lod_methods.h"
#include "pipeline/sweep.h"
#include "volume/score.h"

namespace lodsmith {
namespace {

const Scene& Spider() {
  static const Scene s = [] {
    auto r = ImportScene(std::string(LODSMITH_ASSIMP_MODELS) + "/OBJ/spider.obj");
    return std::move(r).value();
  }();
  return s;
}

SweepSpecPlain Spec() {
  SweepSpecPlain s;
  s.methods = {LodMethod::kDirect, LodMethod::kVoxel};
  s.voxel_grid = 128;
  s.open = {0, 1};
  s.close = {0, 1};
  s.curve_points = 10;
  s.texture = SweepTexture::kNone;
  return s;
}

void BM_SweepShared(benchmark::State& state) {
  size_t candidates = 0;
  for (auto _ : state) {
    auto r = RunSweep(Spider(), Spec());
    candidates = r->candidates.size();
    benchmark::DoNotOptimize(r);
  }
  state.counters["candidates"] = double(candidates);
}

// Every candidate alone: its method run to its one target, then scored against a reference
// built for it (what a naive job queue of independent candidates would do).
void BM_SweepIndependent(benchmark::State& state) {
  const SweepSpecPlain spec = Spec();
  auto plan = RunSweep(Spider(), spec);  // only to list the same candidates
  for (auto _ : state) {
    for (const SweepCandidate& c : plan->candidates) {
      const SweepSetting& set = plan->settings[c.setting];
      MethodOptions m;
      m.method = set.method;
      m.voxel_grid = set.voxel_grid;
      m.open = set.open;
      m.close = set.close;
      auto lod = RunMethod(Spider(), {c.target}, m);
      Scene s;
      s.primitives = lod->lods[0].primitives;
      ScoreOptions so;
      so.grid = spec.score_grid;
      benchmark::DoNotOptimize(Score(FlattenScene(Spider()), FlattenScene(s), so));
    }
  }
  state.counters["candidates"] = double(plan->candidates.size());
}

BENCHMARK(BM_SweepIndependent)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_SweepShared)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
LODSMITH_BENCH_RATIO("BM_SweepIndependent", "BM_SweepShared");

}  // namespace
}  // namespace lodsmith

LODSMITH_BENCH_MAIN();
