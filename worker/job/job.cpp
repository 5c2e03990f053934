#include "job/job.h"

#include <google/protobuf/util/json_util.h>
#include <nlohmann/json.hpp>
#include <openssl/evp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iomanip>
#include <mutex>
#include <optional>
#include <sstream>

#include "io/bundle.h"
#include "io/export.h"
#include "io/image_io.h"
#include "io/import.h"
#include "pipeline/sweep.h"
#include "render/preview.h"
#include "simplify/meshopt_method.h"
#include "skin/pose.h"
#include "volume/score.h"

namespace lodsmith {

std::string Sha256Hex(const void* data, size_t size) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data, size, md, &len, EVP_sha256(), nullptr);
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned i = 0; i < len; ++i) out += hex[md[i] >> 4], out += hex[md[i] & 15];
  return out;
}

void ApplySpecDefaults(v1::SweepSpec* spec) {
  if (spec->methods().empty()) {
    spec->add_methods(v1::DIRECT);
    spec->add_methods(v1::VOXEL);
    spec->add_methods(v1::MESHOPT);
  }
  if (spec->lods().empty())
    for (double r : {0.5, 0.25, 0.1}) spec->add_lods()->set_ratio(r);
  if (spec->voxel().grid() == 0) spec->mutable_voxel()->set_grid(128);
  if (spec->voxel().open().empty()) spec->mutable_voxel()->add_open(0);
  if (spec->voxel().close().empty()) spec->mutable_voxel()->add_close(0);
  if (spec->score_grid() == 0) spec->set_score_grid(256);
  if (spec->selection() == v1::SELECTION_UNSPECIFIED) spec->set_selection(v1::HIGHEST_SCORE);
  if (spec->surface_metric() && spec->surface_samples() == 0) spec->set_surface_samples(uint32_t(kDefaultSurfaceSamples));
  if (spec->adaptive() && spec->adaptive_keep() == 0) spec->set_adaptive_keep(3);
}

namespace {

namespace fs = std::filesystem;

StatusOr<SweepSpecPlain> ToPlain(const v1::SweepSpec& spec) {
  SweepSpecPlain p;
  p.methods.clear();
  for (int m : spec.methods()) {
    if (m == v1::DIRECT) p.methods.push_back(LodMethod::kDirect);
    else if (m == v1::VOXEL) p.methods.push_back(LodMethod::kVoxel);
    else if (m == v1::MESHOPT) p.methods.push_back(LodMethod::kMeshopt);
    else return InvalidArgument("sweep: methods holds an unknown method (" + std::to_string(m) + ")");
  }
  p.voxel_grid = spec.voxel().grid();
  p.open.assign(spec.voxel().open().begin(), spec.voxel().open().end());
  p.close.assign(spec.voxel().close().begin(), spec.voxel().close().end());
  p.lods.clear();
  for (const auto& l : spec.lods()) {
    LodBudgetSpec b;
    if (l.target_case() == v1::LodBudget::kTriangles) b.triangles = l.triangles();
    else if (l.target_case() == v1::LodBudget::kRatio) b.ratio = l.ratio();
    b.min_score = l.min_score();
    b.max_distance = l.max_distance();
    if (l.selection() == v1::HIGHEST_SCORE) b.selection = SweepSelection::kHighestScore;
    if (l.selection() == v1::FEWEST_TRIANGLES) b.selection = SweepSelection::kFewestTriangles;
    p.lods.push_back(b);
  }
  p.curve_points = spec.curve_points();
  p.score_grid = spec.score_grid();
  p.selection = spec.selection() == v1::FEWEST_TRIANGLES ? SweepSelection::kFewestTriangles : SweepSelection::kHighestScore;
  p.texture = spec.texture() == v1::TEXTURE_NONE ? SweepTexture::kNone
              : spec.texture() == v1::TEXTURE_BAKE ? SweepTexture::kBake
                                                   : SweepTexture::kAuto;
  if (spec.texture_size()) p.texture_size = int(spec.texture_size());
  if (spec.color_grid()) p.color_grid = int(spec.color_grid());
  p.normal_map = !spec.no_normal_map();
  p.grid_colors = spec.grid_colors();
  p.surface_samples = spec.surface_metric() ? spec.surface_samples() : 0;
  switch (spec.selection_metric()) {
    case v1::METRIC_AUTO: p.metric = SweepMetric::kAuto; break;
    case v1::METRIC_VOLUME: p.metric = SweepMetric::kVolume; break;
    case v1::METRIC_SURFACE: p.metric = SweepMetric::kSurface; break;
    default: return InvalidArgument("sweep: selection_metric holds an unknown value (" + std::to_string(spec.selection_metric()) + ")");
  }
  p.simplify.remove_parts = !spec.simplifier().keep_parts();
  p.simplify.lock_border = spec.simplifier().lock_border();
  if (spec.simplifier().has_skin_weight()) {
    const double w = spec.simplifier().skin_weight();
    if (!(w >= 0 && w <= 1e6)) return InvalidArgument("sweep: simplifier.skin_weight " + std::to_string(w) + " is not in [0, 1e6]");
    p.simplify.skin_weight = w;
  }
  if (spec.simplifier().has_morph_weight()) {
    const double w = spec.simplifier().morph_weight();
    if (!(w >= 0 && w <= 1e6)) return InvalidArgument("sweep: simplifier.morph_weight " + std::to_string(w) + " is not in [0, 1e6]");
    p.simplify.morph_weight = w;
  }
  p.adaptive = spec.adaptive();
  p.adaptive_keep = spec.adaptive_keep() ? spec.adaptive_keep() : 3;
  return p;
}

DracoOptions DracoFrom(const v1::DracoSettings& d, DracoOptions base) {
  if (d.position_bits()) base.position_bits = d.position_bits();
  if (d.normal_bits()) base.normal_bits = d.normal_bits();
  if (d.texcoord_bits()) base.texcoord_bits = d.texcoord_bits();
  if (d.color_bits()) base.color_bits = d.color_bits();
  if (d.level()) base.level = d.level();
  return base;
}

StatusOr<ExportOptions> ExportFrom(const v1::DracoSettings& d) {
  ExportOptions e;
  e.draco = !d.disabled();
  e.draco_options = DracoFrom(d, e.draco_options);
  RETURN_IF_ERROR(ValidateDracoOptions(e.draco_options));
  return e;
}

std::string Escape(const std::string& in) {
  std::string out;
  for (char c : in) {
    if (c == '<') out += "&lt;";
    else if (c == '>') out += "&gt;";
    else if (c == '&') out += "&amp;";
    else if (c == '"') out += "&quot;";
    else out += c;
  }
  return out;
}

// report.html: self-contained and offline. An SVG plot of score against triangle % per setting
// (the thesis's figures), the selected LODs marked, and tables of the selection and settings.
// A small PNG preview as a data: URI (empty when encoding fails).
std::string PreviewUri(const Scene& scene) {
  auto png = EncodeImage(RenderPreview(scene), ImageFormat::kPng);
  if (!png.ok()) return "";
  std::string b64(4 * ((png->size() + 2) / 3) + 1, '\0');
  const int n = EVP_EncodeBlock(reinterpret_cast<unsigned char*>(b64.data()), png->data(), int(png->size()));
  b64.resize(size_t(std::max(0, n)));
  return "data:image/png;base64," + b64;
}

std::string ReportHtml(const std::string& input, const Scene& original, const SweepResult& r) {
  static const char* kPalette[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
                                   "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#637939", "#8c6d31", "#843c39",
                                   "#7b4173", "#3182bd", "#e6550d", "#31a354"};
  const double W = 760, H = 420, L = 60, R = 190, T = 20, B = 50;
  double lo = 1.0;
  for (const SweepCandidate& c : r.candidates) lo = std::min(lo, c.score);
  lo = std::max(0.0, std::floor(lo * 10) / 10);
  const double n = double(std::max<size_t>(1, r.original_triangles));
  auto X = [&](double tris) { return L + (W - L - R) * std::min(1.0, tris / n); };
  auto Y = [&](double score) { return T + (H - T - B) * (1 - (score - lo) / std::max(1e-9, 1 - lo)); };
  std::ostringstream o;
  o << "<!doctype html><html><head><meta charset=\"utf-8\"><title>lodsmith sweep: " << Escape(input)
    << "</title><style>body{font:14px sans-serif;margin:24px;color:#222}table{border-collapse:collapse;margin:12px 0}"
       "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}th{background:#f4f4f4}td.l{text-align:left}"
       "</style></head><body><h1>lodsmith sweep</h1><p>"
    << Escape(input) << ": " << r.original_triangles << " triangles, " << r.settings.size() << " settings, "
    << r.candidates.size() << " candidates, " << std::fixed << std::setprecision(2) << r.seconds << " s</p>";
  if (r.surface_ranked)
    o << "<p><b>Selected by mean surface distance</b> (lower is better), not by the volumetric score plotted below.</p>";
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\" font-size=\"12\">";
  o << "<rect x=\"" << L << "\" y=\"" << T << "\" width=\"" << (W - L - R) << "\" height=\"" << (H - T - B)
    << "\" fill=\"none\" stroke=\"#888\"/>";
  for (int k = 0; k <= 10; ++k) {
    const double x = L + (W - L - R) * k / 10.0;
    o << "<text x=\"" << x << "\" y=\"" << (H - B + 16) << "\" text-anchor=\"middle\">" << k * 10 << "%</text>";
    const double sc = lo + (1 - lo) * k / 10.0, y = Y(sc);
    o << "<text x=\"" << (L - 6) << "\" y=\"" << (y + 4) << "\" text-anchor=\"end\">" << std::setprecision(2) << sc << "</text>";
    o << "<line x1=\"" << L << "\" x2=\"" << (W - R) << "\" y1=\"" << y << "\" y2=\"" << y << "\" stroke=\"#eee\"/>";
  }
  o << "<text x=\"" << (L + (W - L - R) / 2) << "\" y=\"" << (H - 12) << "\" text-anchor=\"middle\">triangles (% of the original)</text>";
  o << "<text transform=\"rotate(-90)\" x=\"" << -(T + (H - T - B) / 2) << "\" y=\"16\" text-anchor=\"middle\">volumetric score</text>";
  for (size_t si = 0; si < r.settings.size(); ++si) {
    std::vector<const SweepCandidate*> pts;
    for (const SweepCandidate& c : r.candidates)
      if (c.setting == si) pts.push_back(&c);
    std::sort(pts.begin(), pts.end(), [](const SweepCandidate* a, const SweepCandidate* b) { return a->triangles < b->triangles; });
    const char* color = kPalette[si % (sizeof kPalette / sizeof *kPalette)];
    o << "<polyline fill=\"none\" stroke=\"" << color << "\" stroke-width=\"1.5\" points=\"";
    for (const SweepCandidate* c : pts) o << std::setprecision(1) << X(double(c->triangles)) << "," << Y(c->score) << " ";
    o << "\"><title>" << Escape(r.settings[si].Label()) << "</title></polyline>";
    o << "<text x=\"" << (W - R + 10) << "\" y=\"" << (T + 14 * (si + 1)) << "\" fill=\"" << color << "\">"
      << Escape(r.settings[si].Label()) << "</text>";
  }
  for (const SweepSelected& s : r.selected) {
    const SweepCandidate& c = r.candidates[s.candidate];
    o << "<circle cx=\"" << std::setprecision(1) << X(double(c.triangles)) << "\" cy=\"" << Y(c.score)
      << "\" r=\"5\" fill=\"none\" stroke=\"#000\" stroke-width=\"2\"><title>LOD " << (s.lod + 1) << "</title></circle>";
  }
  // The mean surface distance, where the candidates were measured.
  const bool measured = std::any_of(r.selected.begin(), r.selected.end(),
                                    [&](const SweepSelected& s) { return r.candidates[s.candidate].mean_distance >= 0; });
  o << "</svg><h2>Selected LODs</h2><table><tr><th>LOD</th><th>setting</th><th>target</th><th>triangles</th><th>vertices</th><th>score</th>"
    << (measured ? "<th>mean distance</th>" : "") << "<th>file</th></tr>";
  for (const SweepSelected& s : r.selected) {
    const SweepCandidate& c = r.candidates[s.candidate];
    o << "<tr><td>" << (s.lod + 1) << "</td><td class=\"l\">" << Escape(r.settings[c.setting].Label()) << "</td><td>" << c.target
      << "</td><td>" << c.triangles << (c.triangles > c.target ? " (over the budget)" : "") << "</td><td>" << c.vertices
      << "</td><td>" << std::setprecision(6) << c.score << "</td>";
    if (measured) {
      o << "<td>";
      if (c.mean_distance >= 0) o << std::scientific << std::setprecision(3) << c.mean_distance << std::fixed;
      o << "</td>";
    }
    o << "<td class=\"l\">lod" << (s.lod + 1) << ".glb</td></tr>";
  }
  o << "</table><h2>Best score per setting at each LOD budget</h2><table><tr><th>setting</th>";
  for (const SweepSelected& s : r.selected) o << "<th>LOD " << (s.lod + 1) << "</th>";
  o << "</tr>";
  for (size_t si = 0; si < r.settings.size(); ++si) {
    o << "<tr><td class=\"l\">" << Escape(r.settings[si].Label()) << "</td>";
    for (const SweepSelected& s : r.selected) {
      double best = -1;
      for (const SweepCandidate& c : r.candidates)
        if (c.setting == si && c.lod == int(s.lod)) best = std::max(best, c.score);
      o << "<td>";
      if (best >= 0) o << std::setprecision(4) << best;
      o << "</td>";
    }
    o << "</tr>";
  }
  o << "</table><h2>Previews</h2><div style=\"display:flex;gap:12px;flex-wrap:wrap\">";
  auto figure = [&](const Scene& scene, const std::string& caption) {
    const std::string uri = PreviewUri(scene);
    if (uri.empty()) return;
    o << "<figure style=\"margin:0;text-align:center\"><img width=\"192\" height=\"192\" alt=\"" << Escape(caption)
      << "\" src=\"" << uri << "\"><figcaption>" << Escape(caption) << "</figcaption></figure>";
  };
  figure(original, "original, " + std::to_string(r.original_triangles) + " triangles");
  for (const SweepSelected& s : r.selected) {
    const SweepCandidate& c = r.candidates[s.candidate];
    figure(s.scene, "LOD " + std::to_string(s.lod + 1) + ": " + r.settings[c.setting].Label() + ", " + std::to_string(c.triangles) + " triangles");
  }
  o << "</div><p>Every candidate is in report.json.</p></body></html>\n";
  return o.str();
}


v1::Method MethodProto(LodMethod m) {
  switch (m) {
    case LodMethod::kDirect: return v1::DIRECT;
    case LodMethod::kVoxel: return v1::VOXEL;
    case LodMethod::kMeshopt: return v1::MESHOPT;
  }
  return v1::METHOD_UNSPECIFIED;
}

}  // namespace

Status ValidateSpec(const v1::SweepSpec& spec) {
  if (!v1::TextureFormat_IsValid(spec.texture_format()))
    return InvalidArgument("spec: texture_format " + std::to_string(spec.texture_format()) + " is not TEXTURE_PNG or TEXTURE_JPEG");
  ASSIGN_OR_RETURN(SweepSpecPlain plain, ToPlain(spec));
  RETURN_IF_ERROR(ValidateSweep(plain));
  return ExportFrom(spec.draco()).status();
}

size_t CountSettings(const v1::SweepSpec& spec) {
  size_t n = 0;
  for (int m : spec.methods()) n += m == v1::VOXEL ? size_t(spec.voxel().open_size()) * size_t(spec.voxel().close_size()) : 1;
  return n;
}

StatusOr<v1::AssetBundle> PackBundle(const fs::path& main_file, const JobLimits& limits) {
  ImportLimits il;
  il.max_file_bytes = limits.max_file_bytes;
  ASSIGN_OR_RETURN(std::vector<std::string> side, ListSideFiles(main_file, il));
  v1::AssetBundle bundle;
  const std::string main = main_file.filename().string();
  bundle.set_main(main);
  const fs::path root = main_file.parent_path().empty() ? "." : main_file.parent_path();
  side.insert(side.begin(), main);
  for (const std::string& path : side) {
    ASSIGN_OR_RETURN(Bytes b, ReadFileCapped(root / path, limits.max_file_bytes));
    v1::BundleFile* f = bundle.add_files();
    f->set_path(path);
    f->set_data(std::string(b.begin(), b.end()));
  }
  return bundle;
}

StatusOr<v1::AssetBundle> ParseBundle(const std::string& bytes, const JobLimits& limits) {
  v1::AssetBundle bundle;
  if (!bundle.ParseFromString(bytes)) return InvalidArgument("upload is not a lodsmith.v1.AssetBundle");
  if (bundle.main().empty()) return InvalidArgument("asset bundle: main is empty");
  bool has_main = false;
  std::vector<std::string> seen;
  for (const v1::BundleFile& f : bundle.files()) {
    RETURN_IF_ERROR(CheckBundlePath(f.path()).WithContext("asset bundle: file '" + f.path() + "'"));
    if (std::find(seen.begin(), seen.end(), f.path()) != seen.end())
      return InvalidArgument("asset bundle: file '" + f.path() + "' appears twice");
    seen.push_back(f.path());
    if (f.data().size() > limits.max_file_bytes)
      return ResourceExhausted("asset bundle: file '" + f.path() + "' is " + std::to_string(f.data().size()) +
                               " bytes, over the limit of " + std::to_string(limits.max_file_bytes));
    has_main |= f.path() == bundle.main();
  }
  if (!has_main) return InvalidArgument("asset bundle: the main file '" + bundle.main() + "' is not in it");
  return bundle;
}

StatusOr<fs::path> UnpackBundle(const v1::AssetBundle& bundle, const fs::path& dir) {
  std::error_code ec;
  for (const v1::BundleFile& f : bundle.files()) {
    RETURN_IF_ERROR(CheckBundlePath(f.path()).WithContext("asset bundle: file '" + f.path() + "'"));
    const fs::path p = dir / f.path();
    fs::create_directories(p.parent_path(), ec);
    if (ec) return IoError(p.parent_path().string() + ": " + ec.message());
    RETURN_IF_ERROR(WriteFileBytes(p, Bytes(f.data().begin(), f.data().end())));
  }
  RETURN_IF_ERROR(CheckBundlePath(bundle.main()).WithContext("asset bundle: main"));
  return dir / bundle.main();
}

struct SweepJob::Impl {
  v1::SweepSpec spec;
  SweepSpecPlain plain;
  ExportOptions export_options;
  std::string input_name, input_sha256;
  Scene original;  // before context: the context refers to it
  std::unique_ptr<SweepContext> context;
  std::chrono::steady_clock::time_point start;
  std::mutex mutex;  // guards what follows
  std::vector<std::vector<double>> coarse;
  std::optional<SweepMerger> merger;
  std::vector<bool> ran;

  // The settings the full pass runs (every one unless adaptive). With `mutex` held.
  std::vector<bool> Keep() const {
    return spec.adaptive() ? AdaptiveKeep(coarse, spec.lods_size(), plain.adaptive_keep) : std::vector<bool>(ran.size(), true);
  }
  // Merges a setting's outcome once (a task run or delivered twice counts once).
  void Absorb(SettingOutcome o) {
    std::lock_guard<std::mutex> lock(mutex);
    if (ran[o.setting]) return;
    ran[o.setting] = true;
    merger->Add(std::move(o));
  }
  std::vector<v1::Candidate> CandidatesOf(const SettingOutcome& o) const;
};

SweepJob::SweepJob(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
SweepJob::~SweepJob() = default;

StatusOr<std::unique_ptr<SweepJob>> SweepJob::Create(const fs::path& main_file, v1::SweepSpec spec, Options options) {
  auto im = std::make_unique<Impl>();
  im->start = std::chrono::steady_clock::now();
  ApplySpecDefaults(&spec);
  im->spec = spec;
  ASSIGN_OR_RETURN(im->plain, ToPlain(spec));
  RETURN_IF_ERROR(ValidateSweep(im->plain));
  ASSIGN_OR_RETURN(im->export_options, ExportFrom(spec.draco()));
  im->plain.threads = options.threads;
  im->plain.cancelled = options.cancelled;

  ImportOptions io;
  io.limits.max_file_bytes = options.limits.max_file_bytes;
  io.limits.max_triangles = options.limits.max_triangles;
  ASSIGN_OR_RETURN(Bytes bytes, ReadFileCapped(main_file, io.limits.max_file_bytes));
  im->input_name = main_file.filename().string();
  im->input_sha256 = Sha256Hex(bytes.data(), bytes.size());
  ASSIGN_OR_RETURN(im->original, ImportScene(main_file, bytes, io));  // the bytes hashed are the bytes imported
  if (options.cancelled && options.cancelled()) return Cancelled("job cancelled");
  ASSIGN_OR_RETURN(im->context, SweepContext::Create(im->original, im->plain));
  // Vertices far outside the rest stretch every grid over the mesh: say so with the import's warnings.
  if (std::string w = StrayVerticesNote(im->context->original_mesh(), "--score-grid and --voxel-grid"); !w.empty())
    im->original.warnings.push_back(std::move(w));
  const size_t n = im->context->plan().settings.size();
  im->coarse.assign(n, {});
  im->ran.assign(n, false);
  im->merger.emplace(*im->context);
  return std::unique_ptr<SweepJob>(new SweepJob(std::move(im)));
}

const v1::SweepSpec& SweepJob::spec() const { return impl_->spec; }
size_t SweepJob::setting_count() const { return impl_->context->plan().settings.size(); }
std::string SweepJob::setting_label(size_t s) const { return impl_->context->plan().settings.at(s).Label(); }
size_t SweepJob::original_triangles() const { return impl_->context->plan().original_triangles; }
size_t SweepJob::candidates_per_setting() const { return impl_->context->plan().targets.size(); }

Status SweepJob::Rank(size_t setting, unsigned threads) {
  ASSIGN_OR_RETURN(std::vector<double> sc, impl_->context->RankSetting(setting, threads));
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->coarse[setting] = std::move(sc);
  return Status();
}

std::vector<bool> SweepJob::SettingsToRun() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->Keep();
}

namespace {

// A measured candidate's surface metric (hausdorff >= 0), absolute and as a fraction of the
// original's box diagonal.
v1::SurfaceMetric SurfaceProto(const SweepCandidate& c, double diagonal) {
  v1::SurfaceMetric s;
  s.set_hausdorff(c.hausdorff);
  s.set_mean(c.mean_distance);
  s.set_hausdorff_of_diagonal(diagonal > 0 ? c.hausdorff / diagonal : 0);
  s.set_mean_of_diagonal(diagonal > 0 ? c.mean_distance / diagonal : 0);
  return s;
}

nlohmann::json SurfaceJson(const SweepCandidate& c, double diagonal) {
  const v1::SurfaceMetric s = SurfaceProto(c, diagonal);
  return {{"hausdorff", s.hausdorff()}, {"mean", s.mean()}, {"hausdorff_of_diagonal", s.hausdorff_of_diagonal()},
          {"mean_of_diagonal", s.mean_of_diagonal()}};
}

v1::Candidate CandidateProto(const SweepPlan& plan, const SweepCandidate& c, double diagonal) {
  v1::Candidate p;
  p.set_setting(uint32_t(c.setting));
  p.set_label(plan.settings[c.setting].Label());
  p.set_method(MethodProto(plan.settings[c.setting].method));
  p.set_target(c.target);
  p.set_lod(c.lod);
  p.set_triangles(c.triangles);
  p.set_vertices(c.vertices);
  p.set_score(c.score);
  p.set_error(c.error);
  p.set_seconds(c.seconds);
  p.set_probe(c.probe);
  if (c.hausdorff >= 0) *p.mutable_surface() = SurfaceProto(c, diagonal);
  return p;
}

SweepCandidate CandidateFrom(const v1::Candidate& p) {
  SweepCandidate c;
  c.setting = p.setting();
  c.target = p.target();
  c.lod = p.lod();
  c.triangles = p.triangles();
  c.vertices = p.vertices();
  c.score = p.score();
  c.error = p.error();
  c.seconds = p.seconds();
  c.probe = p.probe();
  if (p.has_surface()) c.hausdorff = p.surface().hausdorff(), c.mean_distance = p.surface().mean();
  return c;
}

template <typename T, size_t N>
void PutFloats(const std::vector<std::array<T, N>>& v, google::protobuf::RepeatedField<float>* out) {
  out->Reserve(int(v.size() * N));
  for (const auto& a : v)
    for (size_t k = 0; k < N; ++k) out->AddAlreadyReserved(float(a[k]));
}

template <size_t N, typename V>
Status GetFloats(const google::protobuf::RepeatedField<float>& in, size_t vertices, bool optional, std::vector<V>* out,
                 const char* what) {
  if (optional && in.empty()) return Status();
  if (size_t(in.size()) != vertices * N) return InvalidArgument(std::string("task result: ") + what + " has the wrong size");
  out->resize(vertices);
  for (size_t i = 0; i < vertices; ++i)
    for (size_t k = 0; k < N; ++k) (*out)[i][k] = in[int(i * N + k)];
  return Status();
}

void MeshesTo(const std::vector<Primitive>& prims, v1::MeshList* out) {
  for (const Primitive& p : prims) {
    v1::MeshData* m = out->add_meshes();
    m->set_name(p.name);
    PutFloats(p.positions, m->mutable_positions());
    PutFloats(p.normals, m->mutable_normals());
    PutFloats(p.uv0, m->mutable_uv0());
    PutFloats(p.uv1, m->mutable_uv1());
    PutFloats(p.colors, m->mutable_colors());
    PutFloats(p.tangents, m->mutable_tangents());
    m->mutable_indices()->Add(p.indices.begin(), p.indices.end());
    m->set_material(p.material);
  }
}

StatusOr<std::vector<Primitive>> MeshesFrom(const v1::MeshList& in, size_t materials) {
  std::vector<Primitive> out;
  for (const v1::MeshData& m : in.meshes()) {
    Primitive p;
    p.name = m.name();
    if (m.positions_size() % 3) return InvalidArgument("task result: positions is not xyz");
    const size_t n = size_t(m.positions_size()) / 3;
    RETURN_IF_ERROR(GetFloats<3>(m.positions(), n, false, &p.positions, "positions"));
    RETURN_IF_ERROR(GetFloats<3>(m.normals(), n, true, &p.normals, "normals"));
    RETURN_IF_ERROR(GetFloats<2>(m.uv0(), n, true, &p.uv0, "uv0"));
    RETURN_IF_ERROR(GetFloats<2>(m.uv1(), n, true, &p.uv1, "uv1"));
    RETURN_IF_ERROR(GetFloats<4>(m.colors(), n, true, &p.colors, "colors"));
    RETURN_IF_ERROR(GetFloats<4>(m.tangents(), n, true, &p.tangents, "tangents"));
    if (!p.tangents.empty() && p.normals.empty()) return InvalidArgument("task result: tangents without normals");
    if (m.indices_size() % 3) return InvalidArgument("task result: indices is not triangles");
    for (uint32_t i : m.indices())
      if (i >= n) return OutOfRange("task result: an index is out of range");
    p.indices.assign(m.indices().begin(), m.indices().end());
    if (m.material() < -1 || m.material() >= int(materials)) return OutOfRange("task result: material out of range");
    p.material = m.material();
    out.push_back(std::move(p));
  }
  return out;
}

}  // namespace

std::vector<v1::Candidate> SweepJob::Impl::CandidatesOf(const SettingOutcome& o) const {
  const double diagonal = double(original.bounds().diagonal());
  std::vector<v1::Candidate> out;
  for (const SweepCandidate& c : o.candidates) out.push_back(CandidateProto(context->plan(), c, diagonal));
  return out;
}

StatusOr<std::vector<v1::Candidate>> SweepJob::Run(size_t setting, unsigned threads) {
  ASSIGN_OR_RETURN(SettingOutcome o, impl_->context->RunSetting(setting, threads));
  std::vector<v1::Candidate> out = impl_->CandidatesOf(o);
  impl_->Absorb(std::move(o));
  return out;
}

StatusOr<std::string> SweepJob::RunToBytes(size_t setting, bool ranking, unsigned threads) {
  v1::TaskResult r;
  r.set_setting(uint32_t(setting));
  r.set_ranking(ranking);
  if (ranking) {
    ASSIGN_OR_RETURN(std::vector<double> sc, impl_->context->RankSetting(setting, threads));
    r.mutable_coarse_scores()->Add(sc.begin(), sc.end());
    return r.SerializeAsString();
  }
  ASSIGN_OR_RETURN(SettingOutcome o, impl_->context->RunSetting(setting, threads));
  for (v1::Candidate& c : impl_->CandidatesOf(o)) *r.add_candidates() = std::move(c);
  r.set_textured(o.textured);
  r.set_reference_filled(o.reference.filled);
  r.set_reference_rays_hit(o.reference.rays_hit);
  r.set_reference_rays_discarded(o.reference.rays_discarded);
  r.set_reference_reversed_copies(o.reference.reversed_copies);
  r.set_reference_known(o.reference.known);
  for (size_t l = 0; l < o.best.size(); ++l) {
    r.add_best(o.best[l]);
    r.add_fewest(o.fewest[l]);
    MeshesTo(o.best_prims[l], r.add_best_meshes());
    MeshesTo(o.fewest_prims[l], r.add_fewest_meshes());
  }
  return r.SerializeAsString();
}

StatusOr<std::vector<v1::Candidate>> SweepJob::Merge(const std::string& bytes) {
  Impl& im = *impl_;
  v1::TaskResult r;
  if (!r.ParseFromString(bytes)) return InvalidArgument("task result does not parse");
  const size_t setting = r.setting(), budgets = size_t(im.spec.lods_size());
  if (setting >= setting_count()) return OutOfRange("task result: no setting " + std::to_string(setting));
  if (r.ranking()) {
    if (size_t(r.coarse_scores_size()) != budgets) return InvalidArgument("task result: coarse scores per budget expected");
    std::lock_guard<std::mutex> lock(im.mutex);
    im.coarse[setting].assign(r.coarse_scores().begin(), r.coarse_scores().end());
    return std::vector<v1::Candidate>();
  }
  SettingOutcome o;
  o.setting = setting;
  o.textured = r.textured();
  if (r.reference_rays_discarded() > r.reference_rays_hit())
    return InvalidArgument("task result: more rays discarded than met the original");
  // A worker that predates reference_known says so by rays (its reference met some ray); one
  // that predates every reference field sends none: unknown, not empty.
  o.reference = {r.reference_known() || r.reference_rays_hit() > 0, r.reference_filled(), r.reference_rays_hit(), r.reference_rays_discarded(),
                 r.reference_reversed_copies()};
  for (const v1::Candidate& c : r.candidates()) {
    if (c.setting() != setting) return InvalidArgument("task result: a candidate of another setting");
    o.candidates.push_back(CandidateFrom(c));
  }
  if (size_t(r.best_size()) != budgets || size_t(r.fewest_size()) != budgets || size_t(r.best_meshes_size()) != budgets ||
      size_t(r.fewest_meshes_size()) != budgets)
    return InvalidArgument("task result: contenders per LOD budget expected");
  for (size_t l = 0; l < budgets; ++l) {
    for (int idx : {r.best(int(l)), r.fewest(int(l))})
      if (idx < -1 || idx >= int(o.candidates.size())) return OutOfRange("task result: contender index out of range");
    o.best.push_back(r.best(int(l)));
    o.fewest.push_back(r.fewest(int(l)));
    ASSIGN_OR_RETURN(std::vector<Primitive> b, MeshesFrom(r.best_meshes(int(l)), im.original.materials.size()));
    ASSIGN_OR_RETURN(std::vector<Primitive> f, MeshesFrom(r.fewest_meshes(int(l)), im.original.materials.size()));
    o.best_prims.push_back(std::move(b));
    o.fewest_prims.push_back(std::move(f));
  }
  std::vector<v1::Candidate> out(r.candidates().begin(), r.candidates().end());
  im.Absorb(std::move(o));
  return out;
}

StatusOr<JobOutput> SweepJob::Finish() {
  Impl& im = *impl_;
  std::lock_guard<std::mutex> lock(im.mutex);
  const std::vector<bool> run = im.Keep();
  for (size_t si = 0; si < run.size(); ++si) {
    if (!run[si]) im.merger->Skip(si);
    else if (!im.ran[si]) return Internal("job: setting " + std::to_string(si) + " has not run");
  }
  ASSIGN_OR_RETURN(SweepResult result, im.merger->Finish());
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - im.start).count();
  const v1::SweepSpec& spec = im.spec;
  if (spec.texture_format() == v1::TEXTURE_JPEG)  // baked atlases; the original's images keep their encoding
    for (SweepSelected& s : result.selected) RETURN_IF_ERROR(EncodeNewImages(&s.scene, ImageFormat::kJpeg));
  JobOutput out;
  out.settings = result.settings.size();
  out.candidates = result.candidates.size();
  out.skipped_candidates = result.skipped_candidates;
  out.coarse_grid = result.coarse_grid;
  out.seconds = result.seconds;
  out.warnings = im.original.warnings;
  if (result.reference.known)
    if (std::string w = ScoreReferenceWarning(result.reference.filled, result.reference.rays_hit, result.reference.rays_discarded);
        !w.empty()) {
      if (result.surface_ranked && spec.selection_metric() == v1::METRIC_AUTO) {
        w += "; the LODs are selected by mean surface distance instead (selection_metric METRIC_AUTO)";
        bool min_score = false, unbounded = false;  // fewest-triangles budgets with a min_score / no max_distance
        for (const LodBudgetSpec& l : im.plain.lods)
          if (l.selection.value_or(im.plain.selection) == SweepSelection::kFewestTriangles) {
            min_score |= l.min_score > 0;
            unbounded |= l.max_distance == 0;
          }
        if (min_score) w += "; min_score, a volumetric score, is not applied";
        if (unbounded) w += "; FEWEST_TRIANGLES budgets without a max_distance are selected as HIGHEST_SCORE ones";
      }
      out.warnings.push_back(std::move(w));
    }
  if (result.reference.known && result.reference.reversed_copies)
    out.warnings.push_back(ReversedCopiesNote(result.reference.reversed_copies) + " (voxel LODs are one-sided)");
  // A setting that gave no candidate: a voxel remesh that came out empty (nothing encloses a
  // volume at its grid, or its opening removed everything), or meshopt refusing a hub vertex
  // (kMeshoptMaxFanWork). Say so rather than leave the setting silently missing from the report.
  {
    std::vector<size_t> per_setting(result.settings.size(), 0);
    for (const SweepCandidate& c : result.candidates) ++per_setting[c.setting];
    for (size_t si = 0; si < result.settings.size(); ++si) {
      // Adaptive: a setting whose first pass gave nothing is not run (nothing to rank).
      const bool empty = run[si] ? per_setting[si] == 0
                                 : spec.adaptive() && si < im.coarse.size() &&
                                       std::all_of(im.coarse[si].begin(), im.coarse[si].end(), [](double r) { return r < 0; });
      if (!empty) continue;
      const SweepSetting& s = result.settings[si];
      std::string w = "setting '" + s.Label() + "' gave no candidates";
      if (s.method == LodMethod::kVoxel)
        w += ": its voxel remesh is empty (nothing encloses a volume at grid " + std::to_string(s.voxel_grid) +
             (s.open > 0 ? ", or the opening removed all of it" : ", as on a card or an open shell") + ")";
      else if (s.method == LodMethod::kMeshopt)
        w += std::string(": ") + kMeshoptHubReason;
      out.warnings.push_back(std::move(w));
    }
  }
  // A selected LOD over its budget (every candidate stopped above the target: UV seams, locked
  // borders, a part's floor, a closed shape's four triangles) or keeping nothing of the solid
  // (score 0: every candidate did, or a fewest-triangles rule without a min_score took it): the
  // build farm asked for something this asset cannot give.
  for (const SweepSelected& s : result.selected) {
    const SweepCandidate& c = result.candidates[s.candidate];
    const std::string lod = "LOD " + std::to_string(s.lod + 1) + " (lod" + std::to_string(s.lod + 1) + ".glb)";
    const std::string label = result.settings[c.setting].Label();
    if (c.triangles > c.target)
      out.warnings.push_back(lod + ": no candidate came down to its budget of " + std::to_string(c.target) +
                             (c.target == 1 ? " triangle" : " triangles") + "; the selected one (" + label + ") has " +
                             std::to_string(c.triangles));
    if (!result.surface_ranked && !(c.score > 0))
      out.warnings.push_back(lod + ": the selected one (" + label + ", " + std::to_string(c.triangles) +
                             " triangles) scores 0: it shares no voxel with the original's solid");
  }
  auto add = [&](std::string name, std::string bytes) {
    const std::string sha = Sha256Hex(bytes);
    out.artifacts.push_back({std::move(name), std::move(bytes), sha});
  };

  std::string spec_json;
  google::protobuf::util::JsonPrintOptions po;
  po.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(spec, &spec_json, po);
  nlohmann::json report;
  report["generator"] = "lodsmith 0.1.0";
  report["versions"] = {{"lodsmith", "0.1.0"}, {"draco", DracoVersion()}, {"meshoptimizer", MeshoptimizerVersion()},
                        {"protobuf", google::protobuf::internal::VersionString(GOOGLE_PROTOBUF_VERSION)}};
  size_t skinned_primitives = 0, morphed_primitives = 0;
  for (const Primitive& p : im.original.primitives) skinned_primitives += p.skin >= 0, morphed_primitives += p.morph_set >= 0;
  report["input"] = {{"file", im.input_name}, {"sha256", im.input_sha256},
                     {"triangles", result.original_triangles}, {"textured", result.original_textured},
                     // What every LOD carries of a skinned original (its skins, joints' nodes, animations).
                     {"skins", im.original.skins.size()}, {"skinned_primitives", skinned_primitives},
                     {"animations", im.original.animations.size()},
                     // And of a morphed one: its morph sets (one per mesh instance with targets).
                     {"morph_sets", im.original.morph_sets.size()}, {"morphed_primitives", morphed_primitives},
                     // Poses the candidates were scored in besides the bind pose (kScorePoses).
                     {"score_poses", AnimationPoses(im.original, kScorePoses).size()},
                     {"warnings", out.warnings}};
  if (result.reference.known)
    report["input"]["score_reference"] = {{"filled_voxels", result.reference.filled},
                                          {"rays_hit", result.reference.rays_hit},
                                          {"rays_discarded", result.reference.rays_discarded},
                                          {"reversed_copies_skipped", result.reference.reversed_copies}};
  report["spec"] = nlohmann::json::parse(spec_json);
  report["spec_sha256"] = Sha256Hex(spec_json);
  nlohmann::json settings = nlohmann::json::array();
  for (const SweepSetting& s : result.settings)
    settings.push_back({{"label", s.Label()}, {"method", MethodName(s.method)}, {"voxel_grid", s.voxel_grid}, {"open", s.open}, {"close", s.close}});
  report["settings"] = settings;
  nlohmann::json cands = nlohmann::json::array();
  const double diagonal = double(im.original.bounds().diagonal());
  for (const SweepCandidate& c : result.candidates) {
    nlohmann::json jc = {{"setting", c.setting}, {"method", MethodName(result.settings[c.setting].method)},
                         {"label", result.settings[c.setting].Label()}, {"target", c.target}, {"lod", c.lod},
                         {"triangles", c.triangles}, {"vertices", c.vertices}, {"score", c.score}, {"error", c.error},
                         {"seconds", c.seconds}, {"probe", c.probe}};
    if (c.hausdorff >= 0) jc["surface"] = SurfaceJson(c, diagonal);
    cands.push_back(jc);
  }
  report["candidates"] = cands;
  nlohmann::json selected = nlohmann::json::array();
  for (const SweepSelected& s : result.selected) {
    const SweepCandidate& c = result.candidates[s.candidate];
    const std::string file = "lod" + std::to_string(s.lod + 1) + ".glb";
    const std::string name = AssetName(im.input_name) + "_LOD" + std::to_string(s.lod + 1);  // its place in lods.glb's chain
    StatusOr<Bytes> exported = ExportGlb(s.scene, im.export_options.Named(name));
    if (!exported.ok()) return exported.status().WithContext(file);
    const Bytes& glb = *exported;
    const std::string sha = Sha256Hex(glb.data(), glb.size());
    nlohmann::json js = {{"lod", s.lod}, {"file", file}, {"candidate", s.candidate}, {"label", result.settings[c.setting].Label()},
                         {"target", c.target}, {"triangles", c.triangles}, {"within_budget", c.triangles <= c.target},
                         {"score", c.score}, {"bytes", glb.size()}, {"sha256", sha}};
    if (c.hausdorff >= 0) js["surface"] = SurfaceJson(c, diagonal);
    selected.push_back(std::move(js));
    v1::LodSelected p;
    p.set_lod(uint32_t(s.lod));
    p.set_file(file);
    p.set_label(result.settings[c.setting].Label());
    p.set_target(c.target);
    p.set_triangles(c.triangles);
    p.set_score(c.score);
    p.set_bytes(glb.size());
    p.set_sha256(sha);
    if (c.hausdorff >= 0) *p.mutable_surface() = SurfaceProto(c, diagonal);
    p.set_by_surface(result.surface_ranked);
    out.selected.push_back(p);
    add(file, std::string(glb.begin(), glb.end()));
  }
  report["selected"] = selected;
  // What ranked the candidates: "volume" (the score) or "surface" (mean surface distance).
  report["selection_metric"] = result.surface_ranked ? "surface" : "volume";
  report["search"] = {{"mode", spec.adaptive() ? "adaptive" : "full"}, {"skipped_candidates", result.skipped_candidates},
                      {"coarse_grid", result.coarse_grid}};
  // lods.glb: the original as lod0, then every selected LOD, with MSFT_lod and screen-coverage
  // hints (0.5 x sqrt of the triangle fraction: a LOD is shown while the object covers at least
  // that much of the screen height).
  {
    std::vector<const Scene*> chain{&im.original};
    std::vector<double> coverage{0.5};
    for (const SweepSelected& s : result.selected) {
      chain.push_back(&s.scene);
      coverage.push_back(0.5 * std::sqrt(double(s.scene.triangle_count()) / double(result.original_triangles)));
    }
    StatusOr<Bytes> exported = ExportLodChainGlb(chain, coverage, im.export_options.Named(AssetName(im.input_name)));
    if (!exported.ok()) return exported.status().WithContext("lods.glb");
    const Bytes& glb = *exported;
    report["lods_glb"] = {{"file", "lods.glb"}, {"bytes", glb.size()}, {"sha256", Sha256Hex(glb.data(), glb.size())},
                          {"screen_coverage", coverage}};
    add("lods.glb", std::string(glb.begin(), glb.end()));
  }
  report["seconds"] = result.seconds;
  add("report.json", report.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  add("report.html", ReportHtml(im.input_name, im.original, result));
  return out;
}

}  // namespace lodsmith
