// The sweep (the thesis's idea): run several LOD methods and settings side by side, score every
// candidate against the original, keep the best per LOD budget. Shared work: the original is
// voxelized once per voxel grid, opened once per open distance and closed once per (open, close),
// remeshed once per setting; each setting is one progressive simplification for all its targets;
// the original's scoring solid is built once; a setting's candidates are scored in parallel.
// Plain data in and out (the proto spec is converted by the callers).
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "pipeline/lod_methods.h"

namespace lodsmith {

enum class SweepSelection { kHighestScore, kFewestTriangles };

struct LodBudgetSpec {
  double ratio = 0;         // of the original's triangles, used when triangles == 0
  size_t triangles = 0;
  double min_score = 0;     // for SweepSelection::kFewestTriangles
  std::optional<SweepSelection> selection = std::nullopt;  // this budget's rule; unset: the spec's
};

// Every method competes. For a textured original, kAuto keeps the original's textures on LODs
// whose UVs survived (direct, meshopt) and bakes the rest (voxel); kBake bakes every selected LOD;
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
  // Adaptive search: rank the settings by a cheap first pass (LOD targets only, scoring grid / 4)
  // and run the full pass only for the best `adaptive_keep` settings of each budget.
  bool adaptive = false;
  unsigned adaptive_keep = 3;
  // Also measure every candidate's Metro-style surface distance to the original (symmetric
  // Hausdorff and mean, object space) with this many samples per surface; 0 = off.
  size_t surface_samples = 0;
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

struct SweepResult {
  size_t original_triangles = 0;
  bool original_textured = false;
  std::vector<SweepSetting> settings;
  std::vector<SweepCandidate> candidates;
  std::vector<SweepSelected> selected;  // one per LOD budget, in spec order
  size_t skipped_candidates = 0;  // adaptive: candidates of settings the full pass did not run
  int coarse_grid = 0;            // adaptive: the first pass's scoring grid
  double seconds = 0;
};

StatusOr<SweepResult> RunSweep(const Scene& original, const SweepSpecPlain& spec);

}  // namespace lodsmith
