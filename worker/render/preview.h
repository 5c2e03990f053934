// A small software preview of a scene (for report.html): orthographic three-quarter view,
// z-buffered triangles, base colour (factor x texture, sampled as the colour grid samples it, x
// vertex colour) lit by one directional
// light plus ambient. Plain data in, RGBA8 pixels out; encoding is the caller's business.
#pragma once

#include "core/scene.h"

namespace lodsmith {

struct PreviewOptions {
  int width = 192, height = 192;
  float yaw_degrees = 35, pitch_degrees = 20;
  uint8_t background[4] = {246, 246, 246, 255};
};

Image RenderPreview(const Scene& scene, const PreviewOptions& options = {});

}  // namespace lodsmith
