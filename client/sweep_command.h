// `lodsmith sweep`: the sweep in-process (the embedded default for users without a server). The
// spec is the proto message lodsmith.v1.SweepSpec, read from JSON (--spec) and/or flags.
#pragma once

#include <string>
#include <vector>

#include "io/export.h"

namespace lodsmith {

struct SweepFlags {
  std::string input, output_dir, spec_file;
  std::vector<double> lods;                 // ratios
  std::vector<std::string> methods;
  std::vector<double> open, close;
  int voxel_grid = 0, score_grid = 0;       // 0: from the spec or its default
  unsigned curve = 0;
  bool curve_set = false;
  std::string select;                       // "highest" | "fewest"
  std::string texture;
  std::string search;
  int texture_size = 0, color_grid = 0;     // 0: from the spec or its default                       // "full" | "adaptive"                      // "auto" | "none" | "bake"
  double min_score = -1;
  bool json = false;
  bool surface_metric = false;
};

// Exit code: 0 success, 1 bad input or failed run, 2 bad spec.
int RunSweepCommand(const SweepFlags& flags, const ExportOptions& export_options);

}  // namespace lodsmith
