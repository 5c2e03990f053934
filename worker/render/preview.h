// A small software renderer: orthographic, z-buffered triangles, base colour (factor x texture,
// sampled as the colour grid samples it, x vertex colour), optionally lit by one directional
// light plus ambient. Plain data in, RGBA8 pixels out; encoding is the caller's business.
//  - RenderView: any view direction, framed by a given box (so an original and its LOD are
//    drawn in the same frame), unlit for colour comparisons; pixels the scene covers get alpha
//    255, the rest the background.
//  - RenderPreview: the report's three-quarter lit view.
#pragma once

#include <array>
#include <optional>

#include "core/scene.h"

namespace lodsmith {

struct ViewOptions {
  int width = 256, height = 256;
  std::array<float, 3> direction{0, 0, 1};  // from the object towards the viewer
  std::optional<Box> frame;                 // the box to frame (default: the scene's bounds)
  bool lit = false;
  uint8_t background[4] = {0, 0, 0, 0};
};

Image RenderView(const Scene& scene, const ViewOptions& options);

// The 14 directions of a colour comparison: the 6 axes and the 8 cube diagonals.
std::array<std::array<float, 3>, 14> ComparisonViews();

struct PreviewOptions {
  int width = 192, height = 192;
  float yaw_degrees = 35, pitch_degrees = 20;
  uint8_t background[4] = {246, 246, 246, 255};
};

Image RenderPreview(const Scene& scene, const PreviewOptions& options = {});

}  // namespace lodsmith
