#include "simplify/meshopt_method.h"

#include <meshoptimizer.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "core/triangle_mesh.h"

namespace lodsmith {
namespace {

// All primitives as one vertex buffer (positions first, as meshoptimizer wants), exact duplicates
// within a primitive welded; material boundaries become seams (equal positions, other vertices).
struct Welded {
  std::vector<Vec3> positions;
  std::vector<uint32_t> indices;
  std::vector<uint32_t> prim, source;  // per vertex: primitive and its vertex there
  std::vector<size_t> prim_begin;     // first welded vertex of each primitive
};

Welded Weld(const std::vector<Primitive>& in) {
  Welded w;
  for (size_t p = 0; p < in.size(); ++p) {
    const Primitive& pr = in[p];
    w.prim_begin.push_back(w.prim.size());
    // Welded on position, UV sets and colour; normals would keep faceted meshes (one normal per
    // corner) from welding at all, so the first vertex's normal stands for its welded group.
    std::vector<meshopt_Stream> streams{{pr.positions.data(), sizeof(Vec3), sizeof(Vec3)}};
    if (!pr.uv0.empty()) streams.push_back({pr.uv0.data(), sizeof(Vec2), sizeof(Vec2)});
    if (!pr.uv1.empty()) streams.push_back({pr.uv1.data(), sizeof(Vec2), sizeof(Vec2)});
    if (!pr.colors.empty()) streams.push_back({pr.colors.data(), sizeof(Vec4), sizeof(Vec4)});
    // And on the tangents' sign (a mirrored chart's own vertices; their directions, like normals,
    // follow the first vertex).
    std::vector<float> sign;
    if (!pr.tangents.empty()) {
      sign.resize(pr.tangents.size());
      for (size_t v = 0; v < sign.size(); ++v) sign[v] = pr.tangents[v][3] < 0 ? -1.f : 1.f;
      streams.push_back({sign.data(), sizeof(float), sizeof(float)});
    }
    // And on what deforms a vertex: coincident vertices that joints or morph targets move apart
    // (closed lips) stay apart, so each LOD vertex keeps its own (skin/skin_transfer.h).
    if (pr.skin >= 0 && pr.joints.size() == pr.positions.size() && pr.weights.size() == pr.positions.size()) {
      streams.push_back({pr.joints.data(), sizeof(Joints), sizeof(Joints)});
      streams.push_back({pr.weights.data(), sizeof(Vec4), sizeof(Vec4)});
    }
    for (const MorphTarget& t : pr.targets)
      if (t.positions.size() == pr.positions.size()) streams.push_back({t.positions.data(), sizeof(Vec3), sizeof(Vec3)});
    std::vector<uint32_t> remap(pr.positions.size());
    const size_t unique = meshopt_generateVertexRemapMulti(remap.data(), pr.indices.data(), pr.indices.size(),
                                                           pr.positions.size(), streams.data(), streams.size());
    const size_t base = w.prim.size();
    w.prim.resize(base + unique);
    w.source.resize(base + unique);
    w.positions.resize(base + unique);
    for (size_t v = 0; v < pr.positions.size(); ++v) {
      if (remap[v] == ~0u) continue;  // unreferenced
      const size_t o = base + remap[v];
      w.prim[o] = uint32_t(p);
      w.source[o] = uint32_t(v);
      w.positions[o] = pr.positions[v];
    }
    for (uint32_t i : pr.indices) w.indices.push_back(uint32_t(base + remap[i]));
  }
  return w;
}

}  // namespace

std::string MeshoptimizerVersion() {
  return std::to_string(MESHOPTIMIZER_VERSION / 1000) + "." + std::to_string(MESHOPTIMIZER_VERSION % 1000 / 10);
}

StatusOr<std::vector<Lod>> MeshoptSimplify(const std::vector<Primitive>& input, const std::vector<size_t>& targets,
                                           const MeshoptOptions& options) {
  if (targets.empty()) return InvalidArgument("no simplification targets");
  for (size_t p = 0; p < input.size(); ++p) {
    if (input[p].indices.size() % 3) return InvalidArgument("primitive " + std::to_string(p) + ": index count not a multiple of 3");
    for (uint32_t i : input[p].indices)
      if (i >= input[p].positions.size()) return OutOfRange("primitive " + std::to_string(p) + ": index out of range");
  }
  Welded w = Weld(input);
  // Repeats of a triangle (the same corners in the same order) in one material go, as direct
  // drops them: a LOD would carry them as triangles of its budget that add nothing.
  if (options.drop_repeats) {
    // Within one material: the same triangle in two materials may be a layer drawn over the other.
    std::vector<uint32_t> material(w.indices.size() / 3);
    for (size_t t = 0; t < material.size(); ++t) material[t] = uint32_t(input[w.prim[w.indices[3 * t]]].material + 1);
    const std::vector<uint32_t> repeats = RepeatedTriangles(w.positions.data(), w.positions.size(), w.indices.data(), w.indices.size(), 1, material.data());
    if (!repeats.empty()) {
      size_t kept = 0, r = 0;
      for (size_t t = 0; 3 * t < w.indices.size(); ++t) {
        if (r < repeats.size() && repeats[r] == t) {
          ++r;
          continue;
        }
        for (int c = 0; c < 3; ++c) w.indices[3 * kept + c] = w.indices[3 * t + c];
        ++kept;
      }
      w.indices.resize(3 * kept);
    }
  }
  // meshoptimizer 0.18 takes time quadratic in a position's triangle count (about 4 ns x d^2: a
  // bicone of 100,000 slices took 41 s): refused past kMeshoptMaxFanWork.
  {
    // One primitive with positions only is welded by position already; otherwise equal positions
    // (across UVs, colours, primitives) are counted together, as meshoptimizer sees them.
    const bool by_position_already = input.size() == 1 && input[0].uv0.empty() && input[0].uv1.empty() && input[0].colors.empty() &&
                                     input[0].tangents.empty() && input[0].skin < 0 && input[0].targets.empty();
    std::vector<uint32_t> ids;
    if (!by_position_already) {
      std::vector<uint32_t> by_position(w.prim.size());
      meshopt_generateVertexRemap(by_position.data(), nullptr, w.prim.size(), w.positions.data()->data(), w.prim.size(), sizeof(Vec3));
      ids.resize(w.indices.size());
      for (size_t c = 0; c < ids.size(); ++c) ids[c] = by_position[w.indices[c]];
    }
    if (HubFanWork(by_position_already ? w.indices : ids, w.prim.size()) > kMeshoptMaxFanWork)
      return Unimplemented(std::string("meshopt: ") + kMeshoptHubReason + " (a huge fan's apex, many triangles on one edge); the direct method handles them");
  }
  std::vector<Vec3> all;
  for (const Primitive& p : input) all.insert(all.end(), p.positions.begin(), p.positions.end());
  const Box box = BoundsOf(all);
  const double extent = box.empty() ? 1.0 : double(box.max_extent());
  std::vector<Lod> out;
  std::vector<uint32_t> dst(w.indices.size());
  for (size_t target : targets) {
    float err = 0;
    // meshopt_simplify asserts (aborts the process) on a target above what it is given, which a
    // target near the input's count is once repeats are dropped (box_longline.obj at 50%).
    auto run = [&](size_t triangles) {
      return meshopt_simplify(dst.data(), w.indices.data(), w.indices.size(), w.positions.data()->data(), w.prim.size(),
                              sizeof(Vec3), std::min(triangles * 3, w.indices.size()), std::numeric_limits<float>::max(),
                              options.lock_border ? meshopt_SimplifyLockBorder : 0, &err);
    };
    size_t n = run(target);
    // meshoptimizer collapses a closed mesh to nothing when asked for a handful of triangles (a
    // 12-triangle box at 1). A LOD without triangles is never what is wanted: ask again for
    // twice as many until something is left (the LOD then stops above its target, as direct's
    // floors do).
    for (size_t ask = target; n == 0 && ask * 3 < w.indices.size();) {
      ask = std::min(std::max<size_t>(2 * ask, 1), w.indices.size() / 3);
      n = run(ask);
    }
    Lod lod;
    lod.target_triangles = target;
    lod.triangles = n / 3;
    lod.error = double(err) * extent;
    lod.primitives.resize(input.size());
    for (size_t p = 0; p < input.size(); ++p) lod.primitives[p].name = input[p].name, lod.primitives[p].material = input[p].material;
    // A triangle belongs to its first corner's primitive; a corner from another primitive (rare,
    // at material boundaries) is copied into it.
    std::vector<uint32_t> slot(w.prim.size(), ~0u);
    for (size_t t = 0; t < n; t += 3) {
      const uint32_t p = w.prim[dst[t]];
      Primitive& o = lod.primitives[p];
      for (int c = 0; c < 3; ++c) {
        const uint32_t v = dst[t + c];
        if (slot[v] == ~0u || w.prim[v] != p) {
          const Primitive& src = input[w.prim[v]];
          const uint32_t s = w.source[v];
          const uint32_t id = uint32_t(o.positions.size());
          o.positions.push_back(src.positions[s]);
          if (!input[p].normals.empty()) o.normals.push_back(src.normals.empty() ? Vec3{0, 0, 1} : src.normals[s]);
          if (!input[p].tangents.empty())
            o.tangents.push_back(src.tangents.empty() ? OrthonormalTangent(o.normals.empty() ? Vec3{0, 0, 1} : o.normals.back(), {0, 0, 0, 1})
                                                      : src.tangents[s]);
          if (!input[p].uv0.empty()) o.uv0.push_back(src.uv0.empty() ? Vec2{0, 0} : src.uv0[s]);
          if (!input[p].uv1.empty()) o.uv1.push_back(src.uv1.empty() ? Vec2{0, 0} : src.uv1[s]);
          if (!input[p].colors.empty()) o.colors.push_back(src.colors.empty() ? Vec4{1, 1, 1, 1} : src.colors[s]);
          if (w.prim[v] != p) {
            o.indices.push_back(id);
            continue;
          }
          slot[v] = id;
        }
        o.indices.push_back(slot[v]);
      }
    }
    for (const Primitive& o : lod.primitives) lod.vertices += o.positions.size();
    out.push_back(std::move(lod));
  }
  return out;
}

}  // namespace lodsmith
