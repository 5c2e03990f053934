// Skin transfer (worker/skin): influences read off the original's skinned surface, and what the
// simplifier's skinning term buys once a LOD is posed.
#include "skin/skin_transfer.h"

#include "skin/pose.h"

#include <gtest/gtest.h>

#include "metric/surface_distance.h"
#include "pipeline/lod_methods.h"
#include "simplify/simplify.h"
#include "test_util.h"

namespace lodsmith {
namespace {

using test::Posed;
using test::SkinnedArm;

// The LOD's primitives without their skin, as a simplifier or remesher hands them over.
Scene Unskinned(const Scene& s) {
  Scene out;
  for (Primitive p : s.primitives) {
    p.skin = -1;
    p.joints.clear();
    p.weights.clear();
    out.primitives.push_back(std::move(p));
  }
  return out;
}

// Weight of `joint` among a vertex's influences.
float WeightOf(const Joints& j, const Vec4& w, uint16_t joint) {
  float sum = 0;
  for (int k = 0; k < 4; ++k)
    if (w[k] > 0 && j[k] == joint) sum += w[k];
  return sum;
}

TEST(SkinTransfer, ALodOnTheOriginalsVerticesTakesTheirInfluencesExactly) {
  const Scene arm = SkinnedArm(21, 12);
  Scene lod = Unskinned(arm);
  SkinTransferStats st;
  TransferSkin(arm, lod, {0}, {}, &st);
  ASSERT_EQ(lod.primitives[0].skin, 0);
  EXPECT_EQ(lod.primitives[0].joints, arm.primitives[0].joints);
  EXPECT_EQ(lod.primitives[0].weights, arm.primitives[0].weights);
  EXPECT_EQ(st.exact_vertices, arm.primitives[0].positions.size());
  EXPECT_EQ(st.nearest_vertices, 0u);
  ASSERT_EQ(lod.nodes.size(), 2u);
  EXPECT_EQ(lod.nodes[1].parent, 0);
  ASSERT_EQ(lod.skins.size(), 1u);
  EXPECT_EQ(lod.skins[0].joints, arm.skins[0].joints);
  EXPECT_EQ(lod.skins[0].inverse_bind, arm.skins[0].inverse_bind);
}

TEST(SkinTransfer, ANewPositionTakesTheInfluencesInterpolatedAtTheNearestPoint) {
  const int slices = 12;
  const Scene arm = SkinnedArm(21, slices);  // rings every 0.1: rings 10 and 11 at y = 1.0 and 1.1
  const Primitive& o = arm.primitives[0];
  const uint32_t a = 10 * slices + 3, c = 11 * slices + 3;  // one edge along the arm, in the blend band
  const float wa = WeightOf(o.joints[a], o.weights[a], 1), wc = WeightOf(o.joints[c], o.weights[c], 1);
  ASSERT_GT(wa, 0.1f);
  ASSERT_GT(wc, wa + 0.1f);
  for (double t : {0.5, 0.25}) {
    Vec3 m;
    for (int k = 0; k < 3; ++k) m[k] = float((1 - t) * o.positions[a][k] + t * o.positions[c][k]);
    for (float out : {1.0f, 1.02f}) {  // on the surface, and a little outside it (a remesh's vertex)
      Scene lod;
      Primitive p;
      p.positions = {{m[0] * out, m[1], m[2] * out}, {0, 0, 0}, {0, 2, 0}};
      p.indices = {0, 1, 2};
      lod.primitives.push_back(p);
      SkinTransferStats st;
      TransferSkin(arm, lod, {}, {}, &st);
      const Primitive& q = lod.primitives[0];
      ASSERT_EQ(q.skin, 0);
      EXPECT_EQ(st.exact_vertices, 2u);  // the caps' centres are original vertices
      EXPECT_EQ(st.nearest_vertices, 1u);
      EXPECT_NEAR(WeightOf(q.joints[0], q.weights[0], 1), (1 - t) * wa + t * wc, out == 1.0f ? 1e-5 : 2e-3) << t << " " << out;
      EXPECT_NEAR(q.weights[0][0] + q.weights[0][1] + q.weights[0][2] + q.weights[0][3], 1.0f, 1e-6);
    }
  }
}

TEST(SkinTransfer, TheFourLargestInfluencesAreKeptAndNormalized) {
  // One triangle whose corners name nine joints between them.
  Scene s;
  s.nodes.resize(9);
  Skin skin;
  for (int j = 0; j < 9; ++j) skin.joints.push_back(j), skin.inverse_bind.push_back({1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1});
  s.skins = {skin};
  Primitive p;
  p.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  p.indices = {0, 1, 2};
  p.skin = 0;
  p.joints = {{0, 1, 2, 3}, {4, 5, 6, 1}, {7, 8, 1, 0}};
  p.weights = {{0.4f, 0.3f, 0.2f, 0.1f}, {0.55f, 0.2f, 0.15f, 0.1f}, {0.7f, 0.15f, 0.1f, 0.05f}};
  s.primitives = {p};
  Scene lod;
  Primitive q;
  q.positions = {{1.0f / 3, 1.0f / 3, 0}};  // the centroid: a third of each corner
  q.indices = {0, 0, 0};
  lod.primitives = {q};
  TransferSkin(s, lod);
  const Primitive& r = lod.primitives[0];
  // Sums over the corners (each / 3): joint 7: 0.7, 4: 0.55, 1: 0.3 + 0.1 + 0.1, 0: 0.4 + 0.05,
  // then 2 and 5 at 0.2, 6 and 8 at 0.15, 3 at 0.1 (dropped).
  const Joints want_j = {7, 4, 1, 0};
  const double want_w[4] = {0.7, 0.55, 0.5, 0.45}, total = 2.2;
  EXPECT_EQ(r.joints[0], want_j);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(r.weights[0][k], want_w[k] / total, 1e-6);
}

TEST(SkinTransfer, StaticOriginalsAndAmbiguousSkinsLeaveTheLodStatic) {
  Scene box = test::SceneOf(test::BoxPrimitive({0, 0, 0}, {1, 1, 1}));
  Scene lod = Unskinned(box);
  SkinTransferStats st;
  TransferSkin(box, lod, {}, {}, &st);
  EXPECT_EQ(lod.primitives[0].skin, -1);
  EXPECT_TRUE(lod.nodes.empty());
  EXPECT_TRUE(lod.skins.empty());

  // Two arms with a skin each: a LOD primitive with a source takes its source's; one without
  // (a voxel remesh of both) cannot take either.
  Scene two = SkinnedArm(11, 8);
  Scene other = SkinnedArm(11, 8);
  Primitive second = other.primitives[0];
  for (Vec3& q : second.positions) q[0] += 1;
  second.skin = 1;
  two.skins.push_back(other.skins[0]);
  two.primitives.push_back(second);
  lod = Unskinned(two);
  TransferSkin(two, lod, {0, 1}, {}, &st);
  EXPECT_EQ(lod.primitives[0].skin, 0);
  EXPECT_EQ(lod.primitives[1].skin, 1);
  EXPECT_EQ(st.skinned_primitives, 2u);
  lod = Unskinned(two);
  TransferSkin(two, lod, {}, {}, &st);
  EXPECT_EQ(lod.primitives[0].skin, -1);
  EXPECT_EQ(lod.primitives[1].skin, -1);
  EXPECT_EQ(st.static_primitives, 2u);
  EXPECT_EQ(lod.skins.size(), 2u);  // the skeleton still comes along
}

// Farthest distance between the posed original and the posed LOD, over the original's size.
double PosedHausdorff(const Scene& original, const Scene& lod) {
  const std::array<double, 4> bend = {0, 0, std::sin(M_PI / 4), std::cos(M_PI / 4)};  // 90 degrees about z
  SurfaceDistanceOptions o;
  o.samples = 20000;
  auto d = MeasureSurfaceDistance(Posed(original, 1, bend), Posed(lod, 1, bend), o);
  EXPECT_TRUE(d.ok());
  return d.ok() ? d->hausdorff / d->diagonal : 1;
}

TEST(SkinTransfer, JointsKeepTheVerticesTheyBendOnSoPosedLodsStayClose) {
  const Scene arm = SkinnedArm(61, 24);  // 2,928 triangles
  const size_t target = arm.triangle_count() / 20;
  double posed[2], bind[2];
  for (int aware = 0; aware < 2; ++aware) {
    SimplifyOptions o;
    o.skin_weight = aware ? 1.0 : 0.0;
    auto lods = Simplify(arm.primitives, {target}, o);
    ASSERT_TRUE(lods.ok()) << lods.status().message();
    const Scene lod = LodScene(arm, (*lods)[0], true);
    ASSERT_EQ(lod.primitives.size(), 1u);
    ASSERT_EQ(lod.primitives[0].skin, 0);
    posed[aware] = PosedHausdorff(arm, lod);
    SurfaceDistanceOptions so;
    so.samples = 20000;
    auto d = MeasureSurfaceDistance(TriangleMesh{arm.primitives[0].positions, arm.primitives[0].indices},
                                    TriangleMesh{lod.primitives[0].positions, lod.primitives[0].indices}, so);
    ASSERT_TRUE(d.ok());
    bind[aware] = d->hausdorff / d->diagonal;
  }
  // Without the term the tube's rings go evenly and the bend folds long triangles; with it the
  // elbow keeps its rings.
  EXPECT_LT(posed[1], 0.5 * posed[0]) << posed[1] << " vs " << posed[0];
  EXPECT_LT(posed[1], 0.02) << posed[1];  // measured 0.012 (0.285 without)
  EXPECT_LT(bind[1], 0.01) << bind[1];     // the price in the bind pose: measured 0.004
}

// The voxel method's remesh is skinned before it is simplified, so the same term keeps its elbow.
TEST(SkinTransfer, TheVoxelMethodsRemeshIsSimplifiedWithItsJoints) {
  const Scene arm = SkinnedArm(61, 24);
  double posed[2];
  for (int aware = 0; aware < 2; ++aware) {
    MethodOptions o;
    o.method = LodMethod::kVoxel;
    o.voxel_grid = 128;
    o.simplify.skin_weight = aware ? 1.0 : 0.0;
    auto run = RunMethod(arm, {300}, o);
    ASSERT_TRUE(run.ok()) << run.status().message();
    const Scene lod = LodScene(arm, run->lods[0], run->textured);
    ASSERT_EQ(lod.primitives.size(), 1u);
    EXPECT_EQ(lod.primitives[0].skin, 0);
    EXPECT_LE(lod.triangle_count(), 300u);
    posed[aware] = PosedHausdorff(arm, lod);
  }
  EXPECT_LT(posed[1], 0.5 * posed[0]) << posed[1] << " vs " << posed[0];
}

// Poses from animation tracks: LINEAR rotations interpolate spherically, STEP holds, CUBICSPLINE
// follows its Hermite curve; the posed mesh is linear blend skinning with the pose's matrices.
TEST(SkinPose, TracksAreSampledAsGltfDefinesAndPosedMeshesBlendTheJoints) {
  Scene arm = SkinnedArm(21, 8);
  const double h = std::sqrt(0.5);
  AnimationTrack turn;  // the elbow: 0 -> 90 degrees about z over one second
  turn.node = 1;
  turn.path = AnimationTrack::Path::kRotation;
  turn.times = {0, 1};
  turn.values = {0, 0, 0, 1, 0, 0, float(h), float(h)};
  arm.animations.push_back({"turn", {turn}});
  AnimationTrack step = turn;
  step.interpolation = AnimationTrack::Interpolation::kStep;
  arm.animations.push_back({"step", {step}});
  AnimationTrack lift;  // the shoulder: y from 0 to 1 on a cubic spline with zero tangents
  lift.node = 0;
  lift.path = AnimationTrack::Path::kTranslation;
  lift.interpolation = AnimationTrack::Interpolation::kCubicSpline;
  lift.times = {0, 1};
  lift.values = {0, 0, 0, 0, 0, 0, 0, 0, 0, /* key 1 */ 0, 0, 0, 0, 1, 0, 0, 0, 0};
  arm.animations.push_back({"lift", {lift}});

  // A quarter through the turn: 22.5 degrees (spherical; a normalized lerp of the quaternions
  // would give 21.6).
  const SkinPose quarter = PoseAt(arm, 0, 0.25);
  const auto& elbow = quarter.joint_matrices[0][1];  // world(elbow) x inverse bind
  const double c = std::cos(M_PI / 8), s = std::sin(M_PI / 8);
  EXPECT_NEAR(elbow[0], c, 1e-6);
  EXPECT_NEAR(elbow[1], s, 1e-6);
  // A point at the tip (0, 2, 0): about the elbow at (0, 1, 0) by 22.5 degrees.
  const double tip[3] = {elbow[4] * 2 + elbow[12], elbow[5] * 2 + elbow[13], elbow[6] * 2 + elbow[14]};
  EXPECT_NEAR(tip[0], -s, 1e-6);
  EXPECT_NEAR(tip[1], 1 + c, 1e-6);
  // STEP holds the first key until the second.
  EXPECT_NEAR(PoseAt(arm, 1, 0.9).joint_matrices[0][1][0], 1.0, 1e-9);
  EXPECT_NEAR(PoseAt(arm, 1, 1.0).joint_matrices[0][1][0], 0.0, 1e-6);
  // The cubic spline with zero tangents at s = 0.25: 3 s^2 - 2 s^3 = 0.15625.
  EXPECT_NEAR(PoseAt(arm, 2, 0.25).joint_matrices[0][0][13], 0.15625, 1e-6);
  // The posed mesh is the blend the test's own skinning computes.
  const TriangleMesh posed = PosedMesh(arm, PoseAt(arm, 0, 1.0));
  const TriangleMesh expected = Posed(arm, 1, {0, 0, h, h});
  ASSERT_EQ(posed.positions.size(), expected.positions.size());
  for (size_t v = 0; v < posed.positions.size(); ++v)
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(posed.positions[v][k], expected.positions[v][k], 1e-5) << v;
  // Sampled poses: a third and two thirds of each animation with a time range, up to the count.
  EXPECT_EQ(AnimationPoses(arm, 10).size(), 6u);
  EXPECT_EQ(AnimationPoses(arm, 2).size(), 2u);
  EXPECT_TRUE(AnimationPoses(test::SceneOf(test::BoxPrimitive({0, 0, 0}, {1, 1, 1})), 2).empty());
}

// MoveToOrigin on a skinned scene (a skinned candidate scored against a far static original is
// moved to its frame): the skeleton's roots, their animated translations and the inverse bind
// matrices move with the positions, so every pose lands where it did, offset by the move.
TEST(SkinPose, ASkinnedSceneMovedToAnotherOriginPosesInPlace) {
  Scene arm = SkinnedArm(21, 8);
  const double h = std::sqrt(0.5);
  AnimationTrack turn;  // the elbow
  turn.node = 1;
  turn.path = AnimationTrack::Path::kRotation;
  turn.times = {0, 1};
  turn.values = {0, 0, 0, 1, 0, 0, float(h), float(h)};
  AnimationTrack lift;  // the shoulder (the root), on a cubic spline with tangents
  lift.node = 0;
  lift.path = AnimationTrack::Path::kTranslation;
  lift.interpolation = AnimationTrack::Interpolation::kCubicSpline;
  lift.times = {0, 1};
  lift.values = {0, 0, 0, 0, 0, 0, 0, 1, 0, /* key 1 */ 0, -1, 0, 0.5f, 1, 0, 0, 0, 0};
  arm.animations.push_back({"move", {turn, lift}});
  ASSERT_LT(arm.nodes[0].parent, 0);
  Scene moved = arm;
  const std::array<double, 3> origin = {10, -5, 3};
  MoveToOrigin(moved, origin);
  for (double t : {0.0, 0.3, 0.7, 1.0}) {
    const TriangleMesh a = PosedMesh(arm, PoseAt(arm, 0, t)), b = PosedMesh(moved, PoseAt(moved, 0, t));
    ASSERT_EQ(a.positions.size(), b.positions.size());
    for (size_t v = 0; v < a.positions.size(); ++v)
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(b.positions[v][k] + origin[k], a.positions[v][k], 1e-4) << t << " " << v;
  }
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// A primitive with one morph set of its own: target 0 displaces each vertex by f(position).
template <typename F>
void AddMorph(Scene& s, size_t primitive, const std::string& name, F f) {
  Primitive& p = s.primitives[primitive];
  p.morph_set = int(s.morph_sets.size());
  s.morph_sets.push_back({name, {name}, {0}});
  MorphTarget t;
  for (const Vec3& q : p.positions) t.positions.push_back(f(q));
  p.targets = {t};
}

// A morph linear across the surface is exact at every point of it, so the LODs of a flat grid
// (direct and meshopt keep its primitive, their vertices new or original) carry it exactly.
TEST(MorphTransfer, LodsOfAFlatGridCarryALinearMorphExactly) {
  Scene grid;
  grid.primitives.push_back(test::FlatGrid(24));
  auto tilt = [](const Vec3& q) { return Vec3{0, 0, 0.3f * q[0] + 0.2f * q[1]}; };
  AddMorph(grid, 0, "tilt", tilt);
  for (LodMethod method : {LodMethod::kDirect, LodMethod::kMeshopt}) {
    MethodOptions o;
    o.method = method;
    auto run = RunMethod(grid, {100}, o);
    ASSERT_TRUE(run.ok()) << run.status().message();
    const Scene lod = LodScene(grid, run->lods[0], run->textured);
    ASSERT_EQ(lod.primitives.size(), 1u);
    EXPECT_LE(lod.triangle_count(), 100u);
    ASSERT_EQ(lod.morph_sets.size(), 1u);
    EXPECT_EQ(lod.morph_sets[0].target_names, (std::vector<std::string>{"tilt"}));
    const Primitive& p = lod.primitives[0];
    EXPECT_EQ(p.morph_set, 0);
    ASSERT_EQ(p.targets.size(), 1u);
    ASSERT_EQ(p.targets[0].positions.size(), p.positions.size());
    for (size_t v = 0; v < p.positions.size(); ++v)
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(p.targets[0].positions[v][k], tilt(p.positions[v])[k], 1e-5) << v;
  }
}

// A voxel remesh's vertices lie near, not on, the original surface: each takes the displacement
// at its nearest point, so a sphere's radial "inflate" stays radial on the remesh. With two
// morph sets in the original, which one a remeshed vertex belongs to is ambiguous: the voxel LOD
// has none, while a direct LOD keeps each primitive's own.
TEST(MorphTransfer, AVoxelRemeshTakesTheMorphAtItsNearestPointAndAmbiguousSetsNone) {
  Scene ball;
  ball.primitives.push_back(PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1.0f), "ball"));
  auto inflate = [](const Vec3& q) {
    const float r = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    return Vec3{0.1f * q[0] / r, 0.1f * q[1] / r, 0.1f * q[2] / r};
  };
  AddMorph(ball, 0, "inflate", inflate);
  MethodOptions o;
  o.method = LodMethod::kVoxel;
  o.voxel_grid = 64;
  auto run = RunMethod(ball, {800}, o);
  ASSERT_TRUE(run.ok()) << run.status().message();
  const Scene lod = LodScene(ball, run->lods[0], run->textured);
  ASSERT_EQ(lod.primitives.size(), 1u);
  const Primitive& p = lod.primitives[0];
  ASSERT_EQ(p.targets.size(), 1u);
  double worst = 0;
  for (size_t v = 0; v < p.positions.size(); ++v)
    for (int k = 0; k < 3; ++k) worst = std::max(worst, double(std::abs(p.targets[0].positions[v][k] - inflate(p.positions[v])[k])));
  EXPECT_LT(worst, 0.01) << "of a displacement of 0.1";

  // The remesh's simplifier input carries the displacements for the morph term, unless they
  // would pass the cap (then only the LODs get them).
  TriangleMesh remesh;
  remesh.positions = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  remesh.indices = {0, 1, 2};
  EXPECT_EQ(VoxelSimplifierInput(ball, remesh).targets.size(), 1u);
  EXPECT_TRUE(VoxelSimplifierInput(ball, remesh, 0, 8).targets.empty());  // 3 vertices x 1 target x 3 > 8

  Scene two = ball;
  two.primitives.push_back(PrimitiveFromMesh(test::Sphere({3, 0, 0}, 1.0f), "other"));
  AddMorph(two, 1, "other", inflate);
  auto voxel = RunMethod(two, {1600}, o);
  ASSERT_TRUE(voxel.ok()) << voxel.status().message();
  Scene vox = LodScene(two, voxel->lods[0], voxel->textured);
  for (const Primitive& q : vox.primitives) EXPECT_TRUE(q.targets.empty() && q.morph_set < 0);
  MethodOptions d;
  d.method = LodMethod::kDirect;
  auto direct = RunMethod(two, {1600}, d);
  ASSERT_TRUE(direct.ok()) << direct.status().message();
  const Scene dl = LodScene(two, direct->lods[0], direct->textured);
  ASSERT_EQ(dl.primitives.size(), 2u);
  EXPECT_EQ(dl.primitives[0].morph_set, 0);
  EXPECT_EQ(dl.primitives[1].morph_set, 1);
  EXPECT_EQ(dl.primitives[1].targets.size(), 1u);
}

// The morphed shape of a scene: each primitive's positions plus `weight` x its first target.
TriangleMesh Morphed(const Scene& s, float weight) {
  TriangleMesh out;
  for (const Primitive& p : s.primitives) {
    const uint32_t base = uint32_t(out.positions.size());
    for (size_t v = 0; v < p.positions.size(); ++v) {
      Vec3 q = p.positions[v];
      if (!p.targets.empty())
        for (int k = 0; k < 3; ++k) q[k] += weight * p.targets[0].positions[v][k];
      out.positions.push_back(q);
    }
    for (uint32_t i : p.indices) out.indices.push_back(base + i);
  }
  return out;
}

// A blend shape that raises a bump out of a flat sheet: its rest shape is flat, so without the
// morph term nothing keeps the bump's vertices and the morphed LOD loses the bump; with it
// (direct, and voxel on a thin slab) the morphed LOD stays close to the morphed original.
TEST(MorphTransfer, ABlendShapesBumpKeepsItsVerticesSoMorphedLodsStayClose) {
  Scene sheet;
  sheet.primitives.push_back(test::FlatGrid(60));  // 7,200 triangles on [0, 1]^2
  auto bump = [](const Vec3& q) {
    const double r2 = (q[0] - 0.6) * (q[0] - 0.6) + (q[1] - 0.4) * (q[1] - 0.4);
    return Vec3{0, 0, float(0.2 * std::exp(-r2 / 0.01))};
  };
  AddMorph(sheet, 0, "bump", bump);
  double err[2];
  for (int aware = 0; aware < 2; ++aware) {
    MethodOptions o;
    o.method = LodMethod::kDirect;
    o.simplify.morph_weight = aware ? 1.0 : 0.0;
    auto run = RunMethod(sheet, {150}, o);
    ASSERT_TRUE(run.ok()) << run.status().message();
    const Scene lod = LodScene(sheet, run->lods[0], run->textured);
    EXPECT_LE(lod.triangle_count(), 150u);
    ASSERT_EQ(lod.primitives.at(0).targets.size(), 1u);
    SurfaceDistanceOptions so;
    auto d = MeasureSurfaceDistance(Morphed(sheet, 1), Morphed(lod, 1), so);
    ASSERT_TRUE(d.ok()) << d.status().message();
    err[aware] = d->hausdorff;
    // At rest both are the flat sheet.
    auto rest = MeasureSurfaceDistance(Morphed(sheet, 0), Morphed(lod, 0), so);
    ASSERT_TRUE(rest.ok());
    EXPECT_LT(rest->hausdorff, 1e-4) << aware;
  }
  EXPECT_LT(err[1], 0.3 * err[0]) << err[1] << " vs " << err[0];
  EXPECT_LT(err[1], 0.05) << "of a bump 0.2 high";
}

// Closed lips: two sheets at the same positions facing apart (one primitive, separate vertices
// with opposite normals),
// an "open" target moving them apart and a jaw joint moving only the lower one. Every LOD vertex
// takes its own sheet's displacement and weights, at original positions and between them,
// whichever sheet's vertex comes first in the file.
TEST(MorphTransfer, CoincidentSheetsFacingApartKeepTheirOwnDisplacementsAndWeights) {
  for (bool lower_first : {false, true}) {
    Scene lips;
    lips.nodes = {Node{}, Node{}};
    lips.nodes[1].parent = 0;
    Skin skin;
    skin.joints = {0, 1};
    const std::array<float, 16> id = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
    skin.inverse_bind = {id, id};
    lips.skins = {skin};
    Primitive p;
    const Primitive sheet = test::FlatGrid(12);  // faces +z
    const size_t n = sheet.positions.size();
    for (int side = 0; side < 2; ++side) {
      const bool upper = (side == 0) != lower_first;
      const uint32_t base = uint32_t(p.positions.size());
      for (const Vec3& q : sheet.positions) {
        p.positions.push_back(q);
        p.normals.push_back({0, 0, upper ? 1.0f : -1.0f});  // what keeps the sheets' vertices apart in the simplifier
        p.joints.push_back({upper ? uint16_t(0) : uint16_t(1), 0, 0, 0});
        p.weights.push_back({1, 0, 0, 0});
      }
      for (size_t t = 0; t < sheet.indices.size(); t += 3) {
        const uint32_t a = base + sheet.indices[t], b = base + sheet.indices[t + 1], c = base + sheet.indices[t + 2];
        if (upper) p.indices.insert(p.indices.end(), {a, b, c});  // +z
        else p.indices.insert(p.indices.end(), {a, c, b});        // -z
      }
    }
    p.skin = 0;
    lips.primitives.push_back(std::move(p));
    AddMorph(lips, 0, "open", [](const Vec3&) { return Vec3{0, 0, 0}; });
    for (size_t v = 0; v < 2 * n; ++v) {
      const bool upper = (v < n) != lower_first;
      lips.primitives[0].targets[0].positions[v] = {0, 0, upper ? 0.1f : -0.1f};
    }
    for (LodMethod method : {LodMethod::kDirect, LodMethod::kMeshopt}) {
      MethodOptions o;
      o.method = method;
      auto run = RunMethod(lips, {60}, o);
      ASSERT_TRUE(run.ok()) << run.status().message();
      const Scene lod = LodScene(lips, run->lods[0], run->textured);
      ASSERT_EQ(lod.primitives.size(), 1u);
      const Primitive& q = lod.primitives[0];
      ASSERT_EQ(q.targets.size(), 1u);
      // Each LOD vertex's sheet, from the way its triangles face.
      std::vector<double> nz(q.positions.size(), 0);
      for (size_t t = 0; t < q.indices.size(); t += 3) {
        const Vec3 &a = q.positions[q.indices[t]], &b = q.positions[q.indices[t + 1]], &c = q.positions[q.indices[t + 2]];
        const double z = (double(b[0]) - a[0]) * (double(c[1]) - a[1]) - (double(b[1]) - a[1]) * (double(c[0]) - a[0]);
        for (int k = 0; k < 3; ++k) nz[q.indices[t + k]] += z;
      }
      size_t upper = 0, lower = 0;
      for (size_t v = 0; v < q.positions.size(); ++v) {
        ASSERT_NE(nz[v], 0) << v;
        const bool up = nz[v] > 0;
        (up ? upper : lower) += 1;
        EXPECT_FLOAT_EQ(q.targets[0].positions[v][2], up ? 0.1f : -0.1f) << "vertex " << v << (lower_first ? ", lower first" : "");
        EXPECT_EQ(q.joints[v][0], up ? 0 : 1) << "vertex " << v;
        EXPECT_FLOAT_EQ(q.weights[v][0], 1.0f) << "vertex " << v;
      }
      EXPECT_GT(upper, 0u);
      EXPECT_GT(lower, 0u);
    }
  }
}

// Poses carry morph weights: a weights track of four targets interpolates each weight linearly
// (not as a quaternion), and the posed mesh adds the weighted displacements (before skinning).
TEST(SkinPose, MorphWeightsAreSampledAndDisplaceThePosedMesh) {
  Scene s;
  s.primitives.push_back(test::FlatGrid(2));
  s.morph_sets.push_back({"face", {"a", "b", "c", "d"}, {0, 0, 0, 0.5f}});
  Primitive& p = s.primitives[0];
  p.morph_set = 0;
  for (int t = 0; t < 4; ++t) {
    MorphTarget m;
    m.positions.assign(p.positions.size(), Vec3{0, 0, 0});
    m.positions[0] = {0, 0, float(1 << t)};  // target t lifts vertex 0 by 2^t
    p.targets.push_back(m);
  }
  AnimationTrack w;
  w.node = 0;
  w.path = AnimationTrack::Path::kWeights;
  w.times = {0, 2};
  w.values = {0, 0, 0, 0, 1, 0.5f, 0, 0.2f};
  s.animations = {{"talk", {w}}};
  const SkinPose pose = PoseAt(s, 0, 1.0);
  ASSERT_EQ(pose.morph_weights.size(), 1u);
  ASSERT_EQ(pose.morph_weights[0].size(), 4u);
  const double expected[4] = {0.5, 0.25, 0, 0.1};
  for (int t = 0; t < 4; ++t) EXPECT_NEAR(pose.morph_weights[0][t], expected[t], 1e-6) << t;
  const TriangleMesh posed = PosedMesh(s, pose);
  EXPECT_NEAR(posed.positions[0][2], 0.5 * 1 + 0.25 * 2 + 0.1 * 8, 1e-6);
  EXPECT_EQ(posed.positions[1], p.positions[1]);
  // Without an animation: the default weights; and poses are sampled for a morphed scene.
  EXPECT_NEAR(PosedMesh(s, PoseAt(s, 9, 0)).positions[0][2], 0.5 * 8, 1e-6);
  EXPECT_EQ(AnimationPoses(s, 2).size(), 2u);
}

}  // namespace
}  // namespace lodsmith
