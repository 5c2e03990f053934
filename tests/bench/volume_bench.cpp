// Volumetric core timings (Google Benchmark), side by side with OpenVDB where it has a peer:
// voxelizing a >= 400 k-triangle real-asset-derived mesh at 256^3 (ours vs OpenVDB's
// meshToLevelSet on the same mesh and voxel size), the exact EDT of a 256^3 volume, marching
// cubes of a 256^3 volume, and scoring a >= 1 M-triangle candidate at 256^3.
// Run: build/bin/volume_bench [--benchmark_repetitions=5]; the ratio lines at the end are the
// figures for docs/NOTES.md. Not part of the test suite (the machine is shared and noisy).
#include <cmath>
#include <map>

#include "bench_main.h"
#include "core/triangle_mesh.h"
#include "io/import.h"
#include "volume/distance.h"
#include "volume/marching_cubes.h"
#include "volume/score.h"
#include "volume/voxelize.h"

#ifdef LODSMITH_HAVE_OPENVDB
#include <openvdb/openvdb.h>
#include <openvdb/tools/MeshToVolume.h>
#endif

namespace lodsmith {
namespace {

// A dense closed mesh from a real asset: WusonOBJ remeshed through an N^3 voxel grid (the
// triangle count grows as N^2: 420 gives ~410 k, 680 gives ~1.1 M).
const TriangleMesh& Remeshed(int n) {
  static std::map<int, TriangleMesh> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  ImportOptions o;
  o.decode_images = false;
  auto s = ImportScene(std::string(LODSMITH_ASSIMP_MODELS) + "/OBJ/WusonOBJ.obj", o);
  TriangleMesh m = FlattenScene(*s);
  auto grid = MakeGrid(BoundsOf(m.positions), n);
  auto v = Voxelize(m, *grid);
  return cache[n] = std::move(MarchingCubes(v->solid, *grid, &v->hits)).value();
}

const TriangleMesh& Mesh400k() { return Remeshed(420); }
const TriangleMesh& Mesh1M() { return Remeshed(680); }

const VoxelizeResult& Volume256() {
  static const VoxelizeResult v = [] {
    auto grid = MakeGrid(BoundsOf(Mesh400k().positions), 256);
    return std::move(Voxelize(Mesh400k(), *grid)).value();
  }();
  return v;
}

void BM_Voxelize256(benchmark::State& state) {
  const TriangleMesh& m = Mesh400k();
  auto grid = MakeGrid(BoundsOf(m.positions), 256);
  for (auto _ : state) benchmark::DoNotOptimize(Voxelize(m, *grid));
  state.counters["triangles"] = double(m.triangle_count());
}

#ifdef LODSMITH_HAVE_OPENVDB
// The peer: OpenVDB's signed narrow-band level set (half width 3 voxels, interior by its sign
// flood fill) of the same mesh with the same voxel size and origin, on all cores (TBB).
void BM_OpenVdbMeshToLevelSet256(benchmark::State& state) {
  openvdb::initialize();
  const TriangleMesh& m = Mesh400k();
  auto grid = MakeGrid(BoundsOf(m.positions), 256);
  std::vector<openvdb::Vec3s> points(m.positions.size());
  for (size_t i = 0; i < points.size(); ++i) {
    const Vec3 p = m.positions[i];
    points[i] = openvdb::Vec3s(float(p[0] - grid->origin[0]), float(p[1] - grid->origin[1]), float(p[2] - grid->origin[2]));
  }
  std::vector<openvdb::Vec3I> tris(m.triangle_count());
  for (size_t t = 0; t < tris.size(); ++t)
    tris[t] = openvdb::Vec3I(m.indices[3 * t], m.indices[3 * t + 1], m.indices[3 * t + 2]);
  auto xform = openvdb::math::Transform::createLinearTransform(grid->voxel_size);
  for (auto _ : state) {
    auto ls = openvdb::tools::meshToLevelSet<openvdb::FloatGrid>(*xform, points, tris, 3.0f);
    benchmark::DoNotOptimize(ls->activeVoxelCount());
  }
  state.counters["triangles"] = double(m.triangle_count());
}
BENCHMARK(BM_OpenVdbMeshToLevelSet256)->Unit(benchmark::kMillisecond)->UseRealTime();
LODSMITH_BENCH_RATIO("BM_OpenVdbMeshToLevelSet256", "BM_Voxelize256");
#endif

void BM_Edt256(benchmark::State& state) {
  Volume256();  // build the input outside the timed loop
  for (auto _ : state) benchmark::DoNotOptimize(DistanceTransform(Volume256().solid));
}

void BM_EdtNearest256(benchmark::State& state) {
  Volume256();
  DistanceOptions o;
  o.nearest = true;
  for (auto _ : state) benchmark::DoNotOptimize(DistanceTransform(Volume256().solid, false, o));
}

void BM_MarchingCubes256(benchmark::State& state) {
  Volume256();
  auto grid = MakeGrid(BoundsOf(Mesh400k().positions), 256);
  for (auto _ : state) benchmark::DoNotOptimize(MarchingCubes(Volume256().solid, *grid, &Volume256().hits));
}

// Scoring one candidate against a prepared original (the sweep's inner loop): the candidate is a
// >= 1 M-triangle mesh, the original's solid is built once.
void BM_Score1M256(benchmark::State& state) {
  ScoreOptions o;
  auto ref = MakeScoreReference(Mesh400k(), o);
  o.candidates_without_repeats = true;  // as the sweep scores its own candidates
  const TriangleMesh& candidate = Mesh1M();
  for (auto _ : state) benchmark::DoNotOptimize(ScoreAgainst(*ref, candidate, o));
  state.counters["triangles"] = double(candidate.triangle_count());
}

// The voxelizer's look for repeated triangles (part of every Voxelize), on its own.
void BM_RepeatedTriangles1M(benchmark::State& state) {
  const TriangleMesh& m = Mesh1M();
  for (auto _ : state) benchmark::DoNotOptimize(RepeatedTriangles(m, unsigned(state.range(0))));
  state.counters["triangles"] = double(m.triangle_count());
}

BENCHMARK(BM_Voxelize256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RepeatedTriangles1M)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Edt256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EdtNearest256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_MarchingCubes256)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Score1M256)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace lodsmith

LODSMITH_BENCH_MAIN();
