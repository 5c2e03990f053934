// A GLB whose one primitive is KHR_draco_mesh_compression over `draco` (POSITION from Draco
// attribute 0): how a raw Draco stream reaches the import's Draco path, for the Draco fuzz harness
// and the import tests.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "io/export.h"

namespace lodsmith::test {

inline Bytes DracoGlb(const uint8_t* draco, size_t size) {
  const std::string json =
      R"({"asset":{"version":"2.0"},"extensionsUsed":["KHR_draco_mesh_compression"],)"
      R"("extensionsRequired":["KHR_draco_mesh_compression"],"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"extensions":{"KHR_draco_mesh_compression":)"
      R"({"bufferView":0,"attributes":{"POSITION":0}}}}]}],)"
      R"("accessors":[{"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,1]},)"
      R"({"componentType":5125,"count":3,"type":"SCALAR"}],)"
      R"("bufferViews":[{"buffer":0,"byteLength":)" + std::to_string(size) + R"(}],"buffers":[{"byteLength":)" +
      std::to_string(size) + "}]}";
  return GlbContainer(json, draco, size);
}

}  // namespace lodsmith::test
