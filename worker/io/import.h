// Asset import: glTF 2.0 (.glb, .gltf with data URIs or side files), OBJ + MTL. The result is a
// flattened Scene in world space. Every size a file declares is checked against ImportLimits
// before it is allocated; every side file is read through an AssetBundle rooted at the main
// file's folder. Errors name the file and the problem.
#pragma once

#include <filesystem>
#include <string>

#include "core/scene.h"
#include "core/status.h"
#include "io/bundle.h"
#include "io/limits.h"

namespace lodsmith {

struct ImportOptions {
  ImportLimits limits;
  bool decode_images = true;  // false: skip textures (geometry-only tools such as `score`)
};

// Picks the importer from the file's magic bytes and extension.
StatusOr<Scene> ImportScene(const std::filesystem::path& path, const ImportOptions& options = {});
// The same with the file's bytes already read (side files still come from its folder).
StatusOr<Scene> ImportScene(const std::filesystem::path& path, const Bytes& file, const ImportOptions& options = {});

// glTF from bytes already read: `name` is used in messages and to tell .glb from .gltf (by magic),
// side files come from `bundle`.
StatusOr<Scene> ImportGltf(const Bytes& bytes, const std::string& name, AssetBundle& bundle,
                           const ImportOptions& options);
// OBJ text, with MTL files and textures from `bundle`.
StatusOr<Scene> ImportObj(const Bytes& bytes, const std::string& name, AssetBundle& bundle,
                          const ImportOptions& options);

// PLY (ASCII or binary) and STL (ASCII or binary), one untextured primitive.
StatusOr<Scene> ImportPly(const Bytes& bytes, const std::string& name, const ImportOptions& options);
StatusOr<Scene> ImportStl(const Bytes& bytes, const std::string& name, const ImportOptions& options);

// Checks the invariants every importer guarantees (indices in range, attribute sizes, finite
// positions, limits) and drops triangles with repeated indices. Called by every importer.
Status FinalizeScene(Scene& scene, const ImportLimits& limits);

}  // namespace lodsmith
