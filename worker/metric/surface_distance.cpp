#include "metric/surface_distance.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "core/parallel.h"
#include "core/triangle_grid.h"

namespace lodsmith {
namespace {

P3 Sub(const P3& a, const P3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double Dot(const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
P3 Cross(const P3& a, const P3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
P3 ToP3(const Vec3& v) { return {v[0], v[1], v[2]}; }

// Area-weighted deterministic samples: every vertex, then per triangle its share of `count`
// (error diffusion across triangles), at low-discrepancy barycentric points.
struct Samples {
  std::vector<P3> points;
  std::vector<double> weight;  // area represented by each sample (vertices weigh 0)
};

Samples Sample(const TriangleMesh& m, size_t count) {
  Samples s;
  for (const Vec3& v : m.positions) s.points.push_back(ToP3(v)), s.weight.push_back(0);
  const size_t nt = m.triangle_count();
  std::vector<double> area(nt);
  double total = 0;
  for (size_t t = 0; t < nt; ++t) {
    const P3 a = ToP3(m.positions[m.indices[3 * t]]), b = ToP3(m.positions[m.indices[3 * t + 1]]), c = ToP3(m.positions[m.indices[3 * t + 2]]);
    const P3 n = Cross(Sub(b, a), Sub(c, a));
    area[t] = 0.5 * std::sqrt(Dot(n, n));
    total += area[t];
  }
  if (!(total > 0)) return s;
  double carry = 0;
  for (size_t t = 0; t < nt; ++t) {
    const double want = area[t] / total * double(count) + carry;
    const size_t k = size_t(std::max(0.0, std::floor(want)));
    carry = want - double(k);
    const P3 a = ToP3(m.positions[m.indices[3 * t]]), b = ToP3(m.positions[m.indices[3 * t + 1]]), c = ToP3(m.positions[m.indices[3 * t + 2]]);
    for (size_t i = 0; i < k; ++i) {
      // R2 sequence (Roberts) folded into the triangle.
      double u = std::fmod(0.5 + 0.7548776662466927 * double(i + 1), 1.0), v = std::fmod(0.5 + 0.5698402909980532 * double(i + 1), 1.0);
      if (u + v > 1) u = 1 - u, v = 1 - v;
      s.points.push_back({a[0] + u * (b[0] - a[0]) + v * (c[0] - a[0]), a[1] + u * (b[1] - a[1]) + v * (c[1] - a[1]),
                          a[2] + u * (b[2] - a[2]) + v * (c[2] - a[2])});
      s.weight.push_back(area[t] / double(k));
    }
  }
  return s;
}

struct OneWay {
  double max = 0, weighted_sum = 0, weight = 0;
};

OneWay Measure(const Samples& from, const TriangleGrid& to, unsigned threads) {
  std::vector<double> d(from.points.size());
  ParallelFor(d.size(), threads, [&](size_t b, size_t e, unsigned) {
    for (size_t i = b; i < e; ++i) d[i] = std::sqrt(to.Nearest2(from.points[i]));
  });
  OneWay r;
  for (size_t i = 0; i < d.size(); ++i) {
    r.max = std::max(r.max, d[i]);
    r.weighted_sum += d[i] * from.weight[i];
    r.weight += from.weight[i];
  }
  return r;
}

}  // namespace

struct SurfaceReference::Impl {
  explicit Impl(const TriangleMesh& a, size_t samples) : mesh(a), grid(mesh), points(Sample(mesh, samples)) {}
  TriangleMesh mesh;
  TriangleGrid grid;  // over `mesh`
  Samples points;
  double diagonal = 0;
};

StatusOr<SurfaceReference> SurfaceReference::Make(const TriangleMesh& a, const SurfaceDistanceOptions& options) {
  if (a.triangle_count() == 0) return InvalidArgument("surface distance: a mesh has no triangles");
  auto impl = std::make_shared<Impl>(a, options.samples);
  impl->diagonal = BoundsOf(a.positions).diagonal();
  SurfaceReference r;
  r.impl = std::move(impl);
  return r;
}

StatusOr<SurfaceDistance> MeasureSurfaceDistance(const SurfaceReference& ref, const TriangleMesh& b, const SurfaceDistanceOptions& options) {
  if (!ref.impl) return InvalidArgument("surface distance: empty reference");
  if (b.triangle_count() == 0) return InvalidArgument("surface distance: a mesh has no triangles");
  const unsigned threads = ResolveThreads(options.threads);
  const TriangleGrid gb(b);
  const OneWay ab = Measure(ref.impl->points, gb, threads);
  const OneWay ba = Measure(Sample(b, options.samples), ref.impl->grid, threads);
  SurfaceDistance r;
  r.a_to_b_max = ab.max;
  r.b_to_a_max = ba.max;
  r.hausdorff = std::max(ab.max, ba.max);
  const double w = ab.weight + ba.weight;
  r.mean = w > 0 ? (ab.weighted_sum + ba.weighted_sum) / w : 0;
  r.diagonal = ref.impl->diagonal;
  return r;
}

StatusOr<SurfaceDistance> MeasureSurfaceDistance(const TriangleMesh& a, const TriangleMesh& b, const SurfaceDistanceOptions& options) {
  ASSIGN_OR_RETURN(SurfaceReference ref, SurfaceReference::Make(a, options));
  return MeasureSurfaceDistance(ref, b, options);
}

}  // namespace lodsmith
