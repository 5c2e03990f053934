#include "texture/bake.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <tuple>

#include "core/color.h"
#include "core/parallel.h"
#include "core/triangle_mesh.h"
#include "core/vertex_normals.h"

namespace lodsmith {
namespace {

using D3 = std::array<double, 3>;
using D2 = std::array<double, 2>;
D3 Sub(const D3& a, const D3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
D3 Cross(const D3& a, const D3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
double Dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
D3 ToD3(const Vec3& v) { return {v[0], v[1], v[2]}; }
D3 Normalized(const D3& v, const D3& fallback) {
  const double l = std::sqrt(Dot(v, v));
  return l > 0 ? D3{v[0] / l, v[1] / l, v[2] / l} : fallback;
}
double Orient(const D2& a, const D2& b, const D2& c) { return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]); }

// An undirected edge between welded vertices, as one sortable key.
uint64_t EdgeKey(uint32_t x, uint32_t y) { return (uint64_t(std::min(x, y)) << 32) | std::max(x, y); }

// Half of a texel's diagonal: a texel is "covered" by a triangle when its centre lies within
// this distance of each of the triangle's edge lines (conservative rasterization, so chart
// borders have no holes under bilinear filtering).
constexpr double kCoverReach = 0.7072;

// Up to this many charts, the packing is also tried in two more orders (each packing costs
// charts x atlas rows).
constexpr size_t kMaxChartsForOrders = 1500;

// Welded geometry and triangle adjacency (triangles sharing a welded edge).
struct Topology {
  const TriangleMesh* mesh = nullptr;
  std::vector<uint32_t> vid;                // corner vertex -> welded id
  std::vector<D3> normal;                   // unit face normals
  std::vector<double> area;
  std::vector<uint32_t> adj_offset, adj;    // CSR: triangles across each triangle's edges
  uint32_t corner(size_t t, int k) const { return vid[mesh->indices[3 * t + k]]; }
  D3 point(size_t t, int k) const { return ToD3(mesh->positions[mesh->indices[3 * t + k]]); }
};

Topology BuildTopology(const TriangleMesh& m) {
  Topology topo;
  topo.mesh = &m;
  const size_t nt = m.triangle_count();
  std::map<Vec3, uint32_t> weld;
  topo.vid.resize(m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) topo.vid[i] = weld.emplace(m.positions[i], uint32_t(weld.size())).first->second;
  topo.normal.resize(nt);
  topo.area.resize(nt);
  struct Edge {
    uint64_t key;
    uint32_t tri;
  };
  std::vector<Edge> edges;
  edges.reserve(3 * nt);
  for (size_t t = 0; t < nt; ++t) {
    const D3 a = topo.point(t, 0), b = topo.point(t, 1), c = topo.point(t, 2);
    const D3 n = Cross(Sub(b, a), Sub(c, a));
    topo.area[t] = 0.5 * std::sqrt(Dot(n, n));
    topo.normal[t] = Normalized(n, D3{0, 0, 1});
    for (int k = 0; k < 3; ++k) {
      const uint32_t x = topo.corner(t, k), y = topo.corner(t, (k + 1) % 3);
      if (x != y) edges.push_back({EdgeKey(x, y), uint32_t(t)});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const Edge& a, const Edge& b) { return a.key != b.key ? a.key < b.key : a.tri < b.tri; });
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j].key == edges[i].key) ++j;
    for (size_t a = i; a < j; ++a)
      for (size_t b = i; b < j; ++b)
        if (a != b && edges[a].tri != edges[b].tri) pairs.push_back({edges[a].tri, edges[b].tri});
    i = j;
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  topo.adj_offset.assign(nt + 1, 0);
  for (const auto& p : pairs) ++topo.adj_offset[p.first + 1];
  for (size_t t = 0; t < nt; ++t) topo.adj_offset[t + 1] += topo.adj_offset[t];
  topo.adj.resize(pairs.size());
  for (size_t i = 0; i < pairs.size(); ++i) topo.adj[i] = pairs[i].second;  // pairs are sorted by first
  return topo;
}

struct Chart {
  std::vector<uint32_t> tris;  // sorted once the chart is made
  D3 normal{0, 0, 1};
  // 2D coordinates (object units) of the chart's welded vertices, sorted by id.
  std::vector<std::pair<uint32_t, D2>> coord;
  double min_u = 0, min_v = 0, max_u = 0, max_v = 0;  // extent of `coord`
  const D2& at(uint32_t vid) const {
    return std::lower_bound(coord.begin(), coord.end(), vid, [](const auto& e, uint32_t v) { return e.first < v; })->second;
  }
  D2 corner(const Topology& topo, uint32_t t, int k) const { return at(topo.corner(t, k)); }
};

// Where a chart goes in the atlas: its local texel frame (lu, lv) = ((u - min_u) * density +
// margin, ...), turned (and mirrored) as `rot` says inside its w x h box, offset by (ox, oy).
struct Placement {
  int rot = 0, ox = 0, oy = 0, w = 0, h = 0;
};

// Largest distortion allowed in a chart's parametrization. Per triangle, from the singular
// values s1 >= s2 of its 3D -> 2D map: anisotropy s1 / s2 and area scale s1 s2 within 2 of 1.
// Per chart, the area-weighted RMS of (s1^2 + s2^2 + 1/s1^2 + 1/s2^2) / 4 (1 when isometric,
// symmetric in shrinking and growing) within 1.1^2: a bumpy chart may tilt a few triangles, a
// chart may not stretch as a whole.
constexpr double kMaxTriangleStretch = 2.0, kMaxChartStretch = 1.1;

// Singular values of the 3D -> 2D map of one triangle (0, 0 when the 3D triangle is degenerate;
// negative determinant: turned over).
void TriangleStretch(const D3& p0, const D3& p1, const D3& p2, const D2& q0, const D2& q1, const D2& q2, double* s1, double* s2, double* det) {
  const D3 e1 = Sub(p1, p0), e2 = Sub(p2, p0);
  const double l1 = std::sqrt(Dot(e1, e1));
  const D3 n = Cross(e1, e2);
  const double nl = std::sqrt(Dot(n, n));
  *s1 = *s2 = *det = 0;
  if (!(l1 > 0) || !(nl > 1e-30 * l1)) return;
  const D3 x{e1[0] / l1, e1[1] / l1, e1[2] / l1};
  const D3 y = Cross(Normalized(n, D3{0, 0, 1}), x);
  // P = [ (l1, 0), (e2.x, e2.y) ] columns; J = Q P^-1.
  const double pa = l1, pb = Dot(e2, x), pd = Dot(e2, y);  // P = [[pa, pb], [0, pd]]
  const double qa = q1[0] - q0[0], qb = q2[0] - q0[0], qc = q1[1] - q0[1], qd = q2[1] - q0[1];
  // P^-1 = [[1/pa, -pb/(pa pd)], [0, 1/pd]]
  const double j00 = qa / pa, j01 = (qb - qa * pb / pa) / pd, j10 = qc / pa, j11 = (qd - qc * pb / pa) / pd;
  *det = j00 * j11 - j01 * j10;
  const double f = j00 * j00 + j01 * j01 + j10 * j10 + j11 * j11;
  const double root = std::sqrt(std::max(0.0, f * f - 4 * *det * *det));
  *s1 = std::sqrt(std::max(0.0, (f + root) / 2));
  *s2 = std::sqrt(std::max(0.0, (f - root) / 2));
}

// Whether the chart's 2D coordinates are a faithful, one-to-one parametrization: every
// non-degenerate triangle keeps its orientation, the stretch stays within the bounds above, and the border (the
// edges no other triangle of the chart shares) does not cross itself. Non-manifold edges fail.
bool ParametrizationIsValid(const Topology& topo, const Chart& ch) {
  double l2 = 0, a3 = 0;
  for (uint32_t t : ch.tris) {
    double s1, s2, det;
    TriangleStretch(topo.point(t, 0), topo.point(t, 1), topo.point(t, 2), ch.corner(topo, t, 0), ch.corner(topo, t, 1),
                    ch.corner(topo, t, 2), &s1, &s2, &det);
    if (s1 == 0 && det == 0) continue;  // degenerate in 3D: covers no surface
    if (!(det > 0) || s1 > kMaxTriangleStretch * s2 || det > kMaxTriangleStretch || det * kMaxTriangleStretch < 1) return false;
    l2 += topo.area[t] * 0.5 * (s1 * s1 + s2 * s2 + 1 / (s1 * s1) + 1 / (s2 * s2)) * 0.5;
    a3 += topo.area[t];
  }
  if (a3 > 0 && std::sqrt(l2 / a3) > kMaxChartStretch) return false;
  // Around a vertex inside the chart the 2D angles of its triangles must add up to one turn
  // (more: the fan overlaps itself, as isometric unfolding does around a saddle).
  std::map<uint32_t, double> angle_sum;
  for (uint32_t t : ch.tris)
    for (int k = 0; k < 3; ++k) {
      const D2 a = ch.corner(topo, t, k), b = ch.corner(topo, t, (k + 1) % 3), c = ch.corner(topo, t, (k + 2) % 3);
      const double ang = std::atan2(std::fabs(Orient(a, b, c)), (b[0] - a[0]) * (c[0] - a[0]) + (b[1] - a[1]) * (c[1] - a[1]));
      angle_sum[topo.corner(t, k)] += ang;
    }
  for (const auto& [v, sum] : angle_sum)
    if (sum > 3 * M_PI) return false;
  // (Border vertices are checked below: their fans must stay under one turn.)
  struct Seg {
    uint64_t key;
    uint32_t a, b;
  };
  std::vector<Seg> half;
  for (uint32_t t : ch.tris)
    for (int k = 0; k < 3; ++k) {
      const uint32_t x = topo.corner(t, k), y = topo.corner(t, (k + 1) % 3);
      if (x != y) half.push_back({EdgeKey(x, y), x, y});
    }
  std::sort(half.begin(), half.end(), [](const Seg& p, const Seg& q) { return p.key < q.key; });
  struct Border {
    D2 p, q;
    uint32_t a, b;
    double lo, hi;
  };
  std::vector<Border> border;
  for (size_t i = 0; i < half.size();) {
    size_t j = i;
    while (j < half.size() && half[j].key == half[i].key) ++j;
    if (j - i > 2) return false;
    // Two triangles on one edge must run it in opposite directions, or the second folds back
    // over the first (a mesh with inconsistent winding; the border test cannot see it).
    if (j - i == 2 && !(half[i].a == half[i + 1].b && half[i].b == half[i + 1].a)) return false;
    if (j - i == 1) {
      const D2 &p = ch.at(half[i].a), &q = ch.at(half[i].b);
      border.push_back({p, q, half[i].a, half[i].b, std::min(p[0], q[0]), std::max(p[0], q[0])});
      // A border vertex's fan covering a full turn overlaps itself between its two border
      // edges, which the crossing test below skips as neighbours.
      if (angle_sum[half[i].a] >= 2 * M_PI - 1e-9 || angle_sum[half[i].b] >= 2 * M_PI - 1e-9) return false;
    }
    i = j;
  }
  std::sort(border.begin(), border.end(), [](const Border& x, const Border& y) { return x.lo < y.lo; });
  for (size_t i = 0; i < border.size(); ++i)
    for (size_t j = i + 1; j < border.size() && border[j].lo <= border[i].hi; ++j) {
      const Border &s = border[i], &r = border[j];
      if (s.a == r.a || s.a == r.b || s.b == r.a || s.b == r.b) continue;  // neighbours along the border
      const double d1 = Orient(s.p, s.q, r.p), d2 = Orient(s.p, s.q, r.q), d3 = Orient(r.p, r.q, s.p), d4 = Orient(r.p, r.q, s.q);
      if (((d1 > 0) != (d2 > 0) || d1 == 0 || d2 == 0) && ((d3 > 0) != (d4 > 0) || d3 == 0 || d4 == 0) &&
          std::min(s.p[1], s.q[1]) <= std::max(r.p[1], r.q[1]) && std::min(r.p[1], r.q[1]) <= std::max(s.p[1], s.q[1]))
        return false;
    }
  return true;
}

// Planar projection onto the plane of the chart's mean normal.
void ProjectChart(const Topology& topo, Chart& ch) {
  const D3 helper = std::fabs(ch.normal[0]) < 0.9 ? D3{1, 0, 0} : D3{0, 1, 0};
  const D3 u = Normalized(Cross(helper, ch.normal), D3{1, 0, 0});
  const D3 v = Cross(ch.normal, u);
  ch.coord.clear();
  for (uint32_t t : ch.tris)
    for (int k = 0; k < 3; ++k) {
      const D3 p = topo.point(t, k);
      ch.coord.push_back({topo.corner(t, k), D2{Dot(p, u), Dot(p, v)}});
    }
  std::sort(ch.coord.begin(), ch.coord.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  ch.coord.erase(std::unique(ch.coord.begin(), ch.coord.end(), [](const auto& x, const auto& y) { return x.first == y.first; }), ch.coord.end());
}

// Unfolding: the first triangle laid flat with its true shape, then breadth first every
// triangle across an edge whose two ends are placed gets its third corner where its own shape
// puts it (isometric for developable pieces such as the strips of a limb or a cylinder, where a
// projection would squash the sides). Corners reached twice keep their first place; the
// validity check measures what that costs.
bool UnfoldChart(const Topology& topo, Chart& ch) {
  std::map<uint32_t, D2> placed;
  std::vector<uint32_t> members = ch.tris;  // sorted, for membership
  std::sort(members.begin(), members.end());
  std::vector<uint8_t> done(members.size(), 0);
  auto place_third = [&](uint32_t t, int k_first) {  // corners k_first, +1 placed; place +2
    const uint32_t a = topo.corner(t, k_first), b = topo.corner(t, (k_first + 1) % 3), w = topo.corner(t, (k_first + 2) % 3);
    if (placed.count(w)) return;
    const D3 pa = topo.point(t, k_first), pb = topo.point(t, (k_first + 1) % 3), pw = topo.point(t, (k_first + 2) % 3);
    const D3 e = Sub(pb, pa), f = Sub(pw, pa);
    const double ee = Dot(e, e);
    const D2 qa = placed.at(a), qb = placed.at(b);
    if (!(ee > 0)) {
      placed.emplace(w, qa);
      return;
    }
    const D3 c = Cross(e, f);
    const double along = Dot(f, e) / ee, across = std::sqrt(Dot(c, c)) / ee;  // in edge lengths
    const D2 d{qb[0] - qa[0], qb[1] - qa[1]};
    placed.emplace(w, D2{qa[0] + along * d[0] - across * d[1], qa[1] + along * d[1] + across * d[0]});  // left of a -> b
  };
  {
    const uint32_t t = ch.tris[0];
    const D3 p0 = topo.point(t, 0), p1 = topo.point(t, 1);
    const D3 e = Sub(p1, p0);
    placed.emplace(topo.corner(t, 0), D2{0, 0});
    placed.emplace(topo.corner(t, 1), D2{std::sqrt(Dot(e, e)), 0});
    place_third(t, 0);
  }
  std::vector<uint32_t> queue{ch.tris[0]};
  done[std::lower_bound(members.begin(), members.end(), ch.tris[0]) - members.begin()] = 1;
  for (size_t qi = 0; qi < queue.size(); ++qi) {
    const uint32_t t = queue[qi];
    for (uint32_t i = topo.adj_offset[t]; i < topo.adj_offset[t + 1]; ++i) {
      const uint32_t nb = topo.adj[i];
      const auto it = std::lower_bound(members.begin(), members.end(), nb);
      if (it == members.end() || *it != nb || done[it - members.begin()]) continue;
      // The edge nb shares with t, in nb's own winding.
      int k_first = -1;
      for (int k = 0; k < 3 && k_first < 0; ++k) {
        const uint32_t x = topo.corner(nb, k), y = topo.corner(nb, (k + 1) % 3);
        if (placed.count(x) && placed.count(y) && x != y) k_first = k;
      }
      if (k_first < 0) continue;  // reached again from another side later
      place_third(nb, k_first);
      done[it - members.begin()] = 1;
      queue.push_back(nb);
    }
  }
  if (queue.size() != ch.tris.size()) return false;  // not edge-connected (a chart joined at a vertex)
  ch.coord.assign(placed.begin(), placed.end());
  return true;
}

// Turns the chart's coordinates to their minimal-area bounding rectangle (one side lies on an
// edge of the convex hull: rotating calipers) and records the extent.
void FitRectangle(Chart& ch) {
  std::vector<D2> pts;
  for (const auto& [v, q] : ch.coord) pts.push_back(q);
  std::sort(pts.begin(), pts.end());
  pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
  std::vector<D2> hull;  // Andrew's monotone chain
  for (int pass = 0; pass < 2; ++pass) {
    const size_t start = hull.size();
    for (size_t i = 0; i < pts.size(); ++i) {
      const D2& q = pass == 0 ? pts[i] : pts[pts.size() - 1 - i];
      while (hull.size() >= start + 2 && Orient(hull[hull.size() - 2], hull.back(), q) <= 0) hull.pop_back();
      hull.push_back(q);
    }
    hull.pop_back();
  }
  double best_area = 1e300, best_angle = 0;
  for (size_t i = 0; i < hull.size(); ++i) {
    const D2& h0 = hull[i];
    const D2& h1 = hull[(i + 1) % hull.size()];
    const double angle = std::atan2(h1[1] - h0[1], h1[0] - h0[0]);
    const double ca = std::cos(angle), sa = std::sin(angle);
    double lo_u = 1e300, hi_u = -1e300, lo_v = 1e300, hi_v = -1e300;
    for (const D2& q : hull) {
      const double ru = ca * q[0] + sa * q[1], rv = -sa * q[0] + ca * q[1];
      lo_u = std::min(lo_u, ru), hi_u = std::max(hi_u, ru), lo_v = std::min(lo_v, rv), hi_v = std::max(hi_v, rv);
    }
    const double a = (hi_u - lo_u) * (hi_v - lo_v);
    if (a < best_area * (1 - 1e-9)) best_area = a, best_angle = angle;
  }
  const double ca = std::cos(best_angle), sa = std::sin(best_angle);
  ch.min_u = ch.min_v = 1e300;
  ch.max_u = ch.max_v = -1e300;
  for (auto& [v, q] : ch.coord) {
    q = D2{ca * q[0] + sa * q[1], -sa * q[0] + ca * q[1]};
    ch.min_u = std::min(ch.min_u, q[0]), ch.max_u = std::max(ch.max_u, q[0]);
    ch.min_v = std::min(ch.min_v, q[1]), ch.max_v = std::max(ch.max_v, q[1]);
  }
}

// Gives the chart valid coordinates, unfolded if that works, else projected; false when
// neither is valid.
bool Parametrize(const Topology& topo, Chart& ch) {
  if (!(UnfoldChart(topo, ch) && ParametrizationIsValid(topo, ch))) {
    ProjectChart(topo, ch);
    if (!ParametrizationIsValid(topo, ch)) return false;
  }
  FitRectangle(ch);
  return true;
}

// Normal-cone growth over `subset` (breadth first from the lowest unassigned triangle, so the
// result depends only on the mesh); a chart that cannot be parametrized validly is grown again
// with half the cone angle, down to single triangles.
void GrowCharts(const Topology& topo, const std::vector<uint32_t>& subset, double angle_degrees, std::vector<int>& chart_of,
                std::vector<Chart>& charts) {
  const double cos_limit = std::cos(angle_degrees * M_PI / 180);
  const int kOpen = -2;  // in the subset, not yet in a chart
  for (uint32_t t : subset) chart_of[t] = kOpen;
  for (uint32_t seed : subset) {
    if (chart_of[seed] != kOpen) continue;
    Chart ch;
    const int id = int(charts.size());
    D3 sum{0, 0, 0};
    chart_of[seed] = id;
    ch.tris.push_back(seed);
    for (size_t qi = 0; qi < ch.tris.size(); ++qi) {
      const uint32_t t = ch.tris[qi];
      for (int k = 0; k < 3; ++k) sum[k] += topo.normal[t][k] * std::max(topo.area[t], 1e-30);
      const D3 mean = Normalized(sum, topo.normal[t]);
      for (uint32_t i = topo.adj_offset[t]; i < topo.adj_offset[t + 1]; ++i) {
        const uint32_t nb = topo.adj[i];
        if (chart_of[nb] == kOpen && Dot(topo.normal[nb], mean) >= cos_limit) {
          chart_of[nb] = id;
          ch.tris.push_back(nb);
        }
      }
    }
    ch.normal = Normalized(sum, topo.normal[seed]);
    const bool valid = Parametrize(topo, ch);  // in growth order (its sums' order)
    std::sort(ch.tris.begin(), ch.tris.end());
    if (valid) {
      charts.push_back(std::move(ch));
    } else if (angle_degrees > 2) {
      GrowCharts(topo, ch.tris, angle_degrees / 2, chart_of, charts);
    } else {
      for (uint32_t t : ch.tris) {  // nothing left to grow: one chart a triangle
        Chart single;
        single.tris = {t};
        single.normal = topo.normal[t];
        chart_of[t] = int(charts.size());
        UnfoldChart(topo, single);  // one triangle: its exact shape
        FitRectangle(single);
        charts.push_back(std::move(single));
      }
    }
  }
}

// What a chart costs the packer at `density`: its bounding rectangle in texels with the half
// gutter and the coverage reach around it (bays that small charts fill are not credited).
double RectCost(const Chart& c, double density, int half_gutter) {
  const double m = 2 * (half_gutter + kCoverReach);
  return ((c.max_u - c.min_u) * density + m) * ((c.max_v - c.min_v) * density + m);
}

// Merges adjacent charts while a merge packs cheaper than its two parts: the union is
// parametrized afresh (unfolded, else projected; same validity bounds as growth) and taken when
// its rectangle with gutters costs under 0.95 of the two rectangles with theirs, best saving
// first (at 1.0 marginal merges leave sprawling charts: measured 1-4% less atlas use).
// Growth by normal cone cuts a low-poly limb into one chart per facet strip, each paying its own
// gutter; unfolded across their shared edges the strips pack as one band. Deterministic: ties
// go to the lower chart ids. Work is bounded: at most `budget` triangles are parametrized.
void MergeCharts(const Topology& topo, double density, int half_gutter, std::vector<int>& chart_of, std::vector<Chart>& charts) {
  const size_t n = charts.size();
  if (n < 2) return;
  std::vector<uint32_t> version(n, 0);
  std::vector<uint8_t> alive(n, 1);
  std::vector<double> cost(n);
  for (size_t c = 0; c < n; ++c) cost[c] = RectCost(charts[c], density, half_gutter);
  size_t budget = 64 * topo.area.size() + 4096;
  struct Candidate {
    double saving;
    uint32_t a, b, va, vb;
  };
  auto worse = [](const Candidate& x, const Candidate& y) {
    if (x.saving != y.saving) return x.saving < y.saving;
    return std::make_pair(x.a, x.b) > std::make_pair(y.a, y.b);
  };
  std::vector<Candidate> heap;  // ids only: a taken merge is parametrized again (memory stays O(pairs))
  auto neighbours = [&](uint32_t a) {
    std::vector<uint32_t> out;
    for (uint32_t t : charts[a].tris)
      for (uint32_t i = topo.adj_offset[t]; i < topo.adj_offset[t + 1]; ++i) {
        const int c = chart_of[topo.adj[i]];
        if (c >= 0 && uint32_t(c) != a) out.push_back(uint32_t(c));
      }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  };
  auto unite = [&](uint32_t a, uint32_t b, Chart* u) {
    const Chart &ca = charts[a], &cb = charts[b];
    u->tris.reserve(ca.tris.size() + cb.tris.size());
    std::merge(ca.tris.begin(), ca.tris.end(), cb.tris.begin(), cb.tris.end(), std::back_inserter(u->tris));
    D3 sum{0, 0, 0};
    for (uint32_t t : u->tris)
      for (int k = 0; k < 3; ++k) sum[k] += topo.normal[t][k] * std::max(topo.area[t], 1e-30);
    u->normal = Normalized(sum, ca.normal);
    return Parametrize(topo, *u);
  };
  auto evaluate = [&](uint32_t a, uint32_t b) {
    if (a > b) std::swap(a, b);
    // The union's rectangle holds either part's, so it costs (nearly: rectangles are fitted by
    // area, costs add gutters) at least the dearer part: a chart 19 times dearer than its
    // neighbour cannot save the 5%, and the pair is not parametrized.
    if (std::max(cost[a], cost[b]) >= 0.95 * (cost[a] + cost[b])) return;
    const size_t size = charts[a].tris.size() + charts[b].tris.size();
    if (size > budget) return;
    budget -= size;
    Chart u;
    if (!unite(a, b, &u)) return;
    const double saving = 0.95 * (cost[a] + cost[b]) - RectCost(u, density, half_gutter);
    if (!(saving > 0)) return;
    heap.push_back({saving, a, b, version[a], version[b]});
    std::push_heap(heap.begin(), heap.end(), worse);
  };
  for (uint32_t a = 0; a < n; ++a)
    for (uint32_t b : neighbours(a))
      if (b > a) evaluate(a, b);
  while (!heap.empty()) {
    std::pop_heap(heap.begin(), heap.end(), worse);
    const Candidate best = heap.back();
    heap.pop_back();
    if (!alive[best.a] || !alive[best.b] || version[best.a] != best.va || version[best.b] != best.vb) continue;
    Chart merged;
    unite(best.a, best.b, &merged);  // the same parts as when evaluated: the same (valid) result
    for (uint32_t t : charts[best.b].tris) chart_of[t] = int(best.a);
    charts[best.a] = std::move(merged);
    cost[best.a] = RectCost(charts[best.a], density, half_gutter);
    charts[best.b] = Chart{};
    alive[best.b] = 0;
    ++version[best.a];
    for (uint32_t c : neighbours(best.a)) evaluate(best.a, c);
  }
  // Survivors keep their order.
  std::vector<int> renumber(n, -1);
  std::vector<Chart> kept;
  for (size_t c = 0; c < n; ++c)
    if (alive[c]) renumber[c] = int(kept.size()), kept.push_back(std::move(charts[c]));
  for (int& c : chart_of) c = renumber[c];
  charts.swap(kept);
}

// Cuts a chart in two where its bounding rectangle is mostly empty, as for a bent strip (a limb's
// side through a knee): triangles sorted along the rectangle's long side, cut at up to 31
// places, each side kept only if edge-connected; the best cut is taken when the two rectangles
// with their gutters cost under 0.9 of the one (a cut adds a seam), and the halves are cut
// again. A part of a valid parametrization is valid, so the halves keep their coordinates (each
// turned to its own rectangle).
void SplitCharts(const Topology& topo, double density, int half_gutter, std::vector<int>& chart_of, std::vector<Chart>& charts) {
  std::vector<int> side(topo.area.size(), -1);
  auto part = [&](const Chart& parent, const std::vector<uint32_t>& tris) {
    Chart c;
    c.tris = tris;
    std::sort(c.tris.begin(), c.tris.end());
    c.normal = parent.normal;
    for (uint32_t t : c.tris)
      for (int k = 0; k < 3; ++k) c.coord.push_back({topo.corner(t, k), parent.corner(topo, t, k)});
    std::sort(c.coord.begin(), c.coord.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
    c.coord.erase(std::unique(c.coord.begin(), c.coord.end(), [](const auto& x, const auto& y) { return x.first == y.first; }), c.coord.end());
    FitRectangle(c);
    return c;
  };
  auto connected = [&](const std::vector<uint32_t>& tris, int id) {
    for (uint32_t t : tris) side[t] = id;
    std::vector<uint32_t> queue{tris[0]};
    side[tris[0]] = -id - 2;  // reached
    for (size_t qi = 0; qi < queue.size(); ++qi)
      for (uint32_t i = topo.adj_offset[queue[qi]]; i < topo.adj_offset[queue[qi] + 1]; ++i) {
        const uint32_t nb = topo.adj[i];
        if (side[nb] == id) side[nb] = -id - 2, queue.push_back(nb);
      }
    for (uint32_t t : tris) side[t] = -1;
    return queue.size() == tris.size();
  };
  for (size_t ci = 0; ci < charts.size(); ++ci) {
    for (;;) {
      const Chart& c = charts[ci];
      if (c.tris.size() < 2) break;
      const bool along_u = c.max_u - c.min_u >= c.max_v - c.min_v;
      std::vector<std::pair<double, uint32_t>> by_pos;
      for (uint32_t t : c.tris) {
        double pos = 0;
        for (int k = 0; k < 3; ++k) pos += c.corner(topo, t, k)[along_u ? 0 : 1];
        by_pos.push_back({pos, t});
      }
      std::sort(by_pos.begin(), by_pos.end());
      const double whole = RectCost(c, density, half_gutter);
      double best = 0.9 * whole;
      // A part's rectangle holds at least its surface: a chart that fills 0.9 of its own cannot
      // gain.
      double surface = 0;
      for (uint32_t t : c.tris) surface += topo.area[t];
      if (surface * density * density >= best) break;
      std::optional<std::pair<Chart, Chart>> halves;  // of the best cut so far
      const size_t n = by_pos.size(), cuts = std::min<size_t>(n - 1, 31);
      for (size_t j = 1; j <= cuts; ++j) {
        const size_t cut = j * n / (cuts + 1);
        if (cut == 0 || cut >= n) continue;
        std::vector<uint32_t> lo, hi;
        for (size_t i = 0; i < n; ++i) (i < cut ? lo : hi).push_back(by_pos[i].second);
        Chart a = part(c, lo), b = part(c, hi);
        const double sum = RectCost(a, density, half_gutter) + RectCost(b, density, half_gutter);
        if (sum < best && connected(lo, 0) && connected(hi, 1)) best = sum, halves.emplace(std::move(a), std::move(b));
      }
      if (!halves) break;
      Chart& a = halves->first;
      Chart& b = halves->second;
      for (uint32_t t : b.tris) chart_of[t] = int(charts.size());
      charts[ci] = std::move(a);
      charts.push_back(std::move(b));
    }
  }
}

// Texels a triangle covers (conservatively), in texel coordinates; fn(x, y, w0, w1, w2) with
// barycentrics clamped to the triangle. Rows outside [row_lo, row_hi) and columns outside
// [0, width) are skipped.
template <typename Fn>
void CoverTriangle(const D2& a, const D2& b, const D2& c, int width, int row_lo, int row_hi, Fn&& fn) {
  double den = Orient(a, b, c);
  if (std::fabs(den) < 1e-12) return;
  // Each edge's distance reach in barycentric units: w_i >= -reach * |edge_i| / |den|.
  const double l0 = std::hypot(c[0] - b[0], c[1] - b[1]), l1 = std::hypot(a[0] - c[0], a[1] - c[1]), l2 = std::hypot(b[0] - a[0], b[1] - a[1]);
  const double e0 = -kCoverReach * l0 / std::fabs(den), e1 = -kCoverReach * l1 / std::fabs(den), e2 = -kCoverReach * l2 / std::fabs(den);
  // Texel centres within the reach of the bounding box only (bounds the spikes that offset edge
  // lines make at sharp corners).
  const int x0 = std::max(0, int(std::ceil(std::min({a[0], b[0], c[0]}) - kCoverReach - 0.5)));
  const int x1 = std::min(width - 1, int(std::floor(std::max({a[0], b[0], c[0]}) + kCoverReach - 0.5)));
  const int y0 = std::max(row_lo, int(std::ceil(std::min({a[1], b[1], c[1]}) - kCoverReach - 0.5)));
  const int y1 = std::min(row_hi - 1, int(std::floor(std::max({a[1], b[1], c[1]}) + kCoverReach - 0.5)));
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const D2 p{x + 0.5, y + 0.5};
      double w0 = Orient(p, b, c) / den, w1 = Orient(a, p, c) / den, w2 = 1 - w0 - w1;
      if (w0 < e0 || w1 < e1 || w2 < e2) continue;
      w0 = std::max(0.0, w0), w1 = std::max(0.0, w1), w2 = std::max(0.0, w2);
      const double s = w0 + w1 + w2;
      fn(x, y, w0 / s, w1 / s, w2 / s);
    }
}

D2 LocalTexel(const Chart& c, const D2& q, double density, int margin) {
  return {(q[0] - c.min_u) * density + margin, (q[1] - c.min_v) * density + margin};
}

// A chart's footprint at one density, turned by rot * 90 degrees: per row, the runs of texels
// its triangles cover grown by the half gutter (a square of radius g, so two footprints that do
// not touch keep 2g texels between their charts). Holes and bays stay free for other charts.
struct Footprint {
  using Runs = std::vector<std::pair<int, int>>;
  std::vector<Runs> rows;  // of the turned frame
  std::vector<int> widest, widest_lo;  // longest run per row, and where it starts
  std::vector<int> by_width;           // the non-empty rows, longest run first
  int first = 0, last = -1, x_min = 0, x_max = -1;  // non-empty rows; x offsets that stay >= 0 / < width
};

// The grown coverage bitmap of the chart in its local frame (W x H, row-major).
std::vector<uint8_t> CoverageMask(const Topology& topo, const Chart& c, double density, int half_gutter, int* W, int* H) {
  const int margin = half_gutter + 1;
  *W = int(std::ceil((c.max_u - c.min_u) * density)) + 2 * margin;
  *H = int(std::ceil((c.max_v - c.min_v) * density)) + 2 * margin;
  const int w = *W, h = *H;
  std::vector<uint8_t> core(size_t(w) * h, 0);
  for (uint32_t t : c.tris) {
    const D2 a = LocalTexel(c, c.corner(topo, t, 0), density, margin), b = LocalTexel(c, c.corner(topo, t, 1), density, margin),
             d = LocalTexel(c, c.corner(topo, t, 2), density, margin);
    CoverTriangle(a, b, d, w, 0, h, [&](int x, int y, double, double, double) { core[size_t(y) * w + x] = 1; });
    for (const D2& q : {a, b, d})  // corners too: a degenerate triangle still claims its texels
      core[size_t(std::clamp(int(q[1]), 0, h - 1)) * w + std::clamp(int(q[0]), 0, w - 1)] = 1;
  }
  const int g = half_gutter;
  std::vector<uint8_t> across(core.size(), 0), grown(core.size(), 0);
  for (int y = 0; y < h; ++y)  // separable square dilation: rows, then columns
    for (int x = 0; x < w; ++x)
      if (core[size_t(y) * w + x])
        for (int k = std::max(0, x - g); k <= std::min(w - 1, x + g); ++k) across[size_t(y) * w + k] = 1;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (across[size_t(y) * w + x])
        for (int k = std::max(0, y - g); k <= std::min(h - 1, y + g); ++k) grown[size_t(k) * w + x] = 1;
  return grown;
}

// Turned frame (tx, ty) <- frame (x, y): rot % 4 quarter turns, r0 (x, y), r1 (H-1-y, x),
// r2 (W-1-x, H-1-y), r3 (y, W-1-x), after mirroring x (x -> W-1-x) when rot >= 4.
Footprint Turn(const std::vector<uint8_t>& mask, int W, int H, int rot, int width) {
  Footprint f;
  const int tw = rot % 2 ? H : W, th = rot % 2 ? W : H;
  f.rows.resize(th);
  f.widest.assign(th, 0);
  f.widest_lo.assign(th, 0);
  for (int ty = 0; ty < th; ++ty) {
    int start = -1;
    for (int tx = 0; tx <= tw; ++tx) {
      bool on = false;
      if (tx < tw) {
        int x = tx, y = ty;
        if (rot % 4 == 1) x = ty, y = H - 1 - tx;
        if (rot % 4 == 2) x = W - 1 - tx, y = H - 1 - ty;
        if (rot % 4 == 3) x = W - 1 - ty, y = tx;
        if (rot >= 4) x = W - 1 - x;
        on = mask[size_t(y) * W + x];
      }
      if (on && start < 0) start = tx;
      if (!on && start >= 0) {
        f.rows[ty].push_back({start, tx - 1});
        if (tx - start > f.widest[ty]) f.widest[ty] = tx - start, f.widest_lo[ty] = start;
        start = -1;
      }
    }
  }
  for (int ty = 0; ty < th; ++ty)
    if (!f.rows[ty].empty()) f.by_width.push_back(ty);
  std::stable_sort(f.by_width.begin(), f.by_width.end(), [&](int a, int b) { return f.widest[a] > f.widest[b]; });
  f.first = 0, f.last = th - 1;
  while (f.first < th && f.rows[f.first].empty()) ++f.first;
  while (f.last >= 0 && f.rows[f.last].empty()) --f.last;
  f.x_min = 0, f.x_max = width - 1;
  for (const auto& runs : f.rows)
    if (!runs.empty()) f.x_min = std::max(f.x_min, -runs.front().first), f.x_max = std::min(f.x_max, width - 1 - runs.back().second);
  return f;
}

// The atlas so far: one bit per texel (set: taken; the bits past the width of the last word
// are set too), and per row the longest free run.
class Occupancy {
 public:
  Occupancy(int width, int narrowest) : width_(width), words_((width + 63) / 64), narrowest_(narrowest) {}
  int height() const { return int(longest_free_.size()); }
  // Rows below this one have no free run a footprint row fits in (every footprint row is at
  // least `narrowest` wide), so searches start here.
  int floor() const { return floor_; }

  // The highest taken texel of atlas row `row` in [a, b], or -1.
  int LastTaken(int row, int a, int b) const {
    const uint64_t* occ = &bits_[size_t(row) * words_];
    for (int j = b >> 6; j >= (a >> 6); --j) {
      uint64_t w = occ[j];
      if (j == (b >> 6) && (b & 63) != 63) w &= (uint64_t(2) << (b & 63)) - 1;
      if (j == (a >> 6)) w &= ~uint64_t(0) << (a & 63);
      if (w) return j * 64 + 63 - __builtin_clzll(w);
    }
    return -1;
  }

  // Where the footprint's row r, shifted to x, meets a taken texel of atlas row `row`: -1 when it
  // does not, else the smallest x' > x at which that texel is clear of the run that met it.
  int RowHit(const Footprint& f, int r, int x, int row) const {
    if (row >= height()) return -1;
    for (const auto& [lo, hi] : f.rows[r]) {
      const int t = LastTaken(row, x + lo, x + hi);
      if (t >= 0) return t - lo + 1;
    }
    return -1;
  }

  // The smallest x at which the footprint, its row 0 at row y, touches nothing; -1 when none.
  // Only the x where its longest run lands on a free stretch of its row are tried: those come
  // from the row's free bits, eroded to run starts of that length by shifted ANDs.
  // `starts` and `last_hit` are the caller's scratch (so searches can run side by side).
  int FirstFit(const Footprint& f, int y, std::vector<uint64_t>& starts, int& last_hit) const {
    // Every row needs a free run as long as its own longest: the widest rows first, they fail
    // most often.
    for (int r : f.by_width)
      if (y + r < height() && longest_free_[y + r] < f.widest[r]) return -1;
    // The key row: the one with the longest run among the rows that reach placed texels.
    int kr = -1;
    for (int r : f.by_width)
      if (y + r < height()) {
        kr = r;
        break;
      }
    if (kr < 0) return f.x_min;  // above everything placed
    const int len = f.widest[kr], key_lo = f.widest_lo[kr];
    // starts[i] set: texels i .. i + len - 1 of the key row are all free.
    starts.assign(bits_.begin() + size_t(y + kr) * words_, bits_.begin() + size_t(y + kr + 1) * words_);
    for (uint64_t& w : starts) w = ~w;
    for (int have = 1; have < len;) {
      const int step = std::min(have, len - have);
      for (int j = 0; j < words_; ++j) {  // starts &= starts >> step (towards lower texels)
        const int from = j + step / 64, sh = step % 64;
        uint64_t v = from < words_ ? starts[from] >> sh : 0;
        if (sh && from + 1 < words_) v |= starts[from + 1] << (64 - sh);
        starts[j] &= v;
      }
      have += step;
    }
    // Walk the candidate starts; a row that hits moves the walk past what it hit.
    for (int x = f.x_min; x <= f.x_max;) {
      int p = x + key_lo, j = p >> 6;
      if (j >= words_) return -1;
      uint64_t w = starts[j] & (~uint64_t(0) << (p & 63));
      while (!w && ++j < words_) w = starts[j];
      if (!w) return -1;
      x = j * 64 + __builtin_ctzll(w) - key_lo;
      if (x > f.x_max) return -1;
      int next = -1;
      for (int i = 0, n = f.last - f.first + 1; i < n && next < 0; ++i) {
        int r = last_hit + i;  // the row that hit last is tried first
        if (r < f.first || r > f.last) r = f.first + (r - f.first) % n;
        if ((next = RowHit(f, r, x, y + r)) >= 0) last_hit = r;
      }
      if (next < 0) return x;
      x = std::max(next, x + 1);
    }
    return -1;
  }

  void Place(const Footprint& f, int x, int y) {
    for (int r = f.first; r <= f.last; ++r) {
      const int row = y + r;
      while (row >= height()) {
        const size_t at = bits_.size();
        bits_.resize(at + words_, 0);
        if (width_ % 64) bits_[at + words_ - 1] = ~uint64_t(0) << (width_ % 64);
        longest_free_.push_back(width_);
      }
      uint64_t* occ = &bits_[size_t(row) * words_];
      for (const auto& [lo, hi] : f.rows[r])
        for (int t = x + lo; t <= x + hi; ++t) occ[t >> 6] |= uint64_t(1) << (t & 63);
      int longest = 0, run = 0;  // free runs, carried across words
      for (int j = 0; j < words_; ++j) {
        const uint64_t w = occ[j];
        for (int pos = 0; pos < 64;) {
          const uint64_t rest = w >> pos;
          if (!rest) {  // the rest of the word is free
            run += 64 - pos;
            break;
          }
          const int free_bits = __builtin_ctzll(rest);
          longest = std::max(longest, run + free_bits);
          run = 0;
          pos += free_bits;
          const uint64_t inv = ~(w >> pos);
          pos += inv ? __builtin_ctzll(inv) : 64 - pos;  // past the taken bits
        }
      }
      longest_free_[row] = std::max(longest, run);
    }
    while (floor_ < height() && longest_free_[floor_] < narrowest_) ++floor_;
  }

 private:
  int width_, words_, narrowest_, floor_ = 0;
  std::vector<uint64_t> bits_;
  std::vector<int> longest_free_;
};

// Bottom-left packing of the charts' footprints (their texel masks, not their rectangles) into
// a strip `width` texels wide: each chart, largest first, goes where the top of its footprint
// ends lowest, so small charts fill the holes and bays that big ones leave; four quarter turns,
// each also mirrored, are tried (a base colour atlas has no tangent frame to keep). The strip's
// own edges need no gutter (the sampler clamps): footprints are packed into a strip one half
// gutter wider on each side, whose outer half gutters are then cut off. Returns the strip height
// the charts' texels use.
int Pack(const Topology& topo, const std::vector<Chart>& charts, const std::vector<size_t>& order, double density, int width,
         int half_gutter, unsigned threads, std::vector<Placement>* placements) {
  placements->assign(charts.size(), {});
  const int g = half_gutter, outer = width + 2 * g;
  Occupancy occ(outer, 2 * g + 1);
  int used = 0;
  const double small = 0.002 * double(width) * width;  // footprints below this try 2 turns, not 8
  for (size_t ci : order) {
    const Chart& c = charts[ci];
    // Longer than the atlas is wide: it cannot fit either way round (the strip is cut at that
    // height), and its mask would only cost memory.
    if ((c.max_u - c.min_u) * density > width || (c.max_v - c.min_v) * density > width) return INT32_MAX;
    int W = 0, H = 0;
    const std::vector<uint8_t> mask = CoverageMask(topo, c, density, half_gutter, &W, &H);
    // Each turn's lowest placement; turns are searched side by side for big footprints, and
    // a search stops once it cannot beat the best top found so far (ties go to the lower turn,
    // whatever finished first, so the result does not depend on the threads).
    const int turns = double(W) * H < small ? 2 : 8;
    struct Found {
      int top = INT32_MAX, x = 0, y = 0;
      Footprint f;
    };
    std::vector<Found> found(turns);
    std::atomic<int> bound{INT32_MAX};
    ParallelFor(size_t(turns), turns == 8 ? threads : 1, [&](size_t r0, size_t r1, unsigned) {
      std::vector<uint64_t> starts;
      for (size_t rot = r0; rot < r1; ++rot) {
        Footprint f = Turn(mask, W, H, int(rot), outer);
        if (f.first > f.last || f.x_min > f.x_max) continue;  // wider than the atlas this way round
        int last_hit = f.first;
        // Rows above the occupied height are free, so y = height() - first always fits.
        for (int y = occ.floor() - f.first; y + f.last + 1 <= bound.load(std::memory_order_relaxed) && y <= occ.height() - f.first; ++y) {
          const int x = occ.FirstFit(f, y, starts, last_hit);
          if (x < 0) continue;
          const int top = y + f.last + 1;
          found[rot] = {top, x, y, std::move(f)};
          for (int b = bound.load(); top < b && !bound.compare_exchange_weak(b, top);) {
          }
          break;
        }
      }
    });
    int best = -1;
    for (int rot = 0; rot < turns; ++rot)
      if (found[rot].top < INT32_MAX && (best < 0 || found[rot].top < found[best].top)) best = rot;
    if (best < 0) return INT32_MAX;
    const Found& b = found[best];
    occ.Place(b.f, b.x, b.y);
    (*placements)[ci] = {best, b.x - g, b.y - g, W, H};
    used = std::max(used, b.top);
  }
  return used - 2 * g;
}

// A chart-local texel point turned and placed as Pack decided.
D2 AtlasTexel(const Placement& c, D2 local) {
  const double W = c.w, H = c.h;
  if (c.rot >= 4) local[0] = W - local[0];  // mirrored first
  switch (c.rot % 4) {
    case 1: return {c.ox + H - local[1], c.oy + local[0]};
    case 2: return {c.ox + W - local[0], c.oy + H - local[1]};
    case 3: return {c.ox + local[1], c.oy + W - local[0]};
    default: return {c.ox + local[0], c.oy + local[1]};
  }
}

// The packing that ships: the largest texel density at which the charts pack no taller than
// the atlas is wide.
struct Atlas {
  double density = 0;
  int height = 0;  // texels the packing uses
  std::vector<Placement> placements;
  int packings = 0;
};

// The first guess comes from the footprints' total area; then each packing's height predicts
// the next density, bracketed by the best that fitted and the least that did not.
StatusOr<Atlas> PackAtlas(const Topology& topo, const std::vector<Chart>& charts, const std::vector<std::vector<size_t>>& orders,
                          int S, int g, const BakeOptions& o) {
  const std::vector<size_t>& order = orders[0];
  const double total_area = std::max(std::accumulate(topo.area.begin(), topo.area.end(), 0.0), 1e-30);
  // Above either bound nothing fits: the charts' area would exceed the atlas, or the longest
  // chart its width (a needle-thin mesh has little area and a long extent).
  double longest = 0;
  for (const Chart& c : charts) longest = std::max({longest, c.max_u - c.min_u, c.max_v - c.min_v});
  double fit = 0, fail = std::sqrt(double(S) * S / total_area);
  if (longest > 0) fail = std::min(fail, double(S) / longest);
  double d = fail * 0.85;
  {
    // From the footprints alone (no packing): their total area is close to a d^2 + b d
    // (surface plus gutters along the borders); aim it at what packings fill.
    auto footprints = [&](double dd) {
      double sum = 0;
      for (const Chart& c : charts) {
        int W = 0, H = 0;
        const std::vector<uint8_t> mask = CoverageMask(topo, c, dd, g, &W, &H);
        sum += double(std::count(mask.begin(), mask.end(), uint8_t(1)));
      }
      return sum;
    };
    const double d1 = d, d2 = d * 0.5, f1 = footprints(d1), f2 = footprints(d2);
    const double a = (f1 / d1 - f2 / d2) / (d1 - d2), b = f1 / d1 - a * d1;
    const double goal = 0.8 * double(S) * S;  // bottom-left packings fill 0.7-0.85 of the height used
    if (a > 0) d = std::min(fail, (-b + std::sqrt(std::max(0.0, b * b + 4 * a * goal))) / (2 * a));
  }
  Atlas best;
  std::vector<Placement> placements;
  double prev_d = 0, prev_h = 0;  // the packing before: gives the local exponent of height(density)
  for (int attempt = 0; attempt < o.pack_iterations || fit == 0; ++attempt) {
    if (o.cancelled && o.cancelled()) return Cancelled("bake cancelled");
    if (attempt > 60) return ResourceExhausted("bake: " + std::to_string(charts.size()) + " charts do not fit a " + std::to_string(S) + " texture");
    const int h = Pack(topo, charts, order, d, S, g, o.threads, &placements);
    ++best.packings;
    if (h <= S) {
      fit = d;
      best.density = d, best.height = h, best.placements.swap(placements);
    } else {
      fail = d;
    }
    if (fail / fit < 1.01) break;
    // Height grows like density^k: k = 2 for area alone, less where fixed-width gutters weigh;
    // aim a little under the atlas height while nothing fits yet.
    double k = 2;
    if (prev_d > 0 && h < INT32_MAX && prev_h < INT32_MAX && std::fabs(std::log(d / prev_d)) > 1e-6)
      k = std::clamp(std::log(double(h) / prev_h) / std::log(d / prev_d), 0.8, 2.5);
    const double predicted = h < INT32_MAX ? d * std::pow((fit == 0 ? 0.99 : 1.0) * S / h, 1 / k) : d * 0.5;
    prev_d = d, prev_h = h;
    d = fit == 0 ? std::min(predicted, d * 0.99) : (predicted > fit && predicted < fail ? predicted : std::sqrt(fit * fail));
  }
  // Bottom-left packings are chaotic in the order: the other orders each try to beat the best
  // density by 1% steps (a handful of packings, no search from scratch).
  for (size_t k = 1; k < orders.size(); ++k) {
    for (int step = 0; step < 4; ++step) {
      if (o.cancelled && o.cancelled()) return Cancelled("bake cancelled");
      const double dk = best.density * 1.01;
      const int h = Pack(topo, charts, orders[k], dk, S, g, o.threads, &placements);
      ++best.packings;
      if (h > S) break;
      best.density = dk, best.height = h, best.placements.swap(placements);
    }
  }
  return best;
}

}  // namespace

// Per-vertex tangents of a baked mesh from its atlas coordinates (texel units, v down): xyz the
// direction of increasing u, w such that cross(normal, xyz) * w runs up the image (decreasing v),
// the convention of glTF normal textures (+y up). Triangle directions are summed weighted by area.
std::vector<Vec4> AtlasTangents(const Primitive& p, const std::vector<D2>& texel) {
  const size_t nv = p.positions.size();
  std::vector<D3> du(nv, D3{0, 0, 0}), dv(nv, D3{0, 0, 0});
  for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
    const uint32_t i0 = p.indices[t], i1 = p.indices[t + 1], i2 = p.indices[t + 2];
    const D3 a = ToD3(p.positions[i0]), e1 = Sub(ToD3(p.positions[i1]), a), e2 = Sub(ToD3(p.positions[i2]), a);
    const double s1 = texel[i1][0] - texel[i0][0], s2 = texel[i2][0] - texel[i0][0];
    const double t1 = texel[i1][1] - texel[i0][1], t2 = texel[i2][1] - texel[i0][1];
    const double det = s1 * t2 - s2 * t1;
    const double area = 0.5 * std::sqrt(Dot(Cross(e1, e2), Cross(e1, e2)));
    if (det == 0 || !(area > 0)) continue;
    D3 u, v;
    for (int k = 0; k < 3; ++k) u[k] = (t2 * e1[k] - t1 * e2[k]) / det, v[k] = (s1 * e2[k] - s2 * e1[k]) / det;
    u = Normalized(u, D3{0, 0, 0}), v = Normalized(v, D3{0, 0, 0});
    for (uint32_t i : {i0, i1, i2})
      for (int k = 0; k < 3; ++k) du[i][k] += area * u[k], dv[i][k] += area * v[k];
  }
  std::vector<Vec4> out(nv);
  for (size_t i = 0; i < nv; ++i) {
    const D3 n = ToD3(p.normals[i]);
    const float w = Dot(Cross(n, du[i]), dv[i]) > 0 ? -1.0f : 1.0f;
    out[i] = OrthonormalTangent(p.normals[i], {float(du[i][0]), float(du[i][1]), float(du[i][2]), w});
  }
  return out;
}

// The tangent-space normal a texel stores so that a renderer, which builds
// normalize(T * x + B * y + N * z) from the interpolated frame, shows `target`: the frame's inverse
// applied to it, unit, kept in front of the surface (z >= 0.05).
D3 TangentSpaceNormal(const D3& t, const D3& b, const D3& n, const D3& target) {
  // Solve [t b n] x = target by Cramer's rule; an orthonormal frame makes it three dot products.
  const double det = Dot(t, Cross(b, n));
  D3 x{0, 0, 1};
  if (std::fabs(det) > 1e-12) x = {Dot(target, Cross(b, n)) / det, Dot(t, Cross(target, n)) / det, Dot(t, Cross(b, target)) / det};
  x = Normalized(x, D3{0, 0, 1});
  if (!std::isfinite(x[0]) || !std::isfinite(x[1]) || !std::isfinite(x[2])) return {0, 0, 1};
  if (x[2] < 0.05) {
    x[2] = 0.05;
    x = Normalized(x, D3{0, 0, 1});
  }
  return x;
}

StatusOr<Scene> BakeTexture(const Scene& scene, const ColorGrid& colors, const BakeOptions& o, BakeStats* stats,
                            const SurfaceSource* surface) {
  const SurfaceSource* shading = o.normal_map ? surface : nullptr;
  const SurfaceSource* painting = o.surface_colors ? surface : nullptr;
  // The original's other material values: one texture for what varies over its surface (ORM:
  // occlusion, roughness, metallic; emission), the rest constant in the baked material.
  const SurfaceSource::Look* look = o.material_maps && surface ? &surface->look() : nullptr;
  const bool orm = look && look->orm, emissive = look && look->emissive;
  const bool masking = look && look->alpha_mode != AlphaMode::kOpaque;
  if (o.texture_size < 16 || o.texture_size > 8192) return InvalidArgument("texture size " + std::to_string(o.texture_size) + " is outside 16..8192");
  if (o.gutter < 1 || o.gutter > 64 || o.dilate < 0 || o.dilate > 64) return InvalidArgument("gutter must be 1..64 and dilate 0..64 texels");
  if (!(o.chart_angle_degrees > 0 && o.chart_angle_degrees < 90)) return InvalidArgument("chart angle must be in (0, 90) degrees");
  // Shading normals: the mesh's own, else made (a voxel remesh's LOD has none), so the baked LOD
  // is not shaded flat; flattened in FlattenScene's order.
  std::vector<Primitive> shaded;
  shaded.reserve(scene.primitives.size());
  std::vector<Vec3> normals;
  for (const Primitive& src : scene.primitives) {
    Primitive light;
    light.positions = src.positions;
    light.indices = src.indices;
    if (src.normals.size() == src.positions.size() && !src.positions.empty()) light.normals = src.normals;
    else light = WithVertexNormals(light);
    normals.insert(normals.end(), light.normals.begin(), light.normals.end());
    shaded.push_back(std::move(light));
  }
  const TriangleMesh m = FlattenPrimitives(shaded);
  shaded = {};
  const size_t nt = m.triangle_count();
  if (nt == 0) return InvalidArgument("bake: the mesh has no triangles");
  const Topology topo = BuildTopology(m);
  std::vector<int> chart_of(nt, -1);
  std::vector<Chart> charts;
  {
    std::vector<uint32_t> all(nt);
    std::iota(all.begin(), all.end(), 0u);
    GrowCharts(topo, all, o.chart_angle_degrees, chart_of, charts);
  }
  {
    // Growth leaves one chart per facet strip on low-poly limbs and bent strips through knees:
    // strips are merged, then bent charts cut, both by what their rectangles cost the packer at
    // the density the surface alone would have at 0.75 of the atlas.
    const double total_area = std::max(std::accumulate(topo.area.begin(), topo.area.end(), 0.0), 1e-30);
    const double density = std::sqrt(0.75 * double(o.texture_size) * o.texture_size / total_area);
    MergeCharts(topo, density, (o.gutter + 1) / 2, chart_of, charts);
    if (o.cancelled && o.cancelled()) return Cancelled("bake cancelled");
    SplitCharts(topo, density, (o.gutter + 1) / 2, chart_of, charts);
  }
  if (o.cancelled && o.cancelled()) return Cancelled("bake cancelled");
  // Packing order: largest surface area first, then longest side (object units, density-free).
  std::vector<size_t> order(charts.size());
  std::iota(order.begin(), order.end(), 0);
  auto extent = [&](const Chart& c) { return std::max(c.max_u - c.min_u, c.max_v - c.min_v); };
  std::vector<double> chart_area(charts.size(), 0.0);
  for (size_t c = 0; c < charts.size(); ++c)
    for (uint32_t t : charts[c].tris) chart_area[c] += topo.area[t];
  // Largest first, by three measures: surface area, bounding rectangle, shorter side (ties: the
  // longer side).
  std::vector<std::vector<size_t>> orders;
  for (int mode = 0; mode < (charts.size() <= kMaxChartsForOrders ? 3 : 1); ++mode) {
    auto key = [&](size_t c) {
      const Chart& ch = charts[c];
      const double w = ch.max_u - ch.min_u, h = ch.max_v - ch.min_v;
      return mode == 0 ? chart_area[c] : mode == 1 ? w * h : std::min(w, h);
    };
    std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
      if (key(a) != key(b)) return key(a) > key(b);
      return extent(charts[a]) > extent(charts[b]);
    });
    orders.push_back(order);
  }
  const int S = o.texture_size, g = (o.gutter + 1) / 2;
  ASSIGN_OR_RETURN(const Atlas atlas, PackAtlas(topo, charts, orders, S, g, o));
  // The atlas is S wide and as tall as the packing needs (a multiple of 4 texels, for block
  // compression): a width-bound packing does not ship empty rows.
  const int SH = std::min(S, std::max(4, (atlas.height + 3) / 4 * 4));
  // New vertices: one per (welded position, chart, normal); UVs in texel units, then normalized.
  Scene out;
  Primitive p;
  p.name = "baked";
  p.material = 0;
  std::map<std::tuple<uint32_t, int, Vec3>, uint32_t> split;
  std::vector<D2> texel;
  const int margin = g + 1;
  for (size_t t = 0; t < nt; ++t) {
    const Chart& c = charts[chart_of[t]];
    const Placement& place = atlas.placements[chart_of[t]];
    for (int k = 0; k < 3; ++k) {
      const uint32_t src = m.indices[3 * t + k];
      auto [it, fresh] = split.emplace(std::make_tuple(topo.vid[src], chart_of[t], normals[src]), uint32_t(p.positions.size()));
      if (fresh) {
        const D2 tx = AtlasTexel(place, LocalTexel(c, c.at(topo.vid[src]), atlas.density, margin));
        p.positions.push_back(m.positions[src]);
        p.normals.push_back(normals[src]);
        texel.push_back(tx);
        p.uv0.push_back({float(tx[0] / S), float(tx[1] / SH)});
      }
      p.indices.push_back(it->second);
    }
  }
  // With the original's shading normals: tangents from the atlas, and a normal map beside the colours.
  if (shading) p.tangents = AtlasTangents(p, texel);
  std::vector<D3> bitangent(shading ? p.positions.size() : 0);
  for (size_t v = 0; v < bitangent.size(); ++v) {  // what a vertex shader passes on: cross(N, T) * w
    const D3 b = Cross(ToD3(p.normals[v]), D3{p.tangents[v][0], p.tangents[v][1], p.tangents[v][2]});
    for (int k = 0; k < 3; ++k) bitangent[v][k] = b[k] * p.tangents[v][3];
  }
  // Bake: every covered texel takes the colour grid's trilinear colour at its 3D point. Rows are
  // split in bands, each band rasterizing the triangles that reach it in triangle order, so the
  // bytes do not depend on the thread count.
  Image img;
  img.name = "baked_base_color";
  img.width = S;
  img.height = SH;
  img.channels = 4;
  img.pixels.assign(size_t(S) * SH * 4, 0);
  Image nmap;
  if (shading) {
    nmap.name = "baked_normal";
    nmap.width = S;
    nmap.height = SH;
    nmap.channels = 3;
    // Texels no chart covers (past the dilation) hold the flat normal, so mipmaps fade to flat.
    nmap.pixels.resize(size_t(S) * SH * 3);
    for (size_t i = 0; i < nmap.pixels.size(); i += 3) nmap.pixels[i] = 128, nmap.pixels[i + 1] = 128, nmap.pixels[i + 2] = 255;
  }
  Image orm_map, emissive_map;
  auto fresh = [&](Image& im, const char* name, std::array<uint8_t, 3> value) {
    im.name = name;
    im.width = S;
    im.height = SH;
    im.channels = 3;
    im.pixels.resize(size_t(S) * SH * 3);
    for (size_t i = 0; i < im.pixels.size(); i += 3) std::copy(value.begin(), value.end(), im.pixels.begin() + i);
  };
  auto unit = [](float v) { return uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255)); };
  auto orm_of = [&](const SurfaceSource::Pbr& v) { return std::array<uint8_t, 3>{unit(v.occlusion), unit(v.roughness), unit(v.metallic)}; };
  auto emissive_of = [&](const SurfaceSource::Pbr& v) {
    return std::array<uint8_t, 3>{unit(LinearToSrgb(v.emissive[0])), unit(LinearToSrgb(v.emissive[1])), unit(LinearToSrgb(v.emissive[2]))};
  };
  // Texels no chart covers hold the constant values, as do those that find no surface.
  if (orm) fresh(orm_map, "baked_occlusion_roughness_metallic", orm_of(look->constant));
  if (emissive) fresh(emissive_map, "baked_emissive", emissive_of(look->constant));
  std::vector<uint8_t> covered(size_t(S) * SH, 0);
  constexpr int kBand = 32;
  const int bands = (SH + kBand - 1) / kBand;
  std::vector<std::vector<uint32_t>> band_tris(bands);
  for (size_t t = 0; t < nt; ++t) {
    const double lo = std::min({texel[p.indices[3 * t]][1], texel[p.indices[3 * t + 1]][1], texel[p.indices[3 * t + 2]][1]}) - 1;
    const double hi = std::max({texel[p.indices[3 * t]][1], texel[p.indices[3 * t + 1]][1], texel[p.indices[3 * t + 2]][1]}) + 1;
    for (int b = std::max(0, int(lo) / kBand); b <= std::min(bands - 1, int(hi) / kBand); ++b) band_tris[b].push_back(uint32_t(t));
  }
  ParallelFor(size_t(bands), o.threads, [&](size_t b0, size_t b1, unsigned) {
    for (size_t b = b0; b < b1; ++b)
      for (uint32_t t : band_tris[b]) {
        const uint32_t i0 = p.indices[3 * t], i1 = p.indices[3 * t + 1], i2 = p.indices[3 * t + 2];
        CoverTriangle(texel[i0], texel[i1], texel[i2], S, int(b) * kBand, std::min(SH, int(b + 1) * kBand),
                      [&](int x, int y, double w0, double w1, double w2) {
                        const double w[3] = {w0, w1, w2};
                        const uint32_t id[3] = {i0, i1, i2};
                        // The original's surface for this texel: along the interpolated normal.
                        D3 nn{0, 0, 0}, at{0, 0, 0};
                        SurfaceSource::Point found;
                        if (shading || painting || orm || emissive || masking) {
                          for (int c = 0; c < 3; ++c)
                            for (int k = 0; k < 3; ++k) {
                              nn[k] += w[c] * p.normals[id[c]][k];
                              at[k] += w[c] * p.positions[id[c]][k];
                            }
                          nn = Normalized(nn, D3{0, 0, 1});
                          found = surface->Find(at, nn);
                        }
                        std::array<float, 4> col;
                        SurfaceSource::Pbr pbr = look ? look->constant : SurfaceSource::Pbr{};
                        if ((orm || emissive || masking) && found.found()) pbr = surface->PbrAt(found);
                        if (painting && found.found()) {
                          col = painting->BaseColor(found);
                        } else {
                          Vec3 q;
                          for (int k = 0; k < 3; ++k) q[k] = float(w0 * p.positions[i0][k] + w1 * p.positions[i1][k] + w2 * p.positions[i2][k]);
                          col = colors.Sample(q);
                        }
                        // An opaque material's alpha is no part of its look (its texture's alpha
                        // channel may hold anything); the baked material masks or blends.
                        if (masking && found.found() && pbr.opaque) col[3] = 1;
                        uint8_t* px = &img.pixels[(size_t(y) * S + x) * 4];
                        for (int k = 0; k < 3; ++k) px[k] = uint8_t(std::lround(LinearToSrgb(col[k]) * 255));
                        px[3] = uint8_t(std::lround(std::clamp(col[3], 0.0f, 1.0f) * 255));
                        covered[size_t(y) * S + x] = 1;
                        const size_t at3 = (size_t(y) * S + x) * 3;
                        if (orm) {
                          const auto v = orm_of(pbr);
                          std::copy(v.begin(), v.end(), orm_map.pixels.begin() + at3);
                        }
                        if (emissive) {
                          const auto v = emissive_of(pbr);
                          std::copy(v.begin(), v.end(), emissive_map.pixels.begin() + at3);
                        }
                        if (!shading) return;
                        // The frame a renderer interpolates, and the original's normal there
                        // (nothing found: flat, (0, 0, 1)).
                        D3 tn{0, 0, 0}, bn{0, 0, 0};
                        for (int c = 0; c < 3; ++c)
                          for (int k = 0; k < 3; ++k) {
                            tn[k] += w[c] * p.tangents[id[c]][k];
                            bn[k] += w[c] * bitangent[id[c]][k];
                          }
                        tn = Normalized(tn, D3{1, 0, 0}), bn = Normalized(bn, D3{0, 1, 0});
                        D3 target;
                        const D3 ts = found.found() && shading->Normal(found, &target) ? TangentSpaceNormal(tn, bn, nn, target) : D3{0, 0, 1};
                        uint8_t* nx = &nmap.pixels[(size_t(y) * S + x) * 3];
                        for (int k = 0; k < 3; ++k) nx[k] = uint8_t(std::lround(std::clamp(ts[k] * 0.5 + 0.5, 0.0, 1.0) * 255));
                      });
      }
  });
  const size_t covered_count = size_t(std::count(covered.begin(), covered.end(), uint8_t(1)));
  // Dilation into the gutters: each pass gives uncovered texels the mean of covered neighbours
  // (reads only texels covered before the pass, so rows run in parallel).
  // Texel (x, y) of `im` takes the mean of its covered neighbours; false when it has none.
  auto fill = [&](Image& im, int x, int y) {
    const int ch = im.channels;
    int sum[4] = {0, 0, 0, 0}, cnt = 0;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= S || ny >= SH || !covered[size_t(ny) * S + nx]) continue;
        const uint8_t* q = &im.pixels[(size_t(ny) * S + nx) * ch];
        for (int k = 0; k < ch; ++k) sum[k] += q[k];
        ++cnt;
      }
    if (!cnt) return false;
    for (int k = 0; k < ch; ++k) im.pixels[(size_t(y) * S + x) * ch + k] = uint8_t(sum[k] / cnt);
    return true;
  };
  for (int pass = 0; pass < o.dilate; ++pass) {
    std::vector<uint8_t> next = covered;
    ParallelFor(size_t(SH), o.threads, [&](size_t y0, size_t y1, unsigned) {
      for (int y = int(y0); y < int(y1); ++y)
        for (int x = 0; x < S; ++x) {
          if (covered[size_t(y) * S + x] || !fill(img, x, y)) continue;
          next[size_t(y) * S + x] = 1;
          if (shading) fill(nmap, x, y);
          if (orm) fill(orm_map, x, y);
          if (emissive) fill(emissive_map, x, y);
        }
    });
    covered.swap(next);
  }
  out.images.push_back(std::move(img));
  Sampler smp;
  smp.wrap_s = smp.wrap_t = 33071;  // CLAMP_TO_EDGE: an atlas never repeats
  smp.mag_filter = 9729, smp.min_filter = 9987;
  out.samplers.push_back(smp);
  out.textures.push_back({0, 0});
  Material mat;
  mat.name = "baked";
  mat.base_color.texture = 0;
  if (shading) {
    out.images.push_back(std::move(nmap));
    out.textures.push_back({1, 0});
    mat.normal.texture = 1;
  }
  if (!look) {  // nothing to read them from: a rough dielectric
    mat.metallic_factor = 0;
    mat.roughness_factor = 1;
  } else {
    mat.metallic_factor = orm ? 1 : look->constant.metallic;
    mat.roughness_factor = orm ? 1 : look->constant.roughness;
    mat.emissive_factor = emissive ? Vec3{1, 1, 1} : look->constant.emissive;
    mat.extensions = look->extensions;
    mat.alpha_mode = look->alpha_mode;
    mat.alpha_cutoff = look->alpha_cutoff;
    mat.double_sided = look->double_sided;
    auto add = [&](Image&& im) {
      out.images.push_back(std::move(im));
      out.textures.push_back({int(out.images.size()) - 1, 0});
      return int(out.textures.size()) - 1;
    };
    if (orm) {
      mat.metallic_roughness.texture = add(std::move(orm_map));
      if (look->occlusion) mat.occlusion.texture = mat.metallic_roughness.texture;  // glTF's ORM packing: R
    }
    if (emissive) mat.emissive.texture = add(std::move(emissive_map));
  }
  out.materials.push_back(mat);
  out.primitives.push_back(std::move(p));
  out.origin = scene.origin;
  if (stats) {
    stats->charts = charts.size();
    stats->atlas_use = double(covered_count) / (double(S) * SH);
    stats->vertices = out.primitives[0].positions.size();
    stats->width = S;
    stats->height = SH;
    stats->texels_per_unit = atlas.density;
    stats->packings = atlas.packings;
    stats->orm = orm;
    stats->emissive = emissive;
  }
  return out;
}

}  // namespace lodsmith
