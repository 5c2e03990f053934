// Column-major 4x4 double matrices (glTF's layout): the identity and the product, shared by the
// glTF import (node and skin transforms) and the skin poses.
#pragma once

#include <array>

namespace lodsmith {

using Mat4d = std::array<double, 16>;

inline Mat4d Mat4Identity() { return {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}; }

inline Mat4d MulMat4(const Mat4d& a, const Mat4d& b) {
  Mat4d r{};
  for (int c = 0; c < 4; ++c)
    for (int row = 0; row < 4; ++row) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[c * 4 + k];
      r[c * 4 + row] = s;
    }
  return r;
}

}  // namespace lodsmith
