// The formats read through Open Asset Import Library (FBX, COLLADA, 3DS, DirectX .x, OFF, ...):
// each file is converted to a GLB by the lodsmith-assimp process (assimp_helper.cpp) under
// memory, CPU-time and wall-clock limits, and the GLB goes through the glTF importer like any
// other. A crash or hang of the converter is an error for that file only.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/scene.h"
#include "core/status.h"
#include "io/bundle.h"
#include "io/import.h"

namespace lodsmith {

// True for an extension (lower case, with the dot) that lodsmith reads through assimp.
bool IsAssimpFormat(const std::string& ext);
// The extensions, for messages: ".fbx, .dae, ...".
std::string AssimpFormatList();

// The file's scene: `bytes` are its contents, `root` the folder its side files come from.
StatusOr<Scene> ImportAssimp(const Bytes& bytes, const std::string& name, const std::filesystem::path& root,
                             const ImportOptions& options);

// The side files the converter reads for the file (`bytes`, named `name`, in the folder `root`):
// textures, MTL, external parts, as bundle paths relative to `root`.
StatusOr<std::vector<std::string>> ListAssimpSideFiles(const Bytes& bytes, const std::string& name,
                                                       const std::filesystem::path& root, const ImportLimits& limits);

}  // namespace lodsmith
