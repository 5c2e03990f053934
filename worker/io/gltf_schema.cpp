#include "io/gltf_schema.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <functional>
#include <map>
#include <string>

namespace lodsmith {
namespace {

using json = nlohmann::json;

enum class Kind { kAny, kString, kBool, kNumber, kIndex, kNumbers, kStrings, kObject, kObjectArray, kIndexMap, kIndexArray };

struct Rule;
using Schema = std::map<std::string, Rule>;
struct Rule {
  Kind kind = Kind::kAny;
  const Schema* schema = nullptr;  // for kObject / kObjectArray
};

const char* TypeName(const json& j) {
  switch (j.type()) {
    case json::value_t::null: return "null";
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::string: return "a string";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float: return "a number";
    default: return "an unknown value";
  }
}

bool IsIndex(const json& j) {
  if (j.is_number_unsigned()) return true;
  if (j.is_number_integer()) return j.get<int64_t>() >= 0;
  if (j.is_number_float()) {
    const double d = j.get<double>();
    // Range first: converting an out-of-range double to an integer is undefined (fuzz_gltf).
    return d >= 0 && d < 4294967296.0 && d == std::floor(d);
  }
  return false;
}

Status Fail(const std::string& path, const char* expected, const json& got) {
  return InvalidArgument(path + ": expected " + expected + ", got " + TypeName(got));
}

Status CheckObject(const json& j, const std::string& path, const Schema& schema);

Status CheckValue(const json& j, const std::string& path, const Rule& rule) {
  switch (rule.kind) {
    case Kind::kAny: return Status::Ok();
    case Kind::kString: return j.is_string() ? Status::Ok() : Fail(path, "a string", j);
    case Kind::kBool: return j.is_boolean() ? Status::Ok() : Fail(path, "a boolean", j);
    case Kind::kNumber: return j.is_number() ? Status::Ok() : Fail(path, "a number", j);
    case Kind::kIndex: return IsIndex(j) ? Status::Ok() : Fail(path, "a non-negative integer", j);
    case Kind::kNumbers:
      if (!j.is_array()) return Fail(path, "an array of numbers", j);
      for (size_t i = 0; i < j.size(); ++i)
        if (!j[i].is_number()) return Fail(path + "/" + std::to_string(i), "a number", j[i]);
      return Status::Ok();
    case Kind::kStrings:
      if (!j.is_array()) return Fail(path, "an array of strings", j);
      for (size_t i = 0; i < j.size(); ++i)
        if (!j[i].is_string()) return Fail(path + "/" + std::to_string(i), "a string", j[i]);
      return Status::Ok();
    case Kind::kIndexArray:
      if (!j.is_array()) return Fail(path, "an array of indices", j);
      for (size_t i = 0; i < j.size(); ++i)
        if (!IsIndex(j[i])) return Fail(path + "/" + std::to_string(i), "a non-negative integer", j[i]);
      return Status::Ok();
    case Kind::kIndexMap:
      if (!j.is_object()) return Fail(path, "an object", j);
      for (const auto& [k, v] : j.items())
        if (!IsIndex(v)) return Fail(path + "/" + k, "a non-negative integer", v);
      return Status::Ok();
    case Kind::kObject:
      if (!j.is_object()) return Fail(path, "an object", j);
      return rule.schema ? CheckObject(j, path, *rule.schema) : Status::Ok();
    case Kind::kObjectArray:
      if (!j.is_array()) return Fail(path, "an array", j);
      for (size_t i = 0; i < j.size(); ++i) {
        const std::string p = path + "/" + std::to_string(i);
        if (!j[i].is_object()) return Fail(p, "an object", j[i]);
        if (rule.schema) RETURN_IF_ERROR(CheckObject(j[i], p, *rule.schema));
      }
      return Status::Ok();
  }
  return Status::Ok();
}

Status CheckObject(const json& j, const std::string& path, const Schema& schema) {
  for (const auto& [key, value] : j.items()) {
    const std::string p = path + "/" + key;
    if (key == "extensions") {
      if (!value.is_object()) return Fail(p, "an object", value);
      // Every extension (KHR_, EXT_, vendor) is specified as a JSON object.
      for (const auto& [name, ext] : value.items())
        if (!ext.is_object()) return Fail(p + "/" + name, "an object", ext);
      continue;
    }
    if (key == "extras") continue;
    if (key == "name") {
      RETURN_IF_ERROR(CheckValue(value, p, {Kind::kString}));
      continue;
    }
    auto it = schema.find(key);
    if (it != schema.end()) RETURN_IF_ERROR(CheckValue(value, p, it->second));
  }
  return Status::Ok();
}

const Schema& RootSchema() {
  static const Schema texture_info = {{"index", {Kind::kIndex}}, {"texCoord", {Kind::kIndex}},
                                      {"scale", {Kind::kNumber}}, {"strength", {Kind::kNumber}}};
  static const Schema pbr = {{"baseColorFactor", {Kind::kNumbers}}, {"baseColorTexture", {Kind::kObject, &texture_info}},
                             {"metallicFactor", {Kind::kNumber}}, {"roughnessFactor", {Kind::kNumber}},
                             {"metallicRoughnessTexture", {Kind::kObject, &texture_info}}};
  static const Schema material = {{"pbrMetallicRoughness", {Kind::kObject, &pbr}},
                                  {"normalTexture", {Kind::kObject, &texture_info}},
                                  {"occlusionTexture", {Kind::kObject, &texture_info}},
                                  {"emissiveTexture", {Kind::kObject, &texture_info}},
                                  {"emissiveFactor", {Kind::kNumbers}}, {"alphaMode", {Kind::kString}},
                                  {"alphaCutoff", {Kind::kNumber}}, {"doubleSided", {Kind::kBool}}};
  static const Schema target = {};
  static const Schema primitive = {{"attributes", {Kind::kIndexMap}}, {"indices", {Kind::kIndex}},
                                   {"material", {Kind::kIndex}}, {"mode", {Kind::kIndex}},
                                   {"targets", {Kind::kObjectArray, &target}}};
  static const Schema mesh = {{"primitives", {Kind::kObjectArray, &primitive}}, {"weights", {Kind::kNumbers}}};
  static const Schema node = {{"children", {Kind::kIndexArray}}, {"mesh", {Kind::kIndex}}, {"skin", {Kind::kIndex}},
                              {"camera", {Kind::kIndex}}, {"matrix", {Kind::kNumbers}}, {"translation", {Kind::kNumbers}},
                              {"rotation", {Kind::kNumbers}}, {"scale", {Kind::kNumbers}}, {"weights", {Kind::kNumbers}}};
  static const Schema sparse_part = {{"bufferView", {Kind::kIndex}}, {"byteOffset", {Kind::kIndex}},
                                     {"componentType", {Kind::kIndex}}};
  static const Schema sparse = {{"count", {Kind::kIndex}}, {"indices", {Kind::kObject, &sparse_part}},
                                {"values", {Kind::kObject, &sparse_part}}};
  static const Schema accessor = {{"bufferView", {Kind::kIndex}}, {"byteOffset", {Kind::kIndex}},
                                  {"componentType", {Kind::kIndex}}, {"normalized", {Kind::kBool}},
                                  {"count", {Kind::kIndex}}, {"type", {Kind::kString}}, {"max", {Kind::kNumbers}},
                                  {"min", {Kind::kNumbers}}, {"sparse", {Kind::kObject, &sparse}}};
  static const Schema buffer_view = {{"buffer", {Kind::kIndex}}, {"byteOffset", {Kind::kIndex}},
                                     {"byteLength", {Kind::kIndex}}, {"byteStride", {Kind::kIndex}},
                                     {"target", {Kind::kIndex}}};
  static const Schema buffer = {{"uri", {Kind::kString}}, {"byteLength", {Kind::kIndex}}};
  static const Schema image = {{"uri", {Kind::kString}}, {"mimeType", {Kind::kString}}, {"bufferView", {Kind::kIndex}}};
  static const Schema sampler = {{"magFilter", {Kind::kIndex}}, {"minFilter", {Kind::kIndex}},
                                 {"wrapS", {Kind::kIndex}}, {"wrapT", {Kind::kIndex}}};
  static const Schema texture = {{"sampler", {Kind::kIndex}}, {"source", {Kind::kIndex}}};
  static const Schema scene = {{"nodes", {Kind::kIndexArray}}};
  static const Schema asset = {{"version", {Kind::kString}}, {"minVersion", {Kind::kString}},
                               {"generator", {Kind::kString}}, {"copyright", {Kind::kString}}};
  static const Schema root = {
      {"asset", {Kind::kObject, &asset}}, {"scene", {Kind::kIndex}}, {"scenes", {Kind::kObjectArray, &scene}},
      {"nodes", {Kind::kObjectArray, &node}}, {"meshes", {Kind::kObjectArray, &mesh}},
      {"accessors", {Kind::kObjectArray, &accessor}}, {"bufferViews", {Kind::kObjectArray, &buffer_view}},
      {"buffers", {Kind::kObjectArray, &buffer}}, {"images", {Kind::kObjectArray, &image}},
      {"samplers", {Kind::kObjectArray, &sampler}}, {"textures", {Kind::kObjectArray, &texture}},
      {"materials", {Kind::kObjectArray, &material}}, {"skins", {Kind::kObjectArray}},
      {"cameras", {Kind::kObjectArray}}, {"animations", {Kind::kObjectArray}},
      {"extensionsUsed", {Kind::kStrings}}, {"extensionsRequired", {Kind::kStrings}}};
  return root;
}

}  // namespace

Status CheckGltfSchema(const json& root) {
  if (!root.is_object()) return InvalidArgument("the glTF JSON is not an object");
  return CheckObject(root, "", RootSchema());
}

}  // namespace lodsmith
