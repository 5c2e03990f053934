// The sweep (the thesis's idea): run several LOD methods and settings side by side, score every
// candidate against the original, keep the best per LOD budget. Shared work: the original is
// voxelized once per voxel grid, opened once per open distance and closed once per (open, close),
// remeshed once per setting; each setting is one progressive simplification for all its targets;
// the original's scoring solid is built once; a setting's candidates are scored in parallel.
// Plain data in and out (the proto spec is converted by the callers).
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "pipeline/lod_methods.h"

namespace lodsmith {

enum class SweepSelection { kHighestScore, kFewestTriangles };

// What ranks a budget's candidates: the volumetric score, or the symmetric mean surface distance
// (lower wins; ties: Hausdorff distance). kAuto: the score, unless the original's scoring solid
// says it cannot rank (ScoreReferenceWarning: no inside, or most rays dropped), then the distance.
enum class SweepMetric { kAuto, kVolume, kSurface };

// Surface samples per surface when the surface distance ranks and the spec asked for none.
inline constexpr size_t kDefaultSurfaceSamples = 20000;
// A skinned original with animations is scored in its bind pose and in this many poses sampled
// from its animations (skin/pose.h), each candidate skinned from the original and posed alike; a
// candidate's score is the mean over those poses, so LODs that fold at a joint score lower.
inline constexpr size_t kScorePoses = 2;

struct LodBudgetSpec {
  double ratio = 0;         // of the original's triangles, used when triangles == 0
  size_t triangles = 0;
  double min_score = 0;     // for SweepSelection::kFewestTriangles
  // kFewestTriangles: the largest symmetric Hausdorff distance to the original, as a fraction of
  // its box diagonal (0 = no bound).
  double max_distance = 0;
  std::optional<SweepSelection> selection = std::nullopt;  // this budget's rule; unset: the spec's
};

// Every method competes. For a textured original, kAuto keeps the original's textures on LODs
// whose UVs survived (direct, meshopt) and bakes the rest (voxel); kBake bakes every selected LOD,
// of an untextured original too (its material colours, and a normal map of its shading);
// kNone does no texture work (voxel LODs come out untextured).
enum class SweepTexture { kAuto, kNone, kBake };

struct SweepSpecPlain {
  std::vector<LodMethod> methods{LodMethod::kDirect, LodMethod::kVoxel, LodMethod::kMeshopt};
  int voxel_grid = 128;
  std::vector<double> open{0}, close{0};
  std::vector<LodBudgetSpec> lods{{.ratio = 0.5}, {.ratio = 0.25}, {.ratio = 0.1}};
  unsigned curve_points = 0;  // extra targets from 1% to 100%, scored, never written
  int score_grid = 256;
  SweepSelection selection = SweepSelection::kHighestScore;
  SweepTexture texture = SweepTexture::kAuto;
  int texture_size = 1024;  // kBake: atlas width = height
  int color_grid = 128;     // kBake: colour grid N^3
  bool normal_map = true;   // baked LODs also get a normal map of the original's shading normals
  bool grid_colors = false; // baked colours from the colour grid only, not the original's surface
  // Adaptive search: rank the settings by a cheap first pass (LOD targets only, scoring grid / 4)
  // and run the full pass only for the best `adaptive_keep` settings of each budget.
  bool adaptive = false;
  unsigned adaptive_keep = 3;
  // Also measure every candidate's Metro-style surface distance to the original (symmetric
  // Hausdorff and mean, object space) with this many samples per surface; 0 = off.
  size_t surface_samples = 0;
  // Ranking by surface distance (or any max_distance) measures every candidate's surface metric
  // (with surface_samples, or kDefaultSurfaceSamples when 0). A min_score is a volumetric score:
  // with kSurface a fewest-triangles budget needs a max_distance and no min_score; under kAuto's
  // fallback its min_score is not applied (without a max_distance it is selected at its target).
  SweepMetric metric = SweepMetric::kAuto;
  SimplifyOptions simplify;
  unsigned threads = 0;
  std::function<bool()> cancelled;
  // Called after each setting: settings done, settings in all, the setting's label.
  std::function<void(size_t, size_t, const std::string&)> progress;
};

// Checks ranges and emptiness; the message names the field.
Status ValidateSweep(const SweepSpecPlain& spec);

struct SweepSetting {
  LodMethod method = LodMethod::kDirect;
  int voxel_grid = 0;
  double open = 0, close = 0;
  std::string Label() const;  // "direct", "voxel g128 o1 c0", "meshopt"
};

struct SweepCandidate {
  size_t setting = 0;
  size_t target = 0;       // triangles asked
  int lod = -1;            // index into spec.lods when this target is a LOD budget's, else -1
  size_t triangles = 0, vertices = 0;
  double score = 0;        // volumetric (Jaccard) score against the original
  double error = 0;        // simplifier's object-space error (0 for meshopt: its own, relative x extent)
  double seconds = 0;      // this candidate's share of its setting's time
  bool probe = false;      // a state visited by the fewest-triangles bisection (not a planned target)
  double hausdorff = -1, mean_distance = -1;  // surface metric (object space), -1 = not measured
};

struct SweepSelected {
  size_t lod = 0;          // index into spec.lods
  size_t candidate = 0;    // index into SweepResult::candidates
  Scene scene;             // the LOD, ready to export (textured when its method keeps materials)
};

// The original's scoring solid, for judging whether its scores mean anything (ScoreReferenceWarning).
struct ReferenceStats {
  bool known = false;  // false until a full-pass setting has built the solid
  uint64_t filled = 0, rays_hit = 0, rays_discarded = 0;
  uint64_t reversed_copies = 0;  // left out as reversed copies (ScoreReference::reversed_copies)
};

// Whether a sweep with `metric` ranks by surface distance, given the original's scoring solid
// (an unknown one: by the score, unless kSurface).
bool SurfaceRanked(SweepMetric metric, const ReferenceStats& reference);

struct SweepResult {
  ReferenceStats reference;
  bool surface_ranked = false;  // the selection ranked by mean surface distance (SurfaceRanked)
  size_t original_triangles = 0;
  bool original_textured = false;
  std::vector<SweepSetting> settings;
  std::vector<SweepCandidate> candidates;
  std::vector<SweepSelected> selected;  // one per LOD budget, in spec order
  size_t skipped_candidates = 0;  // adaptive: candidates of settings the full pass did not run
  int coarse_grid = 0;            // adaptive: the first pass's scoring grid
  double seconds = 0;
};

// The whole sweep in this thread (settings one after another, each using spec.threads).
StatusOr<SweepResult> RunSweep(const Scene& original, const SweepSpecPlain& spec);

// The sweep in parts, for callers that run each setting as its own task (the service's worker
// pool, remote workers): one SweepContext per job (read-only after Create, except a lock-guarded
// cache of voxel remeshes), RunSetting for every setting in any order and on any thread, a
// SweepMerger that keeps only the winning meshes, then Finish. The result equals RunSweep's for
// the same spec, whatever the order the settings finish in and the threads each one used.
struct SweepPlan {
  size_t original_triangles = 0;
  bool original_textured = false;
  std::vector<SweepSetting> settings;
  std::vector<size_t> targets;  // the LOD budgets' targets first, then the curve's
  std::vector<int> target_lod;  // LOD budget index per target, -1 for curve targets
};

// One setting's candidates (their `setting` is the setting's index) and, per LOD budget, the
// setting's own contenders with their meshes: the highest-scoring candidate at the budget's
// target and (fewest-triangles budgets) the fewest-triangle state that reaches the score.
struct SettingOutcome {
  size_t setting = 0;
  std::vector<SweepCandidate> candidates;
  std::vector<int> best, fewest;  // index into candidates per LOD budget, -1 = none
  std::vector<std::vector<Primitive>> best_prims, fewest_prims;
  bool textured = false;  // the meshes carry the original's materials and UVs
  ReferenceStats reference;  // the same for every setting of a job
};

class SweepContext {
 public:
  // Validates the spec and plans the settings and targets. The original's scoring solid (and the
  // surface-metric samples, and the adaptive pass's coarse solid when asked) are built by the
  // first RankSetting or RunSetting that needs them, once: a caller that only plans and merges
  // (the server in front of remote workers) never builds them.
  static StatusOr<std::unique_ptr<SweepContext>> Create(const Scene& original, const SweepSpecPlain& spec);
  ~SweepContext();

  const SweepPlan& plan() const { return plan_; }
  const SweepSpecPlain& spec() const { return spec_; }
  const Scene& original() const { return original_; }
  // The original flattened into one mesh (FlattenScene), as every grid over it sees it.
  const TriangleMesh& original_mesh() const;
  // The adaptive first pass's scoring grid (0 when the spec is not adaptive).
  int coarse_grid() const;

  // Adaptive first pass of one setting: its coarse score per LOD budget (-1: no candidate).
  StatusOr<std::vector<double>> RankSetting(size_t setting, unsigned threads) const;
  // The full pass of one setting: every target simplified (one progressive run) and scored, and
  // the fewest-triangles bisection. `threads` = 0: all cores. Thread-safe.
  StatusOr<SettingOutcome> RunSetting(size_t setting, unsigned threads) const;

 struct Impl;  // shared state (scoring solids, remesh cache); opaque

 private:
  SweepContext(const Scene& original, const SweepSpecPlain& spec);
  Status References() const;  // builds the scoring solids once; later calls return its status
  const Scene& original_;
  SweepSpecPlain spec_;
  SweepPlan plan_;
  std::unique_ptr<Impl> impl_;
};

// Which settings the full pass runs after an adaptive first pass: per LOD budget the best
// `keep` settings by coarse score (`coarse[setting][budget]`, -1 = none); ties keep the earlier.
std::vector<bool> AdaptiveKeep(const std::vector<std::vector<double>>& coarse, size_t budgets, unsigned keep);

// Collects SettingOutcomes in any order (not thread-safe: callers serialize Add).
class SweepMerger {
 public:
  explicit SweepMerger(const SweepContext& context);
  void Add(SettingOutcome outcome);
  // Marks a setting the adaptive pass skipped (its candidates count as skipped).
  void Skip(size_t setting);
  // Selection per budget, texture transfer, the result (candidates in setting order).
  StatusOr<SweepResult> Finish();

 private:
  const SweepContext& context_;
  std::vector<std::vector<SweepCandidate>> candidates_;  // per setting
  ReferenceStats reference_;
  std::vector<bool> textured_;                           // per setting
  size_t skipped_ = 0;
  struct Pick {
    size_t setting = 0, index = 0;  // into candidates_[setting]
    std::vector<Primitive> prims;
    bool textured = false;
  };
  std::vector<std::optional<Pick>> best_, fewest_;  // per LOD budget
};

}  // namespace lodsmith
