// Garland-Heckbert quadric edge collapse with attributes, progressive over a list of targets.
//
// Model: positions are welded across all primitives into geometric vertices, each carrying an
// area-weighted plane quadric (plus perpendicular constraint planes along open borders and
// attribute seams). Corners reference wedges: a vertex's attribute set (normal, TEXCOORD_0,
// COLOR_0) inside one primitive. Vertices are classified once:
//   free   - one wedge, closed disc fan: may move anywhere;
//   border - one wedge, one open fan: may only collapse into a neighbour along a border edge;
//   seam   - two wedges (UV seam, normal crease or material boundary), closed fan: may only
//            collapse into a neighbour along a seam edge, each side keeping its own attributes;
//   locked - anything else (non-manifold, seam meets border, three or more wedges): never moves.
// Only mesh edges are collapse candidates. A pair's cost is the summed quadric at the optimal
// position (solved from Q1 + Q2 for two free vertices; best of the endpoints and midpoint when
// singular or when the solution leaves the edge's neighbourhood; the kept endpoint otherwise) plus the
// area-weighted squared attribute change of every wedge, with per-channel weights. Candidates
// live in a binary heap with lazy invalidation (vertex versions). A collapse is rejected when it
// would flip or degenerate a triangle, violate the link condition (non-manifold result) or
// duplicate a triangle (so a tetrahedron stops at 4 triangles).
//
// The collapse order never depends on the targets, so the state at a target is the same whether
// it is reached alone or on the way to smaller ones: a progressive run emits byte-identical LODs.
// Single-threaded and deterministic.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "core/scene.h"
#include "core/status.h"

namespace lodsmith {

struct SimplifyOptions {
  // Attribute error weights. The attribute error of a collapse is the squared difference between
  // what the simplified fan interpolates at each removed vertex's old position and the value it
  // had (zero for attributes linear over the fan, as planar UV mappings are); positions are
  // normalized so the bounding box's longest side is 1. Normals default to 0: their change is
  // first order in edge length while the geometric error is second order, so any weight that
  // matters lets normals drive the collapse order and costs shape (measured: WusonOBJ at 10%
  // scores 0.75 with 0.01 against 0.95 with 0).
  double uv_weight = 0.1;
  double normal_weight = 0.0;
  double color_weight = 0.1;
  // Weight of the perpendicular constraint planes along open borders and seams (x edge length^2).
  double boundary_weight = 10.0;
  // Normals of one position and primitive closer than this angle are one wedge (smooth
  // shading); wider differences are creases and kept as seams.
  double crease_angle_degrees = 60.0;
  // Open borders never move.
  bool lock_border = false;
  // Stop (for every remaining target) before the first collapse whose object-space error would
  // exceed this; < 0: no bound.
  double max_error = -1;
  // Threads for the set-up (quadrics, initial costs); 0 = all cores. The collapse loop is
  // sequential, and the result never depends on this.
  unsigned threads = 0;
  std::function<bool()> cancelled;            // polled every few thousand collapses
  std::function<void(double)> progress;       // fraction of the way to the last target, 0..1
};

struct Lod {
  size_t target_triangles = 0;  // what was asked
  size_t triangles = 0;         // what was reached (above the target when the mesh cannot go lower)
  size_t vertices = 0;          // output vertices (wedges) over all primitives
  double error = 0;             // largest object-space quadric error (RMS distance) of any collapse so far
  std::vector<Primitive> primitives;  // same order and materials as the input; empty ones kept
};

struct SimplifyStats {
  size_t input_triangles = 0;       // after dropping triangles with a repeated vertex
  size_t dropped_triangles = 0;     // input triangles with a repeated (welded) vertex
  size_t vertices = 0, wedges = 0;  // welded positions, attribute vertices
  size_t free = 0, border = 0, seam = 0, locked = 0;
  size_t collapses = 0, rejected = 0;
};

// Triangle targets of a list of ratios of `triangles`, in the given order (each at least 1).
std::vector<size_t> TargetsFromRatios(size_t triangles, const std::vector<double>& ratios);

// Simplifies the primitives (triangle lists) together and returns one Lod per target, in the
// order given (targets may be in any order; each is served on the way down).
StatusOr<std::vector<Lod>> Simplify(const std::vector<Primitive>& input, const std::vector<size_t>& targets,
                                    const SimplifyOptions& options = {}, SimplifyStats* stats = nullptr);

}  // namespace lodsmith
