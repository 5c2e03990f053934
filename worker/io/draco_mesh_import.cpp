// PLY through Draco's decoder after a header check (a file cannot declare more elements than it
// can hold), and STL (read here).
#include <draco/io/ply_decoder.h>

#include <cstring>
#include <sstream>

#include "io/import.h"

namespace lodsmith {
namespace {

// PLY header: element counts x properties must fit the file (each property takes at least one
// byte in binary and two characters in ASCII), and the totals must be within the limits.
Status CheckPlyHeader(const Bytes& bytes, const ImportLimits& limits) {
  const size_t head = std::min<size_t>(bytes.size(), 1 << 16);
  const std::string text(reinterpret_cast<const char*>(bytes.data()), head);
  const size_t end = text.find("end_header");
  if (text.rfind("ply", 0) != 0 || end == std::string::npos) return InvalidArgument("not a PLY file (no 'ply' ... 'end_header')");
  std::istringstream in(text.substr(0, end));
  std::string line, element;
  bool ascii = false;
  uint64_t count = 0, props = 0, need = 0, vertices = 0, faces = 0;
  auto close = [&] {
    if (!element.empty()) need += count * std::max<uint64_t>(props, 1);
  };
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      std::string f;
      ls >> f;
      ascii = f == "ascii";
    } else if (word == "element") {
      close();
      std::string c;
      ls >> element >> c;
      if (c.empty() || c.find_first_not_of("0123456789") != std::string::npos || c.size() > 12)
        return InvalidArgument("PLY element '" + element + "' has a bad count '" + c + "'");
      count = std::stoull(c);
      props = 0;
      if (element == "vertex") vertices = count;
      if (element == "face") faces = count;
    } else if (word == "property") {
      ++props;
    }
  }
  close();
  if (vertices > limits.max_vertices) return ResourceExhausted("PLY declares " + std::to_string(vertices) + " vertices (limit " + std::to_string(limits.max_vertices) + ")");
  if (faces > limits.max_triangles) return ResourceExhausted("PLY declares " + std::to_string(faces) + " faces (limit " + std::to_string(limits.max_triangles) + ")");
  if (need * (ascii ? 2 : 1) > bytes.size() - end)
    return InvalidArgument("PLY declares " + std::to_string(need) + " values but the file holds " + std::to_string(bytes.size()) + " bytes (truncated?)");
  return Status();
}

// STL by hand: Draco's STL decoder treats any file not starting with "solid " as binary and
// trusts its triangle count (an ASCII file with a tab after "solid" made it allocate gigabytes).
// Binary: 80-byte header, uint32 count, 50 bytes per triangle. ASCII: "vertex x y z" lines.
StatusOr<Primitive> ParseStl(const Bytes& bytes, const ImportLimits& limits) {
  Primitive p;
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  const bool ascii = text.rfind("solid", 0) == 0 && text.substr(0, 1024).find("facet") != std::string_view::npos;
  if (!ascii) {
    if (bytes.size() < 84) return InvalidArgument("truncated binary STL (" + std::to_string(bytes.size()) + " bytes)");
    uint32_t n;
    std::memcpy(&n, bytes.data() + 80, 4);
    if (n > limits.max_triangles) return ResourceExhausted("STL declares " + std::to_string(n) + " triangles (limit " + std::to_string(limits.max_triangles) + ")");
    if (84 + uint64_t(n) * 50 > bytes.size())
      return InvalidArgument("binary STL declares " + std::to_string(n) + " triangles but holds " + std::to_string((bytes.size() - 84) / 50) + " (truncated?)");
    p.positions.resize(size_t(n) * 3);
    for (uint32_t t = 0; t < n; ++t)
      for (int c = 0; c < 3; ++c) std::memcpy(p.positions[3 * t + c].data(), bytes.data() + 84 + 50 * size_t(t) + 12 + 12 * c, 12);
  } else {
    std::istringstream in{std::string(text)};
    std::string word;
    while (in >> word) {
      if (word != "vertex") continue;
      Vec3 v;
      if (!(in >> v[0] >> v[1] >> v[2])) return InvalidArgument("ASCII STL: bad vertex after " + std::to_string(p.positions.size()) + " vertices");
      p.positions.push_back(v);
      if (p.positions.size() > 3 * limits.max_triangles) return ResourceExhausted("STL has too many triangles");
    }
    if (p.positions.size() % 3) return InvalidArgument("ASCII STL: vertex count " + std::to_string(p.positions.size()) + " is not a multiple of 3");
  }
  p.indices.resize(p.positions.size());
  for (size_t i = 0; i < p.indices.size(); ++i) p.indices[i] = uint32_t(i);
  return p;
}

StatusOr<Primitive> FromDraco(const draco::Mesh& mesh) {
  Primitive p;
  const draco::PointAttribute* pos = mesh.GetNamedAttribute(draco::GeometryAttribute::POSITION);
  if (!pos || pos->num_components() < 3) return InvalidArgument("mesh has no 3D positions");
  const draco::PointAttribute* nrm = mesh.GetNamedAttribute(draco::GeometryAttribute::NORMAL);
  const draco::PointAttribute* col = mesh.GetNamedAttribute(draco::GeometryAttribute::COLOR);
  const draco::PointAttribute* tex = mesh.GetNamedAttribute(draco::GeometryAttribute::TEX_COORD);
  if (nrm && nrm->num_components() != 3) nrm = nullptr;
  if (tex && tex->num_components() != 2) tex = nullptr;
  const uint32_t n = mesh.num_points();
  p.positions.resize(n);
  if (nrm) p.normals.resize(n);
  if (tex) p.uv0.resize(n);
  if (col) p.colors.resize(n);
  for (draco::PointIndex i(0); i < n; ++i) {
    float v[4] = {0, 0, 0, 1};
    pos->ConvertValue<float>(pos->mapped_index(i), 3, v);
    p.positions[i.value()] = {v[0], v[1], v[2]};
    if (nrm) {
      nrm->ConvertValue<float>(nrm->mapped_index(i), 3, v);
      p.normals[i.value()] = {v[0], v[1], v[2]};
    }
    if (tex) {
      tex->ConvertValue<float>(tex->mapped_index(i), 2, v);
      p.uv0[i.value()] = {v[0], 1.0f - v[1]};  // PLY/OBJ convention: origin bottom-left
    }
    if (col) {
      float c[4] = {1, 1, 1, 1};
      const int k = std::min<int>(col->num_components(), 4);
      col->ConvertValue<float>(col->mapped_index(i), int8_t(k), c);
      // Integer colours arrive normalized; PLY colours are sRGB, glTF COLOR_0 is linear.
      for (int j = 0; j < 3; ++j) c[j] = c[j] <= 0.04045f ? c[j] / 12.92f : std::pow((c[j] + 0.055f) / 1.055f, 2.4f);
      p.colors[i.value()] = {c[0], c[1], c[2], k == 4 ? c[3] : 1.0f};
    }
  }
  p.indices.reserve(size_t(mesh.num_faces()) * 3);
  for (draco::FaceIndex f(0); f < mesh.num_faces(); ++f)
    for (int c = 0; c < 3; ++c) p.indices.push_back(mesh.face(f)[c].value());
  return p;
}

StatusOr<Scene> SceneOfPrimitive(StatusOr<Primitive> prim, const std::string& name, const ImportLimits& limits) {
  if (!prim.ok()) return prim.status();
  if (prim->indices.empty()) return InvalidArgument("no triangles (points-only files are not meshes)");
  Scene scene;
  prim->name = name;
  scene.primitives.push_back(std::move(*prim));
  RETURN_IF_ERROR(FinalizeScene(scene, limits));
  return scene;
}

}  // namespace

StatusOr<Scene> ImportPly(const Bytes& bytes, const std::string& name, const ImportOptions& options) {
  RETURN_IF_ERROR(CheckPlyHeader(bytes, options.limits));
  draco::DecoderBuffer buffer;
  buffer.Init(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  draco::Mesh mesh;
  draco::PlyDecoder decoder;
  const draco::Status s = decoder.DecodeFromBuffer(&buffer, &mesh);
  if (!s.ok()) return InvalidArgument(std::string("PLY: ") + s.error_msg());
  return SceneOfPrimitive(FromDraco(mesh), name, options.limits);
}

StatusOr<Scene> ImportStl(const Bytes& bytes, const std::string& name, const ImportOptions& options) {
  return SceneOfPrimitive(ParseStl(bytes, options.limits), name, options.limits);
}

}  // namespace lodsmith
