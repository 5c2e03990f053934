// Nearest-triangle queries over a triangle mesh: triangles binned into a uniform grid over their
// box, a query searching shells of cells outwards until no unseen triangle can be nearer.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "core/triangle_mesh.h"

namespace lodsmith {

using P3 = std::array<double, 3>;

// The point of triangle (a, b, c) nearest to p and its barycentric coordinates (Ericson,
// Real-Time Collision Detection 5.1.5).
struct TrianglePoint {
  P3 point;
  std::array<double, 3> bary;
};
TrianglePoint ClosestOnTriangle(const P3& p, const P3& a, const P3& b, const P3& c);

class TriangleGrid {
 public:
  // Keeps a reference to `mesh`, which must outlive the grid and not change.
  explicit TriangleGrid(const TriangleMesh& mesh);

  struct Hit {
    uint32_t triangle = UINT32_MAX;  // UINT32_MAX: the mesh has no triangles
    double distance2 = 0;
    std::array<double, 3> bary = {1, 0, 0};
  };
  // The nearest triangle to p (the first found of equally near ones: deterministic).
  Hit Nearest(const P3& p) const;
  // The nearest triangle to p that faces `facing` (its winding's normal at a non-negative angle
  // to it) within sqrt(within2) of p; triangle UINT32_MAX when there is none. Tells apart
  // coincident sheets facing apart (closed lips, a card's two sides).
  Hit NearestFacing(const P3& p, const P3& facing, double within2) const;
  // The triangle that the line p + t * dir (dir a unit vector) crosses nearest to p, |t| at most
  // `reach`, among triangles facing dir (as NearestFacing); distance2 = t^2, bary at the
  // crossing. What a baker's ray along the low-poly surface's normal finds, both ways from the
  // surface (the original may lie inside or outside it). Triangle UINT32_MAX when none is
  // crossed (a line through an edge may pass between its two triangles: callers fall back).
  Hit Along(const P3& p, const P3& dir, double reach) const;
  // Squared distance from p to the nearest triangle (infinity without triangles).
  double Nearest2(const P3& p) const { return Nearest(p).distance2; }

 private:
  Hit Search(const P3& p, const P3* facing, double within2) const;
  int Cell(double v, int c) const;
  size_t Index(int x, int y, int z) const { return (size_t(z) * n_[1] + y) * n_[0] + x; }

  const TriangleMesh& m_;
  double lo_[3], size_[3], cell_ = 1;
  int n_[3];
  std::vector<uint32_t> start_, fill_, items_;
};

}  // namespace lodsmith
