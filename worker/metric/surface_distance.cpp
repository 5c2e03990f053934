#include "metric/surface_distance.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

#include "core/parallel.h"

namespace lodsmith {
namespace {

using P3 = std::array<double, 3>;

P3 Sub(const P3& a, const P3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double Dot(const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
P3 Cross(const P3& a, const P3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
P3 ToP3(const Vec3& v) { return {v[0], v[1], v[2]}; }

// Squared distance from p to triangle (a, b, c) (Ericson, Real-Time Collision Detection 5.1.5).
double PointTriangleDistance2(const P3& p, const P3& a, const P3& b, const P3& c) {
  const P3 ab = Sub(b, a), ac = Sub(c, a), ap = Sub(p, a);
  const double d1 = Dot(ab, ap), d2 = Dot(ac, ap);
  auto dist2 = [&](const P3& q) { const P3 d = Sub(p, q); return Dot(d, d); };
  if (d1 <= 0 && d2 <= 0) return dist2(a);
  const P3 bp = Sub(p, b);
  const double d3 = Dot(ab, bp), d4 = Dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return dist2(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return dist2({a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]});
  }
  const P3 cp = Sub(p, c);
  const double d5 = Dot(ab, cp), d6 = Dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return dist2(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return dist2({a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]});
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return dist2({b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2])});
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return dist2({a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w});
}

// Triangles binned into a uniform grid over their box; nearest queries search shells of cells.
class TriangleGrid {
 public:
  explicit TriangleGrid(const TriangleMesh& m) : m_(m) {
    const size_t nt = m.triangle_count();
    Box box = BoundsOf(m.positions);
    for (int c = 0; c < 3; ++c) lo_[c] = box.min[c], size_[c] = std::max<double>(box.max[c] - box.min[c], 1e-12);
    const double cells = std::clamp(std::cbrt(double(nt)) * 1.5, 1.0, 256.0);
    const double longest = std::max({size_[0], size_[1], size_[2]});
    cell_ = longest / cells;
    for (int c = 0; c < 3; ++c) n_[c] = std::max(1, int(std::ceil(size_[c] / cell_)));
    std::vector<uint32_t> count(size_t(n_[0]) * n_[1] * n_[2] + 1, 0);
    auto range = [&](size_t t, std::array<int, 3>& a, std::array<int, 3>& b) {
      for (int c = 0; c < 3; ++c) {
        double mn = std::numeric_limits<double>::infinity(), mx = -mn;
        for (int k = 0; k < 3; ++k) {
          const double v = m.positions[m.indices[3 * t + k]][c];
          mn = std::min(mn, v), mx = std::max(mx, v);
        }
        a[c] = Cell(mn, c), b[c] = Cell(mx, c);
      }
    };
    for (int pass = 0; pass < 2; ++pass) {
      for (size_t t = 0; t < nt; ++t) {
        std::array<int, 3> a, b;
        range(t, a, b);
        for (int z = a[2]; z <= b[2]; ++z)
          for (int y = a[1]; y <= b[1]; ++y)
            for (int x = a[0]; x <= b[0]; ++x) {
              const size_t i = Index(x, y, z);
              if (pass == 0) ++count[i + 1];
              else items_[fill_[i]++] = uint32_t(t);
            }
      }
      if (pass == 0) {
        for (size_t i = 1; i < count.size(); ++i) count[i] += count[i - 1];
        start_ = count;
        fill_.assign(count.begin(), count.end() - 1);
        items_.resize(count.back());
      }
    }
  }

  // Squared distance from p to the nearest triangle.
  double Nearest2(const P3& p) const {
    const int cx = Cell(p[0], 0), cy = Cell(p[1], 1), cz = Cell(p[2], 2);
    double best = std::numeric_limits<double>::infinity();
    // Distance from p to the grid box (a point outside starts its search at the box).
    double outside2 = 0;
    for (int c = 0; c < 3; ++c) {
      const double d = std::max({lo_[c] - p[c], p[c] - (lo_[c] + n_[c] * cell_), 0.0});
      outside2 += d * d;
    }
    const int max_r = std::max({n_[0], n_[1], n_[2]});
    for (int r = 0; r <= max_r; ++r) {
      // Every triangle not yet seen lies outside the cube of radius r cells around p's cell.
      const double reach = std::max(0.0, (r - 1) * cell_);
      if (best < std::numeric_limits<double>::infinity() && reach * reach + outside2 > best) break;
      for (int z = cz - r; z <= cz + r; ++z)
        for (int y = cy - r; y <= cy + r; ++y)
          for (int x = cx - r; x <= cx + r; ++x) {
            if (std::max({std::abs(x - cx), std::abs(y - cy), std::abs(z - cz)}) != r) continue;  // the shell only
            if (x < 0 || y < 0 || z < 0 || x >= n_[0] || y >= n_[1] || z >= n_[2]) continue;
            const size_t i = Index(x, y, z);
            for (uint32_t k = start_[i]; k < start_[i + 1]; ++k) {
              const uint32_t t = items_[k];
              best = std::min(best, PointTriangleDistance2(p, ToP3(m_.positions[m_.indices[3 * t]]),
                                                           ToP3(m_.positions[m_.indices[3 * t + 1]]),
                                                           ToP3(m_.positions[m_.indices[3 * t + 2]])));
            }
          }
    }
    return best;
  }

 private:
  int Cell(double v, int c) const { return std::clamp(int((v - lo_[c]) / cell_), 0, n_[c] - 1); }
  size_t Index(int x, int y, int z) const { return (size_t(z) * n_[1] + y) * n_[0] + x; }

  const TriangleMesh& m_;
  double lo_[3], size_[3], cell_ = 1;
  int n_[3];
  std::vector<uint32_t> start_, fill_, items_;
};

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
