#include "volume/voxelize.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <string>

#include "core/parallel.h"

namespace lodsmith {
namespace {

constexpr int kFracBits = 16;
constexpr double kFixed = double(1 << kFracBits);

// Fixed-point projected coordinates. Edge functions multiply two coordinate differences, so
// int64 is exact while every |coordinate| < 2^30 (a triangle within 16384 voxels of the grid's
// origin, which is every triangle of an original and nearly every candidate); a triangle reaching
// farther (a candidate's stray vertex, anything up to the 1e9-voxel cut-off) takes __int128.
template <typename Int>
struct Fixed2 {
  Int u, v;
};
constexpr int64_t kInt64Safe = int64_t(1) << 30;
// Triangles narrower than this many rays scan their bounding box's rows whole.
constexpr int64_t kSpanWidth = 8;

// Top-left rule for a counter-clockwise triangle (in (u, v) with v up): an edge owns the points
// exactly on it if it is a "left" edge (going down, dv < 0) or a "top" edge (horizontal, going
// left, du < 0). Adjacent triangles traverse a shared edge in opposite directions, so exactly one
// owns it.
template <typename Int>
inline bool OwnsEdge(const Fixed2<Int>& a, const Fixed2<Int>& b) {
  const Int du = b.u - a.u, dv = b.v - a.v;
  return dv < 0 || (dv == 0 && du < 0);
}

// Edge function: > 0 when p is to the left of a->b.
template <typename Int>
inline Int Edge(const Fixed2<Int>& a, const Fixed2<Int>& b, Int pu, Int pv) {
  return (b.u - a.u) * (pv - a.v) - (b.v - a.v) * (pu - a.u);
}

// Rasterizes a counter-clockwise triangle (q, d: fixed-point projection and depth; `area` its
// doubled signed area, > 0) onto the rays of an n x n grid; calls emit(ray_index, depth).
// Each row scans only the span its three edges leave open (computed in double, widened by a ray
// each side; the exact integer test decides every ray), so a long sliver across the grid costs
// its hits and rows, not its bounding box.
template <typename Int, typename Emit>
void RasterizeFixed(const Fixed2<Int> q[3], const double d[3], Int area, int n, Emit&& emit) {
  const Int half = Int(1) << (kFracBits - 1), one = Int(1) << kFracBits;
  Int umin = std::min({q[0].u, q[1].u, q[2].u}), umax = std::max({q[0].u, q[1].u, q[2].u});
  Int vmin = std::min({q[0].v, q[1].v, q[2].v}), vmax = std::max({q[0].v, q[1].v, q[2].v});
  // Ray centres at (i + 0.5, j + 0.5) in voxel units: the first and last centre in [lo, hi],
  // clamped to the grid (the bounds are clamped first so the shifts stay in range).
  const Int lim = Int(n + 2) * one;
  auto clamp = [&](Int x) {  // int64 coordinates are below 2^30: their shifts fit as they are
    if constexpr (sizeof(Int) > sizeof(int64_t)) return std::max<Int>(-lim, std::min<Int>(x, lim));
    else return x;
  };
  auto first_center = [&](Int lo) { return std::max<int64_t>(int64_t((clamp(lo) - half + one - 1) >> kFracBits), 0); };
  auto last_center = [&](Int hi) { return std::min<int64_t>(int64_t((clamp(hi) - half) >> kFracBits), n - 1); };
  const int64_t i0 = first_center(umin), i1 = last_center(umax);
  const int64_t j0 = first_center(vmin), j1 = last_center(vmax);
  if (i0 > i1 || j0 > j1) return;
  const Fixed2<Int>* from[3] = {&q[1], &q[2], &q[0]};
  const Fixed2<Int>* to[3] = {&q[2], &q[0], &q[1]};
  const bool own0 = OwnsEdge(q[1], q[2]), own1 = OwnsEdge(q[2], q[0]), own2 = OwnsEdge(q[0], q[1]);
  const double inv_area = 1.0 / double(area);
  for (int64_t j = j0; j <= j1; ++j) {
    const Int pv = Int(j) * one + half;
    // Edge k is w_k(pu) = (b.u - a.u)(pv - a.v) - (b.v - a.v)(pu - a.u) >= 0.
    double lo = double(i0), hi = double(i1);
    for (int k = 0; k < 3 && lo <= hi && i1 - i0 >= kSpanWidth; ++k) {
      const Fixed2<Int>& a = *from[k];
      const Fixed2<Int>& b = *to[k];
      const Int dv = b.v - a.v;
      const Int c = (b.u - a.u) * (pv - a.v);  // w_k = c - dv (pu - a.u)
      if (dv == 0) {
        if (c < 0) hi = lo - 1;  // the row lies outside this edge
        continue;
      }
      // pu - a.u <= c / dv (dv > 0) or >= c / dv (dv < 0), in ray indices: pu = i one + half.
      const double x = (double(c) / double(dv) + double(a.u) - double(half)) / double(one);
      if (dv > 0) hi = std::min(hi, std::floor(x) + 1);
      else lo = std::max(lo, std::ceil(x) - 1);
    }
    if (lo > hi) continue;
    const int64_t ilo = int64_t(lo), ihi = int64_t(hi);  // within [i0, i1]
    for (int64_t i = ilo; i <= ihi; ++i) {
      const Int pu = Int(i) * one + half;
      const Int w0 = Edge(q[1], q[2], pu, pv), w1 = Edge(q[2], q[0], pu, pv), w2 = Edge(q[0], q[1], pu, pv);
      if (w0 < 0 || w1 < 0 || w2 < 0) continue;
      if ((w0 == 0 && !own0) || (w1 == 0 && !own1) || (w2 == 0 && !own2)) continue;
      const double depth = (double(w0) * d[0] + double(w1) * d[1] + double(w2) * d[2]) * inv_area;
      emit(size_t(j) * n + size_t(i), float(depth));
    }
  }
}

// Whether every coordinate of `p` snaps inside int64's exact range (kInt64Safe).
inline bool FitsInt64(const Vec3d p[3]) {
  constexpr double kLimit = double(kInt64Safe) / kFixed - 1;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k)
      if (!(std::abs(p[i][k]) < kLimit)) return false;
  return true;
}

// Rasterizes triangle `p` (grid coordinates, finite, |p| < 1e9; within FitsInt64 for int64_t)
// onto the rays of `axis`.
template <typename Int, typename Emit>
void RasterizeTriangleAs(const Vec3d p[3], int axis, int n, Emit&& emit) {
  const int au = (axis + 1) % 3, av = (axis + 2) % 3;
  Fixed2<Int> q[3];
  double d[3];
  for (int i = 0; i < 3; ++i) {
    q[i] = {Int(std::llround(p[i][au] * kFixed)), Int(std::llround(p[i][av] * kFixed))};
    d[i] = p[i][axis];
  }
  Int area = Edge(q[0], q[1], q[2].u, q[2].v);
  if (area == 0) return;  // edge-on to this axis
  if (area < 0) {
    std::swap(q[1], q[2]);
    std::swap(d[1], d[2]);
    area = -area;
  }
  RasterizeFixed(q, d, area, n, emit);
}

// `fits`: the caller knows every triangle FitsInt64 (checked once per mesh).
template <typename Emit>
void RasterizeTriangle(const Vec3d p[3], int axis, int n, bool fits, Emit&& emit) {
  if (fits || FitsInt64(p)) RasterizeTriangleAs<int64_t>(p, axis, n, emit);
  else RasterizeTriangleAs<__int128>(p, axis, n, emit);
}

}  // namespace

float SurfaceHits::EdgeHit(int a, int u, int v, int c) const {
  const AxisHits& h = axis[a];
  if (h.offsets.empty()) return -1.0f;
  const size_t ray = size_t(v) * n + size_t(u);
  const float* b = h.depth.data() + h.offsets[ray];
  const float* e = h.depth.data() + h.offsets[ray + 1];
  const float lo = float(c) + 0.5f, hi = float(c) + 1.5f;
  const float* it = std::upper_bound(b, e, lo);
  return (it != e && *it < hi) ? *it : -1.0f;
}

namespace {

// Voxelizes `mesh`, leaving out the triangles in `skip` (ascending).
StatusOr<VoxelizeResult> VoxelizeWithout(const TriangleMesh& mesh, const VoxelGrid& grid, const VoxelizeOptions& options,
                                         const std::vector<uint32_t>& skip) {
  const int n = grid.n;
  const size_t nv = mesh.positions.size();
  const unsigned threads = ResolveThreads(options.threads);
  std::vector<Vec3d> tri;
  tri.reserve(mesh.indices.size());
  const double inv = 1.0 / grid.voxel_size;
  size_t next_skip = 0;
  bool fits = true;  // every triangle FitsInt64 (an original always does: it spans the grid)
  for (size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const uint32_t a = mesh.indices[t], b = mesh.indices[t + 1], c = mesh.indices[t + 2];
    if (a >= nv || b >= nv || c >= nv) return OutOfRange("triangle " + std::to_string(t / 3) + " references a missing vertex");
    if (a == b || b == c || a == c) continue;
    if (next_skip < skip.size() && skip[next_skip] == t / 3) {
      ++next_skip;
      continue;
    }
    Vec3d g[3];
    bool finite = true;
    for (int i = 0; i < 3; ++i) {
      const Vec3& p = mesh.positions[mesh.indices[t + i]];
      for (int k = 0; k < 3; ++k) {
        g[i][k] = (double(p[k]) - grid.origin[k]) * inv;
        finite &= std::isfinite(g[i][k]) && std::abs(g[i][k]) < 1e9;
      }
    }
    if (!finite) continue;
    fits &= FitsInt64(g);
    tri.insert(tri.end(), g, g + 3);
  }
  const size_t nt = tri.size() / 3;
  auto cancelled = [&] { return options.cancelled && options.cancelled(); };

  VoxelizeResult result;
  result.solid = BitVolume(n);
  result.hits.n = n;
  const size_t rays = size_t(n) * n;
  // Hits per axis (4 bytes each, kept for all three axes with keep_hits).
  const uint64_t budget = std::min<uint64_t>(
      UINT32_MAX, std::max<uint64_t>(uint64_t(1) << 20, uint64_t(std::max(0.0, options.max_mean_crossings) * double(rays))));
  for (int axis = 0; axis < 3; ++axis) {
    if (!(options.axes & (1u << axis))) continue;
    if (cancelled()) return Cancelled("voxelization cancelled");
    // Pass 1: count hits per ray (stopping once past the budget); pass 2: fill a CSR array;
    // then sort each ray.
    std::vector<std::atomic<uint32_t>> count(rays);
    std::atomic<uint64_t> counted{0};
    ParallelFor(nt, threads, [&](size_t b, size_t e, unsigned) {
      uint64_t local = 0;
      for (size_t t = b; t < e; ++t) {
        RasterizeTriangle(&tri[t * 3], axis, n, fits, [&](size_t ray, float) {
          count[ray].fetch_add(1, std::memory_order_relaxed);
          ++local;
        });
        if ((t & 63) == 63 || t + 1 == e) {
          if (counted.fetch_add(local, std::memory_order_relaxed) + local > budget) return;
          local = 0;
        }
      }
    });
    if (counted.load() > budget) {
      return ResourceExhausted(std::string("the surface crosses the voxel rays along ") + "xyz"[axis] + " more than " +
                               std::to_string(budget) + " times (grid " + std::to_string(n) + ": over " +
                               std::to_string(int(std::lround(double(budget) / double(rays)))) +
                               " crossings per ray on average, where closed real assets cross 1-5 times): a tangle of overlapping "
                               "triangles (a triangle soup) has no inside to voxelize");
    }
    AxisHits h;
    h.offsets.resize(rays + 1);
    uint64_t total = 0;
    for (size_t r = 0; r < rays; ++r) {
      h.offsets[r] = uint32_t(total);
      total += count[r].load(std::memory_order_relaxed);
    }
    h.offsets[rays] = uint32_t(total);
    h.depth.resize(total);
    for (size_t r = 0; r < rays; ++r) count[r].store(h.offsets[r], std::memory_order_relaxed);
    ParallelFor(nt, threads, [&](size_t b, size_t e, unsigned) {
      for (size_t t = b; t < e; ++t)
        RasterizeTriangle(&tri[t * 3], axis, n, fits, [&](size_t ray, float depth) {
          h.depth[count[ray].fetch_add(1, std::memory_order_relaxed)] = depth;
        });
    });
    count.clear();
    count.shrink_to_fit();
    if (cancelled()) return Cancelled("voxelization cancelled");
    // Sort, check parity and fill. Rays of one slab write disjoint rows, so slabs run in parallel:
    // x-rays (y, z) fill row (y, z); y-rays (z, x) and z-rays (x, y) are split by the slab index
    // that selects disjoint rows (z for y-rays, y for z-rays).
    std::atomic<uint64_t> discarded{0}, hit{0};
    BitVolume& solid = result.solid;
    ParallelFor(size_t(n), threads, [&](size_t sb, size_t se, unsigned) {
      uint64_t local_discarded = 0, local_hit = 0;
      for (size_t s = sb; s < se; ++s) {
        for (int w = 0; w < n; ++w) {
          // axis x: ray (u=y=w, v=z=s); axis y: ray (u=z=s, v=x=w); axis z: ray (u=x=w, v=y=s)
          const size_t ray = axis == 1 ? size_t(w) * n + s : s * n + size_t(w);
          float* b = h.depth.data() + h.offsets[ray];
          float* e = h.depth.data() + h.offsets[ray + 1];
          std::sort(b, e);
          const size_t k = size_t(e - b);
          if (k == 0) continue;
          ++local_hit;
          if (k % 2) {
            ++local_discarded;
            continue;
          }
          for (size_t p = 0; p < k; p += 2) {
            // Voxels whose centre c + 0.5 lies strictly inside (b[p], b[p + 1]).
            int c0 = int(std::max(0.0, std::floor(double(b[p]) - 0.5) + 1));
            int c1 = int(std::min(double(n), std::ceil(double(b[p + 1]) - 0.5)));
            if (c0 >= c1) continue;
            if (axis == 0) {
              solid.set_run(c0, c1, w, int(s));
            } else if (axis == 1) {
              for (int c = c0; c < c1; ++c) solid.set(w, c, int(s));
            } else {
              for (int c = c0; c < c1; ++c) solid.set(w, int(s), c);
            }
          }
        }
      }
      discarded += local_discarded;
      hit += local_hit;
    });
    result.rays += rays;
    result.rays_hit += hit.load();
    result.rays_discarded += discarded.load();
    result.hits_total += total;
    if (options.keep_hits) result.hits.axis[axis] = std::move(h);
  }
  return result;
}

}  // namespace

StatusOr<VoxelizeResult> Voxelize(const TriangleMesh& mesh, const VoxelGrid& grid, const VoxelizeOptions& options) {
  const int n = grid.n;
  if (n < 2 || n > kMaxGrid) return InvalidArgument("grid size " + std::to_string(n) + " is outside 2.." + std::to_string(kMaxGrid));
  // Skipped: degenerate and non-finite triangles (in the loop), repeats of a triangle (the same
  // corners in the same order: two hits at one depth would cancel, and a mesh placed twice at one
  // spot would enclose nothing), and by `reversed_copies` the copies in the opposite order.
  // FindFaceCopies passes over indices out of range, which the loop refuses.
  const bool look = options.skip_repeats || options.reversed_copies != ReversedCopies::kKeep;
  const FaceCopies copies = look ? FindFaceCopies(mesh, ResolveThreads(options.threads)) : FaceCopies{};
  const std::vector<uint32_t> none;
  const std::vector<uint32_t>& repeats = options.skip_repeats ? copies.repeats : none;
  std::vector<uint32_t> one_of_each;  // repeats and reversed copies: one triangle per face
  if (options.reversed_copies != ReversedCopies::kKeep && !copies.reversed.empty()) {
    one_of_each.resize(repeats.size() + copies.reversed.size());
    std::merge(repeats.begin(), repeats.end(), copies.reversed.begin(), copies.reversed.end(), one_of_each.begin());
  }
  auto finish = [&](VoxelizeResult r, bool skipped_reversed) {
    r.repeated_triangles = repeats.size();
    r.reversed_copies = copies.reversed.size();
    r.reversed_copies_skipped = skipped_reversed;
    return r;
  };
  if (one_of_each.empty()) {
    ASSIGN_OR_RETURN(VoxelizeResult r, VoxelizeWithout(mesh, grid, options, repeats));
    return finish(std::move(r), false);
  }
  if (options.reversed_copies == ReversedCopies::kSkip) {
    ASSIGN_OR_RETURN(VoxelizeResult r, VoxelizeWithout(mesh, grid, options, one_of_each));
    return finish(std::move(r), true);
  }
  // kAuto: both ways. One of each face wins when it fills more and the rays it drops beyond those
  // every copy drops are at most a fifth of the rays that meet the mesh: a closed shell exported
  // double-sided (counted twice it encloses nothing, and hides its odd rays). Touching solids
  // (their shared faces cancel, joining them; one of each leaves a seam that drops every ray
  // across it and fills no more) and double-sided cards (no inside either way) keep every copy.
  ASSIGN_OR_RETURN(VoxelizeResult keep, VoxelizeWithout(mesh, grid, options, repeats));
  ASSIGN_OR_RETURN(VoxelizeResult once, VoxelizeWithout(mesh, grid, options, one_of_each));
  const uint64_t extra_dropped = once.rays_discarded > keep.rays_discarded ? once.rays_discarded - keep.rays_discarded : 0;
  if (once.solid.count() > keep.solid.count() && double(extra_dropped) <= 0.2 * double(once.rays_hit))
    return finish(std::move(once), true);
  return finish(std::move(keep), false);
}

}  // namespace lodsmith
