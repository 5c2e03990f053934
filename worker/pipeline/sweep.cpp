#include "pipeline/sweep.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <optional>

#include "core/parallel.h"
#include "core/triangle_mesh.h"
#include "metric/surface_distance.h"
#include "simplify/meshopt_method.h"
#include "skin/pose.h"
#include "skin/skin_transfer.h"
#include "texture/bake.h"
#include "texture/color_grid.h"
#include "texture/material_transfer.h"
#include "texture/surface_source.h"
#include "volume/remesh.h"
#include "volume/score.h"

namespace lodsmith {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

std::string Num(double d) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", d);
  return b;
}

}  // namespace

std::string SweepSetting::Label() const {
  if (method != LodMethod::kVoxel) return MethodName(method);
  return "voxel g" + std::to_string(voxel_grid) + " o" + Num(open) + " c" + Num(close);
}

Status ValidateSweep(const SweepSpecPlain& spec) {
  if (spec.methods.empty()) return InvalidArgument("sweep: methods is empty");
  if (spec.lods.empty()) return InvalidArgument("sweep: lods (the LOD budgets) is empty");
  for (size_t i = 0; i < spec.lods.size(); ++i) {
    const LodBudgetSpec& l = spec.lods[i];
    if (l.triangles == 0 && !(l.ratio > 0 && l.ratio <= 1))
      return InvalidArgument("sweep: lods[" + std::to_string(i) + "] needs a ratio in (0, 1] or a triangle count");
    if (!(l.min_score >= 0 && l.min_score <= 1)) return InvalidArgument("sweep: lods[" + std::to_string(i) + "].min_score must be in [0, 1]");
    if (!(l.max_distance >= 0 && l.max_distance <= 1))
      return InvalidArgument("sweep: lods[" + std::to_string(i) + "].max_distance must be in [0, 1] (a fraction of the box diagonal)");
  }
  const bool voxel = std::find(spec.methods.begin(), spec.methods.end(), LodMethod::kVoxel) != spec.methods.end();
  if (voxel) {
    if (spec.voxel_grid < 8 || spec.voxel_grid > kMaxGrid)
      return InvalidArgument("sweep: voxel.grid " + std::to_string(spec.voxel_grid) + " is outside 8.." + std::to_string(kMaxGrid));
    if (spec.open.empty() || spec.close.empty()) return InvalidArgument("sweep: voxel.open and voxel.close need at least one distance each");
    for (double d : spec.open)
      if (!(d >= 0 && d <= 64)) return InvalidArgument("sweep: voxel.open distance " + Num(d) + " is outside 0..64");
    for (double d : spec.close)
      if (!(d >= 0 && d <= 64)) return InvalidArgument("sweep: voxel.close distance " + Num(d) + " is outside 0..64");
  }
  if (spec.score_grid < 8 || spec.score_grid > kMaxGrid)
    return InvalidArgument("sweep: score_grid " + std::to_string(spec.score_grid) + " is outside 8.." + std::to_string(kMaxGrid));
  if (spec.curve_points > 1000) return InvalidArgument("sweep: curve_points " + std::to_string(spec.curve_points) + " is over 1000");
  if (spec.adaptive && spec.adaptive_keep == 0) return InvalidArgument("sweep: adaptive_keep must be at least 1");
  if (spec.surface_samples > 10000000) return InvalidArgument("sweep: surface_samples is over 10,000,000");
  if (spec.metric == SweepMetric::kSurface)
    for (size_t i = 0; i < spec.lods.size(); ++i) {
      const LodBudgetSpec& l = spec.lods[i];
      if (l.selection.value_or(spec.selection) != SweepSelection::kFewestTriangles) continue;
      if (l.min_score > 0 || l.max_distance == 0)
        return InvalidArgument("sweep: lods[" + std::to_string(i) +
                               "] selects FEWEST_TRIANGLES by " + (l.min_score > 0 ? "min_score, a volumetric score," : "no max_distance") +
                               ": under METRIC_SURFACE it needs a max_distance and no min_score");
    }
  if (spec.texture == SweepTexture::kBake) {
    if (spec.texture_size < 16 || spec.texture_size > 8192) return InvalidArgument("sweep: texture_size " + std::to_string(spec.texture_size) + " is outside 16..8192");
    if (spec.color_grid < 8 || spec.color_grid > 512) return InvalidArgument("sweep: color_grid " + std::to_string(spec.color_grid) + " is outside 8..512");
  }
  return Status();
}

struct SweepContext::Impl {
  TriangleMesh original_mesh;
  ScoreOptions so, so_candidate;
  std::optional<ScoreReference> reference, coarse_reference;
  ScoreOptions coarse;
  std::optional<SurfaceReference> surface_ref;
  size_t surface_samples = 0;   // per surface, when surface_ref is built
  bool surface_ranked = false;  // SurfaceRanked(spec.metric, the reference's stats)
  double diagonal = 0;          // of the original's box (RankSetting's distance-based rank)
  // A mesh's surface distance to the original (surface_ref must be built).
  StatusOr<SurfaceDistance> Distance(const TriangleMesh& mesh, unsigned threads) const {
    SurfaceDistanceOptions dopt;
    dopt.samples = surface_samples;
    dopt.threads = threads;
    return MeasureSurfaceDistance(*surface_ref, mesh, dopt);
  }
  // The voxel front half, computed lazily and shared: one voxelization, one opening per
  // distance, one remesh per setting (guarded: settings may run on several threads).
  mutable std::mutex mutex;
  mutable std::optional<VoxelRemesher> remesher;
  mutable std::map<size_t, std::shared_ptr<const Primitive>> remeshes;
  // The scoring solids and surface samples, built on first use (References()).
  mutable std::once_flag references_once;
  mutable Status references_status;
  // A skinned or morphed, animated original (kScorePoses): its poses, the posed original's solid
  // in each, and its skinned and morphed surfaces to deform the candidates from.
  std::vector<SkinPose> poses;
  std::vector<ScoreReference> posed_references;
  std::unique_ptr<SkinTransfer> skin;

  // The candidate's score against `bind` (its bind-pose solid; the fine or the coarse one), with
  // a skinned original's poses averaged in (posed: against the fine grid's posed solids, so only
  // with the fine reference). `keeps_primitives`: the candidate's primitives are the original's,
  // in order (direct, meshopt), so each is skinned from its own.
  StatusOr<ScoreResult> ScoreCandidate(const ScoreReference& bind, const TriangleMesh& mesh, const std::vector<Primitive>& prims,
                                       bool keeps_primitives, const ScoreOptions& o, bool posed) const {
    ASSIGN_OR_RETURN(ScoreResult r, ScoreAgainst(bind, mesh, o));
    if (!posed || poses.empty()) return r;
    Scene candidate;
    std::vector<int> source;
    for (size_t i = 0; i < prims.size(); ++i) {
      Primitive p;
      p.positions = prims[i].positions;
      p.indices = prims[i].indices;
      candidate.primitives.push_back(std::move(p));
      source.push_back(keeps_primitives ? int(i) : -1);
    }
    SkinTransferOptions to;
    to.threads = 1;
    to.skeleton = false;
    to.morphs = true;  // the poses' morph weights displace the candidate too (nothing without targets)
    skin->Apply(candidate, source, to);
    double sum = r.score;
    for (size_t k = 0; k < poses.size(); ++k) {
      ASSIGN_OR_RETURN(ScoreResult posed_r, ScoreAgainst(posed_references[k], PosedMesh(candidate, poses[k]), o));
      sum += posed_r.score;
    }
    r.score = sum / double(1 + poses.size());
    return r;
  }
};

SweepContext::SweepContext(const Scene& original, const SweepSpecPlain& spec)
    : original_(original), spec_(spec), impl_(std::make_unique<Impl>()) {}
SweepContext::~SweepContext() = default;

StatusOr<std::unique_ptr<SweepContext>> SweepContext::Create(const Scene& original, const SweepSpecPlain& spec) {
  RETURN_IF_ERROR(ValidateSweep(spec));
  std::unique_ptr<SweepContext> ctx(new SweepContext(original, spec));
  SweepPlan& plan = ctx->plan_;
  const size_t n = original.triangle_count();
  if (n == 0) return InvalidArgument("sweep: the asset has no triangles");
  plan.original_triangles = n;
  for (const Primitive& p : original.primitives)
    if (!p.uv0.empty() && p.material >= 0 && p.material < int(original.materials.size()) &&
        original.materials[p.material].base_color.texture >= 0)
      plan.original_textured = true;
  // Targets: the LOD budgets, then the curve; one list for every setting.
  for (size_t i = 0; i < spec.lods.size(); ++i) {
    const LodBudgetSpec& l = spec.lods[i];
    plan.targets.push_back(l.triangles ? std::min(l.triangles, n) : TargetsFromRatios(n, {l.ratio})[0]);
    plan.target_lod.push_back(int(i));
  }
  for (unsigned k = 0; k < spec.curve_points; ++k) {
    const double r = spec.curve_points == 1 ? 1.0 : 0.01 + 0.99 * double(k) / double(spec.curve_points - 1);
    plan.targets.push_back(TargetsFromRatios(n, {r})[0]);
    plan.target_lod.push_back(-1);
  }
  // Settings, voxel ones grouped so the voxelization and openings are shared.
  for (LodMethod m : spec.methods) {
    if (m != LodMethod::kVoxel) {
      plan.settings.push_back({m, 0, 0, 0});
      continue;
    }
    for (double o : spec.open)
      for (double c : spec.close) plan.settings.push_back({m, spec.voxel_grid, o, c});
  }

  Impl& im = *ctx->impl_;
  im.original_mesh = FlattenScene(original);
  im.diagonal = double(original.bounds().diagonal());
  im.so.grid = spec.score_grid;
  im.so.threads = spec.threads;
  im.so_candidate = im.so;
  im.so_candidate.threads = 1;  // candidates are scored in parallel, each on one thread
  im.so_candidate.candidates_without_repeats = true;  // direct and meshopt drop repeats, marching cubes makes none
  if (spec.adaptive) {
    im.coarse = im.so_candidate;
    im.coarse.grid = std::max(16, spec.score_grid / 4);
  }
  return ctx;
}

Status SweepContext::References() const {
  Impl& im = *impl_;
  std::call_once(im.references_once, [&] {
    im.references_status = [&]() -> Status {
      ASSIGN_OR_RETURN(ScoreReference reference, MakeScoreReference(im.original_mesh, im.so));
      im.reference = std::move(reference);
      im.poses = AnimationPoses(original_, kScorePoses);
      for (const SkinPose& pose : im.poses) {
        ASSIGN_OR_RETURN(ScoreReference posed, MakeScoreReference(PosedMesh(original_, pose), im.so));
        im.posed_references.push_back(std::move(posed));
      }
      if (!im.poses.empty()) im.skin = std::make_unique<SkinTransfer>(original_);
      im.surface_ranked =
          SurfaceRanked(spec_.metric, {true, im.reference->filled, im.reference->rays_hit, im.reference->rays_discarded,
                                       im.reference->reversed_copies});
      const bool bounded = std::any_of(spec_.lods.begin(), spec_.lods.end(), [](const LodBudgetSpec& l) { return l.max_distance > 0; });
      if (spec_.surface_samples > 0 || im.surface_ranked || bounded) {
        im.surface_samples = spec_.surface_samples > 0 ? spec_.surface_samples : kDefaultSurfaceSamples;
        SurfaceDistanceOptions dopt;
        dopt.samples = im.surface_samples;
        ASSIGN_OR_RETURN(SurfaceReference r, SurfaceReference::Make(im.original_mesh, dopt));
        im.surface_ref = std::move(r);
      }
      if (spec_.adaptive) {
        ScoreOptions coarse_ref = im.so;
        coarse_ref.grid = im.coarse.grid;
        ASSIGN_OR_RETURN(ScoreReference cr, MakeScoreReference(im.original_mesh, coarse_ref));
        im.coarse_reference = std::move(cr);
      }
      return Status::Ok();
    }().WithContext("scoring the original at " + std::to_string(im.so.grid) + "^3");
  });
  return im.references_status;
}

namespace {

// A setting's candidates at `targets` from one progressive run (voxel front half shared).
struct SettingRun {
  std::vector<Lod> lods;
  bool textured = false;
  std::shared_ptr<const Primitive> remesh;  // the simplifier's input for voxel settings
};

}  // namespace

// -1 when c ranks above b, 1 below, 0 on a tie: by score, or (by_surface) by mean then Hausdorff
// distance, an unmeasured candidate (an empty mesh) last.
static int RankOf(bool by_surface, const SweepCandidate& c, const SweepCandidate& b) {
  if (!by_surface) return c.score > b.score ? -1 : c.score < b.score ? 1 : 0;
  auto key = [](const SweepCandidate& x) {
    return x.mean_distance < 0 ? std::pair(HUGE_VAL, HUGE_VAL) : std::pair(x.mean_distance, x.hausdorff);
  };
  return key(c) < key(b) ? -1 : key(b) < key(c) ? 1 : 0;
}

// A budget is a ceiling: a candidate within it (at most its target's triangles) comes before one
// over it (a method that stops above the target: UV seams, locked vertices, a part's floor), and
// of two over it the one with fewer triangles comes first; otherwise RankOf. One exception, ranked
// by score: a candidate scoring 0 shares not one voxel with the original's solid (a closed box
// flattened to two triangles), so it is no level of detail of it and comes after every candidate
// that keeps something, within the budget or not (the job warns when the pick is over it).
static int RankAtBudget(bool by_surface, const SweepCandidate& c, const SweepCandidate& b) {
  if (!by_surface && (c.score > 0) != (b.score > 0)) return c.score > 0 ? -1 : 1;
  const bool c_over = c.triangles > c.target, b_over = b.triangles > b.target;
  if (c_over != b_over) return c_over ? 1 : -1;
  if (c_over && c.triangles != b.triangles) return c.triangles < b.triangles ? -1 : 1;
  return RankOf(by_surface, c, b);
}

// Defined here (not in Impl) so it can see the spec and the plan.
static StatusOr<SettingRun> MakeLods(const SweepContext& ctx, const SweepContext::Impl& im, size_t si,
                                     const std::vector<size_t>& targets, const SimplifyOptions& simplify,
                                     unsigned threads, std::vector<CollapseRecord>* record) {
  const SweepSetting& set = ctx.plan().settings[si];
  const SweepSpecPlain& spec = ctx.spec();
  SettingRun run;
  SimplifyOptions recorded = simplify;
  recorded.record = record;
  if (set.method == LodMethod::kDirect) {
    ASSIGN_OR_RETURN(run.lods, Simplify(ctx.original().primitives, targets, recorded));
    run.textured = true;
    return run;
  }
  if (set.method == LodMethod::kMeshopt) {
    MeshoptOptions mo;
    mo.lock_border = simplify.lock_border;
    auto lods = MeshoptSimplify(ctx.original().primitives, targets, mo);
    // A mesh meshoptimizer would take quadratic time on: no candidates (the job says why).
    if (!lods.ok() && lods.status().code() == StatusCode::kUnimplemented) return run;
    ASSIGN_OR_RETURN(run.lods, std::move(lods));
    run.textured = true;
    return run;
  }
  {
    std::lock_guard<std::mutex> lock(im.mutex);
    auto it = im.remeshes.find(si);
    if (it == im.remeshes.end()) {
      if (!im.remesher) {
        RemeshOptions ro;
        ro.threads = threads;
        ro.cancelled = spec.cancelled;
        ASSIGN_OR_RETURN(VoxelRemesher v, VoxelRemesher::Create(im.original_mesh, set.voxel_grid, ro));
        im.remesher.emplace(std::move(v));
      }
      ASSIGN_OR_RETURN(TriangleMesh remesh, im.remesher->Remesh(set.open, set.close));
      it = im.remeshes.emplace(si, std::make_shared<const Primitive>(VoxelSimplifierInput(ctx.original(), std::move(remesh), threads))).first;
    }
    run.remesh = it->second;
  }
  if (run.remesh->indices.empty()) return run;  // nothing survives this opening: no candidates
  ASSIGN_OR_RETURN(run.lods, Simplify({*run.remesh}, targets, recorded));
  return run;
}

const TriangleMesh& SweepContext::original_mesh() const { return impl_->original_mesh; }

int SweepContext::coarse_grid() const { return spec_.adaptive ? impl_->coarse.grid : 0; }

StatusOr<std::vector<double>> SweepContext::RankSetting(size_t si, unsigned threads) const {
  if (!spec_.adaptive) return InvalidArgument("sweep: RankSetting needs an adaptive spec");
  if (si >= plan_.settings.size()) return InvalidArgument("sweep: no setting " + std::to_string(si));
  RETURN_IF_ERROR(References());
  SimplifyOptions simplify = spec_.simplify;
  simplify.threads = threads;
  simplify.cancelled = spec_.cancelled;
  const std::vector<size_t> lod_targets(plan_.targets.begin(), plan_.targets.begin() + spec_.lods.size());
  ASSIGN_OR_RETURN(SettingRun run, MakeLods(*this, *impl_, si, lod_targets, simplify, threads, nullptr));
  std::vector<double> sc(spec_.lods.size(), -1);
  const Impl& im = *impl_;
  ParallelFor(run.lods.size(), threads, [&](size_t b, size_t e, unsigned) {
    for (size_t i = b; i < e; ++i) {
      const TriangleMesh mesh = FlattenPrimitives(run.lods[i].primitives);
      if (im.surface_ranked) {
        // Ranked by distance: a rank in (0, 1], higher for closer surfaces (AdaptiveKeep keeps
        // the highest).
        auto d = im.Distance(mesh, 1);
        if (d.ok()) sc[i] = 1 / (1 + d->mean / std::max(im.diagonal, 1e-300));
        continue;
      }
      auto r = ScoreAgainst(*im.coarse_reference, mesh, im.coarse);
      if (r.ok()) sc[i] = r->score;
    }
  });
  return sc;
}

StatusOr<SettingOutcome> SweepContext::RunSetting(size_t si, unsigned threads) const {
  if (si >= plan_.settings.size()) return InvalidArgument("sweep: no setting " + std::to_string(si));
  RETURN_IF_ERROR(References());
  const Impl& im = *impl_;
  const SweepSetting& set = plan_.settings[si];
  const std::vector<size_t>& targets = plan_.targets;
  const size_t budgets = spec_.lods.size();
  SettingOutcome out;
  out.setting = si;
  out.reference = {true, im.reference->filled, im.reference->rays_hit, im.reference->rays_discarded,
                   im.reference->reversed_copies};
  out.best.assign(budgets, -1);
  out.fewest.assign(budgets, -1);
  out.best_prims.resize(budgets);
  out.fewest_prims.resize(budgets);
  if (spec_.cancelled && spec_.cancelled()) return Cancelled("sweep cancelled");

  SimplifyOptions simplify = spec_.simplify;
  simplify.threads = threads;
  simplify.cancelled = spec_.cancelled;
  // The fewest-triangles searches. Ranked by distance, a min_score (a volumetric score) is not
  // applied: a budget with a max_distance is searched by that alone, one without takes its own
  // target's candidate (Finish falls back to it when no fewest-triangles state was offered).
  std::vector<bool> search(budgets, false);
  bool fewest = false;
  for (size_t l = 0; l < budgets; ++l) {
    const LodBudgetSpec& b = spec_.lods[l];
    search[l] = b.selection.value_or(spec_.selection) == SweepSelection::kFewestTriangles && (!im.surface_ranked || b.max_distance > 0);
    fewest |= search[l];
  }

  const auto t0 = std::chrono::steady_clock::now();
  std::vector<CollapseRecord> record;
  const bool bisect = fewest && set.method != LodMethod::kMeshopt;
  // The bisection searches the whole progressive sequence, so its run goes down to 1% (the
  // extra state is not a candidate).
  std::vector<size_t> run_targets = targets;
  if (bisect) run_targets.push_back(std::max<size_t>(4, plan_.original_triangles / 100));
  ASSIGN_OR_RETURN(SettingRun run, MakeLods(*this, im, si, run_targets, simplify, threads, bisect ? &record : nullptr));
  std::vector<Lod>& lods = run.lods;
  out.textured = run.textured;
  if (bisect && !lods.empty()) lods.pop_back();
  if (lods.empty()) return out;

  // Score every candidate of the setting in parallel (each writes its own slot).
  std::vector<StatusOr<ScoreResult>> scores(lods.size(), Status(StatusCode::kInternal, "not scored"));
  std::vector<SurfaceDistance> distances(lods.size());
  std::vector<bool> measured(lods.size(), false);
  ParallelFor(lods.size(), threads, [&](size_t b, size_t e, unsigned) {
    for (size_t i = b; i < e; ++i) {
      const TriangleMesh mesh = FlattenPrimitives(lods[i].primitives);
      scores[i] = im.ScoreCandidate(*im.reference, mesh, lods[i].primitives, run.textured, im.so_candidate, true);
      if (im.surface_ref) {
        auto d = im.Distance(mesh, 1);
        if (d.ok()) distances[i] = *d, measured[i] = true;
      }
    }
  });
  const double per = Seconds(t0) / double(std::max<size_t>(1, lods.size()));
  for (size_t i = 0; i < lods.size(); ++i) {
    if (!scores[i].ok()) return scores[i].status().WithContext(set.Label());
    SweepCandidate c;
    c.setting = si;
    c.target = targets[i];
    c.lod = plan_.target_lod[i];
    c.triangles = lods[i].triangles;
    c.vertices = lods[i].vertices;
    c.score = scores[i]->score;
    c.error = lods[i].error;
    c.seconds = per;
    if (measured[i]) c.hausdorff = distances[i].hausdorff, c.mean_distance = distances[i].mean;
    out.candidates.push_back(c);
    // Every budget's own target is its highest-score contender (also the fallback of a
    // fewest-triangles budget that no state reaches).
    if (c.lod >= 0) {
      out.best[c.lod] = int(out.candidates.size() - 1);
      // Copied when the fewest-triangles pass below may still offer the same state.
      out.best_prims[c.lod] = fewest ? lods[i].primitives : std::move(lods[i].primitives);
    }
  }
  if (!fewest) return out;
  auto offer = [&](size_t l, size_t candidate, std::vector<Primitive> prims) {
    const int b = out.fewest[l];
    const SweepCandidate& c = out.candidates[candidate];
    if (b < 0 || c.triangles < out.candidates[b].triangles ||
        (c.triangles == out.candidates[b].triangles && RankOf(im.surface_ranked, c, out.candidates[b]) < 0)) {
      out.fewest[l] = int(candidate);
      out.fewest_prims[l] = std::move(prims);
    }
  };
  const size_t planned = lods.size();
  for (size_t l = 0; l < budgets; ++l) {
    if (!search[l]) continue;
    const size_t budget = targets[l];
    const double need = im.surface_ranked ? 0.0 : spec_.lods[l].min_score;
    const double max_d = spec_.lods[l].max_distance * im.diagonal;
    // Whether a state reaches the budget's bounds (an unmeasured one never meets a distance bound).
    auto reaches = [&](const SweepCandidate& c) {
      return c.score >= need && (max_d <= 0 || (c.hausdorff >= 0 && c.hausdorff <= max_d));
    };
    if (!bisect) {
      // meshopt is not progressive: its scored candidates are all there is.
      for (size_t i = 0; i < planned; ++i) {
        const SweepCandidate& c = out.candidates[i];
        if (reaches(c) && c.triangles <= budget) offer(l, i, lods[i].primitives);
      }
      continue;
    }
    // Bisection over the progressive sequence: states after m collapses, m from the first
    // within the budget to the last; the score falls as m grows, so find the largest m whose
    // state still reaches the score.
    size_t m_lo = 0;
    while (m_lo < record.size() && record[m_lo].triangles > budget) ++m_lo;
    if (m_lo == record.size()) continue;  // never got under the budget
    ++m_lo;
    const std::vector<Primitive> input = run.remesh ? std::vector<Primitive>{*run.remesh} : original_.primitives;
    std::map<size_t, std::pair<size_t, Lod>> probes;  // m -> (candidate index, state)
    auto probe = [&](size_t m) -> StatusOr<bool> {
      auto it = probes.find(m);
      if (it == probes.end()) {
        ASSIGN_OR_RETURN(Lod lod, ReplayCollapses(input, record, m, simplify));
        const TriangleMesh mesh = FlattenPrimitives(lod.primitives);
        ASSIGN_OR_RETURN(ScoreResult sr, im.ScoreCandidate(*im.reference, mesh, lod.primitives, run.textured, im.so_candidate, true));
        SweepCandidate c;
        if (im.surface_ref) {
          auto d = im.Distance(mesh, threads);
          if (d.ok()) c.hausdorff = d->hausdorff, c.mean_distance = d->mean;
        }
        c.setting = si;
        c.target = lod.triangles;
        c.triangles = lod.triangles;
        c.vertices = lod.vertices;
        c.score = sr.score;
        c.error = lod.error;
        c.probe = true;
        out.candidates.push_back(c);
        it = probes.emplace(m, std::make_pair(out.candidates.size() - 1, std::move(lod))).first;
      }
      return reaches(out.candidates[it->second.first]);
    };
    ASSIGN_OR_RETURN(bool ok_lo, probe(m_lo));
    if (!ok_lo) continue;
    size_t lo = m_lo, hi = record.size();
    ASSIGN_OR_RETURN(bool ok_hi, probe(hi));
    if (ok_hi) {
      lo = hi;
    } else {
      while (hi - lo > 1) {
        const size_t mid = lo + (hi - lo) / 2;
        ASSIGN_OR_RETURN(bool ok, probe(mid));
        (ok ? lo : hi) = mid;
      }
    }
    auto& found = probes.at(lo);
    offer(l, found.first, std::move(found.second.primitives));
  }
  return out;
}

bool SurfaceRanked(SweepMetric metric, const ReferenceStats& reference) {
  if (metric != SweepMetric::kAuto) return metric == SweepMetric::kSurface;
  return reference.known && !ScoreReferenceWarning(reference.filled, reference.rays_hit, reference.rays_discarded).empty();
}

std::vector<bool> AdaptiveKeep(const std::vector<std::vector<double>>& coarse, size_t budgets, unsigned keep) {
  std::vector<bool> run(coarse.size(), false);
  for (size_t l = 0; l < budgets; ++l) {
    std::vector<size_t> order(coarse.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    auto at = [&](size_t s) { return l < coarse[s].size() ? coarse[s][l] : -1.0; };
    std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return at(x) > at(y); });
    for (size_t k = 0; k < std::min<size_t>(keep, order.size()); ++k)
      if (at(order[k]) >= 0) run[order[k]] = true;
  }
  return run;
}

SweepMerger::SweepMerger(const SweepContext& context)
    : context_(context),
      candidates_(context.plan().settings.size()),
      textured_(context.plan().settings.size(), false),
      best_(context.spec().lods.size()),
      fewest_(context.spec().lods.size()) {}

void SweepMerger::Skip(size_t) { skipped_ += context_.plan().targets.size(); }

void SweepMerger::Add(SettingOutcome o) {
  const size_t si = o.setting;
  if (o.reference.known) reference_ = o.reference;
  // Every setting of a job has the same reference, so the ranking is fixed by the first one.
  const bool by_surface = SurfaceRanked(context_.spec().metric, reference_);
  // Total orders (ties: fewer triangles, then the earlier setting), so the winner does not
  // depend on arrival order.
  for (size_t l = 0; l < best_.size(); ++l) {
    if (l < o.best.size() && o.best[l] >= 0) {
      const SweepCandidate& c = o.candidates[o.best[l]];
      const std::optional<Pick>& cur = best_[l];
      const SweepCandidate* b = cur ? &candidates_[cur->setting][cur->index] : nullptr;
      const int r = b ? RankAtBudget(by_surface, c, *b) : -1;
      if (r < 0 || (r == 0 && (c.triangles < b->triangles || (c.triangles == b->triangles && si < cur->setting))))
        best_[l] = Pick{si, size_t(o.best[l]), std::move(o.best_prims[l]), o.textured};
    }
    if (l < o.fewest.size() && o.fewest[l] >= 0) {
      const SweepCandidate& c = o.candidates[o.fewest[l]];
      const std::optional<Pick>& cur = fewest_[l];
      const SweepCandidate* b = cur ? &candidates_[cur->setting][cur->index] : nullptr;
      if (!b || c.triangles < b->triangles ||
          (c.triangles == b->triangles && (RankOf(by_surface, c, *b) < 0 || (RankOf(by_surface, c, *b) == 0 && si < cur->setting))))
        fewest_[l] = Pick{si, size_t(o.fewest[l]), std::move(o.fewest_prims[l]), o.textured};
    }
  }
  // Stored after the comparisons (which read earlier settings' candidates only).
  candidates_[si] = std::move(o.candidates);
  textured_[si] = o.textured;
}

StatusOr<SweepResult> SweepMerger::Finish() {
  const SweepSpecPlain& spec = context_.spec();
  const SweepPlan& plan = context_.plan();
  SweepResult result;
  result.reference = reference_;
  result.surface_ranked = SurfaceRanked(spec.metric, reference_);
  result.original_triangles = plan.original_triangles;
  result.original_textured = plan.original_textured;
  result.settings = plan.settings;
  result.skipped_candidates = skipped_;
  result.coarse_grid = context_.coarse_grid();
  std::vector<size_t> offset(candidates_.size());
  for (size_t si = 0; si < candidates_.size(); ++si) {
    offset[si] = result.candidates.size();
    result.candidates.insert(result.candidates.end(), candidates_[si].begin(), candidates_[si].end());
  }
  auto rule = [&](size_t l) { return spec.lods[l].selection.value_or(spec.selection); };
  auto pick_of = [&](size_t l) -> std::optional<Pick>& {
    return rule(l) == SweepSelection::kFewestTriangles && fewest_[l] ? fewest_[l] : best_[l];
  };
  std::vector<bool> textured(spec.lods.size(), false);
  for (size_t l = 0; l < spec.lods.size(); ++l) {
    if (!pick_of(l)) return InvalidArgument("sweep: no candidate for LOD " + std::to_string(l) + " (every setting came out empty)");
    textured[l] = pick_of(l)->textured;
  }
  const bool bake_all = spec.texture == SweepTexture::kBake;
  bool need_bake = false;
  for (size_t l = 0; l < spec.lods.size(); ++l) need_bake |= bake_all || !textured[l];
  const bool bake = bake_all || (spec.texture == SweepTexture::kAuto && result.original_textured && need_bake);
  // New surfaces that are not baked take the original's materials where they lie on them.
  std::unique_ptr<SurfaceSource> surface;
  if (!bake && need_bake && HasMaterialsToTransfer(context_.original())) {
    ASSIGN_OR_RETURN(surface, SurfaceSource::Build(context_.original()));
  }
  for (size_t l = 0; l < spec.lods.size(); ++l) {
    std::optional<Pick>& pick = pick_of(l);
    Lod lod;
    lod.primitives = std::move(pick->prims);
    result.selected.push_back({l, offset[pick->setting] + pick->index, LodScene(context_.original(), lod, pick->textured, surface.get())});
  }
  if (bake) {
    // One colour grid of the original, baked onto the selected LODs that lost its UVs (voxel),
    // or onto every selected LOD with kBake; direct/meshopt LODs otherwise keep its textures.
    // kBake bakes an untextured original's LODs too: their colours are its material colours, and
    // the normal map brings its shading detail (a sculpt's LODs, normal-mapped).
    ColorGridOptions co;
    co.grid = spec.color_grid;
    co.threads = spec.threads;
    co.cancelled = spec.cancelled;
    ASSIGN_OR_RETURN(ColorGrid grid, BuildColorGrid(context_.original(), co));
    ASSIGN_OR_RETURN(surface, SurfaceSource::Build(context_.original()));  // colours, normals, material maps
    BakeOptions bo;
    bo.normal_map = spec.normal_map;
    bo.surface_colors = !spec.grid_colors;
    bo.texture_size = spec.texture_size;
    bo.threads = spec.threads;
    bo.cancelled = spec.cancelled;
    for (SweepSelected& s : result.selected) {
      if (!bake_all && textured[s.lod]) continue;
      ASSIGN_OR_RETURN(Scene baked, BakeTexture(s.scene, grid, bo, nullptr, surface.get()));  // reads the geometry only
      TransferSkin(s.scene, baked);  // the same influences at the same positions
      s.scene = std::move(baked);
    }
  }
  return result;
}

StatusOr<SweepResult> RunSweep(const Scene& original, const SweepSpecPlain& spec) {
  const auto start = std::chrono::steady_clock::now();
  ASSIGN_OR_RETURN(std::unique_ptr<SweepContext> ctx, SweepContext::Create(original, spec));
  const SweepPlan& plan = ctx->plan();
  const size_t settings = plan.settings.size();
  auto cancelled = [&] { return spec.cancelled && spec.cancelled(); };
  std::vector<bool> run(settings, true);
  if (spec.adaptive) {
    std::vector<std::vector<double>> coarse(settings);
    for (size_t si = 0; si < settings; ++si) {
      if (cancelled()) return Cancelled("sweep cancelled");
      ASSIGN_OR_RETURN(coarse[si], ctx->RankSetting(si, spec.threads));
    }
    run = AdaptiveKeep(coarse, spec.lods.size(), spec.adaptive_keep);
  }
  SweepMerger merger(*ctx);
  for (size_t si = 0; si < settings; ++si) {
    if (cancelled()) return Cancelled("sweep cancelled");
    const std::string label = plan.settings[si].Label();
    if (!run[si]) {
      merger.Skip(si);
      if (spec.progress) spec.progress(si + 1, settings, label + " (skipped)");
      continue;
    }
    ASSIGN_OR_RETURN(SettingOutcome o, ctx->RunSetting(si, spec.threads));
    merger.Add(std::move(o));
    if (spec.progress) spec.progress(si + 1, settings, label);
  }
  ASSIGN_OR_RETURN(SweepResult result, merger.Finish());
  result.seconds = Seconds(start);
  return result;
}

}  // namespace lodsmith
