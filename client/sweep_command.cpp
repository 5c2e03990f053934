#include "client/sweep_command.h"

#include <google/protobuf/util/json_util.h>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "io/bundle.h"
#include "job/job.h"

namespace lodsmith {

namespace fs = std::filesystem;

// Flags override the spec file; unset fields get the documented defaults.
StatusOr<v1::SweepSpec> BuildSpec(const SweepFlags& f, const ExportOptions& export_flags) {
  v1::SweepSpec spec;
  if (!f.spec_file.empty()) {
    auto bytes = ReadFileCapped(f.spec_file, 1 << 20);
    if (!bytes.ok()) return bytes.status();
    const std::string text(bytes->begin(), bytes->end());
    auto st = google::protobuf::util::JsonStringToMessage(text, &spec);
    if (!st.ok()) return InvalidArgument(f.spec_file + ": not a lodsmith.v1.SweepSpec: " + std::string(st.message()));
  }
  if (!f.methods.empty()) {
    spec.clear_methods();
    for (const std::string& m : f.methods) {
      if (m == "direct") spec.add_methods(v1::DIRECT);
      else if (m == "voxel") spec.add_methods(v1::VOXEL);
      else if (m == "meshopt") spec.add_methods(v1::MESHOPT);
      else return InvalidArgument("unknown method '" + m + "' (direct, voxel or meshopt)");
    }
  }
  if (!f.lods.empty()) {
    spec.clear_lods();
    for (double r : f.lods) {
      if (r > 1) spec.add_lods()->set_triangles(uint64_t(r));  // a count (whole, checked by the flag)
      else spec.add_lods()->set_ratio(r);
    }
  }
  if (f.min_score >= 0)
    for (auto& l : *spec.mutable_lods()) l.set_min_score(f.min_score);
  if (f.max_distance >= 0)
    for (auto& l : *spec.mutable_lods()) l.set_max_distance(f.max_distance);
  if (!f.open.empty()) {
    spec.mutable_voxel()->clear_open();
    for (double d : f.open) spec.mutable_voxel()->add_open(d);
  }
  if (!f.close.empty()) {
    spec.mutable_voxel()->clear_close();
    for (double d : f.close) spec.mutable_voxel()->add_close(d);
  }
  if (f.voxel_grid) spec.mutable_voxel()->set_grid(f.voxel_grid);
  if (f.score_grid) spec.set_score_grid(f.score_grid);
  if (f.curve_set) spec.set_curve_points(f.curve);
  if (f.select == "highest") spec.set_selection(v1::HIGHEST_SCORE);
  if (f.select == "fewest") spec.set_selection(v1::FEWEST_TRIANGLES);
  if (f.surface_metric) spec.set_surface_metric(true);
  if (f.rank_by == "auto") spec.set_selection_metric(v1::METRIC_AUTO);
  if (f.rank_by == "volume") spec.set_selection_metric(v1::METRIC_VOLUME);
  if (f.rank_by == "surface") spec.set_selection_metric(v1::METRIC_SURFACE);
  if (f.search == "adaptive") spec.set_adaptive(true);
  if (f.search == "full") spec.set_adaptive(false);
  if (f.texture == "auto") spec.set_texture(v1::TEXTURE_AUTO);
  if (f.texture == "none") spec.set_texture(v1::TEXTURE_NONE);
  if (f.texture == "bake") spec.set_texture(v1::TEXTURE_BAKE);
  if (f.texture_size) spec.set_texture_size(uint32_t(f.texture_size));
  if (f.color_grid) spec.set_color_grid(uint32_t(f.color_grid));
  if (f.texture_format == "png") spec.set_texture_format(v1::TEXTURE_PNG);
  if (f.texture_format == "jpeg") spec.set_texture_format(v1::TEXTURE_JPEG);
  if (f.no_normal_map) spec.set_no_normal_map(true);
  if (f.grid_colors) spec.set_grid_colors(true);
  if (f.keep_parts) spec.mutable_simplifier()->set_keep_parts(true);
  if (f.lock_border) spec.mutable_simplifier()->set_lock_border(true);
  if (f.skin_weight) spec.mutable_simplifier()->set_skin_weight(*f.skin_weight);
  if (f.morph_weight) spec.mutable_simplifier()->set_morph_weight(*f.morph_weight);
  // Draco flags given on the command line override the spec's.
  const DracoOptions defaults;
  v1::DracoSettings* d = spec.mutable_draco();
  if (!export_flags.draco) d->set_disabled(true);
  if (export_flags.draco_options.position_bits != defaults.position_bits) d->set_position_bits(export_flags.draco_options.position_bits);
  if (export_flags.draco_options.normal_bits != defaults.normal_bits) d->set_normal_bits(export_flags.draco_options.normal_bits);
  if (export_flags.draco_options.texcoord_bits != defaults.texcoord_bits) d->set_texcoord_bits(export_flags.draco_options.texcoord_bits);
  if (export_flags.draco_options.color_bits != defaults.color_bits) d->set_color_bits(export_flags.draco_options.color_bits);
  if (export_flags.draco_options.level != defaults.level) d->set_level(export_flags.draco_options.level);
  // Defaults, written into the spec so report.json shows what ran.
  ApplySpecDefaults(&spec);
  if (Status st = ValidateSpec(spec); !st.ok()) return st;
  return spec;
}

Status WriteArtifacts(const std::string& dir, const std::vector<JobArtifact>& artifacts) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return IoError(dir + ": " + ec.message());
  for (const JobArtifact& a : artifacts)
    RETURN_IF_ERROR(WriteFileBytes(fs::path(dir) / a.name, Bytes(a.bytes.begin(), a.bytes.end())));
  return Status();
}

void PrintSelection(const std::vector<v1::LodSelected>& selected) {
  // The surface distance (of the box diagonal) is shown when it was measured.
  const bool surface = std::any_of(selected.begin(), selected.end(), [](const v1::LodSelected& s) { return s.has_surface(); });
  if (std::any_of(selected.begin(), selected.end(), [](const v1::LodSelected& s) { return s.by_surface(); }))
    std::printf("selected by mean surface distance (lower is better), not by score\n");
  std::printf("%-5s %-22s %10s %10s %9s%s  %s\n", "LOD", "setting", "target", "triangles", "score", surface ? "  mean/diag" : "", "file");
  for (const v1::LodSelected& s : selected) {
    char dist[32] = "";
    if (surface && s.has_surface()) std::snprintf(dist, sizeof dist, "  %9.3e", s.surface().mean_of_diagonal());
    else if (surface) std::snprintf(dist, sizeof dist, "  %9s", "-");
    std::printf("%-5u %-22s %10llu %10llu %9.6f%s  %s\n", s.lod() + 1, s.label().c_str(), (unsigned long long)s.target(),
                (unsigned long long)s.triangles(), s.score(), dist, s.file().c_str());
  }
}

int RunSweepCommand(const SweepFlags& flags, const ExportOptions& export_flags) {
  auto fail = [](const Status& st, int code) {
    std::fprintf(stderr, "lodsmith sweep: %s\n", st.message().c_str());
    return code;
  };
  auto spec = BuildSpec(flags, export_flags);
  if (!spec.ok()) return fail(spec.status(), 2);
  auto job = SweepJob::Create(flags.input, *spec, {});
  if (!job.ok()) return fail(job.status().WithContext(flags.input), 1);
  SweepJob& j = **job;

  // The settings one after another, each using every core (the service runs them as tasks).
  const bool tty = isatty(fileno(stderr)) && !flags.json;
  const auto start = std::chrono::steady_clock::now();
  const size_t total = j.setting_count(), per_setting = j.candidates_per_setting();
  auto progress = [&](size_t done, const std::string& label) {
    if (!tty) return;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "\r[%zu/%zu candidates] %-24s %.1f s elapsed, ETA %.1f s   ", done * per_setting,
                 total * per_setting, label.c_str(), el, done ? el / double(done) * double(total - done) : 0.0);
    if (done == total) std::fprintf(stderr, "\n");
  };
  if (spec->adaptive())
    for (size_t si = 0; si < total; ++si)
      if (Status st = j.Rank(si, 0); !st.ok()) return fail(st.WithContext(flags.input), 1);
  const std::vector<bool> run = j.SettingsToRun();
  for (size_t si = 0; si < total; ++si) {
    if (run[si]) {
      auto c = j.Run(si, 0);
      if (!c.ok()) return fail(c.status().WithContext(flags.input), 1);
    }
    progress(si + 1, j.setting_label(si) + (run[si] ? "" : " (skipped)"));
  }
  auto out = j.Finish();
  if (!out.ok()) return fail(out.status().WithContext(flags.input), 1);
  if (Status st = WriteArtifacts(flags.output_dir, out->artifacts); !st.ok()) return fail(st, 1);
  for (const std::string& w : out->warnings) std::fprintf(stderr, "lodsmith sweep: %s: warning: %s\n", flags.input.c_str(), w.c_str());
  if (flags.json) {
    for (const JobArtifact& a : out->artifacts)
      if (a.name == "report.json") std::cout << nlohmann::json::parse(a.bytes).dump() << "\n";
    return 0;
  }
  std::printf("%s: %zu settings, %zu candidates scored at %d^3 in %.2f s -> %s/report.json\n", flags.input.c_str(),
              out->settings, out->candidates, spec->score_grid(), out->seconds, flags.output_dir.c_str());
  if (spec->adaptive())
    std::printf("adaptive: first pass at %d^3, %zu candidates skipped\n", out->coarse_grid, out->skipped_candidates);
  PrintSelection(out->selected);
  return 0;
}

}  // namespace lodsmith
