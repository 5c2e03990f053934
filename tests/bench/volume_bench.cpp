// Volumetric core timings (Google Benchmark): voxelizing a large real-asset-derived mesh at
// 256^3, the exact EDT of a 256^3 volume, marching cubes of a 256^3 volume, and scoring.
// Run: build/bin/volume_bench (not part of the test suite; the machine is shared and noisy).
#include <benchmark/benchmark.h>

#include <cmath>

#include "core/triangle_mesh.h"
#include "io/import.h"
#include "volume/distance.h"
#include "volume/marching_cubes.h"
#include "volume/score.h"
#include "volume/voxelize.h"

namespace lodsmith {
namespace {

// A dense closed mesh from a real asset: WusonOBJ remeshed through a fine voxel grid.
const TriangleMesh& BigMesh() {
  static const TriangleMesh mesh = [] {
    ImportOptions o;
    o.decode_images = false;
    auto s = ImportScene(std::string(LODSMITH_ASSIMP_MODELS) + "/OBJ/WusonOBJ.obj", o);
    TriangleMesh m = FlattenScene(*s);
    auto grid = MakeGrid(BoundsOf(m.positions), 400);
    auto v = Voxelize(m, *grid);
    return std::move(MarchingCubes(v->solid, *grid, &v->hits)).value();
  }();
  return mesh;
}

const VoxelizeResult& Volume256() {
  static const VoxelizeResult v = [] {
    auto grid = MakeGrid(BoundsOf(BigMesh().positions), 256);
    return std::move(Voxelize(BigMesh(), *grid)).value();
  }();
  return v;
}

void BM_Voxelize256(benchmark::State& state) {
  const TriangleMesh& m = BigMesh();
  auto grid = MakeGrid(BoundsOf(m.positions), 256);
  for (auto _ : state) benchmark::DoNotOptimize(Voxelize(m, *grid));
  state.counters["triangles"] = double(m.triangle_count());
}

void BM_Edt256(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(DistanceTransform(Volume256().solid));
}

void BM_MarchingCubes256(benchmark::State& state) {
  auto grid = MakeGrid(BoundsOf(BigMesh().positions), 256);
  for (auto _ : state) benchmark::DoNotOptimize(MarchingCubes(Volume256().solid, *grid, &Volume256().hits));
}

void BM_Score256(benchmark::State& state) {
  ScoreOptions o;
  auto ref = MakeScoreReference(BigMesh(), o);
  for (auto _ : state) benchmark::DoNotOptimize(ScoreAgainst(*ref, BigMesh(), o));
}

BENCHMARK(BM_Voxelize256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Edt256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MarchingCubes256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Score256)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace lodsmith

BENCHMARK_MAIN();
