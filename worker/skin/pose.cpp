#include "skin/pose.h"

#include <algorithm>
#include <cmath>

#include "core/mat4.h"

namespace lodsmith {
namespace {

using M4 = Mat4d;  // column-major

M4 Trs(const std::array<double, 3>& t, std::array<double, 4> q, const std::array<double, 3>& s) {
  const double len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (len > 0)
    for (double& x : q) x /= len;
  const double x = q[0], y = q[1], z = q[2], w = q[3];
  M4 m = {1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0,
          2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0,
          2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0,
          t[0], t[1], t[2], 1};
  for (int c = 0; c < 3; ++c)
    for (int row = 0; row < 3; ++row) m[c * 4 + row] *= s[c];
  return m;
}

// The track's value at `time` (`components` per key: 3, 4, or one per morph target) into `out`.
void Sample(const AnimationTrack& t, double time, int components, double* out) {
  const size_t n = t.times.size();
  const size_t per_key = t.interpolation == AnimationTrack::Interpolation::kCubicSpline ? 3 : 1;
  // The value of key k (the middle of a cubic spline's triple).
  auto value = [&](size_t k, int c) { return double(t.values[(k * per_key + (per_key == 3 ? 1 : 0)) * size_t(components) + size_t(c)]); };
  if (time <= t.times[0] || n == 1) {
    for (int c = 0; c < components; ++c) out[c] = value(0, c);
    return;
  }
  if (time >= t.times[n - 1]) {
    for (int c = 0; c < components; ++c) out[c] = value(n - 1, c);
    return;
  }
  const size_t k = size_t(std::upper_bound(t.times.begin(), t.times.end(), float(time)) - t.times.begin()) - 1;
  const double t0 = t.times[k], t1 = t.times[k + 1], dt = t1 - t0, s = dt > 0 ? (time - t0) / dt : 0;
  switch (t.interpolation) {
    case AnimationTrack::Interpolation::kStep:
      for (int c = 0; c < components; ++c) out[c] = value(k, c);
      return;
    case AnimationTrack::Interpolation::kCubicSpline: {
      const double s2 = s * s, s3 = s2 * s;
      auto at = [&](size_t key, size_t part, int c) { return double(t.values[(key * 3 + part) * size_t(components) + size_t(c)]); };
      for (int c = 0; c < components; ++c)
        out[c] = (2 * s3 - 3 * s2 + 1) * at(k, 1, c) + (s3 - 2 * s2 + s) * dt * at(k, 2, c) + (-2 * s3 + 3 * s2) * at(k + 1, 1, c) +
                 (s3 - s2) * dt * at(k + 1, 0, c);
      return;
    }
    case AnimationTrack::Interpolation::kLinear:
      if (t.path == AnimationTrack::Path::kRotation) {  // spherical, the shorter way
        double a[4], b[4], dot = 0;
        for (int c = 0; c < 4; ++c) a[c] = value(k, c), b[c] = value(k + 1, c), dot += a[c] * b[c];
        if (dot < 0)
          for (double& x : b) x = -x;
        dot = std::min(std::abs(dot), 1.0);
        const double angle = std::acos(dot), sin_angle = std::sin(angle);
        const double wa = sin_angle > 1e-6 ? std::sin((1 - s) * angle) / sin_angle : 1 - s;
        const double wb = sin_angle > 1e-6 ? std::sin(s * angle) / sin_angle : s;
        for (int c = 0; c < 4; ++c) out[c] = wa * a[c] + wb * b[c];
        return;
      }
      for (int c = 0; c < components; ++c) out[c] = (1 - s) * value(k, c) + s * value(k + 1, c);
      return;
  }
}

}  // namespace

SkinPose PoseAt(const Scene& scene, size_t animation, double time) {
  std::vector<std::array<double, 3>> translation(scene.nodes.size()), scale(scene.nodes.size());
  std::vector<std::array<double, 4>> rotation(scene.nodes.size());
  for (size_t i = 0; i < scene.nodes.size(); ++i)
    translation[i] = scene.nodes[i].translation, rotation[i] = scene.nodes[i].rotation, scale[i] = scene.nodes[i].scale;
  if (animation < scene.animations.size())
    for (const AnimationTrack& t : scene.animations[animation].tracks) {
      if (t.path == AnimationTrack::Path::kWeights) continue;  // below
      if (t.node < 0 || size_t(t.node) >= scene.nodes.size() || t.times.empty()) continue;
      const size_t n = size_t(t.node);
      switch (t.path) {
        case AnimationTrack::Path::kTranslation: Sample(t, time, 3, translation[n].data()); break;
        case AnimationTrack::Path::kRotation: Sample(t, time, 4, rotation[n].data()); break;
        case AnimationTrack::Path::kScale: Sample(t, time, 3, scale[n].data()); break;
        case AnimationTrack::Path::kWeights: break;
      }
    }
  std::vector<M4> world(scene.nodes.size());
  for (size_t i = 0; i < scene.nodes.size(); ++i) {  // parents come first
    const Node& n = scene.nodes[i];
    const M4 local = n.has_matrix ? n.matrix : Trs(translation[i], rotation[i], scale[i]);
    world[i] = n.parent >= 0 && size_t(n.parent) < i ? MulMat4(world[size_t(n.parent)], local) : local;
  }
  SkinPose pose;
  for (const MorphSet& m : scene.morph_sets) pose.morph_weights.emplace_back(m.weights.begin(), m.weights.end());
  if (animation < scene.animations.size())
    for (const AnimationTrack& t : scene.animations[animation].tracks) {
      if (t.path != AnimationTrack::Path::kWeights || t.node < 0 || size_t(t.node) >= scene.morph_sets.size() || t.times.empty()) continue;
      std::vector<double>& w = pose.morph_weights[size_t(t.node)];
      const size_t per_key = t.interpolation == AnimationTrack::Interpolation::kCubicSpline ? 3 : 1;
      if (w.empty() || t.values.size() != t.times.size() * per_key * w.size()) continue;
      Sample(t, time, int(w.size()), w.data());
    }
  for (const Skin& s : scene.skins) {
    std::vector<M4> m(s.joints.size());
    for (size_t j = 0; j < s.joints.size(); ++j) {
      M4 ibm;
      for (int k = 0; k < 16; ++k) ibm[k] = j < s.inverse_bind.size() ? s.inverse_bind[j][k] : Mat4Identity()[k];
      m[j] = s.joints[j] >= 0 && size_t(s.joints[j]) < world.size() ? MulMat4(world[size_t(s.joints[j])], ibm) : ibm;
    }
    pose.joint_matrices.push_back(std::move(m));
  }
  return pose;
}

std::vector<SkinPose> AnimationPoses(const Scene& scene, size_t count) {
  std::vector<SkinPose> poses;
  if (scene.skins.empty() && scene.morph_sets.empty()) return poses;
  for (size_t a = 0; a < scene.animations.size() && poses.size() < count; ++a) {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const AnimationTrack& t : scene.animations[a].tracks)
      if (!t.times.empty()) lo = std::min(lo, double(t.times.front())), hi = std::max(hi, double(t.times.back()));
    if (!(hi > lo)) continue;  // a single instant: no movement to sample
    for (double f : {1.0 / 3, 2.0 / 3})
      if (poses.size() < count) poses.push_back(PoseAt(scene, a, lo + f * (hi - lo)));
  }
  return poses;
}

TriangleMesh PosedMesh(const Scene& scene, const SkinPose& pose) {
  TriangleMesh out;
  for (const Primitive& p : scene.primitives) {
    const uint32_t base = uint32_t(out.positions.size());
    const bool skinned = p.skin >= 0 && size_t(p.skin) < pose.joint_matrices.size() && p.joints.size() == p.positions.size() &&
                         p.weights.size() == p.positions.size();
    const std::vector<double>* morph = p.morph_set >= 0 && size_t(p.morph_set) < pose.morph_weights.size() &&
                                               pose.morph_weights[size_t(p.morph_set)].size() == p.targets.size()
                                           ? &pose.morph_weights[size_t(p.morph_set)]
                                           : nullptr;
    for (size_t v = 0; v < p.positions.size(); ++v) {
      Vec3 q = p.positions[v];
      if (morph)  // the targets first, then the skin (glTF's order)
        for (size_t t = 0; t < p.targets.size(); ++t) {
          const double w = (*morph)[t];
          if (w == 0 || p.targets[t].positions.size() != p.positions.size()) continue;
          for (int k = 0; k < 3; ++k) q[k] = float(q[k] + w * p.targets[t].positions[v][k]);
        }
      if (!skinned) {
        out.positions.push_back(q);
        continue;
      }
      const auto& mats = pose.joint_matrices[size_t(p.skin)];
      double acc[3] = {0, 0, 0};
      for (int k = 0; k < 4; ++k) {
        const double w = p.weights[v][k];
        if (!(w > 0) || p.joints[v][k] >= mats.size()) continue;
        const M4& m = mats[p.joints[v][k]];
        for (int r = 0; r < 3; ++r) acc[r] += w * (m[r] * q[0] + m[4 + r] * q[1] + m[8 + r] * q[2] + m[12 + r]);
      }
      out.positions.push_back({float(acc[0]), float(acc[1]), float(acc[2])});
    }
    for (uint32_t i : p.indices) out.indices.push_back(base + i);
  }
  return out;
}

}  // namespace lodsmith
