#include "pipeline/sweep.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <optional>

#include "core/parallel.h"
#include "core/triangle_mesh.h"
#include "metric/surface_distance.h"
#include "simplify/meshopt_method.h"
#include "texture/bake.h"
#include "texture/color_grid.h"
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
  if (spec.texture == SweepTexture::kBake) {
    if (spec.texture_size < 16 || spec.texture_size > 8192) return InvalidArgument("sweep: texture_size " + std::to_string(spec.texture_size) + " is outside 16..8192");
    if (spec.color_grid < 8 || spec.color_grid > 512) return InvalidArgument("sweep: color_grid " + std::to_string(spec.color_grid) + " is outside 8..512");
  }
  return Status();
}

StatusOr<SweepResult> RunSweep(const Scene& original, const SweepSpecPlain& spec) {
  RETURN_IF_ERROR(ValidateSweep(spec));
  const auto start = std::chrono::steady_clock::now();
  SweepResult result;
  const size_t n = original.triangle_count();
  if (n == 0) return InvalidArgument("sweep: the asset has no triangles");
  result.original_triangles = n;
  for (const Primitive& p : original.primitives)
    if (!p.uv0.empty() && p.material >= 0 && p.material < int(original.materials.size()) &&
        original.materials[p.material].base_color.texture >= 0)
      result.original_textured = true;
  auto cancelled = [&] { return spec.cancelled && spec.cancelled(); };

  // Targets: the LOD budgets, then the curve; one list for every setting.
  std::vector<size_t> targets;
  std::vector<int> target_lod;
  for (size_t i = 0; i < spec.lods.size(); ++i) {
    const LodBudgetSpec& l = spec.lods[i];
    targets.push_back(l.triangles ? std::min(l.triangles, n) : TargetsFromRatios(n, {l.ratio})[0]);
    target_lod.push_back(int(i));
  }
  for (unsigned k = 0; k < spec.curve_points; ++k) {
    const double r = spec.curve_points == 1 ? 1.0 : 0.01 + 0.99 * double(k) / double(spec.curve_points - 1);
    targets.push_back(TargetsFromRatios(n, {r})[0]);
    target_lod.push_back(-1);
  }

  // Settings, voxel ones grouped so the voxelization and openings are shared.
  for (LodMethod m : spec.methods) {
    if (m != LodMethod::kVoxel) {
      result.settings.push_back({m, 0, 0, 0});
      continue;
    }
    for (double o : spec.open)
      for (double c : spec.close) result.settings.push_back({m, spec.voxel_grid, o, c});
  }

  const TriangleMesh original_mesh = FlattenScene(original);
  ScoreOptions so;
  so.grid = spec.score_grid;
  so.threads = spec.threads;
  ASSIGN_OR_RETURN(ScoreReference reference, MakeScoreReference(original_mesh, so));
  // The original's side of the surface metric, prepared once for every candidate.
  std::optional<SurfaceReference> surface_ref;
  if (spec.surface_samples > 0) {
    SurfaceDistanceOptions dopt;
    dopt.samples = spec.surface_samples;
    ASSIGN_OR_RETURN(SurfaceReference r, SurfaceReference::Make(original_mesh, dopt));
    surface_ref = std::move(r);
  }
  ScoreOptions so_candidate = so;
  so_candidate.threads = 1;  // candidates are scored in parallel, each on one thread

  SimplifyOptions simplify = spec.simplify;
  if (simplify.threads == 0) simplify.threads = spec.threads;
  simplify.cancelled = spec.cancelled;

  // The voxel front half, computed lazily and shared: one voxelization, one opening per distance.
  std::optional<VoxelRemesher> remesher;

  // Best candidate per LOD budget so far (highest score; ties: fewer triangles, earlier setting).
  std::vector<int> best(spec.lods.size(), -1);
  std::vector<std::vector<Primitive>> best_prims(spec.lods.size());
  std::vector<bool> best_textured(spec.lods.size(), false);

  // A setting's candidates at `tg`, from one progressive run (voxel front half shared and cached).
  std::map<size_t, Primitive> remeshes;
  auto make_lods = [&](size_t si, const std::vector<size_t>& tg, std::vector<Lod>* lods, bool* textured,
                       std::vector<CollapseRecord>* record = nullptr) -> Status {
    const SweepSetting& set = result.settings[si];
    *textured = false;
    SimplifyOptions recorded = simplify;
    recorded.record = record;
    if (set.method == LodMethod::kDirect) {
      ASSIGN_OR_RETURN(*lods, Simplify(original.primitives, tg, recorded));
      *textured = true;
      return Status();
    }
    if (set.method == LodMethod::kMeshopt) {
      ASSIGN_OR_RETURN(*lods, MeshoptSimplify(original.primitives, tg));
      *textured = true;
      return Status();
    }
    if (!remeshes.count(si)) {
      if (!remesher) {
        RemeshOptions ro;
        ro.threads = spec.threads;
        ro.cancelled = spec.cancelled;
        ASSIGN_OR_RETURN(VoxelRemesher v, VoxelRemesher::Create(original_mesh, set.voxel_grid, ro));
        remesher.emplace(std::move(v));
      }
      ASSIGN_OR_RETURN(TriangleMesh remesh, remesher->Remesh(set.open, set.close));
      remeshes.emplace(si, PrimitiveFromMesh(std::move(remesh), "voxel"));
    }
    const Primitive& p = remeshes.at(si);
    lods->clear();
    if (p.indices.empty()) return Status();  // nothing survives this opening: no candidates
    ASSIGN_OR_RETURN(*lods, Simplify({p}, tg, recorded));
    return Status();
  };
  // The input a setting's simplifier ran on (for replaying its record).
  auto simplifier_input = [&](size_t si) -> std::vector<Primitive> {
    if (result.settings[si].method == LodMethod::kVoxel) return {remeshes.at(si)};
    return original.primitives;
  };
  // Each budget's rule: its own, else the spec's.
  auto rule = [&](size_t l) { return spec.lods[l].selection.value_or(spec.selection); };
  bool fewest = false;
  for (size_t l = 0; l < spec.lods.size(); ++l) fewest |= rule(l) == SweepSelection::kFewestTriangles;
  // kFewestTriangles: per budget, the fewest-triangle state found so far that reaches the score.
  std::vector<int> fewest_best(spec.lods.size(), -1);
  std::vector<std::vector<Primitive>> fewest_prims(spec.lods.size());
  std::vector<bool> fewest_textured(spec.lods.size(), false);
  auto offer = [&](size_t l, size_t candidate, std::vector<Primitive> prims, bool textured) {
    const int b = fewest_best[l];
    const SweepCandidate& c = result.candidates[candidate];
    if (b < 0 || c.triangles < result.candidates[b].triangles ||
        (c.triangles == result.candidates[b].triangles && c.score > result.candidates[b].score)) {
      fewest_best[l] = int(candidate);
      fewest_prims[l] = std::move(prims);
      fewest_textured[l] = textured;
    }
  };

  // Adaptive search: a cheap first pass (LOD targets only, coarse scoring grid) ranks the
  // settings per budget; the full pass runs only the best few of each budget.
  std::vector<bool> run_setting(result.settings.size(), true);
  if (spec.adaptive) {
    ScoreOptions coarse = so_candidate;
    coarse.grid = std::max(16, spec.score_grid / 4);
    ScoreOptions coarse_ref = so;
    coarse_ref.grid = coarse.grid;
    ASSIGN_OR_RETURN(ScoreReference coarse_reference, MakeScoreReference(original_mesh, coarse_ref));
    const std::vector<size_t> lod_targets(targets.begin(), targets.begin() + spec.lods.size());
    std::vector<std::vector<double>> coarse_score(spec.lods.size(), std::vector<double>(result.settings.size(), -1));
    for (size_t si = 0; si < result.settings.size(); ++si) {
      if (cancelled()) return Cancelled("sweep cancelled");
      std::vector<Lod> lods;
      bool textured;
      RETURN_IF_ERROR(make_lods(si, lod_targets, &lods, &textured));
      if (lods.empty()) continue;
      std::vector<double> sc(lods.size(), -1);
      ParallelFor(lods.size(), spec.threads, [&](size_t b, size_t e, unsigned) {
        for (size_t i = b; i < e; ++i) {
          auto r = ScoreAgainst(coarse_reference, FlattenPrimitives(lods[i].primitives), coarse);
          if (r.ok()) sc[i] = r->score;
        }
      });
      for (size_t l = 0; l < lods.size(); ++l) coarse_score[l][si] = sc[l];
    }
    run_setting.assign(result.settings.size(), false);
    for (size_t l = 0; l < spec.lods.size(); ++l) {
      std::vector<size_t> order(result.settings.size());
      for (size_t i = 0; i < order.size(); ++i) order[i] = i;
      std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return coarse_score[l][x] > coarse_score[l][y]; });
      for (size_t k = 0; k < std::min<size_t>(spec.adaptive_keep, order.size()); ++k)
        if (coarse_score[l][order[k]] >= 0) run_setting[order[k]] = true;
    }
    for (size_t si = 0; si < result.settings.size(); ++si)
      if (!run_setting[si]) result.skipped_candidates += targets.size();
    result.coarse_grid = coarse.grid;
  }

  for (size_t si = 0; si < result.settings.size(); ++si) {
    if (cancelled()) return Cancelled("sweep cancelled");
    const SweepSetting& set = result.settings[si];
    if (!run_setting[si]) {
      if (spec.progress) spec.progress(si + 1, result.settings.size(), set.Label() + " (skipped)");
      continue;
    }
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Lod> lods;
    bool textured = false;
    std::vector<CollapseRecord> record;
    const bool bisect = fewest && set.method != LodMethod::kMeshopt;
    // The bisection searches the whole progressive sequence, so its run goes down to 1% (the
    // extra state is not a candidate).
    std::vector<size_t> run_targets = targets;
    if (bisect) run_targets.push_back(std::max<size_t>(4, n / 100));
    RETURN_IF_ERROR(make_lods(si, run_targets, &lods, &textured, bisect ? &record : nullptr));
    if (bisect && !lods.empty()) lods.pop_back();
    if (lods.empty()) {
      if (spec.progress) spec.progress(si + 1, result.settings.size(), set.Label());
      continue;
    }
    // Score every candidate of the setting in parallel (each writes its own slot).
    std::vector<StatusOr<ScoreResult>> scores(lods.size(), Status(StatusCode::kInternal, "not scored"));
    std::vector<SurfaceDistance> distances(lods.size());
    std::vector<bool> measured(lods.size(), false);
    ParallelFor(lods.size(), spec.threads, [&](size_t b, size_t e, unsigned) {
      for (size_t i = b; i < e; ++i) {
        const TriangleMesh mesh = FlattenPrimitives(lods[i].primitives);
        scores[i] = ScoreAgainst(reference, mesh, so_candidate);
        if (surface_ref) {
          SurfaceDistanceOptions dopt;
          dopt.samples = spec.surface_samples;
          dopt.threads = 1;
          auto d = MeasureSurfaceDistance(*surface_ref, mesh, dopt);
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
      c.lod = target_lod[i];
      c.triangles = lods[i].triangles;
      c.vertices = lods[i].vertices;
      c.score = scores[i]->score;
      c.error = lods[i].error;
      c.seconds = per;
      if (measured[i]) c.hausdorff = distances[i].hausdorff, c.mean_distance = distances[i].mean;
      result.candidates.push_back(c);
      // The highest score at each budget is tracked for every budget (it is also the fallback of
      // a fewest-triangles budget that no state reaches).
      if (c.lod >= 0) {
        const int b = best[c.lod];
        const SweepCandidate* cur = b >= 0 ? &result.candidates[b] : nullptr;
        if (!cur || c.score > cur->score || (c.score == cur->score && c.triangles < cur->triangles)) {
          best[c.lod] = int(result.candidates.size() - 1);
          best_prims[c.lod] = std::move(lods[i].primitives);
          best_textured[c.lod] = textured;
        }
      }
    }
    if (fewest) {
      const size_t first = result.candidates.size() - lods.size();
      for (size_t l = 0; l < spec.lods.size(); ++l) {
        if (rule(l) != SweepSelection::kFewestTriangles) continue;
        const size_t budget = targets[l];
        const double need = spec.lods[l].min_score;
        if (!bisect) {
          // meshopt is not progressive: its scored candidates are all there is.
          for (size_t i = 0; i < lods.size(); ++i) {
            const SweepCandidate& c = result.candidates[first + i];
            if (c.score >= need && c.triangles <= budget) offer(l, first + i, lods[i].primitives, textured);
          }
          continue;
        }
        // Bisection over the progressive sequence: states after m collapses, m from the first
        // within the budget to the last; the score falls as m grows, so find the largest m
        // whose state still reaches the score.
        size_t m_lo = 0;
        while (m_lo < record.size() && record[m_lo].triangles > budget) ++m_lo;
        if (m_lo == record.size()) continue;  // never got under the budget
        ++m_lo;
        const std::vector<Primitive> input = simplifier_input(si);
        std::map<size_t, std::pair<size_t, Lod>> probes;  // m -> (candidate index, state)
        auto probe = [&](size_t m) -> StatusOr<bool> {
          auto it = probes.find(m);
          if (it == probes.end()) {
            ASSIGN_OR_RETURN(Lod lod, ReplayCollapses(input, record, m, simplify));
            ASSIGN_OR_RETURN(ScoreResult sr, ScoreAgainst(reference, FlattenPrimitives(lod.primitives), so_candidate));
            SweepCandidate c;
            c.setting = si;
            c.target = lod.triangles;
            c.triangles = lod.triangles;
            c.vertices = lod.vertices;
            c.score = sr.score;
            c.error = lod.error;
            c.probe = true;
            result.candidates.push_back(c);
            it = probes.emplace(m, std::make_pair(result.candidates.size() - 1, std::move(lod))).first;
          }
          return result.candidates[it->second.first].score >= need;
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
        offer(l, found.first, std::move(found.second.primitives), textured);
      }
    }
    if (spec.progress) spec.progress(si + 1, result.settings.size(), set.Label());
  }

  // Fewest-triangles budgets that some state reached take it; the others keep the highest score.
  for (size_t l = 0; l < spec.lods.size(); ++l)
    if (rule(l) == SweepSelection::kFewestTriangles && fewest_best[l] >= 0) {
      best[l] = fewest_best[l];
      best_prims[l] = std::move(fewest_prims[l]);
      best_textured[l] = fewest_textured[l];
    }

  for (size_t l = 0; l < spec.lods.size(); ++l) {
    if (best[l] < 0)
      return InvalidArgument("sweep: no candidate for LOD " + std::to_string(l) + " (every setting came out empty)");
    Lod lod;
    lod.primitives = std::move(best_prims[l]);
    result.selected.push_back({l, size_t(best[l]), LodScene(original, lod, best_textured[l])});
  }
  const bool bake_all = spec.texture == SweepTexture::kBake;
  bool need_bake = false;
  for (size_t l = 0; l < result.selected.size(); ++l) need_bake |= bake_all || !best_textured[l];
  if (spec.texture != SweepTexture::kNone && result.original_textured && need_bake) {
    // One colour grid of the original, baked onto the selected LODs that lost its UVs (voxel),
    // or onto every selected LOD with kBake; direct/meshopt LODs otherwise keep its textures.
    ColorGridOptions co;
    co.grid = spec.color_grid;
    co.threads = spec.threads;
    co.cancelled = spec.cancelled;
    ASSIGN_OR_RETURN(ColorGrid grid, BuildColorGrid(original, co));
    BakeOptions bo;
    bo.texture_size = spec.texture_size;
    for (SweepSelected& s : result.selected) {
      if (!bake_all && best_textured[s.lod]) continue;
      ASSIGN_OR_RETURN(s.scene, BakeTexture(s.scene, grid, bo));  // reads the geometry only
    }
  }
  result.seconds = Seconds(start);
  return result;
}

}  // namespace lodsmith
