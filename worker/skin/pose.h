// Poses of a skinned or morphed scene: its nodes' transforms and morph weights at a time of one
// of its animations (tracks interpolated as glTF defines: LINEAR with spherical interpolation of
// rotations, STEP, CUBICSPLINE), and its primitives deformed in that pose: morph targets first,
// then linear blend skinning.
#pragma once

#include <array>
#include <cstddef>
#include <vector>

#include "core/scene.h"
#include "core/triangle_mesh.h"

namespace lodsmith {

// Per skin, per joint: the joint's world transform in the pose times its inverse bind matrix
// (column-major), which takes a bind-pose position to its posed one.
struct SkinPose {
  std::vector<std::vector<std::array<double, 16>>> joint_matrices;
  // Per morph set (Scene::morph_sets), the weight of each target: its default, or its weights
  // track's value at the pose's time.
  std::vector<std::vector<double>> morph_weights;
};

// The pose of `scene` at `time` seconds of animation `animation` (nodes it does not move keep
// their rest transforms).
SkinPose PoseAt(const Scene& scene, size_t animation, double time);

// Up to `count` poses sampled from the scene's animations: a third and two thirds of the way
// through each (a cycle's end is often its start), animations in order. None without skins or
// morph targets, or without animations.
std::vector<SkinPose> AnimationPoses(const Scene& scene, size_t count);

// The scene's primitives in one mesh, deformed by `pose`: displaced by their morph targets at the
// pose's weights, then the skinned ones skinned (static ones without targets as they are).
TriangleMesh PosedMesh(const Scene& scene, const SkinPose& pose);

}  // namespace lodsmith
