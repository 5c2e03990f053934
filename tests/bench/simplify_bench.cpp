// Simplifier throughput side by side with meshoptimizer on a >= 1 M-triangle mesh made from a
// real asset (WusonOBJ remeshed through a 680^3 voxel grid): one target (50%), and a 4-target
// progressive run (50/25/10/1%) against four meshopt_simplify runs. Ratio lines at the end.
// `direct` uses every core (partitioned phases); the OneThread runs are the same work on one
// core (same bytes), for the per-core comparison with meshoptimizer, which is single-threaded.
// Run: build/bin/simplify_bench [--benchmark_repetitions=3]
#include <sys/resource.h>

#include "bench_main.h"
#include "core/triangle_mesh.h"
#include "io/import.h"
#include "simplify/meshopt_method.h"
#include "simplify/simplify.h"
#include "volume/marching_cubes.h"
#include "volume/voxelize.h"

namespace lodsmith {
namespace {

const Primitive& Mesh1M() {
  static const Primitive p = [] {
    ImportOptions o;
    o.decode_images = false;
    auto s = ImportScene(std::string(LODSMITH_ASSIMP_MODELS) + "/OBJ/WusonOBJ.obj", o);
    TriangleMesh m = FlattenScene(*s);
    auto grid = MakeGrid(BoundsOf(m.positions), 680);
    auto v = Voxelize(m, *grid);
    TriangleMesh r = std::move(MarchingCubes(v->solid, *grid, &v->hits)).value();
    Primitive q;
    q.positions = std::move(r.positions);
    q.indices = std::move(r.indices);
    return q;
  }();
  return p;
}

std::vector<size_t> Targets(std::vector<double> ratios) { return TargetsFromRatios(Mesh1M().indices.size() / 3, ratios); }

void Report(benchmark::State& state) {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  state.counters["triangles"] = double(Mesh1M().indices.size() / 3);
  state.counters["peak_rss_MiB"] = double(u.ru_maxrss) / 1024.0;
}

// `direct` to the ratios, in one progressive run, on `threads` (0: every core).
void RunDirect(benchmark::State& state, std::vector<double> ratios, unsigned threads) {
  const auto t = Targets(std::move(ratios));
  SimplifyOptions o;
  o.threads = threads;
  for (auto _ : state) benchmark::DoNotOptimize(Simplify({Mesh1M()}, t, o));
  Report(state);
}

void BM_Direct50(benchmark::State& state) { RunDirect(state, {0.5}, 0); }
void BM_Meshopt50(benchmark::State& state) {
  const auto t = Targets({0.5});
  for (auto _ : state) benchmark::DoNotOptimize(MeshoptSimplify({Mesh1M()}, t));
  Report(state);
}
void BM_DirectProgressive4(benchmark::State& state) { RunDirect(state, {0.5, 0.25, 0.1, 0.01}, 0); }
void BM_Direct50OneThread(benchmark::State& state) { RunDirect(state, {0.5}, 1); }
void BM_DirectProgressive4OneThread(benchmark::State& state) { RunDirect(state, {0.5, 0.25, 0.1, 0.01}, 1); }
void BM_Meshopt4Runs(benchmark::State& state) {
  const auto t = Targets({0.5, 0.25, 0.1, 0.01});
  for (auto _ : state) benchmark::DoNotOptimize(MeshoptSimplify({Mesh1M()}, t));  // one run per target
  Report(state);
}

BENCHMARK(BM_Meshopt50)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct50)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt4Runs)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DirectProgressive4)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct50OneThread)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DirectProgressive4OneThread)->Unit(benchmark::kMillisecond)->UseRealTime();
LODSMITH_BENCH_RATIO("BM_Meshopt50", "BM_Direct50");
LODSMITH_BENCH_RATIO("BM_Meshopt4Runs", "BM_DirectProgressive4");
LODSMITH_BENCH_RATIO("BM_Meshopt50", "BM_Direct50OneThread");
LODSMITH_BENCH_RATIO("BM_Meshopt4Runs", "BM_DirectProgressive4OneThread");

}  // namespace
}  // namespace lodsmith

LODSMITH_BENCH_MAIN();
