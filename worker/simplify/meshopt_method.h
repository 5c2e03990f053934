// The `meshopt` method: meshoptimizer's meshopt_simplify on the welded original, as a peer
// candidate and benchmark baseline. meshoptimizer is not progressive, so each target is its own
// run from the full mesh. Attributes are carried (vertices are kept, not re-placed).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "simplify/simplify.h"

namespace lodsmith {

struct MeshoptOptions {
  bool lock_border = false;
  // Repeats of a triangle (RepeatedTriangles, by welded position) are dropped before
  // meshopt_simplify sees them, as direct drops them; about 60 ns a triangle.
  bool drop_repeats = true;
};

// meshoptimizer's version, e.g. "0.18" (for reports).
std::string MeshoptimizerVersion();

// Meshes whose hub positions (HubFanWork) would cost meshoptimizer's simplifier more than this
// (about 4 s: one vertex in 16,000 triangles) are refused with kUnimplemented.
constexpr uint64_t kMeshoptMaxFanWork = 1'000'000'000;
// Why such a mesh is refused (the error's message and the sweep's warning).
inline constexpr const char* kMeshoptHubReason =
    "vertices in tens of thousands of triangles, where meshoptimizer's simplifier takes quadratic time";

// One Lod per target, in the order given. Lod::error is meshoptimizer's own (relative) error
// scaled to object space by the bounding box's longest side.
StatusOr<std::vector<Lod>> MeshoptSimplify(const std::vector<Primitive>& input, const std::vector<size_t>& targets,
                                           const MeshoptOptions& options = {});

}  // namespace lodsmith
