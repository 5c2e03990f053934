#include "texture/material_transfer.h"

#include <algorithm>
#include <climits>
#include <map>

#include "core/color.h"
#include "core/parallel.h"
#include "texture/color_grid.h"

namespace lodsmith {
namespace {

constexpr int kNone = INT_MIN;  // no material found (yet)

// The mean of a texture's texels as RGBA, read as SampleTexture reads them (grey images are grey
// in RGB; alpha 1 without an alpha channel), colours decoded from sRGB when `srgb`.
std::array<double, 4> TextureMean(const Image& img, bool srgb) {
  const size_t n = size_t(std::max(img.width, 0)) * size_t(std::max(img.height, 0));
  if (n == 0 || img.channels <= 0 || img.pixels.size() < n * img.channels) return {1, 1, 1, 1};
  double lut[256];
  for (int i = 0; i < 256; ++i) lut[i] = srgb ? SrgbToLinear(i / 255.0f) : i / 255.0;
  std::array<double, 4> sum{0, 0, 0, 0};
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = &img.pixels[i * img.channels];
    if (img.channels >= 3) {
      for (int k = 0; k < 3; ++k) sum[k] += lut[p[k]];
      sum[3] += img.channels >= 4 ? p[3] / 255.0 : 1.0;
    } else {
      for (int k = 0; k < 3; ++k) sum[k] += lut[p[0]];
      sum[3] += img.channels == 2 ? p[1] / 255.0 : 1.0;
    }
  }
  for (double& s : sum) s /= double(n);
  return sum;
}

double Area(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double e1[3] = {double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]};
  const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  const double x = e1[1] * e2[2] - e1[2] * e2[1], y = e1[2] * e2[0] - e1[0] * e2[2], z = e1[0] * e2[1] - e1[1] * e2[0];
  return 0.5 * std::sqrt(x * x + y * y + z * z);
}

}  // namespace

bool HasMaterialsToTransfer(const Scene& original) {
  for (const Primitive& p : original.primitives) {
    if (p.material >= 0 && p.material < int(original.materials.size())) return true;
    if (!p.colors.empty() && p.colors.size() == p.positions.size()) return true;
  }
  return false;
}

Material UntexturedMaterial(const Scene& scene, const Material& material) {
  Material out = material;
  auto mean = [&](const TextureRef& ref, bool srgb, std::array<double, 4>* value) {
    const TextureSource t = TextureOf(scene, ref.texture);
    if (!t.image) return false;
    *value = TextureMean(*t.image, srgb);
    return true;
  };
  std::array<double, 4> v;
  if (mean(material.base_color, true, &v)) {
    for (int k = 0; k < 4; ++k) out.base_color_factor[k] = float(out.base_color_factor[k] * v[k]);
    // A cut-out's pattern went with its texture: a cutoff on the mean alpha would drop the part
    // or keep it whole, and a new surface (a voxel remesh fills a leaf canopy) is solid: keep it.
    if (material.alpha_mode == AlphaMode::kMask) out.alpha_mode = AlphaMode::kOpaque;
  }
  if (mean(material.metallic_roughness, false, &v)) {  // glTF: roughness in G, metallic in B
    out.roughness_factor = float(out.roughness_factor * v[1]);
    out.metallic_factor = float(out.metallic_factor * v[2]);
  }
  if (mean(material.emissive, true, &v))
    for (int k = 0; k < 3; ++k) out.emissive_factor[k] = float(out.emissive_factor[k] * v[k]);
  out.base_color = out.metallic_roughness = out.normal = out.occlusion = out.emissive = TextureRef{};
  out.extension_textures.clear();
  return out;
}

void TransferMaterials(const Scene& original, const SurfaceSource& source, const Primitive& surface, Scene& out,
                       const MaterialTransferOptions& options, MaterialTransferStats* stats) {
  const size_t nv = surface.positions.size(), nt = surface.triangle_count();
  const int nm = int(original.materials.size());
  out.origin = original.origin;  // the surface lies on the original, in its frame
  auto in_range = [nm](int m) { return m >= 0 && m < nm ? m : -1; };
  auto corners_ok = [&](size_t t) {
    return surface.indices[3 * t] < nv && surface.indices[3 * t + 1] < nv && surface.indices[3 * t + 2] < nv;
  };

  // Each triangle's material, from the point its centroid finds.
  std::vector<int> mat(nt, kNone);
  ParallelFor(nt, options.threads, [&](size_t b, size_t e, unsigned) {
    for (size_t t = b; t < e; ++t) {
      if (!corners_ok(t)) continue;
      const Vec3 &p0 = surface.positions[surface.indices[3 * t]], &p1 = surface.positions[surface.indices[3 * t + 1]],
                 &p2 = surface.positions[surface.indices[3 * t + 2]];
      P3 c, e1, e2;
      for (int k = 0; k < 3; ++k) {
        c[k] = (double(p0[k]) + p1[k] + p2[k]) / 3;
        e1[k] = double(p1[k]) - p0[k];
        e2[k] = double(p2[k]) - p0[k];
      }
      const P3 n{e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
      const SurfaceSource::Point at = source.Find(c, n);
      if (at.found()) mat[t] = in_range(source.MaterialIndex(at));
    }
  });

  // Triangles across shared vertices (for spreading what was found into what was not).
  std::vector<uint32_t> start(nv + 1, 0), tris;
  for (size_t t = 0; t < nt; ++t)
    if (corners_ok(t))
      for (int k = 0; k < 3; ++k) ++start[surface.indices[3 * t + k] + 1];
  for (size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  tris.resize(start[nv]);
  {
    std::vector<uint32_t> fill(start.begin(), start.end() - 1);
    for (size_t t = 0; t < nt; ++t)
      if (corners_ok(t))
        for (int k = 0; k < 3; ++k) tris[fill[surface.indices[3 * t + k]]++] = uint32_t(t);
  }

  size_t unmatched = 0;
  for (size_t t = 0; t < nt; ++t) unmatched += mat[t] == kNone && corners_ok(t);
  if (unmatched) {
    // Breadth first from the triangles that found their material, in index order.
    std::vector<uint32_t> queue;
    for (size_t t = 0; t < nt; ++t)
      if (mat[t] != kNone) queue.push_back(uint32_t(t));
    std::vector<uint8_t> done(nv, 0);
    for (size_t qi = 0; qi < queue.size(); ++qi) {
      const uint32_t t = queue[qi];
      for (int k = 0; k < 3; ++k) {
        const uint32_t v = surface.indices[3 * t + k];
        if (done[v]) continue;
        done[v] = 1;
        for (uint32_t i = start[v]; i < start[v + 1]; ++i)
          if (mat[tris[i]] == kNone) mat[tris[i]] = mat[t], queue.push_back(tris[i]);
      }
    }
    // Parts that found nothing at all: the material covering most of the original.
    if (std::count(mat.begin(), mat.end(), kNone)) {
      std::map<int, double> area;
      for (const Primitive& p : original.primitives) {
        double& a = area[in_range(p.material)];
        for (size_t i = 0; i + 2 < p.indices.size(); i += 3)
          if (p.indices[i] < p.positions.size() && p.indices[i + 1] < p.positions.size() && p.indices[i + 2] < p.positions.size())
            a += Area(p.positions[p.indices[i]], p.positions[p.indices[i + 1]], p.positions[p.indices[i + 2]]);
      }
      int dominant = -1;
      double most = -1;
      for (const auto& [m, a] : area)
        if (a > most) dominant = m, most = a;
      std::replace(mat.begin(), mat.end(), kNone, dominant);
    }
  }

  // Vertex colours, where the original has any: each vertex's own point, spread likewise.
  bool colors = false;
  if (options.colors)
    for (const Primitive& p : original.primitives) colors |= !p.colors.empty() && p.colors.size() == p.positions.size();
  std::vector<Vec4> color;
  if (colors) {
    color.assign(nv, Vec4{1, 1, 1, 1});
    std::vector<uint8_t> found(nv, 0);
    const bool smooth = surface.normals.size() == nv;
    ParallelFor(nv, options.threads, [&](size_t b, size_t e, unsigned) {
      for (size_t v = b; v < e; ++v) {
        P3 n{0, 0, 0};
        if (smooth) {
          for (int k = 0; k < 3; ++k) n[k] = surface.normals[v][k];
        } else {
          for (uint32_t i = start[v]; i < start[v + 1]; ++i) {
            const uint32_t* id = &surface.indices[3 * tris[i]];
            const Vec3 &a = surface.positions[id[0]], &bb = surface.positions[id[1]], &c = surface.positions[id[2]];
            const double e1[3] = {double(bb[0]) - a[0], double(bb[1]) - a[1], double(bb[2]) - a[2]};
            const double e2[3] = {double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
            n[0] += e1[1] * e2[2] - e1[2] * e2[1], n[1] += e1[2] * e2[0] - e1[0] * e2[2], n[2] += e1[0] * e2[1] - e1[1] * e2[0];
          }
        }
        const P3 p{surface.positions[v][0], surface.positions[v][1], surface.positions[v][2]};
        const SurfaceSource::Point at = source.Find(p, n);
        if (!at.found()) continue;
        found[v] = 1;
        Vec4 c;
        if (source.VertexColor(at, &c)) color[v] = c;
      }
    });
    std::vector<uint32_t> queue;
    for (size_t v = 0; v < nv; ++v)
      if (found[v]) queue.push_back(uint32_t(v));
    for (size_t qi = 0; qi < queue.size(); ++qi) {
      const uint32_t v = queue[qi];
      for (uint32_t i = start[v]; i < start[v + 1]; ++i)
        for (int k = 0; k < 3; ++k) {
          const uint32_t w = surface.indices[3 * tris[i] + k];
          if (!found[w]) found[w] = 1, color[w] = color[v], queue.push_back(w);
        }
    }
  }

  // One primitive per material, in material order (the default material first); materials that
  // come out equal (copies of one material, or ones that differed only in their textures' means
  // being equal) are one.
  std::vector<int> used;
  for (size_t t = 0; t < nt; ++t)
    if (corners_ok(t)) used.push_back(mat[t]);
  std::sort(used.begin(), used.end());
  used.erase(std::unique(used.begin(), used.end()), used.end());
  std::vector<std::pair<int, Material>> untextured;  // the used materials (not the default), in order
  std::map<int, int> same;                            // a used material -> the first used one equal to it
  for (int m : used) {
    if (m < 0) continue;
    Material u = UntexturedMaterial(original, original.materials[m]);
    same[m] = m;
    for (const auto& [first, material] : untextured)
      if (material == u) {
        same[m] = first;
        break;
      }
    untextured.emplace_back(m, std::move(u));
  }
  if (std::any_of(same.begin(), same.end(), [](const auto& kv) { return kv.first != kv.second; })) {
    for (int& m : mat)
      if (m >= 0) m = same[m];
    used.erase(std::remove_if(used.begin(), used.end(), [&](int m) { return m >= 0 && same[m] != m; }), used.end());
  }
  std::vector<uint32_t> remap(nv);
  for (int m : used) {
    Primitive p;
    p.name = surface.name;
    p.skin = surface.skin;
    p.morph_set = surface.morph_set;
    if (m >= 0) {
      for (auto& [index, material] : untextured)
        if (index == m) out.materials.push_back(std::move(material));
      p.material = int(out.materials.size()) - 1;
    }
    std::fill(remap.begin(), remap.end(), UINT32_MAX);
    std::vector<uint32_t> kept;  // surface vertices, in first-use order
    for (size_t t = 0; t < nt; ++t) {
      if (mat[t] != m || !corners_ok(t)) continue;
      for (int k = 0; k < 3; ++k) {
        const uint32_t v = surface.indices[3 * t + k];
        if (remap[v] == UINT32_MAX) remap[v] = uint32_t(kept.size()), kept.push_back(v);
        p.indices.push_back(remap[v]);
      }
    }
    auto copy = [&](const auto& from, auto& to) {
      if (from.size() != nv) return;
      to.reserve(kept.size());
      for (uint32_t v : kept) to.push_back(from[v]);
    };
    copy(surface.positions, p.positions);
    copy(surface.normals, p.normals);
    copy(surface.uv0, p.uv0);
    copy(surface.uv1, p.uv1);
    if (colors) copy(color, p.colors);
    copy(surface.tangents, p.tangents);
    copy(surface.joints, p.joints);
    copy(surface.weights, p.weights);
    for (const MorphTarget& st : surface.targets) {
      MorphTarget mt;
      copy(st.positions, mt.positions);
      copy(st.normals, mt.normals);
      p.targets.push_back(std::move(mt));
    }
    out.primitives.push_back(std::move(p));
  }
  if (stats) {
    stats->materials = used.size();
    stats->unmatched = unmatched;
    stats->colors = colors;
  }
}

}  // namespace lodsmith
