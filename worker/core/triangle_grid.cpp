#include "core/triangle_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lodsmith {
namespace {

P3 Sub(const P3& a, const P3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double Dot(const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
P3 ToP3(const Vec3& v) { return {v[0], v[1], v[2]}; }

}  // namespace

TrianglePoint ClosestOnTriangle(const P3& p, const P3& a, const P3& b, const P3& c) {
  const P3 ab = Sub(b, a), ac = Sub(c, a), ap = Sub(p, a);
  const double d1 = Dot(ab, ap), d2 = Dot(ac, ap);
  if (d1 <= 0 && d2 <= 0) return {a, {1, 0, 0}};
  const P3 bp = Sub(p, b);
  const double d3 = Dot(ab, bp), d4 = Dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return {b, {0, 1, 0}};
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return {{a[0] + v * ab[0], a[1] + v * ab[1], a[2] + v * ab[2]}, {1 - v, v, 0}};
  }
  const P3 cp = Sub(p, c);
  const double d5 = Dot(ab, cp), d6 = Dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return {c, {0, 0, 1}};
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return {{a[0] + w * ac[0], a[1] + w * ac[1], a[2] + w * ac[2]}, {1 - w, 0, w}};
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return {{b[0] + w * (c[0] - b[0]), b[1] + w * (c[1] - b[1]), b[2] + w * (c[2] - b[2])}, {0, 1 - w, w}};
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return {{a[0] + ab[0] * v + ac[0] * w, a[1] + ab[1] * v + ac[1] * w, a[2] + ab[2] * v + ac[2] * w}, {1 - v - w, v, w}};
}

TriangleGrid::TriangleGrid(const TriangleMesh& m) : m_(m) {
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

TriangleGrid::Hit TriangleGrid::Nearest(const P3& p) const {
  return Search(p, nullptr, std::numeric_limits<double>::infinity());
}

TriangleGrid::Hit TriangleGrid::NearestFacing(const P3& p, const P3& facing, double within2) const {
  Hit h = Search(p, &facing, within2);
  if (h.distance2 > within2) h = Hit{};
  return h;
}

TriangleGrid::Hit TriangleGrid::Search(const P3& p, const P3* facing, double within2) const {
  const int cx = Cell(p[0], 0), cy = Cell(p[1], 1), cz = Cell(p[2], 2);
  Hit best;
  best.distance2 = std::numeric_limits<double>::infinity();
  // Distance from p to the grid box (a point outside starts its search at the box).
  double outside2 = 0;
  for (int c = 0; c < 3; ++c) {
    const double d = std::max({lo_[c] - p[c], p[c] - (lo_[c] + n_[c] * cell_), 0.0});
    outside2 += d * d;
  }
  // Inside the box, p's distance to the nearest face of its own cell: whatever lies outside the
  // cube of r cells around that cell is at least r cells plus that far from p (outside the box,
  // the cube's distance alone).
  double face = 0;
  if (outside2 == 0) {
    face = cell_;
    for (int c = 0; c < 3; ++c) {
      const double lo = lo_[c] + Cell(p[c], c) * cell_;
      face = std::min({face, p[c] - lo, lo + cell_ - p[c]});
    }
    face = std::max(face, 0.0);
  }
  const int max_r = std::max({n_[0], n_[1], n_[2]});
  for (int r = 0; r <= max_r; ++r) {
    // Every triangle not yet seen lies outside the cube of radius r - 1 cells around p's cell.
    const double reach = r == 0 ? 0.0 : (r - 1) * cell_ + face;
    if (best.distance2 < std::numeric_limits<double>::infinity() && reach * reach + outside2 > best.distance2) break;
    if (reach * reach + outside2 > within2) break;  // nothing unseen is within reach
    for (int z = cz - r; z <= cz + r; ++z)
      for (int y = cy - r; y <= cy + r; ++y)
        for (int x = cx - r; x <= cx + r; ++x) {
          if (std::max({std::abs(x - cx), std::abs(y - cy), std::abs(z - cz)}) != r) continue;  // the shell only
          if (x < 0 || y < 0 || z < 0 || x >= n_[0] || y >= n_[1] || z >= n_[2]) continue;
          const size_t i = Index(x, y, z);
          for (uint32_t k = start_[i]; k < start_[i + 1]; ++k) {
            const uint32_t t = items_[k];
            const P3 a = ToP3(m_.positions[m_.indices[3 * t]]), b = ToP3(m_.positions[m_.indices[3 * t + 1]]),
                     c = ToP3(m_.positions[m_.indices[3 * t + 2]]);
            if (facing) {
              const P3 u = Sub(b, a), v = Sub(c, a);
              const P3 n = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
              if (Dot(n, *facing) < 0) continue;
            }
            const TrianglePoint q = ClosestOnTriangle(p, a, b, c);
            const P3 d = Sub(p, q.point);
            const double d2 = Dot(d, d);
            if (d2 < best.distance2) best = {t, d2, q.bary};
          }
        }
  }
  return best;
}

namespace {

// The cells a ray from `o` along `d` (unit) passes through for t in [0, t_end], in order
// (Amanatides and Woo, "A Fast Voxel Traversal Algorithm", 1987), clipped to the grid's box.
struct CellWalk {
  int cell[3] = {0, 0, 0}, step[3] = {0, 0, 0};
  double next[3] = {0, 0, 0}, delta[3] = {0, 0, 0};
  double enter = 0, end = 0;  // t where the current cell is entered; the last t
  bool done = true;
};

}  // namespace

TriangleGrid::Hit TriangleGrid::Along(const P3& p, const P3& dir, double reach) const {
  const double inf = std::numeric_limits<double>::infinity();
  auto start = [&](double sign) {
    CellWalk w;
    double t0 = 0, t1 = reach;
    for (int c = 0; c < 3; ++c) {  // clip [0, reach] to the box, slab by slab
      const double d = sign * dir[c], lo = lo_[c], hi = lo_[c] + n_[c] * cell_;
      if (d == 0) {
        if (p[c] < lo || p[c] > hi) return w;
        continue;
      }
      double a = (lo - p[c]) / d, b = (hi - p[c]) / d;
      if (a > b) std::swap(a, b);
      t0 = std::max(t0, a), t1 = std::min(t1, b);
    }
    if (!(t0 <= t1)) return w;
    for (int c = 0; c < 3; ++c) {
      const double d = sign * dir[c];
      w.cell[c] = Cell(p[c] + t0 * d, c);
      if (d > 0) w.step[c] = 1, w.next[c] = (lo_[c] + (w.cell[c] + 1) * cell_ - p[c]) / d, w.delta[c] = cell_ / d;
      else if (d < 0) w.step[c] = -1, w.next[c] = (lo_[c] + w.cell[c] * cell_ - p[c]) / d, w.delta[c] = -cell_ / d;
      else w.next[c] = inf;
    }
    w.enter = t0, w.end = t1, w.done = false;
    return w;
  };
  auto advance = [&](CellWalk& w) {
    const int c = w.next[0] <= w.next[1] ? (w.next[0] <= w.next[2] ? 0 : 2) : (w.next[1] <= w.next[2] ? 1 : 2);
    w.enter = w.next[c];
    w.cell[c] += w.step[c];
    w.next[c] += w.delta[c];
    if (w.enter > w.end || w.cell[c] < 0 || w.cell[c] >= n_[c]) w.done = true;
  };
  Hit best;
  best.distance2 = inf;
  double best_t = inf;
  CellWalk walks[2] = {start(1), start(-1)};
  while (true) {
    // The walk whose next cell starts nearer to p; a cell entered past the best crossing holds
    // nothing nearer (a crossing lies in the cell it is in, entered no later).
    CellWalk* w = nullptr;
    for (CellWalk& x : walks)
      if (!x.done && x.enter <= best_t && (!w || x.enter < w->enter)) w = &x;
    if (!w) break;
    const size_t i = Index(w->cell[0], w->cell[1], w->cell[2]);
    for (uint32_t k = start_[i]; k < start_[i + 1]; ++k) {
      const uint32_t t = items_[k];
      const P3 a = ToP3(m_.positions[m_.indices[3 * t]]), b = ToP3(m_.positions[m_.indices[3 * t + 1]]),
               c = ToP3(m_.positions[m_.indices[3 * t + 2]]);
      // Moeller-Trumbore, on the whole line.
      const P3 e1 = Sub(b, a), e2 = Sub(c, a);
      const P3 n = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
      if (Dot(n, dir) <= 0) continue;  // faces away (or edge-on)
      const P3 q = {dir[1] * e2[2] - dir[2] * e2[1], dir[2] * e2[0] - dir[0] * e2[2], dir[0] * e2[1] - dir[1] * e2[0]};
      const double det = Dot(e1, q);
      if (det == 0) continue;
      const P3 s0 = Sub(p, a);
      const double u = Dot(s0, q) / det;
      if (u < 0 || u > 1) continue;
      const P3 r = {s0[1] * e1[2] - s0[2] * e1[1], s0[2] * e1[0] - s0[0] * e1[2], s0[0] * e1[1] - s0[1] * e1[0]};
      const double v = Dot(dir, r) / det;
      if (v < 0 || u + v > 1) continue;
      const double along = Dot(e2, r) / det, at = std::abs(along);
      if (at > reach || at >= best_t) continue;
      best_t = at;
      best = {t, along * along, {1 - u - v, u, v}};
    }
    advance(*w);
  }
  return best;
}

int TriangleGrid::Cell(double v, int c) const {
  // Clamped before the conversion: a point far outside the grid (a candidate's stray vertex, up
  // to float's 3e38) does not fit an int.
  const double x = (v - lo_[c]) / cell_;
  return x > 0 ? int(std::min(x, double(n_[c] - 1))) : 0;
}

}  // namespace lodsmith
