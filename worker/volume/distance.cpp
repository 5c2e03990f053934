#include "volume/distance.h"

#include <algorithm>
#include <limits>

#include "core/parallel.h"

namespace lodsmith {
namespace {

constexpr uint32_t kFar = DistanceField::kFar;  // the largest real value (3 * 1023^2) is far below

// Columns are processed in blocks of adjacent x so the gather and scatter read whole cache lines.
constexpr int kBlock = 16;

// Scratch for one 1D lower envelope of parabolas (Felzenszwalb & Huttenlocher).
struct EnvelopeScratch {
  explicit EnvelopeScratch(int n) : v(n), z(n + 1) {}
  std::vector<int32_t> v;
  std::vector<double> z;
};

// 1D squared distance transform of f (length n, kFar = no feature) written to d; when `arg` is
// given, the argmin position (-1 when the column has no feature). Ties go to the lower index.
void Envelope1D(const uint32_t* f, int n, uint32_t* d, int32_t* arg, EnvelopeScratch& s) {
  constexpr double kInfD = std::numeric_limits<double>::infinity();
  int32_t* v = s.v.data();
  double* z = s.z.data();
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] == kFar) continue;
    const double fq = double(f[q]) + double(q) * q;
    if (k < 0) {
      k = 0;
      v[0] = q;
      z[0] = -kInfD;
      z[1] = kInfD;
      continue;
    }
    auto intersect = [&](int p) { return (fq - (double(f[p]) + double(p) * p)) / (2.0 * (q - p)); };
    double sq = intersect(v[k]);
    while (sq <= z[k]) {  // z[0] = -inf ends the loop at k = 0
      --k;
      sq = intersect(v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = sq;
    z[k + 1] = kInfD;
  }
  if (k < 0) {
    std::fill(d, d + n, kFar);
    if (arg) std::fill(arg, arg + n, -1);
    return;
  }
  int j = 0;
  for (int q = 0; q < n; ++q) {
    while (z[j + 1] < q) ++j;
    const int64_t dq = int64_t(q) - v[j];
    d[q] = uint32_t(dq * dq) + f[v[j]];
    if (arg) arg[q] = v[j];
  }
}

}  // namespace

StatusOr<DistanceField> DistanceTransform(const BitVolume& volume, bool invert, const DistanceOptions& options) {
  const int n = volume.n();
  if (n <= 0) return InvalidArgument("empty volume");
  const size_t total = size_t(n) * n * n;
  const unsigned threads = ResolveThreads(options.threads);
  DistanceField out;
  out.n = n;
  out.squared.resize(total);  // transformed in place: peak memory is this array (+ nearest)
  if (options.nearest) out.nearest.resize(total);
  uint32_t* g = out.squared.data();
  uint32_t* near = options.nearest ? out.nearest.data() : nullptr;

  // Pass 1 (x): distance to the nearest feature in the row, by two sweeps.
  ParallelFor(size_t(n) * n, threads, [&](size_t b, size_t e, unsigned) {
    for (size_t row = b; row < e; ++row) {
      const int y = int(row % n), z = int(row / n);
      uint32_t* gr = g + row * n;
      uint32_t* nr = near ? near + row * n : nullptr;
      int last = -1;
      for (int x = 0; x < n; ++x) {
        if (volume.get(x, y, z) != invert) last = x;
        gr[x] = last < 0 ? kFar : uint32_t(x - last);
        if (nr) nr[x] = last < 0 ? UINT32_MAX : uint32_t(row * n + last);
      }
      last = -1;
      for (int x = n - 1; x >= 0; --x) {
        if (volume.get(x, y, z) != invert) last = x;
        if (last < 0) continue;
        const uint32_t dl = uint32_t(last - x);
        if (dl < gr[x]) {  // equal distance keeps the lower index, already there
          gr[x] = dl;
          if (nr) nr[x] = uint32_t(row * n + last);
        }
      }
      for (int x = 0; x < n; ++x)
        if (gr[x] != kFar) gr[x] *= gr[x];
    }
  });
  if (options.cancelled && options.cancelled()) return Cancelled("distance transform cancelled");

  // Passes 2 (y) and 3 (z): lower envelopes along columns. A work item is a block of kBlock
  // columns adjacent in x, gathered into contiguous scratch and scattered back in place (each
  // column's values are only read before they are written).
  const int blocks_x = (n + kBlock - 1) / kBlock;
  for (int axis = 1; axis <= 2; ++axis) {
    const size_t stride = axis == 1 ? size_t(n) : size_t(n) * n;
    ParallelFor(size_t(blocks_x) * n, threads, [&](size_t b, size_t e, unsigned) {
      EnvelopeScratch scratch(n);
      std::vector<uint32_t> f(size_t(kBlock) * n), d(n), nf(near ? size_t(kBlock) * n : 0);
      std::vector<int32_t> arg(near ? n : 0);
      for (size_t item = b; item < e; ++item) {
        const int x0 = int(item % blocks_x) * kBlock, o = int(item / blocks_x);
        const int w = std::min(kBlock, n - x0);
        // For y-columns o is z, for z-columns o is y.
        const size_t base = axis == 1 ? size_t(o) * n * n + x0 : size_t(o) * n + x0;
        for (int q = 0; q < n; ++q) {
          const uint32_t* src = g + base + q * stride;
          for (int i = 0; i < w; ++i) f[size_t(i) * n + q] = src[i];
          if (near) {
            const uint32_t* ns = near + base + q * stride;
            for (int i = 0; i < w; ++i) nf[size_t(i) * n + q] = ns[i];
          }
        }
        for (int i = 0; i < w; ++i) {
          const uint32_t* fi = f.data() + size_t(i) * n;
          Envelope1D(fi, n, d.data(), near ? arg.data() : nullptr, scratch);
          uint32_t* dst = g + base + i;
          for (int q = 0; q < n; ++q) dst[q * stride] = d[q];
          if (near) {
            const uint32_t* nfi = nf.data() + size_t(i) * n;
            uint32_t* ndst = near + base + i;
            for (int q = 0; q < n; ++q) ndst[q * stride] = arg[q] < 0 ? UINT32_MAX : nfi[arg[q]];
          }
        }
      }
    });
    if (options.cancelled && options.cancelled()) return Cancelled("distance transform cancelled");
  }
  return out;
}

}  // namespace lodsmith
