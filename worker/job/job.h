// The pipeline's one entry point for whole sweep jobs, shared by every caller that runs one:
// `lodsmith sweep` (in the CLI process), the server's embedded worker pool and lodsmith-worker.
// Proto spec and asset in; per-setting tasks; candidates out as they are scored; after the last
// task the selected LODs, lods.glb, report.json and report.html as bytes. The three callers
// differ only in how tasks reach Run and where the artifacts go, so they write the same bytes.
// This header is all the server sees of worker/.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "lodsmith/v1/service.pb.h"
#include "lodsmith/v1/sweep.pb.h"

namespace lodsmith {

// Fills every unset field with its documented default (idempotent), so a stored spec, a report
// and a dedup key all show what ran.
void ApplySpecDefaults(v1::SweepSpec* spec);
// Checks a spec (after ApplySpecDefaults) against the pipeline's ranges; the message names the
// field. Does not need the asset.
Status ValidateSpec(const v1::SweepSpec& spec);
// How many settings (tasks of the full pass) a spec makes.
size_t CountSettings(const v1::SweepSpec& spec);

// SHA-256 as lowercase hex.
std::string Sha256Hex(const void* data, size_t size);
inline std::string Sha256Hex(const std::string& s) { return Sha256Hex(s.data(), s.size()); }

struct JobArtifact {
  std::string name;    // "lod1.glb", ..., "lods.glb", "report.json", "report.html"
  std::string bytes;
  std::string sha256;  // hex digest of bytes
};

struct JobOutput {
  std::vector<v1::LodSelected> selected;  // one per LOD budget, in spec order
  std::vector<JobArtifact> artifacts;     // the LOD GLBs, then lods.glb, report.json, report.html
  size_t settings = 0, candidates = 0, skipped_candidates = 0;
  int coarse_grid = 0;
  double seconds = 0;
  std::vector<std::string> warnings;  // the import's (also in report.json, input.warnings)
};

struct JobLimits {
  uint64_t max_file_bytes = 1ull << 30;  // the asset's main file and each side file
  uint64_t max_triangles = 1ull << 26;   // triangles of the imported asset
};

// Asset bundles (what the service stores per upload). PackBundle reads a local asset: its main
// file and the side files it references (glTF buffers/images, OBJ's MTL and maps), with paths
// relative to the main file's folder. ParseBundle checks a serialized bundle (it parses, paths are
// confined, no duplicates, the main file is in it, sizes within the limits). UnpackBundle writes
// its files under `dir` and returns the main file's path.
StatusOr<v1::AssetBundle> PackBundle(const std::filesystem::path& main_file, const JobLimits& limits);
StatusOr<v1::AssetBundle> ParseBundle(const std::string& bytes, const JobLimits& limits);
StatusOr<std::filesystem::path> UnpackBundle(const v1::AssetBundle& bundle, const std::filesystem::path& dir);

class SweepJob {
 public:
  struct Options {
    JobLimits limits;
    unsigned threads = 0;              // threads for import and the original's scoring solid
    std::function<bool()> cancelled;   // polled by every task; a cancelled task fails kCancelled
  };

  // Imports the asset (main file; side files from its folder, confined to it), applies the spec's
  // defaults, validates it and prepares the shared state of every task (the original's scoring
  // solid). Errors name the file or the spec field.
  static StatusOr<std::unique_ptr<SweepJob>> Create(const std::filesystem::path& main_file, v1::SweepSpec spec,
                                                    Options options);
  ~SweepJob();

  const v1::SweepSpec& spec() const;  // with defaults applied
  size_t setting_count() const;
  std::string setting_label(size_t setting) const;
  size_t original_triangles() const;
  // Candidates one setting scores in the full pass (LOD targets + curve; bisection probes extra).
  size_t candidates_per_setting() const;

  // Adaptive search only (spec().adaptive()): the first pass, one task per setting. Thread-safe.
  Status Rank(size_t setting, unsigned threads);
  // After every Rank: the settings the full pass runs; the others are skipped (not Run).
  std::vector<bool> SettingsToRun() const;

  // The full pass of one setting: simplified, every candidate scored, merged into the job; the
  // candidates are returned for streaming. Thread-safe; settings may run in any order.
  StatusOr<std::vector<v1::Candidate>> Run(size_t setting, unsigned threads);

  // The same tasks for remote workers: the outcome as bytes (a serialized v1::TaskResult:
  // the ranking's scores, or the candidates and the setting's winning meshes) and, on the side
  // that owns the job, Merge, which takes it as if Rank/Run had run here (for a full-pass result
  // the candidates are returned; a setting merged twice counts once).
  StatusOr<std::string> RunToBytes(size_t setting, bool ranking, unsigned threads);
  StatusOr<std::vector<v1::Candidate>> Merge(const std::string& task_result);

  // After every setting to run has run: selection, texture transfer, Draco export, reports.
  StatusOr<JobOutput> Finish();

  struct Impl;  // opaque

 private:
  explicit SweepJob(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace lodsmith
