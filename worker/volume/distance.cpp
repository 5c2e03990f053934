#include "volume/distance.h"

#include <algorithm>
#include <limits>

#include "core/parallel.h"

namespace lodsmith {
namespace {

constexpr int64_t kInf = int64_t(1) << 40;  // larger than any squared distance in a 1024^3 grid

// 1D squared distance transform of f (length n) by lower envelope of parabolas, writing d and,
// when `arg` is given, the argmin position. Scratch v (n ints) and z (n + 1 doubles).
void Envelope1D(const int64_t* f, int n, int64_t* d, int32_t* arg, int32_t* v, double* z) {
  constexpr double kInfD = std::numeric_limits<double>::infinity();
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] >= kInf) continue;  // no feature in this column position
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInfD;
      z[1] = kInfD;
      continue;
    }
    auto intersect = [&](int p) {
      return (double(f[q] + int64_t(q) * q) - double(f[p] + int64_t(p) * p)) / (2.0 * (q - p));
    };
    double s = intersect(v[k]);
    while (s <= z[k]) {  // z[0] = -inf ends the loop at k = 0
      --k;
      s = intersect(v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInfD;
  }
  if (k < 0) {
    for (int q = 0; q < n; ++q) {
      d[q] = kInf;
      if (arg) arg[q] = -1;
    }
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const int64_t dq = int64_t(q) - v[j];
    d[q] = dq * dq + f[v[j]];
    if (arg) arg[q] = v[j];
  }
}

}  // namespace

StatusOr<DistanceField> DistanceTransform(const BitVolume& volume, bool invert, const DistanceOptions& options) {
  const int n = volume.n();
  if (n <= 0) return InvalidArgument("empty volume");
  const size_t total = size_t(n) * n * n;
  const unsigned threads = ResolveThreads(options.threads);
  std::vector<int64_t> g(total);
  std::vector<uint32_t> near;
  if (options.nearest) near.resize(total);

  // Pass 1 (x): distance to the nearest feature in the row, by two sweeps.
  ParallelFor(size_t(n) * n, threads, [&](size_t b, size_t e, unsigned) {
    for (size_t row = b; row < e; ++row) {
      const int y = int(row % n), z = int(row / n);
      int64_t* gr = g.data() + row * n;
      uint32_t* nr = options.nearest ? near.data() + row * n : nullptr;
      int last = -1;
      for (int x = 0; x < n; ++x) {
        if (volume.get(x, y, z) != invert) last = x;
        gr[x] = last < 0 ? kInf : x - last;
        if (nr) nr[x] = last < 0 ? UINT32_MAX : uint32_t(row * n + last);
      }
      last = -1;
      for (int x = n - 1; x >= 0; --x) {
        if (volume.get(x, y, z) != invert) last = x;
        if (last >= 0 && last - x < gr[x]) {
          gr[x] = last - x;
          if (nr) nr[x] = uint32_t(row * n + last);
        } else if (last >= 0 && last - x == gr[x] && nr && uint32_t(row * n + last) < nr[x]) {
          nr[x] = uint32_t(row * n + last);
        }
      }
      for (int x = 0; x < n; ++x)
        if (gr[x] < kInf) gr[x] *= gr[x];
    }
  });
  if (options.cancelled && options.cancelled()) return Cancelled("distance transform cancelled");

  // Passes 2 (y) and 3 (z): lower envelopes along columns, gathered into a contiguous buffer.
  for (int axis = 1; axis <= 2; ++axis) {
    const size_t stride = axis == 1 ? size_t(n) : size_t(n) * n;
    std::vector<uint32_t> near_prev;
    if (options.nearest) near_prev = near;
    ParallelFor(size_t(n) * n, threads, [&](size_t b, size_t e, unsigned) {
      std::vector<int64_t> f(n), d(n);
      std::vector<int32_t> arg(n), v(n);
      std::vector<double> zb(n + 1);
      for (size_t col = b; col < e; ++col) {
        // col enumerates the other two coordinates: for y-columns (x, z), for z-columns (x, y).
        const size_t x = col % n, o = col / n;
        const size_t base = axis == 1 ? o * n * n + x : o * n + x;
        for (int q = 0; q < n; ++q) f[q] = g[base + q * stride];
        Envelope1D(f.data(), n, d.data(), options.nearest ? arg.data() : nullptr, v.data(), zb.data());
        for (int q = 0; q < n; ++q) {
          g[base + q * stride] = d[q];
          if (options.nearest) near[base + q * stride] = arg[q] < 0 ? UINT32_MAX : near_prev[base + size_t(arg[q]) * stride];
        }
      }
    });
    if (options.cancelled && options.cancelled()) return Cancelled("distance transform cancelled");
  }
  DistanceField out;
  out.n = n;
  out.squared.resize(total);
  for (size_t i = 0; i < total; ++i) out.squared[i] = g[i] >= kInf ? DistanceField::kFar : uint32_t(g[i]);
  if (options.nearest) out.nearest = std::move(near);
  return out;
}

}  // namespace lodsmith
