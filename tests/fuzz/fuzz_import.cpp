// libFuzzer harnesses for every decoder that takes bytes from users. One source, one binary per
// format (LODSMITH_FUZZ_FORMAT): the input is the whole file; side files resolve against an empty
// bundle folder, so only the file itself is exercised. Limits are small so a declared size that
// slips past a check shows up as an allocation failure (ASan) instead of passing silently.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <string_view>

#include <unistd.h>

#include "../draco_glb.h"
#include "io/bundle.h"
#include "io/export.h"
#include "io/image_io.h"
#include "io/import.h"

#ifndef LODSMITH_FUZZ_FORMAT
#error "define LODSMITH_FUZZ_FORMAT"
#endif

namespace {

lodsmith::ImportOptions FuzzOptions() {
  lodsmith::ImportOptions o;
  o.limits.max_file_bytes = 16 << 20;
  o.limits.max_total_bytes = 64 << 20;
  o.limits.max_accessor_elements = 1 << 20;
  o.limits.max_triangles = 1 << 20;
  o.limits.max_vertices = 1 << 20;
  o.limits.max_image_dimension = 4096;
  o.limits.max_image_pixels = 1 << 22;
  o.limits.max_decoded_image_bytes = 64 << 20;
  o.limits.max_nodes = 1 << 14;
  o.limits.max_instances = 1 << 14;
  // Draco's decode budget (proportional to the stream's size) capped well under libFuzzer's
  // -malloc_limit_mb and its -timeout: a budget spent on one-bit flags (vector<bool>) is 8 loop
  // iterations a byte, about 4 s of ASan time for 32 MiB.
  o.limits.max_draco_decode_bytes = 32 << 20;
  return o;
}

const std::filesystem::path& EmptyBundle() {
  static const std::filesystem::path dir = [] {
    auto d = std::filesystem::temp_directory_path() / ("lodsmith-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const lodsmith::Bytes bytes(data, data + size);
  const lodsmith::ImportOptions options = FuzzOptions();
  lodsmith::AssetBundle bundle(EmptyBundle(), options.limits);
  const std::string format = LODSMITH_FUZZ_FORMAT;
  if (format == "gltf") {
    (void)lodsmith::ImportGltf(bytes, "fuzz.gltf", bundle, options);
  } else if (format == "glb") {
    (void)lodsmith::ImportGltf(bytes, "fuzz.glb", bundle, options);
  } else if (format == "obj") {
    // OBJ + MTL: the part after a line "#MTL" is the material library "m.mtl" (the OBJ can name
    // it with "mtllib m.mtl"), written into the bundle folder for this run.
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    const size_t cut = text.find("\n#MTL\n");
    const auto mtl = EmptyBundle() / "m.mtl";
    if (cut != std::string_view::npos) {
      FILE* f = std::fopen(mtl.c_str(), "wb");
      if (f) {
        std::fwrite(text.data() + cut + 6, 1, text.size() - cut - 6, f);
        std::fclose(f);
      }
      (void)lodsmith::ImportObj(lodsmith::Bytes(data, data + cut), "fuzz.obj", bundle, options);
      std::filesystem::remove(mtl);
    } else {
      (void)lodsmith::ImportObj(bytes, "fuzz.obj", bundle, options);
    }
  } else if (format == "ply") {
    (void)lodsmith::ImportPly(bytes, "fuzz.ply", options);
  } else if (format == "stl") {
    (void)lodsmith::ImportStl(bytes, "fuzz.stl", options);
  } else if (format == "draco") {
    (void)lodsmith::ImportGltf(lodsmith::test::DracoGlb(data, size), "fuzz-draco.glb", bundle, options);
  } else if (format == "image") {
    (void)lodsmith::DecodeImage(bytes, "fuzz.tga", options.limits);  // a TGA has no magic number: only its name makes one
  }
  return 0;
}
