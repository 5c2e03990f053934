// A structural check of glTF 2.0 JSON against the core schema's property types (objects where
// objects belong, non-negative integer indices, numbers, strings, booleans, extension objects).
// tinygltf silently ignores mistyped properties; lodsmith refuses them with the JSON pointer of
// the first offender, e.g. "/materials/0/normalTexture/scale: expected a number, got a string".
#pragma once

#include <nlohmann/json_fwd.hpp>

#include "core/status.h"

namespace lodsmith {

Status CheckGltfSchema(const nlohmann::json& root);

}  // namespace lodsmith
