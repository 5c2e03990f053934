// sRGB transfer functions (IEC 61966-2-1): texels and 8-bit colours are sRGB, glTF's COLOR_0 and
// every blend or light computation are linear.
#pragma once

#include <algorithm>
#include <cmath>

namespace lodsmith {

inline float SrgbToLinear(float c) { return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f); }

// Clamped to [0, 1] first.
inline float LinearToSrgb(float c) {
  c = std::clamp(c, 0.0f, 1.0f);
  return c <= 0.0031308f ? c * 12.92f : 1.055f * std::pow(c, 1 / 2.4f) - 0.055f;
}

}  // namespace lodsmith
