// Simplifier throughput side by side with meshoptimizer on a >= 1 M-triangle mesh made from a
// real asset (WusonOBJ remeshed through a 680^3 voxel grid): each target alone (50, 25, 10, 1%),
// and a 4-target progressive run (50/25/10/1%) against four meshopt_simplify runs. Ratio lines
// at the end.
// `direct` uses every core (partitioned phases); the OneThread runs are the same work on one
// core (same bytes), for the per-core comparison with meshoptimizer, which is single-threaded.
// The AlongX and ShuffledTriangles runs are the same mesh in a worse order (see Mesh1MAlongX).
// Run: build/bin/simplify_bench [--benchmark_repetitions=3 --benchmark_enable_random_interleaving=true]
// (interleaving shuffles the repetitions of all runs together, so a VM whose speed drifts during
// the run shifts peer and ours alike instead of skewing their ratio).
#include <sys/resource.h>

#include <array>
#include <map>
#include <unordered_map>

#include "../reorder.h"
#include "bench_main.h"
#include "core/triangle_mesh.h"
#include "io/import.h"
#include "simplify/meshopt_method.h"
#include "simplify/simplify.h"
#include "volume/marching_cubes.h"
#include "volume/voxelize.h"

namespace lodsmith {
namespace {

using test::Iota;
using test::Renumbered;
using test::Shuffled;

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

// A textured mesh of >= 1 M triangles: jaiqua (4,130 triangles, UV seams) Loop-subdivided four
// times, UVs interpolated linearly (so they are no longer linear in the smoothed positions:
// the attribute term counts there, as on a sculpt or a scan). Written here (no Debian library
// subdivides); normals dropped.
Primitive LoopSubdivide(const Primitive& in) {
  // Position topology: attribute vertices welded by position.
  std::map<std::array<float, 3>, uint32_t> ids;
  std::vector<uint32_t> pid(in.positions.size());
  std::vector<Vec3> pos;
  for (size_t i = 0; i < in.positions.size(); ++i) {
    const Vec3& q = in.positions[i];
    auto [it, fresh] = ids.emplace(std::array<float, 3>{q[0], q[1], q[2]}, uint32_t(pos.size()));
    if (fresh) pos.push_back(q);
    pid[i] = it->second;
  }
  auto key = [](uint32_t a, uint32_t b) { return uint64_t(std::min(a, b)) << 32 | std::max(a, b); };
  std::unordered_map<uint64_t, std::vector<uint32_t>> opposite;  // position edge -> apexes
  std::vector<std::vector<uint32_t>> ring(pos.size());
  for (size_t t = 0; t < in.indices.size(); t += 3)
    for (int c = 0; c < 3; ++c) {
      const uint32_t a = pid[in.indices[t + c]], b = pid[in.indices[t + (c + 1) % 3]], x = pid[in.indices[t + (c + 2) % 3]];
      opposite[key(a, b)].push_back(x);
      ring[a].push_back(b), ring[b].push_back(a);
    }
  std::vector<uint8_t> boundary(pos.size(), 0);
  for (const auto& [k, o] : opposite)
    if (o.size() != 2) boundary[k >> 32] = boundary[uint32_t(k)] = 1;
  Primitive out;
  for (size_t i = 0; i < in.positions.size(); ++i) {  // even vertices: the Loop mask
    const uint32_t v = pid[i];
    std::vector<uint32_t> r = ring[v];
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
    Vec3 q = pos[v];
    const size_t n = r.size();
    if (!boundary[v] && n >= 3) {
      const double beta = n > 3 ? 3.0 / (8.0 * double(n)) : 3.0 / 16.0;
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (uint32_t y : r) sum += pos[y][c];
        q[c] = float((1 - double(n) * beta) * pos[v][c] + beta * sum);
      }
    }
    out.positions.push_back(q);
    out.uv0.push_back(in.uv0[i]);
  }
  std::unordered_map<uint64_t, uint32_t> odd;  // attribute edge -> new vertex
  auto mid = [&](uint32_t i, uint32_t j) {
    auto [it, fresh] = odd.emplace(key(i, j), uint32_t(out.positions.size()));
    if (!fresh) return it->second;
    const uint32_t a = pid[i], b = pid[j];
    const std::vector<uint32_t>& o = opposite[key(a, b)];
    Vec3 q;
    for (int c = 0; c < 3; ++c)
      q[c] = o.size() == 2 ? 0.375f * (pos[a][c] + pos[b][c]) + 0.125f * (pos[o[0]][c] + pos[o[1]][c]) : 0.5f * (pos[a][c] + pos[b][c]);
    out.positions.push_back(q);
    out.uv0.push_back({0.5f * (in.uv0[i][0] + in.uv0[j][0]), 0.5f * (in.uv0[i][1] + in.uv0[j][1])});
    return it->second;
  };
  for (size_t t = 0; t < in.indices.size(); t += 3) {
    const uint32_t a = in.indices[t], b = in.indices[t + 1], c = in.indices[t + 2];
    const uint32_t ab = mid(a, b), bc = mid(b, c), ca = mid(c, a);
    out.indices.insert(out.indices.end(), {a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca});
  }
  return out;
}
const Primitive& Mesh1MTextured() {
  static const Primitive p = [] {
    ImportOptions o;
    o.decode_images = false;
    auto s = ImportScene(std::string(LODSMITH_TEST_DATA) + "/ogre/jaiqua.obj", o);
    Primitive q = s->primitives.at(0);
    q.normals.clear();
    for (int level = 0; level < 4; ++level) q = LoopSubdivide(q);
    return q;
  }();
  return p;
}

// The same mesh in orders a user's file may come in: vertices numbered along x (the slabs cut
// along z, its longest side), or triangles in a random order.
const Primitive& Mesh1MAlongX() {
  static const Primitive p = [] {
    const Primitive& m = Mesh1M();
    std::vector<uint32_t> order = Iota(m.positions.size());
    std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return m.positions[a][0] < m.positions[b][0]; });
    return Renumbered(m, order, Iota(m.indices.size() / 3));
  }();
  return p;
}
const Primitive& Mesh1MShuffledTriangles() {
  static const Primitive p = [] {
    const Primitive& m = Mesh1M();
    return Renumbered(m, Iota(m.positions.size()), Shuffled(m.indices.size() / 3, 12345));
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

// The peer as meshoptimizer runs it: without the repeated-triangle check the product's meshopt
// method adds (MeshoptOptions::drop_repeats; direct's own check reads the topology it builds
// anyway), which would charge the peer for lodsmith's work.
MeshoptOptions PeerOptions() {
  MeshoptOptions o;
  o.drop_repeats = false;
  return o;
}

// meshopt_simplify to the ratios, one run per target.
void RunMeshopt(benchmark::State& state, std::vector<double> ratios) {
  const auto t = Targets(std::move(ratios));
  for (auto _ : state) benchmark::DoNotOptimize(MeshoptSimplify({Mesh1M()}, t, PeerOptions()));
  Report(state);
}

void BM_Direct50(benchmark::State& state) { RunDirect(state, {0.5}, 0); }
void BM_Meshopt50(benchmark::State& state) { RunMeshopt(state, {0.5}); }
void BM_DirectProgressive4(benchmark::State& state) { RunDirect(state, {0.5, 0.25, 0.1, 0.01}, 0); }
void BM_Direct50OneThread(benchmark::State& state) { RunDirect(state, {0.5}, 1); }
void BM_DirectProgressive4OneThread(benchmark::State& state) { RunDirect(state, {0.5, 0.25, 0.1, 0.01}, 1); }
void BM_Meshopt4Runs(benchmark::State& state) { RunMeshopt(state, {0.5, 0.25, 0.1, 0.01}); }

// Each smaller target alone, side by side (the issue asks for throughput per target): `direct`
// runs the whole way down to it, meshopt one run of its own.
void BM_Meshopt25(benchmark::State& state) { RunMeshopt(state, {0.25}); }
void BM_Direct25(benchmark::State& state) { RunDirect(state, {0.25}, 0); }
void BM_Meshopt10(benchmark::State& state) { RunMeshopt(state, {0.1}); }
void BM_Direct10(benchmark::State& state) { RunDirect(state, {0.1}, 0); }
void BM_Meshopt1(benchmark::State& state) { RunMeshopt(state, {0.01}); }
void BM_Direct1(benchmark::State& state) { RunDirect(state, {0.01}, 0); }

void BM_Meshopt4RunsTextured(benchmark::State& state) {
  const auto t = TargetsFromRatios(Mesh1MTextured().indices.size() / 3, {0.5, 0.25, 0.1, 0.01});
  for (auto _ : state) benchmark::DoNotOptimize(MeshoptSimplify({Mesh1MTextured()}, t, PeerOptions()));
  state.counters["triangles"] = double(Mesh1MTextured().indices.size() / 3);
}
void BM_DirectProgressive4Textured(benchmark::State& state) {
  const auto t = TargetsFromRatios(Mesh1MTextured().indices.size() / 3, {0.5, 0.25, 0.1, 0.01});
  for (auto _ : state) benchmark::DoNotOptimize(Simplify({Mesh1MTextured()}, t));
  state.counters["triangles"] = double(Mesh1MTextured().indices.size() / 3);
}
void BM_Meshopt50AlongX(benchmark::State& state) {
  const Primitive& m = Mesh1MAlongX();  // built before the clock starts
  const auto t = Targets({0.5});
  for (auto _ : state) benchmark::DoNotOptimize(MeshoptSimplify({m}, t, PeerOptions()));
}
void BM_Direct50AlongX(benchmark::State& state) {
  const Primitive& m = Mesh1MAlongX();  // built before the clock starts
  const auto t = Targets({0.5});
  for (auto _ : state) benchmark::DoNotOptimize(Simplify({m}, t));
}
void BM_Meshopt50ShuffledTriangles(benchmark::State& state) {
  const Primitive& m = Mesh1MShuffledTriangles();  // built before the clock starts
  const auto t = Targets({0.5});
  for (auto _ : state) benchmark::DoNotOptimize(MeshoptSimplify({m}, t, PeerOptions()));
}
void BM_Direct50ShuffledTriangles(benchmark::State& state) {
  const Primitive& m = Mesh1MShuffledTriangles();  // built before the clock starts
  const auto t = Targets({0.5});
  for (auto _ : state) benchmark::DoNotOptimize(Simplify({m}, t));
}

BENCHMARK(BM_Meshopt50)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct50)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt4Runs)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DirectProgressive4)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt25)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct25)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt10)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct10)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct50OneThread)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DirectProgressive4OneThread)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt4RunsTextured)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DirectProgressive4Textured)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt50AlongX)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct50AlongX)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Meshopt50ShuffledTriangles)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Direct50ShuffledTriangles)->Unit(benchmark::kMillisecond)->UseRealTime();
LODSMITH_BENCH_RATIO("BM_Meshopt50", "BM_Direct50");
LODSMITH_BENCH_RATIO("BM_Meshopt4Runs", "BM_DirectProgressive4");
LODSMITH_BENCH_RATIO("BM_Meshopt25", "BM_Direct25");
LODSMITH_BENCH_RATIO("BM_Meshopt10", "BM_Direct10");
LODSMITH_BENCH_RATIO("BM_Meshopt1", "BM_Direct1");
LODSMITH_BENCH_RATIO("BM_Meshopt50", "BM_Direct50OneThread");
LODSMITH_BENCH_RATIO("BM_Meshopt4Runs", "BM_DirectProgressive4OneThread");
LODSMITH_BENCH_RATIO("BM_Meshopt4RunsTextured", "BM_DirectProgressive4Textured");
LODSMITH_BENCH_RATIO("BM_Meshopt50AlongX", "BM_Direct50AlongX");
LODSMITH_BENCH_RATIO("BM_Meshopt50ShuffledTriangles", "BM_Direct50ShuffledTriangles");

}  // namespace
}  // namespace lodsmith

LODSMITH_BENCH_MAIN();
