// Garland-Heckbert quadric edge collapse with attributes, progressive over a list of targets.
//
// Model: positions are welded across all primitives into geometric vertices, each carrying an
// area-weighted plane quadric (plus perpendicular constraint planes along open borders). Corners
// reference wedges: a vertex's attribute set (normal, TEXCOORD_0, TEXCOORD_1, COLOR_0) inside one primitive
// (and its joint weights and morph displacements, which the cost reads but no output carries:
// see skin_weight, morph_weight).
// Wedges that differ only by their normal (hard edges wider than the crease angle) share a
// group; topology is decided on groups, so hard edges keep their normals but never block.
// The back faces of double-sided cards (a triangle's twin in the opposite order, on the same
// welded vertices) get vertices of their own, so both sides simplify as open sheets.
// Vertices are classified once:
//   free   - one group, closed disc fan: may move anywhere;
//   border - one group, one open fan: may only collapse into a neighbour along a border edge;
//   seam   - two groups (UV seam, colour seam or material boundary), closed fan: may only
//            collapse into a neighbour along a seam edge, each side keeping its own attributes;
//   locked - anything else (non-manifold, bowtie, seam meets border, three or more groups, a
//            seam's end point): never moves; one in more than 1024 triangles is in no pair at all.
// Only mesh edges are collapse candidates. Placement: for two free vertices the quadric's
// minimizer on the volume-preserving plane (Lindstrom-Turk), else the plain minimizer, else the
// midpoint (endpoints are always candidates too); otherwise the kept endpoint. Cost = summed
// quadric at the placement + weighted attribute residuals (what the new fan interpolates at each
// removed vertex's old position against its value there) x area + weighted volume change^2 /
// area (+ the skinning and morph terms, skin_weight and morph_weight). Candidates live in a min-queue (exact heap order) with lazy invalidation (vertex versions);
// a re-queued pair keeps its evaluation while no collapse touches its neighbourhood. A collapse is
// rejected when it would flip, rotate by more than ~78 degrees or degenerate a triangle, violate
// the link condition (non-manifold result) or duplicate a triangle (so a tetrahedron stops at 4).
// Parts: a connected part of the mesh (bolts, eyes, leg segments, leaf cards) can be removed as a
// whole, queued with the collapses at what removing it costs in the same units (its area's
// second moment about its principal axis, i.e. collapsing it onto that axis, plus the volume
// term for the volume it held), so a LOD far down spends its triangles on what holds the shape
// instead of keeping every small part at its floor. The costliest part always stays, and so does a
// part holding more than half of the live triangles when its removal comes up (a removal never
// takes away more than half of what is left; the LOD stops above its target instead).
//
// Large meshes (SimplifyOptions::partition_triangles) are collapsed in partitioned phases: slabs along
// the longest side, each with its own queue over the pairs inside it (the vertices on a cut wait
// for the next phase, whose cuts are shifted, and which starts from this one's queues), run on
// parallel threads. The sequence is defined chunk by chunk (a chunk: every slab's pops up to a
// key threshold and a share of the collapses left), each chunk's pops merged in key order, so it
// is close to the single queue's; the threads run ahead through a chunk and step back exactly
// (undo) to a target inside it.
//
// The collapse order never depends on the targets or the thread count, so the state at a target
// is the same whether it is reached alone or on the way to smaller ones: a progressive run emits
// byte-identical LODs, on any number of threads.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <vector>

#include "core/scene.h"
#include "core/status.h"

namespace lodsmith {

// One collapse of a progressive run: enough to redo it without evaluating anything.
struct CollapseRecord {
  uint32_t u = 0, v = 0;
  int mode = 0;          // 0: u -> v, 1: v -> u, 2: both to p, 3: part u is removed, 4: the parts are found
                         // (numbered) here, on the mesh as it is (no change)
  double p[3] = {0, 0, 0};
  double error = 0;      // normalized RMS error of this collapse
  size_t triangles = 0;  // triangles after it
};

struct SimplifyOptions {
  // Attribute error weights. The attribute error of a collapse is the squared difference between
  // what the simplified fan interpolates at each removed vertex's old position and the value it
  // had (zero for attributes linear over the fan, as planar UV mappings are), times the fan's
  // area, so it is in the quadric's units (positions normalized: longest box side 1). Normals
  // default to 0: their change is first order in edge length while the geometric error is
  // second order, so any weight that matters lets normals drive the collapse order and costs
  // shape. Measured defaults (docs/NOTES.md): uv 0.01 scored best on spider at 10%.
  double uv_weight = 0.01;  // both UV sets
  double normal_weight = 0.0;
  double color_weight = 0.01;
  // Weight of the volume a collapse adds or removes (charged as volume^2 / area of the merged
  // neighbourhood, the same units as the quadric): favours collapses that keep the solid, which
  // is what the volumetric score measures.
  double volume_weight = 10.0;
  // Skinned primitives (Primitive::skin): a collapse joining vertices of different joint
  // weights costs skin_weight x area x |weights apart|^2 x edge length^2, the squared
  // displacement a one-radian bend of the joints gives the triangle that then spans the
  // difference (in the quadric's units), so joints keep the vertices they bend on and rigid
  // regions simplify first. 0: skinning is ignored. The LOD's own weights are read off the
  // original afterwards (skin/skin_transfer.h).
  double skin_weight = 1.0;
  // Morphed primitives (Primitive::targets): a collapse joining vertices that a morph target
  // displaces differently costs morph_weight x area x (the largest such difference over the
  // targets)^2, the squared error of the morphed LOD at full weight, so blend shapes keep the
  // vertices they move on. 0: morph targets are ignored. The LOD's own displacements are read
  // off the original afterwards (skin/skin_transfer.h).
  double morph_weight = 1.0;
  // Weight of the perpendicular constraint planes along open borders (x edge length^2).
  double boundary_weight = 10.0;
  // Normals of one position and primitive closer than this angle are one wedge (smooth
  // shading); wider differences are creases and kept as seams.
  double crease_angle_degrees = 60.0;
  // Open borders never move.
  bool lock_border = false;
  // Connected parts may be removed whole when that is the cheapest step (see the top of this
  // file); false: every part stays (each at least at its floor, e.g. 4 triangles for a closed one).
  bool remove_parts = true;
  // Stop (for every remaining target) before the first collapse whose object-space error would
  // exceed this; < 0: no bound.
  double max_error = -1;
  // Meshes of at least `partition_triangles` are collapsed in partitioned phases: the mesh is cut
  // into slabs along its longest side (at most 8, of at least `slab_triangles` each), the slabs
  // are collapsed side by side (one thread each, the cuts frozen) until the count has halved (at
  // the end of a chunk), and the next phase cuts again, shifted by half a slab, while two slabs'
  // worth remain; the rest is one queue over the whole mesh. 0 (either): one queue throughout. The result depends
  // on these values (a frozen cut waits for the next phase), never on `threads`. Smaller meshes
  // take well under a second on one queue, and a cut costs them a little quality (measured in
  // docs/NOTES.md).
  size_t partition_triangles = 262144;
  size_t slab_triangles = 32768;
  // Threads for the set-up (quadrics, initial costs) and the slabs; 0 = all cores. The result
  // never depends on this.
  unsigned threads = 0;
  std::function<bool()> cancelled;            // polled every few thousand collapses
  std::function<void(double)> progress;       // fraction of the way to the last target, 0..1
  // When set, every collapse of the run is appended here (see ReplayCollapses).
  std::vector<CollapseRecord>* record = nullptr;
};

struct Lod {
  size_t target_triangles = 0;  // what was asked
  size_t triangles = 0;         // what was reached (above the target when the mesh cannot go lower)
  size_t vertices = 0;          // output vertices (wedges) over all primitives
  double error = 0;             // largest object-space error (RMS distance) of any collapse or part removal so far
  std::vector<Primitive> primitives;  // same order and materials as the input; empty ones kept
};

struct SimplifyStats {
  size_t input_triangles = 0;       // after dropping triangles with a repeated vertex
  size_t dropped_triangles = 0;     // input triangles with a repeated (welded) vertex
  size_t repeated_triangles = 0;    // dropped as repeats of another (the same vertices in the same order)
  size_t back_triangles = 0;        // back faces of double-sided cards, given vertices of their own
  size_t vertices = 0, wedges = 0;  // welded positions, attribute vertices
  size_t free = 0, border = 0, seam = 0, locked = 0;
  size_t hubs = 0;  // of the locked: vertices in more than 1024 triangles, in no pair (see kMaxValence)
  size_t collapses = 0, rejected = 0;
  size_t parts = 0, parts_removed = 0;  // connected parts when the last queue started (0: remove_parts off); removed of them
  size_t heap_pushes = 0, stale_pops = 0, requeued = 0;  // work counters (for tuning)
  size_t reused = 0;  // pops of a re-queued pair that kept its evaluation
  size_t partitioned_phases = 0;  // phases collapsed slab by slab (see slab_triangles)
  // Large meshes in no spatial order (see partition_triangles) are renumbered internally:
  // vertices in layers along the longest side, triangles by their lowest vertex.
  bool renumbered_vertices = false, renumbered_triangles = false;
};

// The state after the first `collapses` records of a run on the same input and options: the
// same bytes as a run that stopped there, without evaluating or ordering anything (so a search
// over the progressive sequence costs one set-up and a replay per probe).
StatusOr<Lod> ReplayCollapses(const std::vector<Primitive>& input, const std::vector<CollapseRecord>& record,
                              size_t collapses, const SimplifyOptions& options = {});

// Triangle targets of a list of ratios of `triangles`, in the given order (each at least 1).
std::vector<size_t> TargetsFromRatios(size_t triangles, const std::vector<double>& ratios);

// Simplifies the primitives (triangle lists) together and returns one Lod per target, in the
// order given (targets may be in any order; each is served on the way down).
StatusOr<std::vector<Lod>> Simplify(const std::vector<Primitive>& input, const std::vector<size_t>& targets,
                                    const SimplifyOptions& options = {}, SimplifyStats* stats = nullptr);

}  // namespace lodsmith
