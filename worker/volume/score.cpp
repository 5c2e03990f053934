#include "volume/score.h"

#include <bit>
#include <cstdio>

namespace lodsmith {

ScoreResult CompareVolumes(const BitVolume& a, const BitVolume& b) {
  ScoreResult r;
  r.grid = a.n();
  const auto& wa = a.words();
  const auto& wb = b.words();
  for (size_t i = 0; i < wa.size() && i < wb.size(); ++i) {
    r.both += std::popcount(wa[i] & wb[i]);
    r.only_a += std::popcount(wa[i] & ~wb[i]);
    r.only_b += std::popcount(~wa[i] & wb[i]);
  }
  const uint64_t denom = r.both + r.only_a + r.only_b;
  r.score = denom ? double(r.both) / double(denom) : 1.0;
  return r;
}

StatusOr<ScoreReference> MakeScoreReference(const TriangleMesh& original, const ScoreOptions& options) {
  ScoreReference ref;
  ASSIGN_OR_RETURN(ref.grid, MakeGrid(BoundsOf(original.positions), options.grid, options.box));
  VoxelizeOptions vo;
  vo.keep_hits = false;
  vo.threads = options.threads;
  vo.cancelled = options.cancelled;
  vo.reversed_copies = ReversedCopies::kAuto;
  ASSIGN_OR_RETURN(VoxelizeResult v, Voxelize(original, ref.grid, vo));
  ref.reversed_copies = v.reversed_copies_skipped ? v.reversed_copies : 0;
  ref.solid = std::move(v.solid);
  ref.filled = ref.solid.count();
  ref.rays_hit = v.rays_hit;
  ref.rays_discarded = v.rays_discarded;
  return ref;
}

StatusOr<ScoreResult> ScoreAgainst(const ScoreReference& reference, const TriangleMesh& candidate, const ScoreOptions& options) {
  VoxelizeOptions vo;
  vo.keep_hits = false;
  vo.threads = options.threads;
  vo.cancelled = options.cancelled;
  vo.skip_repeats = !options.candidates_without_repeats;
  vo.reversed_copies = reference.reversed_copies ? ReversedCopies::kSkip : ReversedCopies::kKeep;
  ASSIGN_OR_RETURN(VoxelizeResult v, Voxelize(candidate, reference.grid, vo));
  ScoreResult r = CompareVolumes(reference.solid, v.solid);
  r.rays_hit_a = reference.rays_hit;
  r.rays_hit_b = v.rays_hit;
  r.rays_discarded_a = reference.rays_discarded;
  r.rays_discarded_b = v.rays_discarded;
  return r;
}

std::string ScoreReferenceWarning(uint64_t filled, uint64_t rays_hit, uint64_t rays_discarded) {
  if (filled == 0)
    return "the original encloses no volume at the scoring grid (an open surface such as a card, a plane or a "
           "single-sided shell), so a candidate scores 1 when it encloses none either and 0 when it does: the "
           "volumetric score cannot rank them";
  const double share = rays_hit ? double(rays_discarded) / double(rays_hit) : 0.0;
  if (share <= kMaxDiscardedShare) return {};
  char pct[16];
  std::snprintf(pct, sizeof pct, "%.0f%%", 100 * share);
  return std::string(pct) +
         " of the scoring voxelizer's rays that meet the original cross it an odd number of times (holes, open or "
         "single-sided parts) and are dropped: the volumetric score sees only its closed parts";
}

std::string ReversedCopiesNote(uint64_t reversed_copies) {
  return std::to_string(reversed_copies) +
         " triangles are reversed copies of others (each face again with the opposite winding, as a double-sided "
         "export writes a closed shell): counting both, parity finds no inside, so the score counts one triangle of "
         "every face, in the original and in each candidate";
}

std::string StrayVerticesNote(const TriangleMesh& mesh, const std::string& grid_flags) {
  const StrayVertices s = FindStrayVertices(mesh);
  if (s.count == 0) return {};
  char text[256];
  std::snprintf(text, sizeof text,
                "%zu %s far outside the rest of the mesh (the farthest at (%g, %g, %g); the whole box is %.3g times "
                "the size of the one around the other vertices)",
                s.count, s.count == 1 ? "vertex lies" : "vertices lie", double(s.farthest[0]), double(s.farthest[1]),
                double(s.farthest[2]), s.spread);
  // A finer grid helps only while the rest still spans a few voxels of the finest one.
  const std::string advice = s.spread < 0.25 * kMaxGrid ? "remove them, or raise " + grid_flags : "remove them";
  return std::string(text) +
         ": the voxel grids span them, leaving the rest of the mesh few voxels, so it is scored and remeshed "
         "coarsely (stray vertices from an export? " + advice + ")";
}

StatusOr<ScoreResult> Score(const TriangleMesh& original, const TriangleMesh& candidate, const ScoreOptions& options) {
  ASSIGN_OR_RETURN(ScoreReference ref, MakeScoreReference(original, options));
  return ScoreAgainst(ref, candidate, options);
}

}  // namespace lodsmith
