// GLB writer. The JSON is built with nlohmann::json and the container by hand (12-byte header,
// JSON chunk padded with spaces, BIN chunk padded with zeros). Each primitive is Draco-encoded
// and then decoded once more, so the accessor counts and POSITION min/max written in the JSON are
// exactly what a reader will decode (Draco may reorder or split points).
#include "io/export.h"

#include <draco/compression/decode.h>
#include <draco/core/draco_version.h>
#include <draco/compression/encode.h>
#include <draco/compression/expert_encode.h>
#include <draco/core/decoder_buffer.h>
#include <draco/core/encoder_buffer.h>
#include <draco/mesh/mesh.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <optional>
#include <string_view>
#include <limits>
#include <type_traits>

#include "core/triangle_mesh.h"
#include "io/image_io.h"

namespace lodsmith {
namespace {

using json = nlohmann::json;

constexpr int kFloat = 5126, kUByte = 5121, kUShort = 5123, kUInt = 5125;
// See the Draco branch of the primitive export: about half a second of edgebreaker (one vertex
// in 20,000 triangles).
constexpr uint64_t kMaxDracoFanWork = 400'000'000;
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;

class GlbBuilder {
 public:
  // Appends bytes as a new bufferView (4-byte aligned) and returns its index.
  int AddView(const void* data, size_t size, int target = 0) {
    while (bin_.size() % 4) bin_.push_back(0);
    json view = {{"buffer", 0}, {"byteOffset", bin_.size()}, {"byteLength", size}};
    if (target) view["target"] = target;
    const auto* p = static_cast<const uint8_t*>(data);
    bin_.insert(bin_.end(), p, p + size);
    views_.push_back(view);
    return int(views_.size() - 1);
  }
  int AddAccessor(json accessor) {
    accessors_.push_back(std::move(accessor));
    return int(accessors_.size() - 1);
  }

  Bytes Finish(json root) {
    if (!views_.empty()) root["bufferViews"] = views_;
    if (!accessors_.empty()) root["accessors"] = accessors_;
    while (bin_.size() % 4) bin_.push_back(0);
    if (!bin_.empty()) root["buffers"] = json::array({{{"byteLength", bin_.size()}}});
    return GlbContainer(root.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace), bin_.empty() ? nullptr : bin_.data(),
                        bin_.size());
  }

 private:
  Bytes bin_;
  json views_ = json::array();
  json accessors_ = json::array();
};

json MinMaxAccessor(const std::vector<float>& xyz, size_t count) {
  std::array<float, 3> lo, hi;
  lo.fill(std::numeric_limits<float>::infinity());
  hi.fill(-std::numeric_limits<float>::infinity());
  for (size_t i = 0; i < count; ++i)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], xyz[i * 3 + k]);
      hi[k] = std::max(hi[k], xyz[i * 3 + k]);
    }
  return {{"min", lo}, {"max", hi}};
}

template <typename T>
constexpr draco::DataType DracoTypeOf() {
  if constexpr (std::is_same_v<T, uint8_t>) return draco::DT_UINT8;
  else if constexpr (std::is_same_v<T, uint16_t>) return draco::DT_UINT16;
  else return draco::DT_FLOAT32;
}

template <typename T, size_t N>
int AddGenericAttribute(draco::Mesh& mesh, draco::GeometryAttribute::Type type, const std::vector<std::array<T, N>>& values) {
  static_assert(std::is_same_v<T, float> || std::is_same_v<T, uint8_t> || std::is_same_v<T, uint16_t>);
  draco::GeometryAttribute ga;
  ga.Init(type, nullptr, N, DracoTypeOf<T>(), false, sizeof(T) * N, 0);
  const int id = mesh.AddAttribute(ga, true, uint32_t(values.size()));
  auto* att = mesh.attribute(id);
  for (size_t i = 0; i < values.size(); ++i) att->SetAttributeValue(draco::AttributeValueIndex(uint32_t(i)), values[i].data());
  att->set_unique_id(uint32_t(id));
  return id;
}

// Result of encoding one primitive: the Draco bytes and what a decoder will see.
struct EncodedPrimitive {
  Bytes draco;
  uint32_t num_points = 0;
  uint32_t num_faces = 0;
  std::vector<float> decoded_positions;  // for min/max
  int pos_id = -1, normal_id = -1, uv_id = -1, uv1_id = -1, color_id = -1, tangent_id = -1, joints_id = -1, weights_id = -1;
  bool joints_8bit = false;
};

// JOINTS_0 as bytes when every index fits (a skin of at most 256 joints), else as shorts.
bool JointsFitBytes(const Primitive& p) {
  for (const Joints& j : p.joints)
    for (uint16_t k : j)
      if (k > 255) return false;
  return true;
}

std::vector<std::array<uint8_t, 4>> JointBytes(const std::vector<Joints>& joints) {
  std::vector<std::array<uint8_t, 4>> out(joints.size());
  for (size_t i = 0; i < joints.size(); ++i)
    for (int k = 0; k < 4; ++k) out[i][k] = uint8_t(joints[i][k]);
  return out;
}

StatusOr<EncodedPrimitive> EncodeDraco(const Primitive& p, const DracoOptions& o, bool sequential) {
  draco::Mesh mesh;
  mesh.set_num_points(uint32_t(p.positions.size()));
  EncodedPrimitive e;
  e.pos_id = AddGenericAttribute(mesh, draco::GeometryAttribute::POSITION, p.positions);
  if (!p.normals.empty()) e.normal_id = AddGenericAttribute(mesh, draco::GeometryAttribute::NORMAL, p.normals);
  if (!p.uv0.empty()) e.uv_id = AddGenericAttribute(mesh, draco::GeometryAttribute::TEX_COORD, p.uv0);
  if (!p.uv1.empty()) e.uv1_id = AddGenericAttribute(mesh, draco::GeometryAttribute::TEX_COORD, p.uv1);
  if (!p.colors.empty()) e.color_id = AddGenericAttribute(mesh, draco::GeometryAttribute::COLOR, p.colors);
  // Tangents as a GENERIC attribute (decoders before Draco 1.5 refuse the TANGENT type), quantized
  // with the normals' bits: four components on one uniform grid, w's -1 and +1 on its ends.
  if (!p.tangents.empty()) e.tangent_id = AddGenericAttribute(mesh, draco::GeometryAttribute::GENERIC, p.tangents);
  if (p.skin >= 0) {  // lossless: joints are indices, and quantized weights would no longer sum to 1
    e.joints_8bit = JointsFitBytes(p);
    e.joints_id = e.joints_8bit ? AddGenericAttribute(mesh, draco::GeometryAttribute::GENERIC, JointBytes(p.joints))
                                : AddGenericAttribute(mesh, draco::GeometryAttribute::GENERIC, p.joints);
    e.weights_id = AddGenericAttribute(mesh, draco::GeometryAttribute::GENERIC, p.weights);
  }
  const size_t nf = p.indices.size() / 3;
  mesh.SetNumFaces(nf);
  for (size_t f = 0; f < nf; ++f) {
    draco::Mesh::Face face = {draco::PointIndex(p.indices[3 * f]), draco::PointIndex(p.indices[3 * f + 1]),
                              draco::PointIndex(p.indices[3 * f + 2])};
    mesh.SetFace(draco::FaceIndex(uint32_t(f)), face);
  }
  draco::Encoder encoder;
  encoder.SetAttributeQuantization(draco::GeometryAttribute::POSITION, o.position_bits);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::NORMAL, o.normal_bits);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::TEX_COORD, o.texcoord_bits);
  encoder.SetAttributeQuantization(draco::GeometryAttribute::COLOR, o.color_bits);
  const int speed = 10 - o.level;
  encoder.SetSpeedOptions(speed, speed);
  encoder.SetEncodingMethod(sequential ? draco::MESH_SEQUENTIAL_ENCODING : draco::MESH_EDGEBREAKER_ENCODING);
  // What Encoder::EncodeMeshToBuffer does, with the one per-attribute setting its per-type
  // options cannot give (skin weights are GENERIC too, and stay lossless).
  draco::EncoderOptions expert_options = encoder.CreateExpertEncoderOptions(mesh);
  if (e.tangent_id >= 0) expert_options.SetAttributeInt(e.tangent_id, "quantization_bits", o.normal_bits);
  draco::ExpertEncoder expert(mesh);
  expert.Reset(expert_options);
  draco::EncoderBuffer buffer;
  const draco::Status st = expert.EncodeToBuffer(&buffer);
  if (!st.ok()) return Internal("Draco encode failed: " + st.error_msg_string());
  e.draco.assign(buffer.data(), buffer.data() + buffer.size());

  draco::DecoderBuffer in;
  in.Init(reinterpret_cast<const char*>(e.draco.data()), e.draco.size());
  draco::Decoder decoder;
  auto decoded = decoder.DecodeMeshFromBuffer(&in);
  if (!decoded.ok()) return Internal("Draco round trip failed: " + decoded.status().error_msg_string());
  const std::unique_ptr<draco::Mesh>& dm = decoded.value();
  e.num_points = dm->num_points();
  e.num_faces = dm->num_faces();
  const draco::PointAttribute* pos = dm->GetAttributeByUniqueId(uint32_t(e.pos_id));
  if (!pos) return Internal("Draco round trip lost POSITION");
  e.decoded_positions.resize(size_t(e.num_points) * 3);
  for (uint32_t i = 0; i < e.num_points; ++i)
    pos->GetMappedValue(draco::PointIndex(i), &e.decoded_positions[size_t(i) * 3]);
  return e;
}

// A primitive with morph targets writes them in its own vertex order beside the Draco data: the
// decoder must give back the same points in the same order (within the quantization).
Status CheckPointOrder(const Primitive& p, const EncodedPrimitive& e, int position_bits) {
  if (e.num_points != p.positions.size())
    return Internal("Draco changed the point count of primitive '" + p.name + "', which has morph targets");
  Vec3 lo = p.positions[0], hi = p.positions[0];
  for (const Vec3& q : p.positions)
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], q[k]), hi[k] = std::max(hi[k], q[k]);
  const double extent = std::max({double(hi[0]) - lo[0], double(hi[1]) - lo[1], double(hi[2]) - lo[2], 1e-30});
  // Draco's grid step is extent / (2^bits - 1), its error at most half of it.
  const double tolerance = extent / (std::ldexp(1.0, position_bits) - 1) + 1e-6 * extent;
  for (size_t i = 0; i < p.positions.size(); ++i)
    for (int k = 0; k < 3; ++k)
      if (std::abs(double(e.decoded_positions[i * 3 + k]) - p.positions[i][k]) > tolerance)
        return Internal("Draco reordered the points of primitive '" + p.name + "', which has morph targets");
  return Status::Ok();
}

const char* AlphaModeName(AlphaMode m) {
  switch (m) {
    case AlphaMode::kMask: return "MASK";
    case AlphaMode::kBlend: return "BLEND";
    default: return "OPAQUE";
  }
}

}  // namespace

Status ValidateDracoOptions(const DracoOptions& o) {
  for (int bits : {o.position_bits, o.normal_bits, o.texcoord_bits, o.color_bits})
    if (bits < 1 || bits > 30) return InvalidArgument("Draco quantization bits must be in 1..30, got " + std::to_string(bits));
  if (o.level < 0 || o.level > 10) return InvalidArgument("Draco compression level must be in 0..10, got " + std::to_string(o.level));
  return Status::Ok();
}

namespace {

// Writes one or more scenes as meshes of one GLB.
class GlbWriter {
 public:
  explicit GlbWriter(const ExportOptions& options) : options_(options) {}

  // The scene's primitives with skin `skin` (-1: the static ones) and morph set `morph_set` (-1:
  // none) as one mesh; returns the mesh index.
  StatusOr<int> AddMesh(const Scene& scene, const std::string& name, int skin = -1, int morph_set = -1) {
    // Keep only what the primitives use, renumbered densely; equal materials, textures and images
    // of several scenes (the LODs of one asset) are written once.
    std::vector<int> material_map(scene.materials.size(), -1), texture_map(scene.textures.size(), -1),
        image_map(scene.images.size(), -1), sampler_map(scene.samplers.size(), -1);
    auto texture_index = [&](const TextureRef& ref) -> StatusOr<int> {
      if (ref.texture < 0 || ref.texture >= int(scene.textures.size())) return -1;
      if (texture_map[ref.texture] >= 0) return texture_map[ref.texture];
      const Texture& t = scene.textures[ref.texture];
      if (t.image < 0 || t.image >= int(scene.images.size())) return -1;
      if (image_map[t.image] < 0) {
        const Image& img = scene.images[t.image];
        Bytes encoded;
        std::string mime = img.mime_type;
        if (!img.encoded.empty() && (mime == "image/png" || mime == "image/jpeg")) {
          encoded = img.encoded;
        } else {
          ASSIGN_OR_RETURN(encoded, EncodeImage(img, ImageFormat::kPng));
          mime = "image/png";
        }
        const std::string key = mime + ":" + std::to_string(encoded.size()) + ":" +
                                std::to_string(std::hash<std::string_view>{}(std::string_view(reinterpret_cast<const char*>(encoded.data()), encoded.size())));
        if (auto it = image_index_.find(key); it != image_index_.end()) {
          image_map[t.image] = it->second;
        } else {
          json ji = {{"bufferView", glb.AddView(encoded.data(), encoded.size())}, {"mimeType", mime}};
          if (!img.name.empty()) ji["name"] = img.name;
          images.push_back(ji);
          image_map[t.image] = int(images.size() - 1);
          image_index_[key] = image_map[t.image];
        }
      }
      json jt = {{"source", image_map[t.image]}};
      if (t.sampler >= 0 && t.sampler < int(scene.samplers.size())) {
        if (sampler_map[t.sampler] < 0) {
          const Sampler& s = scene.samplers[t.sampler];
          json js = {{"wrapS", s.wrap_s}, {"wrapT", s.wrap_t}};
          if (s.mag_filter) js["magFilter"] = s.mag_filter;
          if (s.min_filter) js["minFilter"] = s.min_filter;
          sampler_map[t.sampler] = Intern(samplers, js);
        }
        jt["sampler"] = sampler_map[t.sampler];
      }
      texture_map[ref.texture] = Intern(textures, jt);
      return texture_map[ref.texture];
    };
    auto material_index = [&](int m) -> StatusOr<int> {
      if (m < 0 || m >= int(scene.materials.size())) return -1;
      if (material_map[m] >= 0) return material_map[m];
      const Material& src = scene.materials[m];
      json jm = json::object();
      if (!src.name.empty()) jm["name"] = src.name;
      json pbr = {{"baseColorFactor", src.base_color_factor}, {"metallicFactor", src.metallic_factor},
                  {"roughnessFactor", src.roughness_factor}};
      // A texture info: its index, and texCoord when it reads the second UV set.
      auto info = [&](const TextureRef& ref, int index) {
        json j = {{"index", index}};
        if (ref.uv_set != 0) j["texCoord"] = 1;
        return j;
      };
      ASSIGN_OR_RETURN(int base, texture_index(src.base_color));
      if (base >= 0) pbr["baseColorTexture"] = info(src.base_color, base);
      ASSIGN_OR_RETURN(int mr, texture_index(src.metallic_roughness));
      if (mr >= 0) pbr["metallicRoughnessTexture"] = info(src.metallic_roughness, mr);
      jm["pbrMetallicRoughness"] = pbr;
      ASSIGN_OR_RETURN(int normal, texture_index(src.normal));
      if (normal >= 0) (jm["normalTexture"] = info(src.normal, normal))["scale"] = src.normal.scale;
      ASSIGN_OR_RETURN(int occlusion, texture_index(src.occlusion));
      if (occlusion >= 0) (jm["occlusionTexture"] = info(src.occlusion, occlusion))["strength"] = src.occlusion.scale;
      ASSIGN_OR_RETURN(int emissive, texture_index(src.emissive));
      if (emissive >= 0) jm["emissiveTexture"] = info(src.emissive, emissive);
      if (src.emissive_factor != Vec3{0, 0, 0}) jm["emissiveFactor"] = src.emissive_factor;
      if (src.alpha_mode != AlphaMode::kOpaque) jm["alphaMode"] = AlphaModeName(src.alpha_mode);
      if (src.alpha_mode == AlphaMode::kMask) jm["alphaCutoff"] = src.alpha_cutoff;
      if (src.double_sided) jm["doubleSided"] = true;
      // KHR_materials_* (checked on import) with their textures; one whose texture is gone (a
      // scene built without it) is left out whole rather than written without its map.
      json exts = json::object();
      for (const auto& [ext, text] : src.extensions) {
        json e = json::parse(text, nullptr, false);
        if (e.is_discarded() || !e.is_object()) return Internal("material '" + src.name + "': its " + ext + " is not a JSON object");
        exts[ext] = std::move(e);
      }
      std::set<std::string> incomplete;
      for (const Material::ExtensionTexture& t : src.extension_textures) {
        ASSIGN_OR_RETURN(int index, texture_index(t.ref));
        if (index < 0 || !exts.contains(t.extension)) {
          incomplete.insert(t.extension);
          continue;
        }
        json ti = info(t.ref, index);
        if (t.normal_map() && t.ref.scale != 1) ti["scale"] = t.ref.scale;
        exts[t.extension][t.key] = std::move(ti);
      }
      for (const std::string& e : incomplete) exts.erase(e);
      for (auto& [ext, e] : exts.items()) material_extensions_.insert(ext);
      if (!exts.empty()) jm["extensions"] = std::move(exts);
      material_map[m] = Intern(materials, jm);
      return material_map[m];
    };

    json prims = json::array();
    for (const Primitive& p : scene.primitives) {
      if (p.indices.empty() || p.skin != skin || p.morph_set != morph_set) continue;
      if (p.skin >= 0 && (p.joints.size() != p.positions.size() || p.weights.size() != p.positions.size()))
        return Internal("primitive '" + p.name + "': joints and weights do not match its vertices");
      if (morph_set >= 0 && p.targets.size() != scene.morph_sets[size_t(morph_set)].weights.size())
        return Internal("primitive '" + p.name + "': its morph targets do not match its morph set");
      for (const MorphTarget& t : p.targets)
        if (t.positions.size() != p.positions.size() || (!t.normals.empty() && t.normals.size() != p.positions.size()))
          return Internal("primitive '" + p.name + "': a morph target's displacements do not match its vertices");
      json jp = {{"mode", 4}};
      ASSIGN_OR_RETURN(int mat, material_index(p.material));
      if (mat >= 0) jp["material"] = mat;
      json attrs = json::object();
      if (options_.draco) {
        // Edgebreaker drops degenerate faces; the sequential coder keeps every triangle. Edgebreaker
        // also takes time quadratic in a vertex's triangle count (about 1.2 ns x d^2: a vertex in
        // 100,000 triangles took 12 s, 50,000 3.3 s), so a primitive whose hubs would cost more
        // than kMaxDracoFanWork goes sequential from the start (larger, but linear).
        // Morph targets stay outside Draco (KHR_draco_mesh_compression compresses the base
        // attributes only), as accessors in the decoded point order: the sequential coder keeps
        // the points in order, edgebreaker does not.
        const bool sequential = !p.targets.empty() || HubFanWork(p.indices, p.positions.size()) > kMaxDracoFanWork;
        ASSIGN_OR_RETURN(EncodedPrimitive e, EncodeDraco(p, options_.draco_options, sequential));
        if (e.num_faces != p.indices.size() / 3 && !sequential) {
          ASSIGN_OR_RETURN(e, EncodeDraco(p, options_.draco_options, true));
        }
        if (e.num_faces != p.indices.size() / 3) return Internal("Draco lost triangles of primitive '" + p.name + "'");
        if (!p.targets.empty()) RETURN_IF_ERROR(CheckPointOrder(p, e, options_.draco_options.position_bits));
        const int view = glb.AddView(e.draco.data(), e.draco.size());
        json pos = {{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC3"}};
        pos.update(MinMaxAccessor(e.decoded_positions, e.num_points));
        attrs["POSITION"] = glb.AddAccessor(pos);
        json ext_attrs = {{"POSITION", e.pos_id}};
        if (e.normal_id >= 0) {
          attrs["NORMAL"] = glb.AddAccessor({{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC3"}});
          ext_attrs["NORMAL"] = e.normal_id;
        }
        if (e.uv_id >= 0) {
          attrs["TEXCOORD_0"] = glb.AddAccessor({{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC2"}});
          ext_attrs["TEXCOORD_0"] = e.uv_id;
        }
        if (e.uv1_id >= 0) {
          attrs["TEXCOORD_1"] = glb.AddAccessor({{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC2"}});
          ext_attrs["TEXCOORD_1"] = e.uv1_id;
        }
        if (e.color_id >= 0) {
          attrs["COLOR_0"] = glb.AddAccessor({{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC4"}});
          ext_attrs["COLOR_0"] = e.color_id;
        }
        if (e.tangent_id >= 0) {
          attrs["TANGENT"] = glb.AddAccessor({{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC4"}});
          ext_attrs["TANGENT"] = e.tangent_id;
        }
        if (e.joints_id >= 0) {
          attrs["JOINTS_0"] = glb.AddAccessor({{"componentType", e.joints_8bit ? kUByte : kUShort}, {"count", e.num_points}, {"type", "VEC4"}});
          ext_attrs["JOINTS_0"] = e.joints_id;
          attrs["WEIGHTS_0"] = glb.AddAccessor({{"componentType", kFloat}, {"count", e.num_points}, {"type", "VEC4"}});
          ext_attrs["WEIGHTS_0"] = e.weights_id;
        }
        jp["indices"] = glb.AddAccessor({{"componentType", e.num_points <= 65535 ? kUShort : kUInt},
                                         {"count", size_t(e.num_faces) * 3}, {"type", "SCALAR"}});
        jp["extensions"] = {{"KHR_draco_mesh_compression", {{"bufferView", view}, {"attributes", ext_attrs}}}};
      } else {
        const size_t n = p.positions.size();
        attrs["POSITION"] = AddBoundedVec3(p.positions);
        if (!p.normals.empty())
          attrs["NORMAL"] = glb.AddAccessor({{"bufferView", glb.AddView(p.normals.data(), n * sizeof(Vec3), kArrayBuffer)},
                                             {"componentType", kFloat}, {"count", n}, {"type", "VEC3"}});
        if (!p.uv0.empty())
          attrs["TEXCOORD_0"] = glb.AddAccessor({{"bufferView", glb.AddView(p.uv0.data(), n * sizeof(Vec2), kArrayBuffer)},
                                                 {"componentType", kFloat}, {"count", n}, {"type", "VEC2"}});
        if (!p.uv1.empty())
          attrs["TEXCOORD_1"] = glb.AddAccessor({{"bufferView", glb.AddView(p.uv1.data(), n * sizeof(Vec2), kArrayBuffer)},
                                                 {"componentType", kFloat}, {"count", n}, {"type", "VEC2"}});
        if (!p.colors.empty())
          attrs["COLOR_0"] = glb.AddAccessor({{"bufferView", glb.AddView(p.colors.data(), n * sizeof(Vec4), kArrayBuffer)},
                                              {"componentType", kFloat}, {"count", n}, {"type", "VEC4"}});
        if (!p.tangents.empty())
          attrs["TANGENT"] = glb.AddAccessor({{"bufferView", glb.AddView(p.tangents.data(), n * sizeof(Vec4), kArrayBuffer)},
                                              {"componentType", kFloat}, {"count", n}, {"type", "VEC4"}});
        if (p.skin >= 0) {
          if (JointsFitBytes(p)) {
            const auto bytes = JointBytes(p.joints);
            attrs["JOINTS_0"] = glb.AddAccessor({{"bufferView", glb.AddView(bytes.data(), n * 4, kArrayBuffer)},
                                                 {"componentType", kUByte}, {"count", n}, {"type", "VEC4"}});
          } else {
            attrs["JOINTS_0"] = glb.AddAccessor({{"bufferView", glb.AddView(p.joints.data(), n * sizeof(Joints), kArrayBuffer)},
                                                 {"componentType", kUShort}, {"count", n}, {"type", "VEC4"}});
          }
          attrs["WEIGHTS_0"] = glb.AddAccessor({{"bufferView", glb.AddView(p.weights.data(), n * sizeof(Vec4), kArrayBuffer)},
                                                {"componentType", kFloat}, {"count", n}, {"type", "VEC4"}});
        }
        if (n <= 65535) {
          std::vector<uint16_t> idx(p.indices.begin(), p.indices.end());
          jp["indices"] = glb.AddAccessor({{"bufferView", glb.AddView(idx.data(), idx.size() * 2, kElementArrayBuffer)},
                                           {"componentType", kUShort}, {"count", idx.size()}, {"type", "SCALAR"}});
        } else {
          jp["indices"] = glb.AddAccessor({{"bufferView", glb.AddView(p.indices.data(), p.indices.size() * 4, kElementArrayBuffer)},
                                           {"componentType", kUInt}, {"count", p.indices.size()}, {"type", "SCALAR"}});
        }
      }
      jp["attributes"] = attrs;
      if (!p.targets.empty()) {
        json targets = json::array();
        const size_t n = p.positions.size();
        for (const MorphTarget& t : p.targets) {
          json jt = {{"POSITION", AddBoundedVec3(t.positions)}};
          if (!t.normals.empty() && !p.normals.empty())
            jt["NORMAL"] = glb.AddAccessor({{"bufferView", glb.AddView(t.normals.data(), n * sizeof(Vec3), kArrayBuffer)},
                                            {"componentType", kFloat}, {"count", n}, {"type", "VEC3"}});
          targets.push_back(std::move(jt));
        }
        jp["targets"] = std::move(targets);
      }
      prims.push_back(jp);
    }
    json mesh = {{"name", name}, {"primitives", prims}};
    if (morph_set >= 0) {
      const MorphSet& set = scene.morph_sets[size_t(morph_set)];
      mesh["weights"] = set.weights;
      if (!set.target_names.empty()) mesh["extras"] = {{"targetNames", set.target_names}};
    }
    meshes.push_back(std::move(mesh));
    mesh_morph_set_.push_back(morph_set);
    return int(meshes.size() - 1);
  }

  // A float VEC3 vertex accessor with the min and max glTF requires of positions (and of morph
  // targets' position displacements).
  int AddBoundedVec3(const std::vector<Vec3>& v) {
    std::vector<float> flat(v.size() * 3);
    for (size_t i = 0; i < v.size(); ++i)
      for (int k = 0; k < 3; ++k) flat[i * 3 + k] = v[i][k];
    json a = {{"bufferView", glb.AddView(v.data(), v.size() * sizeof(Vec3), kArrayBuffer)},
              {"componentType", kFloat}, {"count", v.size()}, {"type", "VEC3"}};
    a.update(MinMaxAccessor(flat, v.size()));
    return glb.AddAccessor(a);
  }

  // The scene's primitives as mesh nodes, one per skin (skinned first, then the static ones; a
  // node with a skin sits at the root and has no transform, as glTF wants of skinned meshes).
  // Skin indices are the scene's: one skeleton per file (AddSkeleton).
  StatusOr<std::vector<json>> AddMeshNodes(const Scene& scene, const std::string& name) {
    // One mesh per (skin, morph set): glTF gives a mesh one set of morph weights, and every
    // primitive of it the same targets.
    std::vector<std::pair<int, int>> groups;
    for (const Primitive& p : scene.primitives)
      if (!p.indices.empty() && std::find(groups.begin(), groups.end(), std::make_pair(p.skin, p.morph_set)) == groups.end())
        groups.emplace_back(p.skin, p.morph_set);
    std::sort(groups.begin(), groups.end(), [](const std::pair<int, int>& a, const std::pair<int, int>& b) {
      if ((a.first < 0) != (b.first < 0)) return a.first >= 0;
      return a < b;
    });
    std::vector<json> out;
    for (const auto& [skin, morph_set] : groups) {
      if (skin >= int(scene.skins.size())) return Internal("primitive of '" + name + "' refers to a skin the scene does not have");
      if (morph_set >= int(scene.morph_sets.size()))
        return Internal("primitive of '" + name + "' refers to a morph set the scene does not have");
      std::string label = name;
      if (groups.size() > 1 && skin >= 0) label += "-skin" + std::to_string(skin);
      if (groups.size() > 1 && morph_set >= 0) {
        const std::string& set = scene.morph_sets[size_t(morph_set)].name;
        label += set.empty() ? "-morph" + std::to_string(morph_set) : "-" + set;
      }
      ASSIGN_OR_RETURN(int mesh, AddMesh(scene, label, skin, morph_set));
      json node = {{"name", label}, {"mesh", mesh}};
      if (skin >= 0) node["skin"] = skin;
      // Positions relative to the scene's origin: the node puts them back in place (a static
      // scene's; a skinned one is written in its own frame, Placed).
      if (skin < 0 && scene.origin != std::array<double, 3>{0, 0, 0}) node["translation"] = scene.origin;
      out.push_back(std::move(node));
    }
    return out;
  }

  // The scene's skeleton nodes (appended to `nodes`, their roots to `roots`) and skins. Written
  // once per file: every LOD of a chain shares its original's skeleton.
  Status AddSkeleton(const Scene& scene, json& nodes, json& roots) {
    if (scene.nodes.empty() && scene.skins.empty()) return Status::Ok();
    if (skeleton_written_) return Internal("a second skeleton in one file");
    skeleton_written_ = true;
    const size_t base = nodes.size();
    skeleton_base_ = base;
    skeleton_nodes_ = scene.nodes.size();
    std::vector<json> children(scene.nodes.size(), json::array());
    for (size_t i = 0; i < scene.nodes.size(); ++i) {
      const Node& n = scene.nodes[i];
      if (n.parent >= int(i)) return Internal("node " + std::to_string(i) + " comes before its parent");
      if (n.parent >= 0) children[size_t(n.parent)].push_back(base + i);
      else roots.push_back(base + i);
    }
    for (size_t i = 0; i < scene.nodes.size(); ++i) {
      const Node& n = scene.nodes[i];
      json jn = json::object();
      if (!n.name.empty()) jn["name"] = n.name;
      if (!children[i].empty()) jn["children"] = children[i];
      if (n.has_matrix) {
        jn["matrix"] = n.matrix;
      } else {
        if (n.translation != std::array<double, 3>{0, 0, 0}) jn["translation"] = n.translation;
        if (n.rotation != std::array<double, 4>{0, 0, 0, 1}) jn["rotation"] = n.rotation;
        if (n.scale != std::array<double, 3>{1, 1, 1}) jn["scale"] = n.scale;
      }
      nodes.push_back(std::move(jn));
    }
    for (const Skin& sk : scene.skins) {
      if (sk.joints.size() != sk.inverse_bind.size()) return Internal("skin '" + sk.name + "': one inverse bind matrix per joint expected");
      json joints = json::array();
      for (int j : sk.joints) {
        if (j < 0 || j >= int(scene.nodes.size())) return Internal("skin '" + sk.name + "': a joint is not a node");
        joints.push_back(base + size_t(j));
      }
      json js = {{"joints", joints},
                 {"inverseBindMatrices",
                  glb.AddAccessor({{"bufferView", glb.AddView(sk.inverse_bind.data(), sk.inverse_bind.size() * 64)},
                                   {"componentType", kFloat}, {"count", sk.inverse_bind.size()}, {"type", "MAT4"}})}};
      if (!sk.name.empty()) js["name"] = sk.name;
      if (sk.skeleton >= 0 && sk.skeleton < int(scene.nodes.size())) js["skeleton"] = base + size_t(sk.skeleton);
      skins.push_back(std::move(js));
    }
    return Status::Ok();
  }

  // The scene's animations, once per file, after every node is in `nodes`: a joint's track
  // drives its skeleton node (AddSkeleton), a morph set's weights every mesh node of that set
  // (each LOD of a chain has its own; one sampler serves them all). A track with nothing to drive
  // in this file (its set went with a remesh) is left out, and an animation of nothing with it.
  Status AddAnimations(const Scene& scene, const json& nodes) {
    if (animations_written_) return Internal("a second set of animations in one file");
    animations_written_ = true;
    for (const Animation& a : scene.animations) {
      json samplers_json = json::array(), channels = json::array();
      for (const AnimationTrack& t : a.tracks) {
        const bool weights = t.path == AnimationTrack::Path::kWeights;
        std::vector<size_t> targets;
        if (weights) {
          if (t.node < 0 || t.node >= int(scene.morph_sets.size())) return Internal("animation '" + a.name + "': a bad weights track");
          for (size_t i = 0; i < nodes.size(); ++i)
            if (nodes[i].contains("mesh") && mesh_morph_set_.at(nodes[i]["mesh"].get<size_t>()) == t.node) targets.push_back(i);
        } else {
          if (!skeleton_written_) continue;  // no skeleton in this file to move
          if (t.node < 0 || size_t(t.node) >= skeleton_nodes_) return Internal("animation '" + a.name + "': a bad track");
          targets.push_back(skeleton_base_ + size_t(t.node));
        }
        if (targets.empty()) continue;
        if (t.times.empty()) return Internal("animation '" + a.name + "': a track without keyframes");
        const size_t components = weights ? scene.morph_sets[size_t(t.node)].weights.size() : t.path == AnimationTrack::Path::kRotation ? 4 : 3;
        const size_t per_key = t.interpolation == AnimationTrack::Interpolation::kCubicSpline ? 3 : 1;
        if (components == 0 || t.values.size() != t.times.size() * per_key * components)
          return Internal("animation '" + a.name + "': values do not match times");
        const auto [lo, hi] = std::minmax_element(t.times.begin(), t.times.end());
        const int input = glb.AddAccessor({{"bufferView", glb.AddView(t.times.data(), t.times.size() * 4)}, {"componentType", kFloat},
                                           {"count", t.times.size()}, {"type", "SCALAR"}, {"min", {*lo}}, {"max", {*hi}}});
        const int output = glb.AddAccessor({{"bufferView", glb.AddView(t.values.data(), t.values.size() * 4)}, {"componentType", kFloat},
                                            {"count", weights ? t.values.size() : t.values.size() / components},
                                            {"type", weights ? "SCALAR" : components == 4 ? "VEC4" : "VEC3"}});
        const char* interpolation = t.interpolation == AnimationTrack::Interpolation::kStep          ? "STEP"
                                    : t.interpolation == AnimationTrack::Interpolation::kCubicSpline ? "CUBICSPLINE"
                                                                                                     : "LINEAR";
        const char* path = weights ? "weights"
                           : t.path == AnimationTrack::Path::kRotation ? "rotation"
                           : t.path == AnimationTrack::Path::kScale    ? "scale"
                                                                       : "translation";
        for (size_t node : targets) channels.push_back({{"sampler", samplers_json.size()}, {"target", {{"node", node}, {"path", path}}}});
        samplers_json.push_back({{"input", input}, {"output", output}, {"interpolation", interpolation}});
      }
      if (channels.empty()) continue;
      json ja = {{"channels", channels}, {"samplers", samplers_json}};
      if (!a.name.empty()) ja["name"] = a.name;
      animations.push_back(std::move(ja));
    }
    return Status::Ok();
  }

  StatusOr<Bytes> Finish(json nodes, json scene_nodes, std::vector<std::string> extensions_used = {}) {
    json root;
    root["asset"] = {{"version", "2.0"}, {"generator", options_.generator}};
    root["meshes"] = meshes;
    root["nodes"] = std::move(nodes);
    if (!skins.empty()) root["skins"] = skins;
    if (!animations.empty()) root["animations"] = animations;
    root["scenes"] = json::array({{{"nodes", std::move(scene_nodes)}}});
    root["scene"] = 0;
    if (!materials.empty()) root["materials"] = materials;
    if (!textures.empty()) root["textures"] = textures;
    if (!images.empty()) root["images"] = images;
    if (!samplers.empty()) root["samplers"] = samplers;
    extensions_used.insert(extensions_used.end(), material_extensions_.begin(), material_extensions_.end());
    std::vector<std::string> required;
    if (options_.draco) {
      extensions_used.push_back("KHR_draco_mesh_compression");
      required.push_back("KHR_draco_mesh_compression");
    }
    if (!extensions_used.empty()) root["extensionsUsed"] = extensions_used;
    if (!required.empty()) root["extensionsRequired"] = required;
    return glb.Finish(root);
  }

 private:
  // Index of an equal entry already in `array`, else appends it.
  static int Intern(json& array, const json& value) {
    for (size_t i = 0; i < array.size(); ++i)
      if (array[i] == value) return int(i);
    array.push_back(value);
    return int(array.size() - 1);
  }

  const ExportOptions& options_;
  GlbBuilder glb;
  json materials = json::array(), textures = json::array(), images = json::array(), samplers = json::array();
  json meshes = json::array();
  json skins = json::array(), animations = json::array();
  bool skeleton_written_ = false, animations_written_ = false;
  size_t skeleton_base_ = 0, skeleton_nodes_ = 0;  // where AddSkeleton put the scene's nodes
  std::vector<int> mesh_morph_set_;                // per mesh written: its morph set, -1 = none
  std::map<std::string, int> image_index_;
  std::set<std::string> material_extensions_;  // KHR_materials_* the materials written use
};

// `scene` as the exporter writes it: a skinned scene with an origin (MoveToOrigin onto a far
// static one) is moved back to zero, since glTF places a skinned mesh by its joints alone.
const Scene& Placed(const Scene& scene, std::optional<Scene>& copy) {
  if (scene.skins.empty() || scene.origin == std::array<double, 3>{0, 0, 0}) return scene;
  copy = scene;
  MoveToOrigin(*copy, {0, 0, 0});
  return *copy;
}

}  // namespace

std::string DracoVersion() { return draco::kDracoVersion; }

std::string AssetName(const std::string& file) {
  const std::string stem = std::filesystem::path(file).stem().string();
  return stem.empty() ? "lodsmith" : stem;
}

Bytes GlbContainer(std::string_view json, const uint8_t* bin, size_t bin_length) {
  const size_t json_padded = (json.size() + 3) / 4 * 4, bin_padded = (bin_length + 3) / 4 * 4;
  const size_t total = 12 + 8 + json_padded + (bin ? 8 + bin_padded : 0);
  Bytes out;
  out.reserve(total);
  auto u32 = [&](uint64_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(uint8_t(v >> (8 * i)));  // little-endian
  };
  u32(0x46546C67);  // "glTF"
  u32(2);
  u32(total);
  u32(json_padded);
  u32(0x4E4F534A);  // JSON
  out.insert(out.end(), json.begin(), json.end());
  out.resize(out.size() + json_padded - json.size(), ' ');
  if (bin) {
    u32(bin_padded);
    u32(0x004E4942);  // BIN
    out.insert(out.end(), bin, bin + bin_length);
    out.resize(out.size() + bin_padded - bin_length, 0);
  }
  return out;
}

StatusOr<Bytes> ExportGlb(const Scene& input, const ExportOptions& options) {
  if (options.draco) RETURN_IF_ERROR(ValidateDracoOptions(options.draco_options));
  std::optional<Scene> copy;
  const Scene& scene = Placed(input, copy);
  if (scene.triangle_count() == 0) return InvalidArgument("nothing to export: the scene has no triangles");
  GlbWriter w(options);
  ASSIGN_OR_RETURN(std::vector<json> mesh_nodes, w.AddMeshNodes(scene, options.name.empty() ? "lodsmith" : options.name));
  json nodes = json::array(), roots = json::array();
  for (json& n : mesh_nodes) {
    roots.push_back(nodes.size());
    nodes.push_back(std::move(n));
  }
  RETURN_IF_ERROR(w.AddSkeleton(scene, nodes, roots));
  RETURN_IF_ERROR(w.AddAnimations(scene, nodes));
  return w.Finish(std::move(nodes), std::move(roots));
}

StatusOr<Bytes> ExportLodChainGlb(const std::vector<const Scene*>& input, const std::vector<double>& screen_coverage,
                                  const ExportOptions& options) {
  if (options.draco) RETURN_IF_ERROR(ValidateDracoOptions(options.draco_options));
  if (input.empty()) return InvalidArgument("nothing to export: no LODs");
  std::vector<std::optional<Scene>> copies(input.size());
  std::vector<const Scene*> lods;
  for (size_t i = 0; i < input.size(); ++i) lods.push_back(&Placed(*input[i], copies[i]));
  if (screen_coverage.size() != lods.size()) return InvalidArgument("one screen-coverage value per LOD is needed");
  GlbWriter w(options);
  // One node per LOD, ids 0..n-1 (MSFT_lod names them); a LOD with both skinned and static
  // primitives (or several skins) has its further mesh nodes as the LOD node's children, after
  // them. The skeleton is the first skinned LOD's; every LOD of one original shares it.
  json nodes = json::array();
  std::vector<std::vector<json>> extra(lods.size());
  const Scene* skeleton = nullptr;
  for (size_t i = 0; i < lods.size(); ++i) {
    if (lods[i]->triangle_count() == 0) return InvalidArgument("LOD " + std::to_string(i) + " has no triangles");
    const std::string name = options.name.empty() ? "lod" + std::to_string(i) : options.name + "_LOD" + std::to_string(i);
    ASSIGN_OR_RETURN(std::vector<json> mesh_nodes, w.AddMeshNodes(*lods[i], name));
    if (mesh_nodes.empty()) return InvalidArgument("LOD " + std::to_string(i) + " has no triangles");
    nodes.push_back(std::move(mesh_nodes[0]));
    extra[i].assign(std::make_move_iterator(mesh_nodes.begin() + 1), std::make_move_iterator(mesh_nodes.end()));
    if (!lods[i]->skins.empty()) {
      if (!skeleton) skeleton = lods[i];
      else if (lods[i]->nodes.size() != skeleton->nodes.size() || lods[i]->skins.size() != skeleton->skins.size())
        return InvalidArgument("LOD " + std::to_string(i) + " has another skeleton than LOD 0: the LODs of one chain share one");
    }
  }
  for (size_t i = 0; i < lods.size(); ++i)
    for (json& n : extra[i]) {
      nodes[i]["children"].push_back(nodes.size());
      nodes.push_back(std::move(n));
    }
  json roots = json::array({0});
  if (skeleton) RETURN_IF_ERROR(w.AddSkeleton(*skeleton, nodes, roots));
  // The animations of the original every LOD was made from: its skeleton's, else (morph
  // weights only) the first LOD's that has any.
  const Scene* animated = skeleton;
  for (size_t i = 0; i < lods.size() && !animated; ++i)
    if (!lods[i]->animations.empty()) animated = lods[i];
  if (animated) RETURN_IF_ERROR(w.AddAnimations(*animated, nodes));
  // MSFT_lod: the first node lists the lower LODs; MSFT_screencoverage (in extras) gives the
  // screen-coverage thresholds, one per LOD.
  json ids = json::array();
  for (size_t i = 1; i < lods.size(); ++i) ids.push_back(i);
  if (lods.size() > 1) nodes[0]["extensions"] = {{"MSFT_lod", {{"ids", ids}}}};
  nodes[0]["extras"] = {{"MSFT_screencoverage", screen_coverage}};
  std::vector<std::string> used;
  if (lods.size() > 1) used.push_back("MSFT_lod");
  return w.Finish(nodes, roots, used);
}

}  // namespace lodsmith
