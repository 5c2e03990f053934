// Caps that every importer checks *before* it allocates for what a file declares. The defaults
// admit any real game asset (hundreds of MB, tens of millions of triangles) and refuse what would
// exhaust a build-farm worker. All sizes are in bytes or elements.
#pragma once

#include <cstdint>

namespace lodsmith {

struct ImportLimits {
  uint64_t max_file_bytes = 1ull << 30;        // one file of the bundle (1 GiB)
  uint64_t max_total_bytes = 2ull << 30;       // all files and buffers of one asset (2 GiB)
  uint64_t max_accessor_elements = 1ull << 27; // elements in one accessor (134 M)
  uint64_t max_triangles = 1ull << 26;         // triangles in the flattened scene (67 M)
  uint64_t max_vertices = 1ull << 26;          // vertices in the flattened scene
  uint32_t max_image_dimension = 16384;        // width or height of one image
  uint64_t max_image_pixels = 1ull << 26;      // width * height of one image (64 M pixels)
  uint64_t max_decoded_image_bytes = 1ull << 30;  // decoded pixels of all images
  uint32_t max_nodes = 1u << 20;               // glTF nodes
  uint32_t max_node_depth = 256;               // glTF node hierarchy depth
  uint64_t max_instances = 1u << 20;           // mesh instances after expanding the node tree
  uint64_t max_skin_joints = 1u << 20;         // joints over every carried skin (one per skinned
                                               // mesh and node transform), each with a 64-byte matrix
  uint64_t max_animation_values = 1ull << 27;  // keyframe times and values over all animations
  uint64_t max_morph_values = 1ull << 26;      // morph target displacement components (3 per vertex,
                                               // per target and attribute) over all primitives
  // What Draco may allocate (cumulatively) to decode one compressed mesh: 16 MiB plus this many
  // bytes per compressed byte, and never more than max_draco_decode_bytes. Draco sizes its
  // buffers from counts in the stream; a legitimate stream needs 6-3,200 bytes per byte (3,190 on
  // a flat 2 M-triangle grid at 11 bits, the most compressible case measured), a hostile one
  // millions.
  uint64_t draco_decode_bytes_per_byte = 16384;
  uint64_t max_draco_decode_bytes = 16ull << 30;
  // The converter process for the formats read through assimp (FBX, COLLADA, ...: assimp_import.h):
  // its address space, and its CPU and wall-clock time; over either, the file fails by name.
  uint64_t max_converter_memory_bytes = 8ull << 30;
  uint32_t max_converter_seconds = 300;
};

}  // namespace lodsmith
