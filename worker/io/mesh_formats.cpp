// PLY and STL, read here with every count and index checked. Draco's readers were the first
// choice, but both trust their input: its STL reader treats an ASCII file with a tab after
// "solid" as binary and allocates its bogus triangle count (sphereWithHole.stl was OOM-killed),
// and its PLY reader crashes on out-of-range binary face indices and repeated elements
// (fuzz_ply). The formats are small; owning them is cheaper than guarding someone else's.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <iomanip>
#include <sstream>
#include <string_view>

#include "core/color.h"
#include "io/import.h"

namespace lodsmith {
namespace {

// --- PLY ----------------------------------------------------------------------------------------

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

bool ParsePlyType(const std::string& t, PlyType* out) {
  static const std::pair<const char*, PlyType> kTypes[] = {
      {"char", PlyType::kI8},    {"int8", PlyType::kI8},     {"uchar", PlyType::kU8},   {"uint8", PlyType::kU8},
      {"short", PlyType::kI16},  {"int16", PlyType::kI16},   {"ushort", PlyType::kU16}, {"uint16", PlyType::kU16},
      {"int", PlyType::kI32},    {"int32", PlyType::kI32},   {"uint", PlyType::kU32},   {"uint32", PlyType::kU32},
      {"float", PlyType::kF32},  {"float32", PlyType::kF32}, {"double", PlyType::kF64}, {"float64", PlyType::kF64}};
  for (const auto& [name, type] : kTypes)
    if (t == name) return *out = type, true;
  return false;
}

int PlySize(PlyType t) {
  switch (t) {
    case PlyType::kI8: case PlyType::kU8: return 1;
    case PlyType::kI16: case PlyType::kU16: return 2;
    case PlyType::kI32: case PlyType::kU32: case PlyType::kF32: return 4;
    case PlyType::kF64: return 8;
  }
  return 1;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kF32;
  bool list = false;
  PlyType count_type = PlyType::kU8;
};

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<PlyProperty> props;
};

// Reads values one at a time from the body, ASCII or binary, never past its end.
class PlyReader {
 public:
  PlyReader(std::string_view body, bool ascii, bool big_endian) : body_(body), ascii_(ascii), big_(big_endian) {}

  bool Read(PlyType t, double* out) {
    if (ascii_) {
      while (pos_ < body_.size() && std::isspace(static_cast<unsigned char>(body_[pos_]))) ++pos_;
      size_t end = pos_;
      while (end < body_.size() && !std::isspace(static_cast<unsigned char>(body_[end]))) ++end;
      if (end == pos_ || end - pos_ > 64) return false;
      const std::string token(body_.substr(pos_, end - pos_));
      pos_ = end;
      char* stop = nullptr;
      *out = std::strtod(token.c_str(), &stop);
      return stop && *stop == '\0';
    }
    const int n = PlySize(t);
    if (body_.size() - pos_ < size_t(n)) return false;
    uint8_t b[8];
    std::memcpy(b, body_.data() + pos_, n);
    pos_ += n;
    if (big_) std::reverse(b, b + n);
    switch (t) {
      case PlyType::kI8: *out = int8_t(b[0]); break;
      case PlyType::kU8: *out = b[0]; break;
      case PlyType::kI16: { int16_t v; std::memcpy(&v, b, 2); *out = v; break; }
      case PlyType::kU16: { uint16_t v; std::memcpy(&v, b, 2); *out = v; break; }
      case PlyType::kI32: { int32_t v; std::memcpy(&v, b, 4); *out = v; break; }
      case PlyType::kU32: { uint32_t v; std::memcpy(&v, b, 4); *out = v; break; }
      case PlyType::kF32: { float v; std::memcpy(&v, b, 4); *out = v; break; }
      case PlyType::kF64: { double v; std::memcpy(&v, b, 8); *out = v; break; }
    }
    return true;
  }
  size_t remaining() const { return body_.size() - pos_; }

 private:
  std::string_view body_;
  size_t pos_ = 0;
  bool ascii_, big_;
};

// The positions of `xyz` (x, y, z interleaved, as read) relative to their SceneOrigin, which
// `origin` receives: a far asset's detail survives the rounding to float.
void PlacePositions(const std::vector<double>& xyz, Primitive& p, std::array<double, 3>* origin) {
  *origin = SceneOriginOfPoints(xyz.data(), xyz.size() / 3);
  const std::array<double, 3>& o = *origin;
  p.positions.resize(xyz.size() / 3);
  for (size_t i = 0; i < p.positions.size(); ++i)
    for (int k = 0; k < 3; ++k) p.positions[i][k] = float(xyz[3 * i + k] - o[k]);
}

StatusOr<Primitive> ParsePly(const Bytes& bytes, const ImportLimits& limits, std::array<double, 3>* origin) {
  const std::string_view all(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  const size_t header_end = all.substr(0, 1 << 16).find("end_header");
  if (all.rfind("ply", 0) != 0 || header_end == std::string_view::npos) return InvalidArgument("not a PLY file (no 'ply' ... 'end_header')");
  size_t body_start = all.find('\n', header_end);
  if (body_start == std::string_view::npos) return InvalidArgument("PLY header does not end with a newline");
  ++body_start;
  std::istringstream in{std::string(all.substr(0, header_end))};
  std::string line;
  std::getline(in, line);  // "ply"
  std::vector<PlyElement> elements;
  bool ascii = false, big = false, have_format = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      std::string f, v;
      ls >> f >> v;
      if (have_format) return InvalidArgument("PLY header has two format lines");
      if (f != "ascii" && f != "binary_little_endian" && f != "binary_big_endian") return InvalidArgument("PLY format '" + f + "' is not ascii or binary");
      if (v != "1.0") return InvalidArgument("PLY version '" + v + "' (only 1.0)");
      have_format = true, ascii = f == "ascii", big = f == "binary_big_endian";
    } else if (word == "element") {
      PlyElement e;
      std::string c;
      ls >> e.name >> c;
      if (e.name.empty() || c.empty() || c.find_first_not_of("0123456789") != std::string::npos || c.size() > 12)
        return InvalidArgument("PLY element '" + e.name + "' has a bad count '" + c + "'");
      for (const PlyElement& o : elements)
        if (o.name == e.name) return InvalidArgument("PLY header declares element '" + e.name + "' twice");
      e.count = std::stoull(c);
      elements.push_back(std::move(e));
    } else if (word == "property") {
      if (elements.empty()) return InvalidArgument("PLY property before any element");
      PlyProperty p;
      std::string type;
      ls >> type;
      if (type == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        if (!ParsePlyType(ct, &p.count_type) || !ParsePlyType(it, &p.type)) return InvalidArgument("PLY list property '" + p.name + "' has a bad type");
        p.list = true;
      } else {
        ls >> p.name;
        if (!ParsePlyType(type, &p.type)) return InvalidArgument("PLY property '" + p.name + "' has unknown type '" + type + "'");
      }
      if (p.name.empty()) return InvalidArgument("PLY property without a name");
      for (const PlyProperty& o : elements.back().props)
        if (o.name == p.name) return InvalidArgument("PLY element '" + elements.back().name + "' declares property '" + p.name + "' twice");
      elements.back().props.push_back(p);
    }  // anything else is a comment (old Blender writes them without the keyword)
  }
  if (!have_format) return InvalidArgument("PLY header has no format line");
  const PlyElement* vertex = nullptr;
  const PlyElement* face = nullptr;
  for (const PlyElement& e : elements) {
    if (e.name == "vertex") vertex = &e;
    if (e.name == "face") face = &e;
  }
  if (!vertex) return InvalidArgument("PLY has no vertex element");
  if (!face || face->count == 0) return InvalidArgument("PLY has no faces (points-only files are not meshes)");
  if (vertex->count > limits.max_vertices)
    return ResourceExhausted("PLY declares " + std::to_string(vertex->count) + " vertices (limit " + std::to_string(limits.max_vertices) + ")");
  if (face->count > limits.max_triangles)
    return ResourceExhausted("PLY declares " + std::to_string(face->count) + " faces (limit " + std::to_string(limits.max_triangles) + ")");
  // Each value takes at least one byte (binary) or two characters (ASCII): counts must fit.
  const std::string_view body = all.substr(body_start);
  uint64_t min_bytes = 0;
  for (const PlyElement& e : elements) min_bytes += e.count * std::max<uint64_t>(1, e.props.size()) * (ascii ? 2 : 1);
  if (min_bytes > body.size() + (ascii ? 1 : 0))
    return InvalidArgument("PLY declares at least " + std::to_string(min_bytes) + " bytes of data but holds " + std::to_string(body.size()) + " (truncated?)");

  auto index_of = [&](const std::vector<std::string>& names) {
    for (size_t i = 0; i < vertex->props.size(); ++i)
      for (const std::string& n : names)
        if (vertex->props[i].name == n && !vertex->props[i].list) return int(i);
    return -1;
  };
  const int ix = index_of({"x"}), iy = index_of({"y"}), iz = index_of({"z"});
  if (ix < 0 || iy < 0 || iz < 0) return InvalidArgument("PLY vertex element lacks x, y or z");
  const int inx = index_of({"nx"}), iny = index_of({"ny"}), inz = index_of({"nz"});
  const int iu = index_of({"s", "u", "texture_u", "texture_s"}), iv = index_of({"t", "v", "texture_v", "texture_t"});
  const int ir = index_of({"red", "r"}), ig = index_of({"green", "g"}), ib = index_of({"blue", "b"}), ia = index_of({"alpha", "a"});
  const bool normals = inx >= 0 && iny >= 0 && inz >= 0, uvs = iu >= 0 && iv >= 0, colors = ir >= 0 && ig >= 0 && ib >= 0;

  Primitive p;
  PlyReader r(body, ascii, big);
  std::vector<double> values, xyz;
  for (const PlyElement& e : elements) {
    const bool is_vertex = &e == vertex, is_face = &e == face;
    if (is_vertex) {
      xyz.reserve(3 * e.count);
      if (normals) p.normals.reserve(e.count);
      if (uvs) p.uv0.reserve(e.count);
      if (colors) p.colors.reserve(e.count);
    }
    for (uint64_t k = 0; k < e.count; ++k) {
      values.assign(e.props.size(), 0.0);
      for (size_t pi = 0; pi < e.props.size(); ++pi) {
        const PlyProperty& prop = e.props[pi];
        if (!prop.list) {
          if (!r.Read(prop.type, &values[pi])) return InvalidArgument("PLY " + e.name + " " + std::to_string(k) + ": data ends early or is malformed");
          continue;
        }
        double n;
        if (!r.Read(prop.count_type, &n) || !(n >= 0) || n > 1024 || n != std::floor(n))
          return InvalidArgument("PLY " + e.name + " " + std::to_string(k) + ": bad list length");
        thread_local std::vector<uint32_t> corners;
        corners.clear();
        for (int c = 0; c < int(n); ++c) {
          double idx;
          if (!r.Read(prop.type, &idx)) return InvalidArgument("PLY " + e.name + " " + std::to_string(k) + ": data ends early");
          if (is_face && (prop.name == "vertex_indices" || prop.name == "vertex_index")) {
            if (idx != std::floor(idx)) {  // NaN and fractions, which a float-typed index list can hold (infinities fail the range check)
              std::ostringstream v;
              v << idx;
              return InvalidArgument("PLY face " + std::to_string(k) + " has vertex index " + v.str() + ", which is not a whole number");
            }
            if (idx < 0 || idx >= double(vertex->count)) {
              std::ostringstream v;  // printed as a double: a corrupt index can lie outside every integer type
              v << std::setprecision(17) << idx;
              return OutOfRange("PLY face " + std::to_string(k) + " references vertex " + v.str() + " but there are only " +
                                std::to_string(vertex->count));
            }
            corners.push_back(uint32_t(idx));
          }
        }
        if (corners.size() >= 3) {
          for (size_t c = 2; c < corners.size(); ++c) p.indices.insert(p.indices.end(), {corners[0], corners[c - 1], corners[c]});
          if (p.indices.size() / 3 > limits.max_triangles) return ResourceExhausted("PLY has too many triangles");
        }
      }
      if (is_vertex) {
        xyz.insert(xyz.end(), {values[ix], values[iy], values[iz]});
        if (normals) p.normals.push_back({float(values[inx]), float(values[iny]), float(values[inz])});
        if (uvs) p.uv0.push_back({float(values[iu]), 1.0f - float(values[iv])});  // PLY v = 0 is the bottom row
        if (colors) {
          // Integer channels are 0..255 sRGB; glTF COLOR_0 is linear.
          auto channel = [&](int i) {
            const bool integer = vertex->props[i].type != PlyType::kF32 && vertex->props[i].type != PlyType::kF64;
            return std::clamp(integer ? values[i] / 255.0 : values[i], 0.0, 1.0);
          };
          p.colors.push_back({SrgbToLinear(float(channel(ir))), SrgbToLinear(float(channel(ig))), SrgbToLinear(float(channel(ib))),
                              ia >= 0 ? float(channel(ia)) : 1.0f});
        }
      }
    }
  }
  if (p.indices.empty()) return InvalidArgument("PLY faces hold no triangles");
  PlacePositions(xyz, p, origin);
  return p;
}

// --- STL ----------------------------------------------------------------------------------------

StatusOr<Primitive> ParseStl(const Bytes& bytes, const ImportLimits& limits, std::array<double, 3>* origin) {
  Primitive p;
  const std::string_view text(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  // A binary file's size is exactly 84 + 50 x its declared count, which no ASCII file matches
  // (its bytes 80-83 are text, read as a count in the hundreds of millions). Only files that
  // fail that test are sniffed for the ASCII keywords, so a binary header that happens to read
  // "solid part, 1234 facets" (exporters do write such headers) stays binary.
  uint32_t declared = 0;
  if (bytes.size() >= 84) std::memcpy(&declared, bytes.data() + 80, 4);
  const bool exact_binary = bytes.size() >= 84 && 84 + uint64_t(declared) * 50 == bytes.size();
  const bool ascii =
      !exact_binary && text.rfind("solid", 0) == 0 && text.substr(0, 1024).find("facet") != std::string_view::npos;
  if (!ascii) {
    if (bytes.size() < 84) return InvalidArgument("truncated binary STL (" + std::to_string(bytes.size()) + " bytes)");
    const uint32_t n = declared;
    if (n > limits.max_triangles) return ResourceExhausted("STL declares " + std::to_string(n) + " triangles (limit " + std::to_string(limits.max_triangles) + ")");
    if (84 + uint64_t(n) * 50 > bytes.size())
      return InvalidArgument("binary STL declares " + std::to_string(n) + " triangles but holds " + std::to_string((bytes.size() - 84) / 50) + " (truncated?)");
    p.positions.resize(size_t(n) * 3);
    for (uint32_t t = 0; t < n; ++t)
      for (int c = 0; c < 3; ++c) std::memcpy(p.positions[3 * t + c].data(), bytes.data() + 84 + 50 * size_t(t) + 12 + 12 * c, 12);
  } else {
    std::istringstream in{std::string(text)};
    std::string word;
    std::vector<double> xyz;
    while (in >> word) {
      if (word != "vertex") continue;
      double v[3];
      if (!(in >> v[0] >> v[1] >> v[2])) return InvalidArgument("ASCII STL: bad vertex after " + std::to_string(xyz.size() / 3) + " vertices");
      xyz.insert(xyz.end(), v, v + 3);
      if (xyz.size() / 3 > 3 * limits.max_triangles) return ResourceExhausted("STL has too many triangles");
    }
    if (xyz.size() / 3 % 3) return InvalidArgument("ASCII STL: vertex count " + std::to_string(xyz.size() / 3) + " is not a multiple of 3");
    PlacePositions(xyz, p, origin);
  }
  p.indices.resize(p.positions.size());
  for (size_t i = 0; i < p.indices.size(); ++i) p.indices[i] = uint32_t(i);
  return p;
}
StatusOr<Scene> SceneOfPrimitive(StatusOr<Primitive> prim, const std::array<double, 3>& origin, const std::string& name,
                                 const ImportLimits& limits) {
  if (!prim.ok()) return prim.status();
  if (prim->indices.empty()) return InvalidArgument("no triangles (points-only files are not meshes)");
  Scene scene;
  scene.origin = origin;
  prim->name = name;
  scene.primitives.push_back(std::move(*prim));
  RETURN_IF_ERROR(FinalizeScene(scene, limits));
  return scene;
}


}  // namespace

StatusOr<Scene> ImportPly(const Bytes& bytes, const std::string& name, const ImportOptions& options) {
  std::array<double, 3> origin{};
  StatusOr<Primitive> p = ParsePly(bytes, options.limits, &origin);
  return SceneOfPrimitive(std::move(p), origin, name, options.limits);
}

StatusOr<Scene> ImportStl(const Bytes& bytes, const std::string& name, const ImportOptions& options) {
  std::array<double, 3> origin{};  // a binary STL's stays zero: its floats are rounded already
  StatusOr<Primitive> p = ParseStl(bytes, options.limits, &origin);
  ASSIGN_OR_RETURN(Scene scene, SceneOfPrimitive(std::move(p), origin, name, options.limits));
  // Far from zero, though, the pipeline's arithmetic on them (normals, quadrics) is not exact:
  // near its origin it is.
  if (scene.origin == std::array<double, 3>{0, 0, 0}) MoveToOrigin(scene, SceneOrigin(scene.bounds()));
  return scene;
}

}  // namespace lodsmith
