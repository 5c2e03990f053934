#include "client/sweep_command.h"

#include <google/protobuf/util/json_util.h>
#include <nlohmann/json.hpp>
#include <openssl/evp.h>
#include <unistd.h>

#include <cstdio>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <fstream>
#include <iostream>
#include <sstream>

#include "io/bundle.h"
#include "io/import.h"
#include "lodsmith/v1/sweep.pb.h"
#include "io/image_io.h"
#include "pipeline/sweep.h"
#include "simplify/meshopt_method.h"
#include "render/preview.h"

namespace lodsmith {
namespace {

namespace fs = std::filesystem;

std::string Sha256Hex(const void* data, size_t size) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data, size, md, &len, EVP_sha256(), nullptr);
  static const char* hex = "0123456789abcdef";
  std::string out;
  for (unsigned i = 0; i < len; ++i) out += hex[md[i] >> 4], out += hex[md[i] & 15];
  return out;
}

// Flags override the spec file; unset fields get the documented defaults.
StatusOr<v1::SweepSpec> BuildSpec(const SweepFlags& f) {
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
    for (double r : f.lods) spec.add_lods()->set_ratio(r);
  }
  if (f.min_score >= 0)
    for (auto& l : *spec.mutable_lods()) l.set_min_score(f.min_score);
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
  if (spec.surface_metric() && spec.surface_samples() == 0) spec.set_surface_samples(20000);
  if (f.search == "adaptive") spec.set_adaptive(true);
  if (f.search == "full") spec.set_adaptive(false);
  if (spec.adaptive() && spec.adaptive_keep() == 0) spec.set_adaptive_keep(3);
  if (f.texture == "auto") spec.set_texture(v1::TEXTURE_AUTO);
  if (f.texture == "none") spec.set_texture(v1::TEXTURE_NONE);
  if (f.texture == "bake") spec.set_texture(v1::TEXTURE_BAKE);
  if (f.texture_size) spec.set_texture_size(uint32_t(f.texture_size));
  if (f.color_grid) spec.set_color_grid(uint32_t(f.color_grid));
  // Defaults, written into the spec so report.json shows what ran.
  if (spec.methods().empty()) {
    spec.add_methods(v1::DIRECT);
    spec.add_methods(v1::VOXEL);
    spec.add_methods(v1::MESHOPT);
  }
  if (spec.lods().empty())
    for (double r : {0.5, 0.25, 0.1}) spec.add_lods()->set_ratio(r);
  if (spec.voxel().grid() == 0) spec.mutable_voxel()->set_grid(128);
  if (spec.voxel().open().empty()) spec.mutable_voxel()->add_open(0);
  if (spec.voxel().close().empty()) spec.mutable_voxel()->add_close(0);
  if (spec.score_grid() == 0) spec.set_score_grid(256);
  if (spec.selection() == v1::SELECTION_UNSPECIFIED) spec.set_selection(v1::HIGHEST_SCORE);
  return spec;
}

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
  p.surface_samples = spec.surface_metric() ? spec.surface_samples() : 0;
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
  o << "</svg><h2>Selected LODs</h2><table><tr><th>LOD</th><th>setting</th><th>target</th><th>triangles</th><th>vertices</th><th>score</th><th>file</th></tr>";
  for (const SweepSelected& s : r.selected) {
    const SweepCandidate& c = r.candidates[s.candidate];
    o << "<tr><td>" << (s.lod + 1) << "</td><td class=\"l\">" << Escape(r.settings[c.setting].Label()) << "</td><td>" << c.target
      << "</td><td>" << c.triangles << "</td><td>" << c.vertices << "</td><td>" << std::setprecision(6) << c.score
      << "</td><td class=\"l\">lod" << (s.lod + 1) << ".glb</td></tr>";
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

}  // namespace

int RunSweepCommand(const SweepFlags& flags, const ExportOptions& export_flags) {
  auto fail = [](const Status& st, int code) {
    std::fprintf(stderr, "lodsmith sweep: %s\n", st.message().c_str());
    return code;
  };
  auto spec = BuildSpec(flags);
  if (!spec.ok()) return fail(spec.status(), 2);
  auto plain = ToPlain(*spec);
  if (!plain.ok()) return fail(plain.status(), 2);
  if (Status st = ValidateSweep(*plain); !st.ok()) return fail(st, 2);
  ExportOptions export_options = export_flags;
  export_options.draco_options = DracoFrom(spec->draco(), export_options.draco_options);
  if (spec->draco().disabled()) export_options.draco = false;
  if (Status st = ValidateDracoOptions(export_options.draco_options); !st.ok()) return fail(st, 2);

  auto input_bytes = ReadFileCapped(flags.input, ImportLimits{}.max_file_bytes);
  if (!input_bytes.ok()) return fail(input_bytes.status(), 1);
  auto scene = ImportScene(flags.input, *input_bytes);  // the bytes hashed are the bytes imported
  if (!scene.ok()) return fail(scene.status(), 1);

  const bool tty = isatty(fileno(stderr));
  const auto start = std::chrono::steady_clock::now();
  const size_t per_setting = plain->lods.size() + plain->curve_points;  // candidates a setting makes
  plain->progress = [&](size_t done, size_t total, const std::string& label) {
    if (!tty || flags.json) return;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::fprintf(stderr, "\r[%zu/%zu candidates] %-24s %.1f s elapsed, ETA %.1f s   ", done * per_setting,
                 total * per_setting, label.c_str(), el, done ? el / double(done) * double(total - done) : 0.0);
    if (done == total) std::fprintf(stderr, "\n");
  };
  auto result = RunSweep(*scene, *plain);
  if (!result.ok()) return fail(result.status().WithContext(flags.input), 1);

  std::error_code ec;
  fs::create_directories(flags.output_dir, ec);
  if (ec) return fail(IoError(flags.output_dir + ": " + ec.message()), 1);
  std::string spec_json;
  google::protobuf::util::JsonPrintOptions po;
  po.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(*spec, &spec_json, po);

  nlohmann::json report;
  report["generator"] = "lodsmith 0.1.0";
  report["versions"] = {{"lodsmith", "0.1.0"}, {"draco", DracoVersion()}, {"meshoptimizer", MeshoptimizerVersion()},
                        {"protobuf", google::protobuf::internal::VersionString(GOOGLE_PROTOBUF_VERSION)}};
  report["input"] = {{"file", fs::path(flags.input).filename().string()},
                     {"sha256", Sha256Hex(input_bytes->data(), input_bytes->size())},
                     {"triangles", result->original_triangles}, {"textured", result->original_textured}};
  report["spec"] = nlohmann::json::parse(spec_json);
  report["spec_sha256"] = Sha256Hex(spec_json.data(), spec_json.size());
  nlohmann::json settings = nlohmann::json::array();
  for (const SweepSetting& s : result->settings)
    settings.push_back({{"label", s.Label()}, {"method", MethodName(s.method)}, {"voxel_grid", s.voxel_grid}, {"open", s.open}, {"close", s.close}});
  report["settings"] = settings;
  nlohmann::json cands = nlohmann::json::array();
  const double diagonal = double(scene->bounds().diagonal());
  for (const SweepCandidate& c : result->candidates) {
    nlohmann::json jc = {{"setting", c.setting}, {"method", MethodName(result->settings[c.setting].method)},
                         {"label", result->settings[c.setting].Label()}, {"target", c.target}, {"lod", c.lod},
                         {"triangles", c.triangles}, {"vertices", c.vertices}, {"score", c.score}, {"error", c.error},
                         {"seconds", c.seconds}, {"probe", c.probe}};
    if (c.hausdorff >= 0)
      jc["surface"] = {{"hausdorff", c.hausdorff}, {"mean", c.mean_distance},
                       {"hausdorff_of_diagonal", diagonal > 0 ? c.hausdorff / diagonal : 0},
                       {"mean_of_diagonal", diagonal > 0 ? c.mean_distance / diagonal : 0}};
    cands.push_back(jc);
  }
  report["candidates"] = cands;
  nlohmann::json selected = nlohmann::json::array();
  for (const SweepSelected& s : result->selected) {
    const SweepCandidate& c = result->candidates[s.candidate];
    const std::string file = "lod" + std::to_string(s.lod + 1) + ".glb";
    auto glb = ExportGlb(s.scene, export_options);
    if (!glb.ok()) return fail(glb.status().WithContext(file), 1);
    if (Status st = WriteFileBytes(fs::path(flags.output_dir) / file, *glb); !st.ok()) return fail(st, 1);
    selected.push_back({{"lod", s.lod}, {"file", file}, {"candidate", s.candidate}, {"label", result->settings[c.setting].Label()},
                        {"target", c.target}, {"triangles", c.triangles}, {"score", c.score}, {"bytes", glb->size()},
                        {"sha256", Sha256Hex(glb->data(), glb->size())}});
  }
  report["selected"] = selected;
  report["search"] = {{"mode", spec->adaptive() ? "adaptive" : "full"}, {"skipped_candidates", result->skipped_candidates},
                      {"coarse_grid", result->coarse_grid}};
  // lods.glb: the original as lod0, then every selected LOD, with MSFT_lod and screen-coverage
  // hints (0.5 x sqrt of the triangle fraction: a LOD is shown while the object covers at least
  // that much of the screen height).
  {
    std::vector<const Scene*> chain{&*scene};
    std::vector<double> coverage{0.5};
    for (const SweepSelected& s : result->selected) {
      chain.push_back(&s.scene);
      coverage.push_back(0.5 * std::sqrt(double(s.scene.triangle_count()) / double(result->original_triangles)));
    }
    auto glb = ExportLodChainGlb(chain, coverage, export_options);
    if (!glb.ok()) return fail(glb.status().WithContext("lods.glb"), 1);
    if (Status st = WriteFileBytes(fs::path(flags.output_dir) / "lods.glb", *glb); !st.ok()) return fail(st, 1);
    report["lods_glb"] = {{"file", "lods.glb"}, {"bytes", glb->size()}, {"sha256", Sha256Hex(glb->data(), glb->size())},
                          {"screen_coverage", coverage}};
  }
  report["seconds"] = result->seconds;
  const std::string text = report.dump(2) + "\n";
  if (Status st = WriteFileBytes(fs::path(flags.output_dir) / "report.json", Bytes(text.begin(), text.end())); !st.ok())
    return fail(st, 1);
  const std::string html = ReportHtml(fs::path(flags.input).filename().string(), *scene, *result);
  if (Status st = WriteFileBytes(fs::path(flags.output_dir) / "report.html", Bytes(html.begin(), html.end())); !st.ok())
    return fail(st, 1);
  if (flags.json) {
    std::cout << report.dump() << "\n";
    return 0;
  }
  std::printf("%s: %zu settings, %zu candidates scored at %d^3 in %.2f s -> %s/report.json\n", flags.input.c_str(),
              result->settings.size(), result->candidates.size(), spec->score_grid(), result->seconds, flags.output_dir.c_str());
  if (spec->adaptive())
    std::printf("adaptive: first pass at %d^3, %zu candidates skipped\n", result->coarse_grid, result->skipped_candidates);
  std::printf("%-5s %-22s %10s %10s %9s  %s\n", "LOD", "setting", "target", "triangles", "score", "file");
  for (const auto& s : selected)
    std::printf("%-5zu %-22s %10zu %10zu %9.6f  %s\n", s["lod"].get<size_t>() + 1, s["label"].get<std::string>().c_str(),
                s["target"].get<size_t>(), s["triangles"].get<size_t>(), s["score"].get<double>(), s["file"].get<std::string>().c_str());
  return 0;
}

}  // namespace lodsmith
