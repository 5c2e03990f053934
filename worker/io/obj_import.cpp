// Wavefront OBJ + MTL import through tinyobjloader. The OBJ text and every MTL it names are read
// through the AssetBundle (tinyobjloader never opens a file itself); map_Kd textures become the
// base color texture. Faces are triangulated, vertices are welded per (position, uv, normal)
// triple, and one primitive is made per material.
#include <tiny_obj_loader.h>

#include <cmath>
#include <map>
#include <sstream>
#include <unordered_map>

#include "io/image_io.h"
#include "io/import.h"
#include "io/material_ranges.h"

namespace lodsmith {
namespace {

struct Corner {
  int v, t, n;
  bool operator==(const Corner& o) const { return v == o.v && t == o.t && n == o.n; }
};
struct CornerHash {
  size_t operator()(const Corner& c) const {
    uint64_t h = uint64_t(uint32_t(c.v)) * 0x9E3779B97F4A7C15ull;
    h ^= (uint64_t(uint32_t(c.t)) + 0x632BE59BD9B4E019ull) * 0xC2B2AE3D27D4EB4Full;
    h ^= (uint64_t(uint32_t(c.n)) + 0x165667B19E3779F9ull) * 0x27D4EB2F165667C5ull;
    return size_t(h ^ (h >> 29));
  }
};

std::vector<std::string> MtlLibs(const std::string& text) {
  std::vector<std::string> libs;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || line.compare(i, 7, "mtllib ") != 0) continue;
    std::string rest = line.substr(i + 7);
    while (!rest.empty() && (rest.back() == '\r' || rest.back() == ' ' || rest.back() == '\t')) rest.pop_back();
    rest.erase(0, rest.find_first_not_of(" \t"));
    if (!rest.empty()) libs.push_back(rest);
  }
  return libs;
}

// tinyobjloader skips faces with fewer than three corners; lodsmith names them as malformed.
Status CheckFaceLines(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || line[i] != 'f' || (i + 1 < line.size() && line[i + 1] != ' ' && line[i + 1] != '\t' && line[i + 1] != '\r'))
      continue;
    std::istringstream tokens(line.substr(i + 1));
    std::string token;
    int corners = 0;
    while (tokens >> token) ++corners;
    if (corners < 3)
      return InvalidArgument("line " + std::to_string(number) + ": face with " + std::to_string(corners) +
                             " vertices (a face needs at least 3)");
  }
  return Status::Ok();
}

std::string ParentOf(const std::string& rel) {
  const size_t slash = rel.rfind('/');
  return slash == std::string::npos ? "" : rel.substr(0, slash + 1);
}

}  // namespace

StatusOr<Scene> ImportObj(const Bytes& bytes, const std::string& name, AssetBundle& bundle, const ImportOptions& options) {
  (void)name;
  if (bytes.empty()) return InvalidArgument("empty OBJ file");
  const std::string text(bytes.begin(), bytes.end());
  if (text.find('\0') != std::string::npos) return InvalidArgument("OBJ file contains NUL bytes (binary or UTF-16 text?)");
  RETURN_IF_ERROR(CheckFaceLines(text));
  Scene scene;
  std::string mtl_text;
  std::string mtl_dir;
  for (const std::string& lib : MtlLibs(text)) {
    auto mtl = bundle.Read(lib);
    if (!mtl.ok()) {
      if (mtl.status().code() == StatusCode::kPermissionDenied) return mtl.status();
      scene.warnings.push_back("material library skipped: " + mtl.status().message());
      continue;
    }
    mtl_text.append(mtl->begin(), mtl->end());
    mtl_text.push_back('\n');
    if (mtl_dir.empty()) mtl_dir = ParentOf(lib);
  }
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = true;
  tinyobj::ObjReader reader;
  bool ok;
  try {
    ok = reader.ParseFromString(text, mtl_text, config);
  } catch (const std::exception& e) {
    return InvalidArgument(std::string("OBJ parse failed: ") + e.what());
  }
  if (!ok) {
    std::string err = reader.Error();
    while (!err.empty() && err.back() == '\n') err.pop_back();
    return InvalidArgument("invalid OBJ: " + (err.empty() ? std::string("parse failed") : err));
  }
  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const auto& materials = reader.GetMaterials();
  const int nv = int(attrib.vertices.size() / 3), nt = int(attrib.texcoords.size() / 2), nn = int(attrib.normals.size() / 3);
  bool has_colors = false;
  for (double c : attrib.colors)
    if (c != 1.0) { has_colors = true; break; }
  if (attrib.colors.size() != attrib.vertices.size()) has_colors = false;

  // Materials and their map_Kd textures.
  std::map<std::string, int> image_by_path;
  for (const auto& m : materials) {
    Material d;
    d.name = m.name;
    const float alpha = m.dissolve;
    d.base_color_factor = {float(m.diffuse[0]), float(m.diffuse[1]), float(m.diffuse[2]), alpha};
    d.metallic_factor = 0.0f;
    d.roughness_factor = 1.0f;
    if (alpha < 1.0f) d.alpha_mode = AlphaMode::kBlend;
    if (!m.diffuse_texname.empty() && options.decode_images) {
      std::string rel = mtl_dir + m.diffuse_texname;
      for (char& c : rel) if (c == '\\') c = '/';
      auto it = image_by_path.find(rel);
      int image = -1;
      if (it != image_by_path.end()) {
        image = it->second;
      } else {
        auto img_bytes = bundle.Read(rel);
        if (!img_bytes.ok()) {
          if (img_bytes.status().code() == StatusCode::kPermissionDenied) return img_bytes.status();
          scene.warnings.push_back("material '" + m.name + "': texture skipped: " + img_bytes.status().message());
        } else {
          auto img = DecodeImage(*img_bytes, rel, options.limits);
          if (img.ok()) {
            image = int(scene.images.size());
            scene.images.push_back(std::move(img).value());
          } else if (img.status().code() == StatusCode::kUnimplemented) {  // a TIFF, PSD, DDS, ...: as if missing
            scene.warnings.push_back("material '" + m.name + "': texture skipped: " + img.status().message());
          } else {
            return img.status().WithContext("material '" + m.name + "'");
          }
        }
        image_by_path[rel] = image;
      }
      if (image >= 0) {
        if (scene.samplers.empty()) scene.samplers.push_back(Sampler{});
        d.base_color.texture = int(scene.textures.size());
        scene.textures.push_back(Texture{image, 0});
        d.base_color_factor = {1, 1, 1, alpha};
      }
    }
    SanitizeMaterialFactors(d, scene.materials.size(), &scene.warnings);  // an MTL's Kd may exceed 1
    scene.materials.push_back(d);
  }

  // tinyobjloader's double build: a far asset's positions are taken relative to its origin
  // before they are rounded to float (Scene::origin).
  scene.origin = SceneOriginOfPoints(attrib.vertices.data(), attrib.vertices.size() / 3);
  const std::array<double, 3>& o = scene.origin;

  // One primitive per material (index materials.size() stands for "no material").
  std::vector<Primitive> prims(materials.size() + 1);
  std::vector<std::unordered_map<Corner, uint32_t, CornerHash>> welds(prims.size());
  std::vector<bool> missing_normal(prims.size(), false), missing_uv(prims.size(), false);
  uint64_t triangles = 0;
  for (const auto& shape : reader.GetShapes()) {
    const auto& mesh = shape.mesh;
    size_t offset = 0;
    for (size_t f = 0; f < mesh.num_face_vertices.size(); ++f) {
      const int fv = mesh.num_face_vertices[f];
      if (offset + fv > mesh.indices.size()) return InvalidArgument("OBJ face list is inconsistent");
      if (fv != 3) { offset += fv; continue; }  // triangulate=true leaves only triangles
      int mat = f < mesh.material_ids.size() ? mesh.material_ids[f] : -1;
      if (mat < 0 || mat >= int(materials.size())) mat = int(materials.size());
      Primitive& p = prims[mat];
      for (int k = 0; k < 3; ++k) {
        const tinyobj::index_t ix = mesh.indices[offset + k];
        if (ix.vertex_index < 0 || ix.vertex_index >= nv)
          return OutOfRange("face " + std::to_string(f) + " of '" + shape.name + "' references vertex " +
                            std::to_string(ix.vertex_index + 1) + " of " + std::to_string(nv));
        if (ix.texcoord_index >= nt || ix.normal_index >= nn)
          return OutOfRange("face " + std::to_string(f) + " of '" + shape.name + "' references a texcoord or normal that does not exist");
        const Corner c{ix.vertex_index, ix.texcoord_index, ix.normal_index};
        auto [it, inserted] = welds[mat].try_emplace(c, uint32_t(p.positions.size()));
        if (inserted) {
          const int v = c.v;
          p.positions.push_back({float(attrib.vertices[3 * v] - o[0]), float(attrib.vertices[3 * v + 1] - o[1]),
                                 float(attrib.vertices[3 * v + 2] - o[2])});
          if (c.n >= 0)
            p.normals.push_back({float(attrib.normals[3 * c.n]), float(attrib.normals[3 * c.n + 1]), float(attrib.normals[3 * c.n + 2])});
          else { p.normals.push_back({0, 0, 0}); missing_normal[mat] = true; }
          if (c.t >= 0) p.uv0.push_back({float(attrib.texcoords[2 * c.t]), 1.0f - float(attrib.texcoords[2 * c.t + 1])});  // as the float build did
          else { p.uv0.push_back({0, 0}); missing_uv[mat] = true; }
          if (has_colors)
            p.colors.push_back({float(attrib.colors[3 * v]), float(attrib.colors[3 * v + 1]), float(attrib.colors[3 * v + 2]), 1.0f});
        }
        p.indices.push_back(it->second);
      }
      offset += 3;
      if (++triangles > options.limits.max_triangles)
        return ResourceExhausted("more than " + std::to_string(options.limits.max_triangles) + " triangles");
    }
  }
  for (size_t m = 0; m < prims.size(); ++m) {
    Primitive& p = prims[m];
    if (p.indices.empty()) continue;
    if (missing_normal[m]) p.normals.clear();
    if (missing_uv[m]) p.uv0.clear();
    // Unit-length normals (OBJ does not promise them).
    for (Vec3& n : p.normals) {
      const float len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
      if (len > 0) n = {n[0] / len, n[1] / len, n[2] / len};
    }
    p.material = m < materials.size() ? int(m) : -1;
    p.name = m < materials.size() ? materials[m].name : "default";
    scene.primitives.push_back(std::move(p));
  }
  if (!reader.Warning().empty()) {
    std::string w = reader.Warning();
    while (!w.empty() && w.back() == '\n') w.pop_back();
    if (w.size() > 500) w = w.substr(0, 500) + "...";
    scene.warnings.push_back("OBJ: " + w);
  }
  RETURN_IF_ERROR(FinalizeScene(scene, options.limits));
  return scene;
}

}  // namespace lodsmith
