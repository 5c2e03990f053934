// The volumetric score (step 5 of docs METHOD): the Jaccard index of two solids voxelized by the
// same parity count into one grid taken from the original's box. Voxels filled in both count as
// correct, voxels filled in exactly one as incorrect, voxels empty in both are ignored:
// score = correct / (correct + incorrect) in [0, 1].
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "core/status.h"
#include "core/triangle_mesh.h"
#include "volume/grid.h"
#include "volume/voxelize.h"

namespace lodsmith {

struct ScoreOptions {
  int grid = 256;  // N of the N^3 scoring grid
  BoxConvention box = BoxConvention::kCubicWithBorder;
  unsigned threads = 0;
  std::function<bool()> cancelled;
  // Set when candidates are known to repeat no triangle (the simplifiers' and the remesher's
  // outputs): their voxelization then skips its look for repeats (VoxelizeOptions::skip_repeats).
  bool candidates_without_repeats = false;
};

struct ScoreResult {
  double score = 0;       // both / (both + only_a + only_b); 1 when both solids are empty
  uint64_t both = 0;      // voxels filled in both
  uint64_t only_a = 0;    // filled in the original only
  uint64_t only_b = 0;    // filled in the candidate only
  uint64_t rays_hit_a = 0;        // voxelizer rays that met the original
  uint64_t rays_hit_b = 0;        // ... the candidate
  uint64_t rays_discarded_a = 0;  // of those, the ones with an odd hit count
  uint64_t rays_discarded_b = 0;
  int grid = 0;
};

// Score of two solids already voxelized into the same grid.
ScoreResult CompareVolumes(const BitVolume& a, const BitVolume& b);

// A voxelized original, to score many candidates against without voxelizing it again.
struct ScoreReference {
  VoxelGrid grid;
  BitVolume solid;
  uint64_t filled = 0;          // voxels inside the original
  uint64_t rays_hit = 0;        // voxelizer rays that met the original
  uint64_t rays_discarded = 0;  // of those, the ones with an odd hit count (not closed there)
  // Reversed copies left out (VoxelizeOptions::reversed_copies, chosen by kAuto for the
  // original: a closed shell exported double-sided); when non-zero, candidates are voxelized
  // with kSkip too, so both count one triangle of every face.
  uint64_t reversed_copies = 0;
};
StatusOr<ScoreReference> MakeScoreReference(const TriangleMesh& original, const ScoreOptions& options = {});
StatusOr<ScoreResult> ScoreAgainst(const ScoreReference& reference, const TriangleMesh& candidate, const ScoreOptions& options = {});

// Whether an original's voxelization can carry a volumetric score (the method assumes closed
// meshes): empty when it can, else what is wrong, in words for the user. `filled`: voxels inside
// it; `rays_hit` / `rays_discarded`: the voxelizer's rays that met it / crossed it an odd number
// of times (dropped). Warns when nothing is inside (every candidate would score 1) or when more
// than `kMaxDiscardedShare` of the rays that meet it are dropped.
inline constexpr double kMaxDiscardedShare = 0.2;
std::string ScoreReferenceWarning(uint64_t filled, uint64_t rays_hit, uint64_t rays_discarded);

// What a reference with `reversed_copies` left out (ScoreReference::reversed_copies > 0) tells
// the user, in words.
std::string ReversedCopiesNote(uint64_t reversed_copies);

// What stray vertices (FindStrayVertices) do to the grids, in words, ending with the advice to
// remove them, or to raise `grid_flags` (the caller's flags for its grids) where a finer grid
// still helps; empty when there are none.
std::string StrayVerticesNote(const TriangleMesh& mesh, const std::string& grid_flags);

// Convenience: voxelize both in the original's grid and compare.
StatusOr<ScoreResult> Score(const TriangleMesh& original, const TriangleMesh& candidate, const ScoreOptions& options = {});

}  // namespace lodsmith
