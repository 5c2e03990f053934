// `lodsmith sweep`: the sweep in-process (the embedded default for users without a server). The
// spec is the proto message lodsmith.v1.SweepSpec, read from JSON (--spec) and/or flags.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "io/export.h"
#include "lodsmith/v1/sweep.pb.h"

namespace lodsmith {

struct SweepFlags {
  std::string input, output_dir, spec_file;
  std::vector<double> lods;                 // ratios in (0, 1], counts above 1
  std::vector<std::string> methods;
  std::vector<double> open, close;
  int voxel_grid = 0, score_grid = 0;       // 0: from the spec or its default
  unsigned curve = 0;
  bool curve_set = false;
  std::string select;                       // "highest" | "fewest"
  std::string rank_by;                      // "auto" | "volume" | "surface" (SelectionMetric)
  std::string texture;                      // "auto" | "none" | "bake"
  std::string texture_format;               // "png" | "jpeg" (baked atlases)
  std::string search;                       // "full" | "adaptive"
  int texture_size = 0, color_grid = 0;     // 0: from the spec or its default
  bool no_normal_map = false;               // baked LODs without a normal map
  bool grid_colors = false;                 // baked colours from the colour grid alone
  double min_score = -1;
  double max_distance = -1;
  bool json = false;
  bool surface_metric = false;
  bool keep_parts = false, lock_border = false;  // set: on in the spec (off: as the spec says)
  std::optional<double> skin_weight;             // set: the spec's simplifier.skin_weight
  std::optional<double> morph_weight;            // set: the spec's simplifier.morph_weight
};

// The spec from --spec JSON and the flags (flags win; Draco flags override spec.draco), with
// defaults applied and validated. Shared by `sweep` and `submit`.
StatusOr<v1::SweepSpec> BuildSpec(const SweepFlags& flags, const ExportOptions& export_flags);

struct JobArtifact;
Status WriteArtifacts(const std::string& dir, const std::vector<JobArtifact>& artifacts);
void PrintSelection(const std::vector<v1::LodSelected>& selected);

// Exit code: 0 success, 1 bad input or failed run, 2 bad spec.
int RunSweepCommand(const SweepFlags& flags, const ExportOptions& export_options);

}  // namespace lodsmith
