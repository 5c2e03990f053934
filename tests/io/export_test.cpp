// Export round trips: import -> export (Draco or plain) -> import keeps every triangle and every
// position within the quantization step.
#include "io/export.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <set>
#include <fstream>
#include <string_view>

#include "io/import.h"
#include "test_util.h"

namespace lodsmith {
namespace {

StatusOr<Scene> RoundTrip(const Scene& scene, const ExportOptions& options) {
  auto glb = ExportGlb(scene, options);
  if (!glb.ok()) return glb.status();
  auto dir = test::TempDir();
  Status st = WriteFileBytes(dir / "out.glb", *glb);
  if (!st.ok()) return st;
  return ImportScene(dir / "out.glb");
}

// Every vertex of `a` has a vertex of `b` within `tol` (per axis), searched in a hash grid.
void ExpectPositionsCovered(const Scene& a, const Scene& b, float tol) {
  std::vector<Vec3> pts;
  for (const auto& p : b.primitives) pts.insert(pts.end(), p.positions.begin(), p.positions.end());
  const float cell = std::max(tol * 4, 1e-6f);
  std::unordered_multimap<int64_t, Vec3> grid;
  auto key = [&](int64_t x, int64_t y, int64_t z) { return (x * 73856093) ^ (y * 19349663) ^ (z * 83492791); };
  for (const Vec3& q : pts) grid.emplace(key(int64_t(std::floor(q[0] / cell)), int64_t(std::floor(q[1] / cell)), int64_t(std::floor(q[2] / cell))), q);
  size_t missing = 0;
  for (const auto& p : a.primitives)
    for (const Vec3& q : p.positions) {
      bool found = false;
      const int64_t cx = int64_t(std::floor(q[0] / cell)), cy = int64_t(std::floor(q[1] / cell)), cz = int64_t(std::floor(q[2] / cell));
      for (int dx = -1; dx <= 1 && !found; ++dx)
        for (int dy = -1; dy <= 1 && !found; ++dy)
          for (int dz = -1; dz <= 1 && !found; ++dz) {
            auto range = grid.equal_range(key(cx + dx, cy + dy, cz + dz));
            for (auto it = range.first; it != range.second; ++it) {
              const Vec3& r = it->second;
              if (std::abs(r[0] - q[0]) <= tol && std::abs(r[1] - q[1]) <= tol && std::abs(r[2] - q[2]) <= tol) {
                found = true;
                break;
              }
            }
          }
      missing += !found;
    }
  EXPECT_EQ(missing, 0u);
}

void CheckRoundTrip(const std::string& path, int position_bits) {
  auto original = ImportScene(path);
  ASSERT_TRUE(original.ok()) << original.status().ToString();
  ExportOptions options;
  options.draco_options.position_bits = position_bits;
  auto back = RoundTrip(*original, options);
  ASSERT_TRUE(back.ok()) << path << ": " << back.status().ToString();
  EXPECT_EQ(back->triangle_count(), original->triangle_count()) << path;
  EXPECT_EQ(back->primitives.size(), original->primitives.size()) << path;
  // Draco quantizes each primitive over its own extent: one step is extent / (2^bits - 1).
  float step = 0;
  for (const auto& p : original->primitives) step = std::max(step, BoundsOf(p.positions).max_extent());
  step /= float((1 << position_bits) - 1);
  ExpectPositionsCovered(*original, *back, step);
  ExpectPositionsCovered(*back, *original, step);
  // Every primitive keeps its base color texture, pixel for pixel.
  for (size_t i = 0; i < back->primitives.size() && i < original->primitives.size(); ++i) {
    auto image_of = [](const Scene& s, const Primitive& p) -> const Image* {
      if (p.material < 0 || s.materials[p.material].base_color.texture < 0) return nullptr;
      return &s.images[s.textures[s.materials[p.material].base_color.texture].image];
    };
    const Image* a = image_of(*original, original->primitives[i]);
    const Image* b = image_of(*back, back->primitives[i]);
    ASSERT_EQ(a == nullptr, b == nullptr) << path << " primitive " << i;
    if (a) {
      EXPECT_EQ(a->width, b->width);
      EXPECT_EQ(a->pixels, b->pixels);
    }
  }
}

TEST(ExportDraco, RoundTripKeepsTrianglesAndPositionsWithinTheQuantizationStep) {
  CheckRoundTrip(test::Assimp("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb"), 14);
  CheckRoundTrip(test::Assimp("OBJ/spider.obj"), 14);
  CheckRoundTrip(test::Assimp("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"), 14);
  CheckRoundTrip(test::Data("ogre/penguin.obj"), 11);
}

TEST(ExportDraco, FewerPositionBitsGiveASmallerFile) {
  auto s = ImportScene(test::Assimp("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
  ASSERT_TRUE(s.ok());
  ExportOptions fine, coarse, plain;
  coarse.draco_options.position_bits = 8;
  plain.draco = false;
  auto a = ExportGlb(*s, fine), b = ExportGlb(*s, coarse), c = ExportGlb(*s, plain);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_LT(b->size(), a->size());
  EXPECT_LT(a->size(), c->size());
}

// The Draco method byte of the first Draco stream in a GLB: 0 sequential, 1 edgebreaker (the
// header is "DRACO", major, minor, geometry type, method).
int DracoMethod(const Bytes& glb) {
  const std::string_view bytes(reinterpret_cast<const char*>(glb.data()), glb.size());
  const size_t at = bytes.find("DRACO");
  return at == std::string_view::npos || at + 8 >= bytes.size() ? -1 : int(uint8_t(bytes[at + 8]));
}

// Edgebreaker takes time quadratic in a vertex's triangle count (a vertex in 100,000 triangles:
// 12 s): a primitive with such hubs is coded sequentially, every triangle kept; ordinary meshes
// stay on edgebreaker.
TEST(ExportDraco, HubVerticesAreCodedSequentially) {
  auto spider = ImportScene(test::Assimp("OBJ/spider.obj"));
  ASSERT_TRUE(spider.ok());
  auto plain = ExportGlb(*spider, {});
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(DracoMethod(*plain), 1);
  const Scene cone = test::SceneOf(test::Bicone(40000));  // two apexes in 40,000 triangles each
  auto glb = ExportGlb(cone, {});
  ASSERT_TRUE(glb.ok()) << glb.status().message();
  EXPECT_EQ(DracoMethod(*glb), 0);
  auto back = RoundTrip(cone, {});
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->triangle_count(), 80000u);
}

TEST(ExportPlain, RoundTripIsExact) {
  Scene s = test::SceneOf(test::BoxPrimitive({-1, -2, -3}, {1, 2, 3}));
  ExportOptions options;
  options.draco = false;
  auto back = RoundTrip(s, options);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->primitives.size(), 1u);
  EXPECT_EQ(back->primitives[0].positions, s.primitives[0].positions);
  EXPECT_EQ(back->primitives[0].indices, s.primitives[0].indices);
}

// A second UV set and the textures reading it survive export and import, plain (exact) and
// Draco (within the texcoord quantization step), with texCoord 1 on those textures only.
TEST(Export, SecondUvSetAndItsTexturesRoundTrip) {
  auto s = ImportScene(test::Assimp("glTF2/BoxTexcoords-glTF/boxTexcoords.gltf"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  const Primitive& in = s->primitives[0];
  ASSERT_EQ(in.uv1.size(), in.positions.size());
  for (bool draco : {false, true}) {
    ExportOptions options;
    options.draco = draco;
    auto glb = ExportGlb(*s, options);
    ASSERT_TRUE(glb.ok()) << glb.status().ToString();
    const auto j = test::GlbJson(*glb);
    const auto& pbr = j["materials"][0]["pbrMetallicRoughness"];
    EXPECT_FALSE(pbr["baseColorTexture"].contains("texCoord")) << draco;
    EXPECT_EQ(pbr["metallicRoughnessTexture"].value("texCoord", 0), 1) << draco;
    EXPECT_TRUE(j["meshes"][0]["primitives"][0]["attributes"].contains("TEXCOORD_1")) << draco;
    auto back = RoundTrip(*s, options);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    const Primitive& out = back->primitives[0];
    ASSERT_EQ(out.uv1.size(), out.positions.size()) << draco;
    EXPECT_EQ(back->materials[out.material].metallic_roughness.uv_set, 1);
    EXPECT_GE(back->materials[out.material].metallic_roughness.texture, 0);
    // Each output vertex has an input vertex with the same position and both UVs (within Draco's
    // steps: positions over the extent, UVs over theirs, at the default bits).
    const float tol_p = draco ? 2.0f / ((1 << 14) - 1) : 0, tol_uv = draco ? 1.0f / ((1 << 12) - 1) : 0;
    for (size_t i = 0; i < out.positions.size(); ++i) {
      bool found = false;
      for (size_t k = 0; k < in.positions.size() && !found; ++k) {
        bool same = true;
        for (int c = 0; c < 3; ++c) same &= std::abs(out.positions[i][c] - in.positions[k][c]) <= tol_p;
        for (int c = 0; c < 2; ++c)
          same &= std::abs(out.uv0[i][c] - in.uv0[k][c]) <= tol_uv && std::abs(out.uv1[i][c] - in.uv1[k][c]) <= tol_uv;
        found = same;
      }
      EXPECT_TRUE(found) << (draco ? "draco" : "plain") << " vertex " << i;
    }
  }
}

// TANGENT is written (plain: exact; Draco: a GENERIC attribute on the normals' grid), reads back
// unit, perpendicular and with its sign, and an output vertex has an input vertex with its
// position, UV and tangent; the file validates (tests/client/cli_test.sh).
TEST(Export, TangentsRoundTripWithTheirSign) {
  Scene s = test::SceneOf(test::MirroredTangentSheet(8));
  const Primitive& in = s.primitives[0];
  for (bool draco : {false, true}) {
    ExportOptions options;
    options.draco = draco;
    auto glb = ExportGlb(s, options);
    ASSERT_TRUE(glb.ok()) << glb.status().ToString();
    const auto j = test::GlbJson(*glb);
    const auto& prim = j["meshes"][0]["primitives"][0];
    ASSERT_TRUE(prim["attributes"].contains("TANGENT")) << draco;
    EXPECT_EQ(j["accessors"][prim["attributes"]["TANGENT"].get<int>()]["type"], "VEC4");
    if (draco) {
      EXPECT_TRUE(prim["extensions"]["KHR_draco_mesh_compression"]["attributes"].contains("TANGENT"));
    }
    auto back = RoundTrip(s, options);
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    const Primitive& out = back->primitives[0];
    ASSERT_EQ(out.tangents.size(), out.positions.size()) << draco;
    ASSERT_EQ(out.positions.size(), in.positions.size()) << draco;
    const float tol_p = draco ? 2.0f / ((1 << 14) - 1) : 0, tol_t = draco ? 4.0f / ((1 << 10) - 1) : 0;
    size_t negative = 0;
    for (size_t i = 0; i < out.positions.size(); ++i) {
      const Vec4& t = out.tangents[i];
      EXPECT_TRUE(t[3] == 1 || t[3] == -1) << t[3];
      negative += t[3] < 0;
      bool found = false;
      for (size_t k = 0; k < in.positions.size() && !found; ++k) {
        bool same = in.tangents[k][3] == t[3];
        for (int c = 0; c < 3; ++c)
          same &= std::abs(out.positions[i][c] - in.positions[k][c]) <= tol_p && std::abs(t[c] - in.tangents[k][c]) <= tol_t;
        found = same;
      }
      EXPECT_TRUE(found) << (draco ? "draco" : "plain") << " vertex " << i;
    }
    EXPECT_EQ(negative, in.positions.size() / 2) << draco;
  }
}

TEST(Export, RefusesEmptyScenesAndBadOptions) {
  EXPECT_FALSE(ExportGlb(Scene{}).ok());
  Scene s = test::SceneOf(test::BoxPrimitive({0, 0, 0}, {1, 1, 1}));
  ExportOptions bad;
  bad.draco_options.position_bits = 31;
  EXPECT_EQ(ExportGlb(s, bad).status().code(), StatusCode::kInvalidArgument);
  bad.draco_options.position_bits = 14;
  bad.draco_options.level = 11;
  EXPECT_EQ(ExportGlb(s, bad).status().code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(ExportLodChain, OneNodePerLodSharedTexturesAndMsftLod) {
  auto box = ImportScene(test::Assimp("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb"));
  ASSERT_TRUE(box.ok());
  const Scene copy = *box;  // a second LOD with its own copies of the same material and image
  auto glb = ExportLodChainGlb({&*box, &copy}, {0.5, 0.1});
  ASSERT_TRUE(glb.ok()) << glb.status().message();
  const auto j = test::GlbJson(*glb);
  EXPECT_EQ(j["meshes"].size(), 2u);
  EXPECT_EQ(j["images"].size(), 1u);     // written once
  EXPECT_EQ(j["materials"].size(), 1u);
  EXPECT_EQ(j["nodes"][0]["extensions"]["MSFT_lod"]["ids"], nlohmann::json::array({1}));
  EXPECT_EQ(j["nodes"][0]["extras"]["MSFT_screencoverage"], nlohmann::json::array({0.5, 0.1}));
  EXPECT_EQ(j["scenes"][0]["nodes"], nlohmann::json::array({0}));  // the chain hangs off node 0
  // Reading it back gives the most detailed LOD.
  auto dir = test::TempDir();
  ASSERT_TRUE(WriteFileBytes(dir / "lods.glb", *glb).ok());
  auto back = ImportScene(dir / "lods.glb");
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->triangle_count(), box->triangle_count());
  EXPECT_FALSE(ExportLodChainGlb({&*box}, {0.5, 0.1}).ok());  // one coverage value per LOD
  // Named after the asset, the LOD nodes and meshes carry the _LODn suffix importers group
  // LODs by; a single file's node and mesh take the name as it is. Unnamed: lod0, lod1, lodsmith.
  auto names = [](const Bytes& g, const char* what) {
    const auto js = test::GlbJson(g);
    std::vector<std::string> out;
    for (const auto& x : js[what]) out.push_back(x.value("name", ""));
    return out;
  };
  EXPECT_EQ(names(*glb, "nodes"), (std::vector<std::string>{"lod0", "lod1"}));
  ExportOptions named;
  named.name = AssetName("props/crate.glb");
  EXPECT_EQ(named.name, "crate");
  EXPECT_EQ(AssetName(""), "lodsmith");
  auto chain = ExportLodChainGlb({&*box, &copy}, {0.5, 0.1}, named);
  ASSERT_TRUE(chain.ok());
  EXPECT_EQ(names(*chain, "nodes"), (std::vector<std::string>{"crate_LOD0", "crate_LOD1"}));
  EXPECT_EQ(names(*chain, "meshes"), (std::vector<std::string>{"crate_LOD0", "crate_LOD1"}));
  named.name = "crate_LOD1";
  auto one = ExportGlb(copy, named);
  ASSERT_TRUE(one.ok());
  EXPECT_EQ(names(*one, "nodes"), (std::vector<std::string>{"crate_LOD1"}));
  EXPECT_EQ(names(*ExportGlb(copy), "meshes"), (std::vector<std::string>{"lodsmith"}));
}


// The arm of the skin tests with a wave on its elbow and a static box beside it.
Scene AnimatedArm() {
  Scene arm = test::SkinnedArm(11, 8);
  AnimationTrack t;
  t.node = 1;
  t.path = AnimationTrack::Path::kRotation;
  t.times = {0, 0.5f, 1};
  t.values = {0, 0, 0, 1, 0, 0, 0.3826834f, 0.9238795f, 0, 0, 0.7071068f, 0.7071068f};
  arm.animations.push_back({"wave", {t}});
  arm.primitives.push_back(test::BoxPrimitive({1, 0, 0}, {1.5f, 0.5f, 0.5f}));
  return arm;
}

TEST(Export, SkinsTheirSkeletonAndAnimationsRoundTrip) {
  const Scene arm = AnimatedArm();
  for (bool draco : {false, true}) {
    ExportOptions o;
    o.draco = draco;
    auto back = RoundTrip(arm, o);
    ASSERT_TRUE(back.ok()) << back.status().message();
    EXPECT_TRUE(back->warnings.empty()) << back->warnings[0];
    ASSERT_EQ(back->nodes.size(), 2u);
    EXPECT_EQ(back->nodes[0].name, "shoulder");
    EXPECT_EQ(back->nodes[1].parent, 0);
    EXPECT_EQ(back->nodes[1].translation, arm.nodes[1].translation);
    ASSERT_EQ(back->skins.size(), 1u);
    EXPECT_EQ(back->skins[0].joints, arm.skins[0].joints);
    EXPECT_EQ(back->skins[0].inverse_bind, arm.skins[0].inverse_bind);
    ASSERT_EQ(back->animations.size(), 1u);
    EXPECT_EQ(back->animations[0].name, "wave");
    ASSERT_EQ(back->animations[0].tracks.size(), 1u);
    EXPECT_EQ(back->animations[0].tracks[0].node, 1);
    EXPECT_EQ(back->animations[0].tracks[0].times, arm.animations[0].tracks[0].times);
    EXPECT_EQ(back->animations[0].tracks[0].values, arm.animations[0].tracks[0].values);
    ASSERT_EQ(back->primitives.size(), 2u);
    const Primitive* skinned = nullptr;
    for (const Primitive& p : back->primitives) {
      if (p.skin >= 0) skinned = &p;
      else EXPECT_EQ(p.triangle_count(), 12u);  // the box stays static
    }
    ASSERT_NE(skinned, nullptr);
    // Every vertex keeps its influences exactly (Draco codes them losslessly), found by position.
    const Primitive& src = arm.primitives[0];
    ASSERT_EQ(skinned->positions.size(), src.positions.size());
    for (size_t v = 0; v < src.positions.size(); ++v) {
      size_t best = 0;
      double best_d = 1e30;
      for (size_t w = 0; w < skinned->positions.size(); ++w) {
        double d = 0;
        for (int k = 0; k < 3; ++k) d += std::pow(double(skinned->positions[w][k]) - src.positions[v][k], 2);
        if (d < best_d) best_d = d, best = w;
      }
      ASSERT_LT(best_d, 1e-6) << v;
      EXPECT_EQ(skinned->joints[best], src.joints[v]) << v;
      EXPECT_EQ(skinned->weights[best], src.weights[v]) << v;
    }
  }
}

TEST(ExportLodChain, SkinnedLodsShareOneSkeleton) {
  const Scene arm = AnimatedArm();
  auto glb = ExportLodChainGlb({&arm, &arm}, {0.5, 0.1});
  ASSERT_TRUE(glb.ok()) << glb.status().message();
  const auto j = test::GlbJson(*glb);
  // Node 0 and 1: the LODs' skinned meshes (MSFT_lod ids), each with its static box as a child
  // (nodes 2 and 3), then the skeleton (4, 5), written once, a root of the scene.
  EXPECT_EQ(j["nodes"][0]["skin"], 0);
  EXPECT_EQ(j["nodes"][1]["skin"], 0);
  EXPECT_EQ(j["nodes"][0]["children"], nlohmann::json::array({2}));
  EXPECT_EQ(j["nodes"][1]["children"], nlohmann::json::array({3}));
  EXPECT_EQ(j["nodes"][0]["extensions"]["MSFT_lod"]["ids"], nlohmann::json::array({1}));
  EXPECT_EQ(j["skins"].size(), 1u);
  EXPECT_EQ(j["skins"][0]["joints"], nlohmann::json::array({4, 5}));
  EXPECT_EQ(j["animations"].size(), 1u);
  EXPECT_EQ(j["scenes"][0]["nodes"], nlohmann::json::array({0, 4}));
  auto dir = test::TempDir();
  ASSERT_TRUE(WriteFileBytes(dir / "lods.glb", *glb).ok());
  auto back = ImportScene(dir / "lods.glb");  // the most detailed LOD, skinned
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->triangle_count(), arm.triangle_count());
  EXPECT_EQ(back->skins.size(), 1u);
  // LODs of different originals cannot share a file's one skeleton.
  Scene other = arm;
  other.nodes.push_back(other.nodes[1]);
  EXPECT_FALSE(ExportLodChainGlb({&arm, &other}, {0.5, 0.1}).ok());
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// A 6 x 6 grid (z = 0, normals +z) with two morph targets: "bulge" (z up by x * y, normals
// tilted) and "slide" (x by 0.5, positions only), and a second grid in another morph set.
Scene MorphedGrids() {
  Scene s;
  s.morph_sets = {{"grids", {"bulge", "slide"}, {0.25f, 0}}, {"other", {}, {1}}};
  for (int g = 0; g < 2; ++g) {
    Primitive p = test::FlatGrid(6);
    p.name = g == 0 ? "a" : "b";
    p.normals.assign(p.positions.size(), Vec3{0, 0, 1});
    MorphTarget bulge, slide;
    for (Vec3& q : p.positions) {
      q[0] += 2.0f * float(g);
      bulge.positions.push_back({0, 0, q[0] * q[1]});
      bulge.normals.push_back({-0.1f * q[1], -0.1f * q[0], 0});
      slide.positions.push_back({0.5f, 0, 0});
    }
    p.morph_set = g;
    p.targets = g == 0 ? std::vector<MorphTarget>{bulge, slide} : std::vector<MorphTarget>{bulge};
    if (g == 1) p.targets[0].normals.clear();
    s.primitives.push_back(std::move(p));
  }
  // "pulse" animates the first set's two weights over three keys.
  AnimationTrack w;
  w.node = 0;
  w.path = AnimationTrack::Path::kWeights;
  w.times = {0, 0.5f, 1};
  w.values = {0, 0, 1, 0.5f, 0, 1};
  s.animations = {{"pulse", {w}}};
  return s;
}

// Morph targets round-trip exactly (they stay outside Draco, in the decoded point order), with
// their names and weights, one mesh per morph set.
TEST(Export, MorphTargetsRoundTripWithTheirNamesAndWeights) {
  const Scene grids = MorphedGrids();
  for (bool draco : {false, true}) {
    ExportOptions o;
    o.draco = draco;
    auto glb = ExportGlb(grids, o);
    ASSERT_TRUE(glb.ok()) << glb.status().message();
    const auto j = test::GlbJson(*glb);
    ASSERT_EQ(j["meshes"].size(), 2u) << "one mesh per morph set";
    EXPECT_EQ(j["meshes"][0]["weights"], nlohmann::json({0.25, 0.0}));
    EXPECT_EQ(j["meshes"][0]["extras"]["targetNames"], nlohmann::json({"bulge", "slide"}));
    EXPECT_FALSE(j["meshes"][1].contains("extras"));
    EXPECT_EQ(j["meshes"][0]["primitives"][0].contains("extensions"), draco);
    EXPECT_TRUE(j["accessors"][j["meshes"][0]["primitives"][0]["targets"][0]["POSITION"].get<int>()].contains("min"));
    auto back = RoundTrip(grids, o);
    ASSERT_TRUE(back.ok()) << back.status().message();
    EXPECT_TRUE(back->warnings.empty()) << back->warnings[0];
    ASSERT_EQ(back->morph_sets.size(), 2u);
    EXPECT_EQ(back->morph_sets[0].name, "lodsmith-grids");  // the mesh's name: the file's, with its set's
    EXPECT_EQ(back->morph_sets[0].target_names, grids.morph_sets[0].target_names);
    EXPECT_EQ(back->morph_sets[0].weights, grids.morph_sets[0].weights);
    EXPECT_EQ(back->morph_sets[1].weights, grids.morph_sets[1].weights);
    ASSERT_EQ(back->animations.size(), 1u);
    EXPECT_EQ(back->animations[0].name, "pulse");
    ASSERT_EQ(back->animations[0].tracks.size(), 1u);
    const AnimationTrack& w = back->animations[0].tracks[0];
    EXPECT_EQ(w.path, AnimationTrack::Path::kWeights);
    EXPECT_EQ(w.node, 0);
    EXPECT_EQ(w.times, grids.animations[0].tracks[0].times);
    EXPECT_EQ(w.values, grids.animations[0].tracks[0].values);
    ASSERT_EQ(back->primitives.size(), 2u);
    for (size_t pi = 0; pi < 2; ++pi) {
      const Primitive& src = grids.primitives[pi];
      const Primitive& got = back->primitives[pi];
      ASSERT_EQ(got.targets.size(), src.targets.size()) << pi;
      ASSERT_EQ(got.positions.size(), src.positions.size()) << pi;
      // Normal displacements are all or none per primitive: a target without them beside one
      // with them comes back with zeros.
      bool any_normals = false;
      for (const MorphTarget& t : src.targets) any_normals = any_normals || !t.normals.empty();
      for (size_t t = 0; t < src.targets.size(); ++t) {
        ASSERT_EQ(got.targets[t].normals.empty(), !any_normals) << pi << " " << t;
        if (any_normals && src.targets[t].normals.empty()) {
          for (const Vec3& n : got.targets[t].normals) EXPECT_EQ(n, (Vec3{0, 0, 0}));
        }
        for (size_t v = 0; v < src.positions.size(); ++v) {
          for (int k = 0; k < 3; ++k) ASSERT_NEAR(got.positions[v][k], src.positions[v][k], 1e-3) << "point order, vertex " << v;
          EXPECT_EQ(got.targets[t].positions[v], src.targets[t].positions[v]) << pi << " " << t << " " << v;
          if (!src.targets[t].normals.empty()) {
            for (int k = 0; k < 3; ++k) EXPECT_NEAR(got.targets[t].normals[v][k], src.targets[t].normals[v][k], 1e-6);
          }
        }
      }
    }
  }
}

// In a LOD chain every LOD's mesh of a morph set is driven by the one animation: a channel per
// LOD node, one sampler; a set no LOD uses drives nothing, and its track is left out.
TEST(ExportLodChain, MorphWeightsAnimateEveryLodsMesh) {
  const Scene grids = MorphedGrids();
  Scene only_b = grids;  // a LOD without the animated set: its track has nothing to drive there
  only_b.primitives.erase(only_b.primitives.begin());
  for (const auto& [lods, driven] : std::vector<std::pair<std::vector<const Scene*>, size_t>>{{{&grids, &grids}, 2}, {{&only_b}, 0}}) {
    auto glb = ExportLodChainGlb(lods, std::vector<double>(lods.size(), 0.5));
    ASSERT_TRUE(glb.ok()) << glb.status().message();
    const auto j = test::GlbJson(*glb);
    if (driven == 0) {
      EXPECT_FALSE(j.contains("animations"));
      continue;
    }
    ASSERT_EQ(j["animations"].size(), 1u);
    const auto& a = j["animations"][0];
    EXPECT_EQ(a["samplers"].size(), 1u);
    ASSERT_EQ(a["channels"].size(), driven);
    std::set<int> nodes;
    for (const auto& c : a["channels"]) {
      EXPECT_EQ(c["target"]["path"], "weights");
      EXPECT_EQ(c["sampler"], 0);
      const int n = c["target"]["node"];
      nodes.insert(n);
      const int mesh = j["nodes"][n]["mesh"];
      EXPECT_EQ(j["meshes"][mesh]["weights"].size(), 2u) << "a mesh of the animated set";
    }
    EXPECT_EQ(nodes.size(), driven);
    const auto& out = j["accessors"][a["samplers"][0]["output"].get<int>()];
    EXPECT_EQ(out["type"], "SCALAR");
    EXPECT_EQ(out["count"], 6);
  }
}

}  // namespace
}  // namespace lodsmith
