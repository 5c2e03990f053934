#include "volume/score.h"

#include <bit>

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
  ASSIGN_OR_RETURN(VoxelizeResult v, Voxelize(original, ref.grid, vo));
  ref.solid = std::move(v.solid);
  ref.rays_discarded = v.rays_discarded;
  return ref;
}

StatusOr<ScoreResult> ScoreAgainst(const ScoreReference& reference, const TriangleMesh& candidate, const ScoreOptions& options) {
  VoxelizeOptions vo;
  vo.keep_hits = false;
  vo.threads = options.threads;
  vo.cancelled = options.cancelled;
  ASSIGN_OR_RETURN(VoxelizeResult v, Voxelize(candidate, reference.grid, vo));
  ScoreResult r = CompareVolumes(reference.solid, v.solid);
  r.rays_discarded_a = reference.rays_discarded;
  r.rays_discarded_b = v.rays_discarded;
  return r;
}

StatusOr<ScoreResult> Score(const TriangleMesh& original, const TriangleMesh& candidate, const ScoreOptions& options) {
  ASSIGN_OR_RETURN(ScoreReference ref, MakeScoreReference(original, options));
  return ScoreAgainst(ref, candidate, options);
}

}  // namespace lodsmith
