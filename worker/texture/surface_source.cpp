#include "texture/surface_source.h"

#include <algorithm>
#include <cmath>

#include "texture/color_grid.h"

namespace lodsmith {
namespace {

P3 Cross(const P3& a, const P3& b) { return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; }
double Dot(const P3& a, const P3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
bool Normalize(P3& v) {
  const double len = std::sqrt(Dot(v, v));
  if (!(len > 1e-30) || !std::isfinite(len)) return false;
  for (double& x : v) x /= len;
  return true;
}

}  // namespace

StatusOr<std::unique_ptr<SurfaceSource>> SurfaceSource::Build(const Scene& original, const SurfaceSourceOptions& options) {
  if (!(options.reach > 0) || !std::isfinite(options.reach)) return InvalidArgument("surface source: the reach must be positive");
  std::unique_ptr<SurfaceSource> s(new SurfaceSource());
  for (const Primitive& p : original.primitives) {
    const size_t nv = p.positions.size();
    Source src;
    src.prim = &p;
    src.smooth = p.normals.size() == nv;
    src.tangents = p.tangents.size() == nv;
    src.base = BaseColorOf(original, p);
    if (src.base.material) {
      auto map = [&](const TextureRef& ref, Source::Map* out) {
        const std::vector<Vec2>& set = ref.uv_set == 1 ? p.uv1 : p.uv0;
        const TextureSource tex = TextureOf(original, ref.texture);
        if (tex.image && set.size() == nv) out->image = tex.image, out->sampler = tex.sampler, out->uvs = &set;
      };
      if (src.smooth) map(src.base.material->normal, &src.normal), src.normal_scale = src.base.material->normal.scale;
      map(src.base.material->metallic_roughness, &src.metallic_roughness);
      map(src.base.material->occlusion, &src.occlusion);
      map(src.base.material->emissive, &src.emissive);
    }
    const uint32_t base = uint32_t(s->mesh_.positions.size());
    s->mesh_.positions.insert(s->mesh_.positions.end(), p.positions.begin(), p.positions.end());
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      if (p.indices[t] >= nv || p.indices[t + 1] >= nv || p.indices[t + 2] >= nv) continue;
      for (int k = 0; k < 3; ++k) s->mesh_.indices.push_back(base + p.indices[t + k]);
      s->source_of_.push_back(uint32_t(s->sources_.size()));
      s->local_.push_back(uint32_t(t));
    }
    s->sources_.push_back(src);
  }
  if (s->mesh_.indices.empty()) return InvalidArgument("surface source: the original has no triangles");
  // The look the primitives with triangles share.
  Look& look = s->look_;
  bool first = true, all_blend = true, masked = false;
  for (size_t i = 0; i < s->sources_.size(); ++i) {
    const Source& src = s->sources_[i];
    if (src.prim->indices.size() < 3) continue;
    const Material* m = src.base.material;
    Pbr pbr;
    if (m) {
      pbr.metallic = m->metallic_factor, pbr.roughness = m->roughness_factor, pbr.emissive = m->emissive_factor;
      look.orm |= src.metallic_roughness.image != nullptr;
      look.occlusion |= src.occlusion.image != nullptr;
      look.emissive |= src.emissive.image != nullptr;
      look.double_sided |= m->double_sided;
      if (m->alpha_mode == AlphaMode::kMask && !masked) masked = true, look.alpha_cutoff = m->alpha_cutoff;
    }
    all_blend &= m && m->alpha_mode == AlphaMode::kBlend;
    // Extensions shared alike, without textures (an extension with a texture somewhere is not).
    std::vector<std::pair<std::string, std::string>> shared;
    if (m)
      for (const auto& e : m->extensions)
        if (std::none_of(m->extension_textures.begin(), m->extension_textures.end(), [&](const auto& t) { return t.extension == e.first; }) &&
            (first || std::find(look.extensions.begin(), look.extensions.end(), e) != look.extensions.end()))
          shared.push_back(e);
    look.extensions = std::move(shared);
    if (first) {
      look.constant = pbr, first = false;
    } else {
      look.orm |= pbr.metallic != look.constant.metallic || pbr.roughness != look.constant.roughness;
      look.emissive |= pbr.emissive != look.constant.emissive;
    }
  }
  look.orm |= look.occlusion;
  look.alpha_mode = masked ? AlphaMode::kMask : all_blend && !first ? AlphaMode::kBlend : AlphaMode::kOpaque;
  const double reach = options.reach * std::max(double(BoundsOf(s->mesh_.positions).diagonal()), 1e-30);
  s->reach_ = reach, s->reach2_ = reach * reach;
  s->along_normal_ = options.along_normal;
  s->grid_ = std::make_unique<TriangleGrid>(s->mesh_);
  return s;
}

SurfaceSource::Point SurfaceSource::Find(const P3& p, const P3& facing) const {
  TriangleGrid::Hit hit;
  P3 dir = facing;
  if (along_normal_ && Normalize(dir)) hit = grid_->Along(p, dir, reach_);
  if (hit.triangle == UINT32_MAX) hit = grid_->NearestFacing(p, facing, reach2_);
  Point at;
  if (hit.triangle != UINT32_MAX) at.triangle = hit.triangle, at.bary = hit.bary;
  return at;
}

std::array<float, 4> SurfaceSource::BaseColor(const Point& at) const {
  const Source& src = sources_[source_of_[at.triangle]];
  return BaseColorAt(src.base, *src.prim, &src.prim->indices[local_[at.triangle]], at.bary.data());
}

int SurfaceSource::MaterialIndex(const Point& at) const { return sources_[source_of_[at.triangle]].prim->material; }

bool SurfaceSource::VertexColor(const Point& at, Vec4* color) const {
  const Primitive& prim = *sources_[source_of_[at.triangle]].prim;
  if (prim.colors.size() != prim.positions.size()) return false;
  const uint32_t* id = &prim.indices[local_[at.triangle]];
  for (int k = 0; k < 4; ++k)
    (*color)[k] = float(at.bary[0] * prim.colors[id[0]][k] + at.bary[1] * prim.colors[id[1]][k] + at.bary[2] * prim.colors[id[2]][k]);
  return true;
}

SurfaceSource::Pbr SurfaceSource::PbrAt(const Point& at) const {
  const Source& src = sources_[source_of_[at.triangle]];
  Pbr pbr;
  const Material* m = src.base.material;
  if (!m) return pbr;
  const Primitive& prim = *src.prim;
  const uint32_t* id = &prim.indices[local_[at.triangle]];
  auto sample = [&](const Source::Map& map, bool srgb) {
    const std::vector<Vec2>& uv = *map.uvs;
    double u = 0, v = 0;
    for (int i = 0; i < 3; ++i) u += at.bary[i] * uv[id[i]][0], v += at.bary[i] * uv[id[i]][1];
    return SampleTexture(*map.image, map.sampler, float(u), float(v), srgb);
  };
  pbr.metallic = m->metallic_factor, pbr.roughness = m->roughness_factor, pbr.emissive = m->emissive_factor;
  pbr.opaque = m->alpha_mode == AlphaMode::kOpaque;
  if (src.metallic_roughness.image) {
    const auto t = sample(src.metallic_roughness, false);
    pbr.roughness *= t[1], pbr.metallic *= t[2];
  }
  if (src.occlusion.image) pbr.occlusion = 1 + m->occlusion.scale * (sample(src.occlusion, false)[0] - 1);
  if (src.emissive.image) {
    const auto t = sample(src.emissive, true);
    for (int k = 0; k < 3; ++k) pbr.emissive[k] *= t[k];
  }
  return pbr;
}

bool SurfaceSource::Normal(const Point& hit, P3* normal) const {
  const Source& src = sources_[source_of_[hit.triangle]];
  const Primitive& prim = *src.prim;
  const uint32_t* id = &prim.indices[local_[hit.triangle]];
  const double w[3] = {hit.bary[0], hit.bary[1], hit.bary[2]};
  const Vec3 &a = prim.positions[id[0]], &b = prim.positions[id[1]], &c = prim.positions[id[2]];
  const P3 e1{double(b[0]) - a[0], double(b[1]) - a[1], double(b[2]) - a[2]}, e2{double(c[0]) - a[0], double(c[1]) - a[1], double(c[2]) - a[2]};
  P3 face = Cross(e1, e2);
  if (!Normalize(face)) return false;
  P3 n = face;
  if (src.smooth) {
    n = {0, 0, 0};
    for (int v = 0; v < 3; ++v)
      for (int k = 0; k < 3; ++k) n[k] += w[v] * prim.normals[id[v]][k];
    if (!Normalize(n)) n = face;
  }
  if (src.normal.image) {
    const std::vector<Vec2>& uv = *src.normal.uvs;
    P3 tan{0, 0, 0};
    double sign = 1;
    if (src.tangents) {
      for (int v = 0; v < 3; ++v)
        for (int k = 0; k < 3; ++k) tan[k] += w[v] * prim.tangents[id[v]][k];
      sign = prim.tangents[id[0]][3] < 0 ? -1 : 1;
    } else {
      // The frame a renderer derives: dP/du, and glTF's v runs down the image while a normal
      // map's +y runs up it, so the bitangent is -dP/dv.
      const double s1 = uv[id[1]][0] - uv[id[0]][0], s2 = uv[id[2]][0] - uv[id[0]][0];
      const double t1 = uv[id[1]][1] - uv[id[0]][1], t2 = uv[id[2]][1] - uv[id[0]][1];
      const double det = s1 * t2 - s2 * t1;
      P3 dv{0, 0, 0};
      if (det != 0)
        for (int k = 0; k < 3; ++k) tan[k] = (t2 * e1[k] - t1 * e2[k]) / det, dv[k] = (s1 * e2[k] - s2 * e1[k]) / det;
      sign = Dot(Cross(face, tan), dv) > 0 ? -1 : 1;
    }
    const double along = Dot(tan, n);
    for (int k = 0; k < 3; ++k) tan[k] -= along * n[k];
    if (Normalize(tan)) {
      P3 bit = Cross(n, tan);
      for (double& x : bit) x *= sign;
      double u = 0, v = 0;
      for (int i = 0; i < 3; ++i) u += w[i] * uv[id[i]][0], v += w[i] * uv[id[i]][1];
      const auto texel = SampleTexture(*src.normal.image, src.normal.sampler, float(u), float(v), false);
      const double x = (2 * texel[0] - 1) * src.normal_scale, y = (2 * texel[1] - 1) * src.normal_scale, z = 2 * texel[2] - 1;
      P3 m{x * tan[0] + y * bit[0] + z * n[0], x * tan[1] + y * bit[1] + z * n[1], x * tan[2] + y * bit[2] + z * n[2]};
      if (Normalize(m)) n = m;
    }
  }
  *normal = n;
  return true;
}

}  // namespace lodsmith
