#include "io/import.h"

#include "io/assimp_import.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <map>
#include <set>

#include "core/triangle_mesh.h"

namespace lodsmith {

StatusOr<Scene> ImportScene(const std::filesystem::path& path, const ImportOptions& options) {
  auto bytes = ReadFileCapped(path, options.limits.max_file_bytes);
  if (!bytes.ok()) return bytes.status();
  return ImportScene(path, *bytes, options);
}

StatusOr<Scene> ImportScene(const std::filesystem::path& path, const Bytes& file, const ImportOptions& options) {
  const std::string name = path.filename().string();
  if (file.size() > options.limits.max_file_bytes) return ResourceExhausted(name + ": over the file size limit");
  AssetBundle bundle(path.has_parent_path() ? path.parent_path() : std::filesystem::path("."),
                     options.limits);
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  const Bytes& b = file;
  const bool glb_magic = b.size() >= 4 && std::memcmp(b.data(), "glTF", 4) == 0;
  StatusOr<Scene> scene = Status(StatusCode::kUnimplemented, "");
  if (glb_magic || ext == ".glb" || ext == ".gltf") {
    scene = ImportGltf(b, name, bundle, options);
  } else if (ext == ".obj") {
    scene = ImportObj(b, name, bundle, options);
  } else if (ext == ".ply") {
    scene = ImportPly(b, name, options);
  } else if (ext == ".stl") {
    scene = ImportStl(b, name, options);
  } else if (IsAssimpFormat(ext)) {
    scene = ImportAssimp(b, name, bundle.root(), options);
  } else {
    return Unimplemented(name + ": unsupported format '" + ext + "' (lodsmith reads .glb, .gltf, .obj, .ply, .stl and, " +
                         "through assimp, " + AssimpFormatList() + ")");
  }
  if (!scene.ok()) return scene.status().WithContext(name);
  return scene;
}

// Replaces zero-length or non-finite normals by the area-weighted normal of the vertex's
// triangles (glTF requires unit normals; OBJ exporters often write zeros).
void RepairNormals(Primitive& p) {
  if (p.normals.empty()) return;
  std::vector<size_t> bad;
  for (size_t v = 0; v < p.normals.size(); ++v) {
    const Vec3& n = p.normals[v];
    const float len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
    if (!std::isfinite(len2) || len2 < 1e-12f) bad.push_back(v);
  }
  if (bad.empty()) return;
  std::vector<Vec3> acc(p.positions.size(), Vec3{0, 0, 0});
  for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
    const uint32_t i0 = p.indices[t], i1 = p.indices[t + 1], i2 = p.indices[t + 2];
    if (i0 >= acc.size() || i1 >= acc.size() || i2 >= acc.size()) continue;  // reported below
    const Vec3 &a = p.positions[i0], &b = p.positions[i1], &c = p.positions[i2];
    const float e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const Vec3 n = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    for (uint32_t i : {i0, i1, i2})
      for (int k = 0; k < 3; ++k) acc[i][k] += n[k];
  }
  for (size_t v : bad) {
    const Vec3& n = acc[v];
    const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    p.normals[v] = len > 0 && std::isfinite(len) ? Vec3{n[0] / len, n[1] / len, n[2] / len} : Vec3{0, 0, 1};
  }
}

// Removes the named KHR_materials_* extensions, with their textures, from a material.
static void DropExtensions(Material& m, const std::set<std::string>& gone) {
  std::erase_if(m.extensions, [&](const auto& e) { return gone.count(e.first) > 0; });
  std::erase_if(m.extension_textures, [&](const Material::ExtensionTexture& t) { return gone.count(t.extension) > 0; });
}

Status FinalizeScene(Scene& scene, const ImportLimits& limits) {
  // Names and notes from the file reach JSON, glTF and protobuf strings: UTF-8 only.
  for (Primitive& p : scene.primitives) p.name = ValidUtf8(std::move(p.name));
  for (Material& m : scene.materials) m.name = ValidUtf8(std::move(m.name));
  for (Image& i : scene.images) i.name = ValidUtf8(std::move(i.name));
  for (std::string& w : scene.warnings) w = ValidUtf8(std::move(w));
  for (Node& n : scene.nodes) n.name = ValidUtf8(std::move(n.name));
  for (Skin& s : scene.skins) s.name = ValidUtf8(std::move(s.name));
  for (Animation& a : scene.animations) a.name = ValidUtf8(std::move(a.name));
  for (MorphSet& m : scene.morph_sets) {
    m.name = ValidUtf8(std::move(m.name));
    for (std::string& t : m.target_names) t = ValidUtf8(std::move(t));
    if (!m.target_names.empty() && m.target_names.size() != m.weights.size())
      return Internal("morph set '" + m.name + "': one name per target expected");
  }
  for (size_t i = 0; i < scene.nodes.size(); ++i)
    if (scene.nodes[i].parent >= int(i)) return Internal("node " + std::to_string(i) + " comes before its parent");
  for (const Skin& s : scene.skins) {
    if (s.joints.empty() || s.joints.size() != s.inverse_bind.size() || s.joints.size() > 65536)
      return Internal("skin '" + s.name + "': joints and inverse bind matrices do not match");
    for (int j : s.joints)
      if (j < 0 || j >= int(scene.nodes.size())) return Internal("skin '" + s.name + "': a joint is not a node");
  }
  uint64_t triangles = 0, vertices = 0, degenerate = 0;
  for (size_t pi = 0; pi < scene.primitives.size(); ++pi) {
    Primitive& p = scene.primitives[pi];
    const std::string where = "primitive " + std::to_string(pi) + (p.name.empty() ? "" : " ('" + p.name + "')");
    const size_t n = p.positions.size();
    if (!p.normals.empty() && p.normals.size() != n) return Internal(where + ": normal count mismatch");
    if (!p.uv0.empty() && p.uv0.size() != n) return Internal(where + ": uv count mismatch");
    if (!p.uv1.empty() && p.uv1.size() != n) return Internal(where + ": uv1 count mismatch");
    if (!p.colors.empty() && p.colors.size() != n) return Internal(where + ": color count mismatch");
    if (!p.tangents.empty() && p.tangents.size() != n) return Internal(where + ": tangent count mismatch");
    if (p.skin >= int(scene.skins.size()) || (p.skin >= 0 && (p.joints.size() != n || p.weights.size() != n)) ||
        (p.skin < 0 && (!p.joints.empty() || !p.weights.empty())))
      return Internal(where + ": skin data mismatch");
    if (p.morph_set >= int(scene.morph_sets.size()) || (p.morph_set < 0 && !p.targets.empty()) ||
        (p.morph_set >= 0 && p.targets.size() != scene.morph_sets[size_t(p.morph_set)].weights.size()))
      return Internal(where + ": morph target data mismatch");
    for (const MorphTarget& t : p.targets)
      if (t.positions.size() != n || (!t.normals.empty() && t.normals.size() != n))
        return Internal(where + ": a morph target's displacements do not match its vertices");
    if (p.skin >= 0)
      for (const Joints& j : p.joints)
        for (uint16_t k : j)
          if (k >= scene.skins[p.skin].joints.size()) return Internal(where + ": a joint index is out of range");
    if (p.indices.size() % 3 != 0) return InvalidArgument(where + ": index count is not a multiple of 3");
    for (size_t v = 0; v < n; ++v) {
      const Vec3& q = p.positions[v];
      if (!std::isfinite(q[0]) || !std::isfinite(q[1]) || !std::isfinite(q[2]))
        return InvalidArgument(where + ": vertex " + std::to_string(v) + " has a non-finite position (NaN or Inf)");
    }
    RepairNormals(p);
    if (p.normals.empty()) p.tangents.clear();
    for (size_t v = 0; v < p.tangents.size(); ++v) p.tangents[v] = OrthonormalTangent(p.normals[v], p.tangents[v]);
    for (auto* uv : {&p.uv0, &p.uv1})
      for (Vec2& t : *uv)
        if (!std::isfinite(t[0]) || !std::isfinite(t[1])) t = {0, 0};
    // Triangles that repeat an index carry no area; they are kept (a converter must not lose
    // triangles) and counted, and the algorithms that need clean input skip them.
    for (size_t t = 0; t < p.indices.size(); t += 3) {
      const uint32_t a = p.indices[t], b = p.indices[t + 1], c = p.indices[t + 2];
      if (a >= n || b >= n || c >= n)
        return OutOfRange(where + ": triangle " + std::to_string(t / 3) + " references vertex " +
                          std::to_string(std::max({a, b, c})) + " but there are only " + std::to_string(n));
      if (a == b || b == c || a == c) ++degenerate;
    }
    triangles += p.triangle_count();
    vertices += n;
    if (triangles > limits.max_triangles)
      return ResourceExhausted("more than " + std::to_string(limits.max_triangles) + " triangles");
    if (vertices > limits.max_vertices)
      return ResourceExhausted("more than " + std::to_string(limits.max_vertices) + " vertices");
    if (p.material >= int(scene.materials.size())) return Internal(where + ": material index out of range");
  }
  // An asset whose every triangle repeats an index has no surface to simplify, score or write.
  if (degenerate && degenerate == triangles)
    return InvalidArgument("the asset contains no triangles with area: all " + std::to_string(degenerate) +
                           " repeat a vertex index (degenerate)");
  if (degenerate) scene.warnings.push_back(std::to_string(degenerate) + " degenerate triangles (repeated vertex indices)");
  // Repeats of a triangle anywhere in the scene (the same corners in the same order) are kept
  // too, and named: the voxelizer counts one of each, the simplifiers keep one of each in one
  // material (RepeatedTriangles).
  if (const size_t repeats = RepeatedTriangles(FlattenScene(scene)).size())
    scene.warnings.push_back(std::to_string(repeats) + " triangles repeat another one (the same corners in the same order: a triangle " +
                             "listed twice, or a mesh placed twice at one spot); scores count one of each, and LODs keep one of each " +
                             "in one material");
  // A textured material on a primitive without the UV set a texture reads cannot be written as
  // valid glTF: that primitive gets a copy of the material without those textures (one copy per
  // material and missing set). A second set without a first becomes no set (glTF numbers its
  // sets from 0).
  auto texture_refs = [](Material& m) {
    return std::array<TextureRef*, 5>{&m.base_color, &m.metallic_roughness, &m.normal, &m.occlusion, &m.emissive};
  };
  std::map<std::pair<int, int>, int> stripped;
  for (Primitive& p : scene.primitives) {
    if (p.uv0.empty()) p.uv1.clear();
    if (p.material < 0 || p.indices.empty()) continue;
    const bool missing[2] = {p.uv0.empty(), p.uv1.empty()};
    const int mask = int(missing[0]) | int(missing[1]) << 1;
    if (mask == 0) continue;
    Material& m = scene.materials[p.material];
    const auto refs = texture_refs(m);
    auto lost = [&](const TextureRef* r) { return r->texture >= 0 && missing[r->uv_set != 0]; };
    const bool ext_lost = std::any_of(m.extension_textures.begin(), m.extension_textures.end(),
                                      [&](const Material::ExtensionTexture& t) { return lost(&t.ref); });
    if (std::none_of(refs.begin(), refs.end(), lost) && !ext_lost) continue;
    auto [it, fresh] = stripped.emplace(std::make_pair(p.material, mask), int(scene.materials.size()));
    if (fresh) {
      Material copy = m;
      for (TextureRef* r : texture_refs(copy))
        if (lost(r)) r->texture = -1;
      // An extension with a lost texture goes whole (a clearcoat without its map is not the same
      // clearcoat).
      std::set<std::string> gone;
      for (const Material::ExtensionTexture& t : copy.extension_textures)
        if (lost(&t.ref)) gone.insert(t.extension);
      DropExtensions(copy, gone);
      const bool all = std::none_of(refs.begin(), refs.end(), [&](const TextureRef* r) { return r->texture >= 0 && !lost(r); }) &&
                       std::none_of(m.extension_textures.begin(), m.extension_textures.end(),
                                    [&](const Material::ExtensionTexture& t) { return !lost(&t.ref); });
      copy.name += all ? " (untextured)" : " (without TEXCOORD_1 textures)";
      scene.warnings.push_back("material " + std::to_string(p.material) + " ('" + m.name + "') is textured but primitive '" +
                               p.name + "' has no " + (missing[0] ? "TEXCOORD_0" : "second UV set") + " for " +
                               (all ? "it: its textures are" : "some of its textures: those are") + " dropped there");
      scene.materials.push_back(std::move(copy));
    }
    p.material = it->second;
  }
  // The normal texture of an extension (a clearcoat's) needs a tangent space: TANGENT, or one a
  // renderer derives from the material's own normal map. A primitive with neither cannot use it
  // (gltf-validator's MESH_PRIMITIVE_NO_TANGENT_SPACE error), so there its material goes without
  // that extension (one copy per material, named).
  std::map<int, int> untangented;
  for (Primitive& p : scene.primitives) {
    if (p.material < 0 || !p.tangents.empty() || p.indices.empty() || scene.materials[p.material].normal.texture >= 0) continue;
    std::set<std::string> gone;
    for (const Material::ExtensionTexture& t : scene.materials[p.material].extension_textures)
      if (t.normal_map()) gone.insert(t.extension);
    if (gone.empty()) continue;
    auto [it, fresh] = untangented.emplace(p.material, int(scene.materials.size()));
    if (fresh) {
      Material copy = scene.materials[p.material];
      DropExtensions(copy, gone);
      std::string names;
      for (const std::string& g : gone) names += (names.empty() ? "" : ", ") + g;
      scene.warnings.push_back("material " + std::to_string(p.material) + " ('" + copy.name + "'): " + names + " is dropped on primitive '" +
                               p.name + "' (and any other without TANGENT): its normal texture needs a tangent space, which neither " +
                               "TANGENT nor a normal texture of the material gives");
      copy.name += " (without " + names + ")";
      scene.materials.push_back(std::move(copy));
    }
    p.material = it->second;
  }
  // Primitives without triangles are removed.
  std::erase_if(scene.primitives, [](const Primitive& p) { return p.indices.empty(); });
  if (scene.primitives.empty()) {
    // The warnings say why (points or lines, no POSITION, ...): they are lost with the scene.
    std::string why;
    for (size_t i = 0; i < scene.warnings.size() && i < 3; ++i) why += (i ? "; " : " (") + scene.warnings[i];
    if (scene.warnings.size() > 3) why += "; " + std::to_string(scene.warnings.size() - 3) + " more";
    return InvalidArgument("the asset contains no triangles" + why + (why.empty() ? "" : ")"));
  }
  return Status::Ok();
}

}  // namespace lodsmith
