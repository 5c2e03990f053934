#include "volume/marching_cubes.h"

#include <array>
#include <cmath>
#include <vector>

namespace lodsmith {
namespace {

// Corner c of a cube sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1).
struct EdgeDef {
  int c0, c1, axis;  // c0 is the lower corner along axis
};
constexpr EdgeDef kEdges[12] = {{0, 1, 0}, {2, 3, 0}, {4, 5, 0}, {6, 7, 0}, {0, 2, 1}, {1, 3, 1},
                                {4, 6, 1}, {5, 7, 1}, {0, 4, 2}, {1, 5, 2}, {2, 6, 2}, {3, 7, 2}};

int EdgeBetween(int a, int b) {
  for (int e = 0; e < 12; ++e)
    if ((kEdges[e].c0 == a && kEdges[e].c1 == b) || (kEdges[e].c0 == b && kEdges[e].c1 == a)) return e;
  return -1;
}

// True when grid edges e1 and e2 of a cube lie on a common cube face.
bool ShareFace(int e1, int e2) {
  for (int k = 0; k < 3; ++k) {
    if (kEdges[e1].axis == k || kEdges[e2].axis == k) continue;
    if (((kEdges[e1].c0 >> k) & 1) == ((kEdges[e2].c0 >> k) & 1)) return true;
  }
  return false;
}

struct Table {
  // Triangles as vertex slots: 0..11 are the cube's edges, 12 + k is the centroid of loop k
  // (used when no fan apex avoids a diagonal across a cube face, see below).
  std::array<std::array<int8_t, 48>, 256> tri;
  std::array<uint8_t, 256> count;
  // Edges of the loops that need a centroid vertex, per configuration: centroid_loops[c][k] is a
  // 12-bit edge mask (0 = unused).
  std::array<std::array<uint16_t, 4>, 256> centroid_loops;

  Table() {
    struct Face {
      int c[4];
      int normal[3];
    };
    const Face faces[6] = {{{0, 2, 6, 4}, {-1, 0, 0}}, {{1, 3, 7, 5}, {1, 0, 0}}, {{0, 1, 5, 4}, {0, -1, 0}},
                           {{2, 3, 7, 6}, {0, 1, 0}},  {{0, 1, 3, 2}, {0, 0, -1}}, {{4, 5, 7, 6}, {0, 0, 1}}};
    auto corner = [](int c) { return std::array<double, 3>{double(c & 1), double((c >> 1) & 1), double((c >> 2) & 1)}; };
    auto edge_mid = [&](int e) {
      auto a = corner(kEdges[e].c0), b = corner(kEdges[e].c1);
      return std::array<double, 3>{(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, (a[2] + b[2]) / 2};
    };
    for (int config = 0; config < 256; ++config) {
      auto inside = [&](int c) { return (config >> c) & 1; };
      int next[12];
      for (int& x : next) x = -1;
      for (const Face& f : faces) {
        // Segments on this face as (edge, edge, reference inside corners).
        struct Seg {
          int e0, e1;
          std::array<double, 3> ref;
        };
        std::vector<Seg> segs;
        int crossing[4], nc = 0;
        for (int i = 0; i < 4; ++i)
          if (inside(f.c[i]) != inside(f.c[(i + 1) % 4])) crossing[nc++] = i;
        if (nc == 2) {
          int e0 = EdgeBetween(f.c[crossing[0]], f.c[(crossing[0] + 1) % 4]);
          int e1 = EdgeBetween(f.c[crossing[1]], f.c[(crossing[1] + 1) % 4]);
          std::array<double, 3> ref{0, 0, 0};
          int k = 0;
          for (int i = 0; i < 4; ++i)
            if (inside(f.c[i])) {
              auto p = corner(f.c[i]);
              for (int a = 0; a < 3; ++a) ref[a] += p[a];
              ++k;
            }
          for (double& r : ref) r /= k;
          segs.push_back({e0, e1, ref});
        } else if (nc == 4) {
          // Ambiguous face: cut off each inside corner on its own.
          for (int i = 0; i < 4; ++i) {
            if (!inside(f.c[i])) continue;
            int e0 = EdgeBetween(f.c[(i + 3) % 4], f.c[i]);
            int e1 = EdgeBetween(f.c[i], f.c[(i + 1) % 4]);
            segs.push_back({e0, e1, corner(f.c[i])});
          }
        }
        for (Seg s : segs) {
          // Orient so that (N x d) points away from the inside corners.
          auto p = edge_mid(s.e0), q = edge_mid(s.e1);
          std::array<double, 3> d{q[0] - p[0], q[1] - p[1], q[2] - p[2]};
          std::array<double, 3> m{(p[0] + q[0]) / 2, (p[1] + q[1]) / 2, (p[2] + q[2]) / 2};
          const int* N = f.normal;
          std::array<double, 3> nd{N[1] * d[2] - N[2] * d[1], N[2] * d[0] - N[0] * d[2], N[0] * d[1] - N[1] * d[0]};
          const double dot = nd[0] * (s.ref[0] - m[0]) + nd[1] * (s.ref[1] - m[1]) + nd[2] * (s.ref[2] - m[2]);
          if (dot > 0) std::swap(s.e0, s.e1);
          next[s.e0] = s.e1;
        }
      }
      // Chain the segments into loops and fan each loop. A fan diagonal must not join two
      // vertices of one cube face: the neighbouring cube could fan the same pair, making an edge
      // with four triangles. Pick an apex whose diagonals all cross the cube's interior; if there
      // is none, fan from the loop's centroid.
      bool used[12] = {};
      count[config] = 0;
      centroid_loops[config].fill(0);
      int centroids = 0;
      auto emit = [&](int a, int b, int c) {
        const int t = count[config]++;
        tri[config][t * 3] = int8_t(a);
        tri[config][t * 3 + 1] = int8_t(b);
        tri[config][t * 3 + 2] = int8_t(c);
      };
      for (int start = 0; start < 12; ++start) {
        if (next[start] < 0 || used[start]) continue;
        std::vector<int> loop;
        for (int e = start; !used[e]; e = next[e]) {
          used[e] = true;
          loop.push_back(e);
        }
        const size_t k = loop.size();
        int apex = -1;
        for (size_t a = 0; a < k && apex < 0; ++a) {
          bool ok = true;
          for (size_t i = 2; i + 1 < k && ok; ++i) ok = !ShareFace(loop[a], loop[(a + i) % k]);
          if (ok) apex = int(a);
        }
        if (apex >= 0) {
          for (size_t i = 1; i + 1 < k; ++i) emit(loop[apex], loop[(apex + i) % k], loop[(apex + i + 1) % k]);
        } else {
          const int c = 12 + centroids;
          for (int e : loop) centroid_loops[config][centroids] |= uint16_t(1u << e);
          ++centroids;
          for (size_t i = 0; i < k; ++i) emit(c, loop[i], loop[(i + 1) % k]);
        }
      }
    }
  }
};

const Table& CaseTable() {
  static const Table table;
  return table;
}

}  // namespace

StatusOr<TriangleMesh> MarchingCubes(const BitVolume& volume, const VoxelGrid& grid, const SurfaceHits* hits,
                                     const MarchingCubesOptions& options) {
  const int n = volume.n();
  if (n != grid.n) return InvalidArgument("volume and grid sizes differ");
  if (hits && hits->n != 0 && hits->n != n) return InvalidArgument("surface hits come from another grid");
  const Table& table = CaseTable();
  const int w = n + 2;  // corner positions -1..n
  auto at = [&](int x, int y, int z) -> int {
    if (x < 0 || y < 0 || z < 0 || x >= n || y >= n || z >= n) return 0;
    return volume.get(x, y, z);
  };
  TriangleMesh mesh;
  // Vertex ids of x- and y-edges in the two corner layers of a slab, and of its z-edges.
  std::vector<uint32_t> xe[2], ye[2], ze(size_t(w) * w);
  for (int l = 0; l < 2; ++l) {
    xe[l].assign(size_t(w) * w, UINT32_MAX);
    ye[l].assign(size_t(w) * w, UINT32_MAX);
  }
  const float lo = options.min_fraction, hi = 1.0f - options.min_fraction;
  auto make_vertex = [&](int axis, int x, int y, int z) -> uint32_t {
    // Edge from corner (x, y, z) one step along axis.
    double pos[3] = {x + 0.5, y + 0.5, z + 0.5};
    const int c = axis == 0 ? x : axis == 1 ? y : z;
    float frac = 0.5f;
    if (hits && hits->n == n) {
      // Ray (u, v) in the voxelizer's cyclic convention.
      const int u = axis == 0 ? y : axis == 1 ? z : x;
      const int v = axis == 0 ? z : axis == 1 ? x : y;
      if (u >= 0 && v >= 0 && u < n && v < n) {
        const float depth = hits->EdgeHit(axis, u, v, c);
        if (depth >= 0) frac = std::clamp(depth - (float(c) + 0.5f), lo, hi);
      }
    }
    pos[axis] += frac;
    mesh.positions.push_back({float(grid.origin[0] + pos[0] * grid.voxel_size), float(grid.origin[1] + pos[1] * grid.voxel_size),
                              float(grid.origin[2] + pos[2] * grid.voxel_size)});
    return uint32_t(mesh.positions.size() - 1);
  };
  int bottom = 0;
  for (int z = -1; z < n; ++z) {
    if (options.cancelled && (z & 15) == 0 && options.cancelled()) return Cancelled("marching cubes cancelled");
    const int top = 1 - bottom;
    std::fill(xe[top].begin(), xe[top].end(), UINT32_MAX);
    std::fill(ye[top].begin(), ye[top].end(), UINT32_MAX);
    std::fill(ze.begin(), ze.end(), UINT32_MAX);
    for (int y = -1; y < n; ++y) {
      // Skip the row when its four corner rows are all empty, or all full with full neighbours:
      // OR and AND of the rows (y, z), (y + 1, z), (y, z + 1), (y + 1, z + 1), out of range = 0.
      const int rw = volume.row_words();
      bool any = false;
      bool all_full = y >= 0 && z >= 0 && y + 1 < n && z + 1 < n;
      for (int wi = 0; wi < rw; ++wi) {
        uint64_t o = 0, a = ~uint64_t(0);
        for (int c = 0; c < 4; ++c) {
          const int yy = y + (c & 1), zz = z + (c >> 1);
          const uint64_t word = (yy >= 0 && zz >= 0 && yy < n && zz < n) ? volume.words()[volume.row_offset(yy, zz) + wi] : 0;
          o |= word;
          a &= word;
        }
        any |= o != 0;
        all_full &= a == ~uint64_t(0);
      }
      if (!any) continue;
      // A full row (all_full needs n % 64 == 0) has surface only against the padding at its ends.
      for (int x = -1; x < n; x = (all_full && x == -1) ? n - 1 : x + 1) {
        int config = 0;
        for (int c = 0; c < 8; ++c) config |= at(x + (c & 1), y + ((c >> 1) & 1), z + ((c >> 2) & 1)) << c;
        if (config == 0 || config == 255) continue;
        const int nt = table.count[config];
        uint32_t vid[16];
        for (int e = 0; e < 16; ++e) vid[e] = UINT32_MAX;
        for (int t = 0; t < nt * 3; ++t) {
          const int e = table.tri[config][t];
          if (vid[e] != UINT32_MAX || e >= 12) continue;
          const EdgeDef& ed = kEdges[e];
          const int cx = x + (ed.c0 & 1), cy = y + ((ed.c0 >> 1) & 1), cz = z + ((ed.c0 >> 2) & 1);
          const size_t slot = size_t(cy + 1) * w + size_t(cx + 1);
          uint32_t* ref;
          if (ed.axis == 2) ref = &ze[slot];
          else {
            const int layer = cz == z ? bottom : top;
            ref = ed.axis == 0 ? &xe[layer][slot] : &ye[layer][slot];
          }
          if (*ref == UINT32_MAX) *ref = make_vertex(ed.axis, cx, cy, cz);
          vid[e] = *ref;
        }
        for (int k = 0; k < 4 && table.centroid_loops[config][k]; ++k) {
          // The loop's centroid, a vertex of this cube only.
          double c[3] = {0, 0, 0};
          int m = 0;
          for (int e = 0; e < 12; ++e) {
            if (!((table.centroid_loops[config][k] >> e) & 1)) continue;
            for (int a = 0; a < 3; ++a) c[a] += mesh.positions[vid[e]][a];
            ++m;
          }
          mesh.positions.push_back({float(c[0] / m), float(c[1] / m), float(c[2] / m)});
          vid[12 + k] = uint32_t(mesh.positions.size() - 1);
        }
        for (int t = 0; t < nt * 3; ++t) mesh.indices.push_back(vid[table.tri[config][t]]);
      }
    }
    bottom = top;
  }
  return mesh;
}

}  // namespace lodsmith
