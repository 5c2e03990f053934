#include "texture/bake.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>

#include "core/color.h"
#include "core/triangle_mesh.h"

namespace lodsmith {
namespace {

using D3 = std::array<double, 3>;
D3 Sub(const D3& a, const D3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
D3 Cross(const D3& a, const D3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
double Dot(const D3& a, const D3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
D3 ToD3(const Vec3& v) { return {v[0], v[1], v[2]}; }

struct Chart {
  std::vector<uint32_t> tris;
  D3 normal{0, 0, 0}, axis_u{1, 0, 0}, axis_v{0, 1, 0};
  double min_u = 0, min_v = 0, max_u = 0, max_v = 0;  // projected extent (object units)
  int w = 0, h = 0, x = 0, y = 0;                      // placed rectangle (texels, gutter excluded)
};

}  // namespace

StatusOr<Scene> BakeTexture(const Scene& scene, const ColorGrid& colors, const BakeOptions& o, BakeStats* stats) {
  if (o.texture_size < 16 || o.texture_size > 8192) return InvalidArgument("texture size " + std::to_string(o.texture_size) + " is outside 16..8192");
  if (o.gutter < 1 || o.gutter > 64 || o.dilate < 0 || o.dilate > 64) return InvalidArgument("gutter must be 1..64 and dilate 0..64 texels");
  const TriangleMesh m = FlattenScene(scene);
  const size_t nt = m.triangle_count();
  if (nt == 0) return InvalidArgument("bake: the mesh has no triangles");
  // Welded positions give the triangle adjacency across attribute splits.
  std::map<Vec3, uint32_t> weld;
  std::vector<uint32_t> vid(m.positions.size());
  for (size_t i = 0; i < m.positions.size(); ++i) vid[i] = weld.emplace(m.positions[i], uint32_t(weld.size())).first->second;
  std::map<std::pair<uint32_t, uint32_t>, std::vector<uint32_t>> edge_tris;
  std::vector<D3> normal(nt);
  std::vector<double> area(nt);
  for (size_t t = 0; t < nt; ++t) {
    const D3 a = ToD3(m.positions[m.indices[3 * t]]), b = ToD3(m.positions[m.indices[3 * t + 1]]), c = ToD3(m.positions[m.indices[3 * t + 2]]);
    D3 n = Cross(Sub(b, a), Sub(c, a));
    const double l = std::sqrt(Dot(n, n));
    area[t] = 0.5 * l;
    normal[t] = l > 0 ? D3{n[0] / l, n[1] / l, n[2] / l} : D3{0, 0, 1};
    for (int k = 0; k < 3; ++k) {
      uint32_t x = vid[m.indices[3 * t + k]], y = vid[m.indices[3 * t + (k + 1) % 3]];
      edge_tris[{std::min(x, y), std::max(x, y)}].push_back(uint32_t(t));
    }
  }
  // Charts by normal-cone growth (breadth first, deterministic).
  const double cos_limit = std::cos(o.chart_angle_degrees * M_PI / 180);
  std::vector<int> chart_of(nt, -1);
  std::vector<Chart> charts;
  for (size_t seed = 0; seed < nt; ++seed) {
    if (chart_of[seed] >= 0) continue;
    Chart ch;
    D3 sum{0, 0, 0};
    std::vector<uint32_t> queue{uint32_t(seed)};
    chart_of[seed] = int(charts.size());
    for (size_t qi = 0; qi < queue.size(); ++qi) {
      const uint32_t t = queue[qi];
      ch.tris.push_back(t);
      for (int k = 0; k < 3; ++k) sum[k] += normal[t][k] * std::max(area[t], 1e-30);
      const double sl = std::sqrt(Dot(sum, sum));
      const D3 mean = sl > 0 ? D3{sum[0] / sl, sum[1] / sl, sum[2] / sl} : normal[t];
      for (int k = 0; k < 3; ++k) {
        uint32_t x = vid[m.indices[3 * t + k]], y = vid[m.indices[3 * t + (k + 1) % 3]];
        for (uint32_t nb : edge_tris[{std::min(x, y), std::max(x, y)}])
          if (chart_of[nb] < 0 && Dot(normal[nb], mean) >= cos_limit) {
            chart_of[nb] = int(charts.size());
            queue.push_back(nb);
          }
      }
    }
    const double sl = std::sqrt(Dot(sum, sum));
    ch.normal = sl > 0 ? D3{sum[0] / sl, sum[1] / sl, sum[2] / sl} : normal[seed];
    // Orthonormal basis of the chart plane.
    const D3 helper = std::fabs(ch.normal[0]) < 0.9 ? D3{1, 0, 0} : D3{0, 1, 0};
    D3 u = Cross(helper, ch.normal);
    const double ul = std::sqrt(Dot(u, u));
    for (double& c : u) c /= ul;
    D3 v = Cross(ch.normal, u);
    // Rotate the axes to the chart's minimal-area bounding rectangle: one side of it lies on an
    // edge of the projected convex hull (rotating calipers), so only hull-edge angles are tried.
    {
      std::vector<std::array<double, 2>> pts;
      for (uint32_t t : ch.tris)
        for (int k = 0; k < 3; ++k) {
          const D3 p = ToD3(m.positions[m.indices[3 * t + k]]);
          pts.push_back({Dot(p, u), Dot(p, v)});
        }
      std::sort(pts.begin(), pts.end());
      pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
      std::vector<std::array<double, 2>> hull;  // Andrew's monotone chain
      auto cross = [](const std::array<double, 2>& o0, const std::array<double, 2>& a2, const std::array<double, 2>& b2) {
        return (a2[0] - o0[0]) * (b2[1] - o0[1]) - (a2[1] - o0[1]) * (b2[0] - o0[0]);
      };
      for (int pass = 0; pass < 2; ++pass) {
        const size_t start = hull.size();
        for (size_t i = 0; i < pts.size(); ++i) {
          const auto& q = pass == 0 ? pts[i] : pts[pts.size() - 1 - i];
          while (hull.size() >= start + 2 && cross(hull[hull.size() - 2], hull.back(), q) <= 0) hull.pop_back();
          hull.push_back(q);
        }
        hull.pop_back();
      }
      double best_area = 1e300, best_angle = 0;
      for (size_t i = 0; i < hull.size(); ++i) {
        const auto& h0 = hull[i];
        const auto& h1 = hull[(i + 1) % hull.size()];
        const double angle = std::atan2(h1[1] - h0[1], h1[0] - h0[0]);
        const double ca = std::cos(angle), sa = std::sin(angle);
        double lo_u = 1e300, hi_u = -1e300, lo_v = 1e300, hi_v = -1e300;
        for (const auto& q : hull) {
          const double ru = ca * q[0] + sa * q[1], rv = -sa * q[0] + ca * q[1];
          lo_u = std::min(lo_u, ru), hi_u = std::max(hi_u, ru), lo_v = std::min(lo_v, rv), hi_v = std::max(hi_v, rv);
        }
        const double area2 = (hi_u - lo_u) * (hi_v - lo_v);
        if (area2 < best_area * (1 - 1e-9)) best_area = area2, best_angle = angle;
      }
      const double ca = std::cos(best_angle), sa = std::sin(best_angle);
      D3 ru, rv;
      for (int k = 0; k < 3; ++k) ru[k] = ca * u[k] + sa * v[k], rv[k] = -sa * u[k] + ca * v[k];
      u = ru, v = rv;
    }
    ch.axis_u = u;
    ch.axis_v = v;
    ch.min_u = ch.min_v = 1e300;
    ch.max_u = ch.max_v = -1e300;
    for (uint32_t t : ch.tris)
      for (int k = 0; k < 3; ++k) {
        const D3 p = ToD3(m.positions[m.indices[3 * t + k]]);
        const double pu = Dot(p, ch.axis_u), pv = Dot(p, ch.axis_v);
        ch.min_u = std::min(ch.min_u, pu), ch.max_u = std::max(ch.max_u, pu);
        ch.min_v = std::min(ch.min_v, pv), ch.max_v = std::max(ch.max_v, pv);
      }
    charts.push_back(std::move(ch));
  }
  // Shelf packing: texels per object unit from the total area, shrunk until everything fits.
  const int S = o.texture_size, G = o.gutter;
  const double total_area = std::accumulate(area.begin(), area.end(), 0.0);
  double density = std::sqrt(double(S) * S / std::max(total_area, 1e-30));
  std::vector<size_t> order(charts.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return charts[a].max_v - charts[a].min_v > charts[b].max_v - charts[b].min_v;
  });
  for (int attempt = 0;; ++attempt) {
    if (attempt > 400) return ResourceExhausted("bake: " + std::to_string(charts.size()) + " charts do not fit a " + std::to_string(S) + " texture");
    int x = G, y = G, shelf = 0;
    bool fits = true;
    for (size_t i : order) {
      Chart& c = charts[i];
      c.w = std::max(1, int(std::ceil((c.max_u - c.min_u) * density)));
      c.h = std::max(1, int(std::ceil((c.max_v - c.min_v) * density)));
      if (c.w + 2 * G > S || c.h + 2 * G > S) { fits = false; break; }
      if (x + c.w + G > S) x = G, y += shelf + G, shelf = 0;
      if (y + c.h + G > S) { fits = false; break; }
      c.x = x, c.y = y;
      x += c.w + G;
      shelf = std::max(shelf, c.h);
    }
    if (fits) break;
    density *= 0.97;
  }
  // New vertices: one per (welded position, chart); UVs in texel units then normalized.
  Scene out;
  Primitive p;
  p.name = "baked";
  p.material = 0;
  std::map<std::pair<uint32_t, int>, uint32_t> split;
  std::vector<std::array<double, 2>> texel_uv;
  for (size_t t = 0; t < nt; ++t) {
    const Chart& c = charts[chart_of[t]];
    for (int k = 0; k < 3; ++k) {
      const uint32_t src = m.indices[3 * t + k];
      auto [it, fresh] = split.emplace(std::make_pair(vid[src], chart_of[t]), uint32_t(p.positions.size()));
      if (fresh) {
        const D3 q = ToD3(m.positions[src]);
        const double tu = c.x + (Dot(q, c.axis_u) - c.min_u) * density, tv = c.y + (Dot(q, c.axis_v) - c.min_v) * density;
        p.positions.push_back(m.positions[src]);
        texel_uv.push_back({tu, tv});
        p.uv0.push_back({float(tu / S), float(tv / S)});
      }
      p.indices.push_back(it->second);
    }
  }
  // Bake: rasterize each triangle in texel space, colour from the grid at the texel's 3D point.
  Image img;
  img.name = "baked_base_color";
  img.width = img.height = S;
  img.channels = 4;
  img.pixels.assign(size_t(S) * S * 4, 0);
  std::vector<uint8_t> covered(size_t(S) * S, 0);
  size_t covered_count = 0;
  for (size_t t = 0; t < nt; ++t) {
    const uint32_t i0 = p.indices[3 * t], i1 = p.indices[3 * t + 1], i2 = p.indices[3 * t + 2];
    const auto &a = texel_uv[i0], &b = texel_uv[i1], &c = texel_uv[i2];
    const double den = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
    if (std::fabs(den) < 1e-12) continue;
    const int x0 = std::max(0, int(std::floor(std::min({a[0], b[0], c[0]})))), x1 = std::min(S - 1, int(std::ceil(std::max({a[0], b[0], c[0]}))));
    const int y0 = std::max(0, int(std::floor(std::min({a[1], b[1], c[1]})))), y1 = std::min(S - 1, int(std::ceil(std::max({a[1], b[1], c[1]}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        double w1 = ((px - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (py - a[1])) / den;
        double w2 = ((b[0] - a[0]) * (py - a[1]) - (px - a[0]) * (b[1] - a[1])) / den;
        double w0 = 1 - w1 - w2;
        // Texels whose centre is a little outside still get the nearest point of the triangle
        // (conservative coverage: chart edges have no holes).
        const double eps = 0.75 / std::max({std::fabs(den), 1e-12}) * std::sqrt(std::fabs(den));
        if (w0 < -eps || w1 < -eps || w2 < -eps) continue;
        w0 = std::max(0.0, w0), w1 = std::max(0.0, w1), w2 = std::max(0.0, w2);
        const double ws = w0 + w1 + w2;
        Vec3 q;
        for (int k = 0; k < 3; ++k)
          q[k] = float((w0 * p.positions[i0][k] + w1 * p.positions[i1][k] + w2 * p.positions[i2][k]) / ws);
        const auto col = colors.Sample(q);
        uint8_t* px8 = &img.pixels[(size_t(y) * S + x) * 4];
        for (int k = 0; k < 3; ++k) px8[k] = uint8_t(std::lround(LinearToSrgb(col[k]) * 255));
        px8[3] = uint8_t(std::lround(std::clamp(col[3], 0.0f, 1.0f) * 255));
        if (!covered[size_t(y) * S + x]) covered[size_t(y) * S + x] = 1, ++covered_count;
      }
  }
  // Dilation into the gutters: each pass gives uncovered texels the mean of covered neighbours.
  for (int pass = 0; pass < o.dilate; ++pass) {
    std::vector<uint8_t> next = covered;
    for (int y = 0; y < S; ++y)
      for (int x = 0; x < S; ++x) {
        if (covered[size_t(y) * S + x]) continue;
        int sum[4] = {0, 0, 0, 0}, cnt = 0;
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = x + dx, ny = y + dy;
            if (nx < 0 || ny < 0 || nx >= S || ny >= S || !covered[size_t(ny) * S + nx]) continue;
            const uint8_t* q = &img.pixels[(size_t(ny) * S + nx) * 4];
            for (int k = 0; k < 4; ++k) sum[k] += q[k];
            ++cnt;
          }
        if (!cnt) continue;
        uint8_t* d = &img.pixels[(size_t(y) * S + x) * 4];
        for (int k = 0; k < 4; ++k) d[k] = uint8_t(sum[k] / cnt);
        next[size_t(y) * S + x] = 1;
      }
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
  mat.metallic_factor = 0;
  mat.roughness_factor = 1;
  out.materials.push_back(mat);
  out.primitives.push_back(std::move(p));
  if (stats) {
    stats->charts = charts.size();
    stats->atlas_use = double(covered_count) / (double(S) * S);
    stats->vertices = out.primitives[0].positions.size();
  }
  return out;
}

}  // namespace lodsmith
