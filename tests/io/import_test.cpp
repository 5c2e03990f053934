// Import of real assets (assimp-testmodels, OGRE samples) and refusal of every bad input.
#include "io/import.h"

#include <nlohmann/json.hpp>

#include <sys/resource.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <fstream>
#include <functional>
#include <set>
#include <thread>

#include "io/bundle.h"
#include "io/export.h"
#include "draco_glb.h"
#include "io/image_io.h"
#include "test_util.h"

namespace lodsmith {
namespace {

// The import's note on repeated triangles, which fixtures with primitives on one shared triangle get.
bool IsRepeatWarning(const std::string& w) { return w.find(" triangles repeat another one (") != std::string::npos; }

using test::Assimp;
using test::Data;

#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LODSMITH_TEST_ASAN 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(LODSMITH_TEST_ASAN)
constexpr bool kAddressSanitizer = true;
#else
constexpr bool kAddressSanitizer = false;
#endif

long PeakRssKb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

TEST(ImportReal, BoxTexturedVariantsAllGiveTheSameTexturedBox) {
  for (const char* f : {"glTF2/BoxTextured-glTF/BoxTextured.gltf", "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb",
                        "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf",
                        "glTF2/BoxTextured-glTF-pbrSpecularGlossiness/BoxTextured.gltf"}) {
    auto s = ImportScene(Assimp(f));
    ASSERT_TRUE(s.ok()) << f << ": " << s.status().ToString();
    EXPECT_EQ(s->triangle_count(), 12u) << f;
    EXPECT_EQ(s->vertex_count(), 24u) << f;
    ASSERT_EQ(s->materials.size(), 1u) << f;
    const int tex = s->materials[0].base_color.texture;
    ASSERT_GE(tex, 0) << f;
    const Image& img = s->images[s->textures[tex].image];
    EXPECT_EQ(img.width, 211) << f;
    EXPECT_EQ(img.height, 211) << f;
    EXPECT_EQ(s->primitives[0].uv0.size(), 24u) << f;
    const Box b = s->bounds();
    EXPECT_FLOAT_EQ(b.min[0], -0.5f);
    EXPECT_FLOAT_EQ(b.max[2], 0.5f);
  }
  // The technique variant's material is a legacy shader technique: geometry imports, untextured.
  auto t = ImportScene(Assimp("glTF2/BoxTextured-glTF-techniqueWebGL/BoxTextured.gltf"));
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->triangle_count(), 12u);
}

TEST(ImportReal, TwoCylinderEngineExpandsEveryInstance) {
  auto s = ImportScene(Assimp("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  // 115 nodes reference 34 meshes (one primitive each); every instance becomes a primitive.
  EXPECT_EQ(s->primitives.size(), 115u);
  EXPECT_EQ(s->triangle_count(), 121496u);
  const Box b = s->bounds();
  EXPECT_NEAR(b.max[0] - b.min[0], 743.4, 0.5);
  // The same engine, Draco-compressed by the Khronos sample pipeline (which dropped its degenerate
  // triangles): same instances, same box within the quantization step.
  auto d = ImportScene(Assimp("glTF2/draco/2CylinderEngine.gltf"));
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ(d->primitives.size(), 115u);
  EXPECT_EQ(d->triangle_count(), 110336u);
  const Box db = d->bounds();
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(db.min[k], b.min[k], 0.1) << k;
    EXPECT_NEAR(db.max[k], b.max[k], 0.1) << k;
  }
}

TEST(ImportReal, ObjWithMtlAndMapKd) {
  auto spider = ImportScene(Assimp("OBJ/spider.obj"));
  ASSERT_TRUE(spider.ok()) << spider.status().ToString();
  EXPECT_EQ(spider->triangle_count(), 1368u);
  int textured = 0;
  for (const Material& m : spider->materials) textured += m.base_color.texture >= 0;
  EXPECT_GE(textured, 3);
  auto wuson = ImportScene(Assimp("OBJ/WusonOBJ.obj"));
  ASSERT_TRUE(wuson.ok()) << wuson.status().ToString();
  EXPECT_EQ(wuson->triangle_count(), 3732u);
  for (const char* f : {"ogre/penguin.obj", "ogre/fish.obj", "ogre/jaiqua.obj"}) {
    auto s = ImportScene(Data(f));
    ASSERT_TRUE(s.ok()) << f << ": " << s.status().ToString();
    ASSERT_FALSE(s->images.empty()) << f;
    EXPECT_GT(s->images[0].width, 0) << f;
    EXPECT_FALSE(s->primitives[0].uv0.empty()) << f;
  }
  auto penguin = ImportScene(Data("ogre/penguin.obj"));
  EXPECT_EQ(penguin->triangle_count(), 382u);
}

TEST(ValidUtf8, KeepsUtf8AndReplacesEveryBadByte) {
  EXPECT_EQ(ValidUtf8("plain"), "plain");
  EXPECT_EQ(ValidUtf8("caf\xC3\xA9 \xE2\x82\xAC \xF0\x9D\x84\x9E"), "caf\xC3\xA9 \xE2\x82\xAC \xF0\x9D\x84\x9E");
  const std::string bad = "\xEF\xBF\xBD";
  EXPECT_EQ(ValidUtf8("a\xE9" "b"), "a" + bad + "b");              // Latin-1
  EXPECT_EQ(ValidUtf8("\xC0\xAF"), bad + bad);                     // overlong
  EXPECT_EQ(ValidUtf8("\xED\xA0\x80"), bad + bad + bad);           // surrogate
  EXPECT_EQ(ValidUtf8("x\xE2\x82"), "x" + bad + bad);               // truncated
  EXPECT_EQ(ValidUtf8("\xF4\x90\x80\x80"), bad + bad + bad + bad);  // past U+10FFFF
  EXPECT_EQ(InvalidArgument("name \xFF").message(), "name " + bad);  // messages too
}

// assimp's regr01.obj names a material with bytes that are not UTF-8: import repairs the name,
// and the exported GLB's JSON is UTF-8.
TEST(ImportReal, NamesThatAreNotUtf8AreRepaired) {
  auto s = ImportScene(Assimp("OBJ/regr01.obj"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  bool repaired = false;
  for (const Material& m : s->materials) {
    EXPECT_EQ(ValidUtf8(m.name), m.name);
    repaired |= m.name.find("\xEF\xBF\xBD") != std::string::npos;
  }
  EXPECT_TRUE(repaired);
  auto glb = ExportGlb(*s);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  uint32_t json_len;
  std::memcpy(&json_len, glb->data() + 12, 4);
  const auto json = nlohmann::json::parse(glb->begin() + 20, glb->begin() + 20 + json_len, nullptr, false);
  EXPECT_FALSE(json.is_discarded());
}

// assimp's texcoord_crash.gltf binds a TEXCOORD_0 texture to a primitive that has only
// TEXCOORD_1: that primitive gets an untextured copy of its material (else the glTF we write is
// invalid), the others keep theirs.
TEST(ImportReal, TexturedMaterialWithoutUvsIsSplitOffUntextured) {
  auto s = ImportScene(Assimp("glTF2/issue_3269/texcoord_crash.gltf"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  size_t without_uv = 0, textured = 0;
  for (const Primitive& p : s->primitives) {
    ASSERT_GE(p.material, 0);
    const Material& m = s->materials[p.material];
    if (p.uv0.empty()) {
      ++without_uv;
      EXPECT_LT(m.base_color.texture, 0) << p.name;
    } else if (m.base_color.texture >= 0) {
      ++textured;
    }
  }
  EXPECT_EQ(without_uv, 2u);  // the TEXCOORD_1-only primitive and the untextured one
  EXPECT_EQ(textured, 3u);
  EXPECT_TRUE(std::any_of(s->warnings.begin(), s->warnings.end(),
                          [](const std::string& w) { return w.find("has no TEXCOORD_0") != std::string::npos; }));
}

TEST(ImportReal, BoxTexcoordsKeepsItsUvs) {
  auto s = ImportScene(Assimp("glTF2/BoxTexcoords-glTF/boxTexcoords.gltf"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangle_count(), 12u);
  EXPECT_FALSE(s->primitives[0].uv0.empty());
}

// Two UV sets are imported: the base color texture's as uv0 and the next one a texture reads as
// uv1 (BoxTexcoords has its metallic-roughness map on TEXCOORD_1); a texture on a third set is
// dropped with a warning, never mapped by the wrong coordinates.
// TANGENT, against the file's own accessor: turned with the node (its linear part), unit and
// perpendicular to the normal, w the bitangent's sign, flipped under a mirroring node; dropped
// without normals (glTF ignores it there); a TANGENT that is not VEC4 is refused by name.
TEST(ImportReal, TangentsFollowTheNodeAndFlipTheirSignUnderAMirror) {
  const std::string rel = "glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/";
  const auto dir = test::TempDir();
  std::filesystem::copy_file(Assimp(rel + "AnimatedMorphCube.bin"), dir / "AnimatedMorphCube.bin");
  nlohmann::json j = nlohmann::json::parse(std::ifstream(Assimp(rel + "AnimatedMorphCube.gltf")));
  const auto bin = ReadFileCapped((dir / "AnimatedMorphCube.bin").string(), 1 << 20);
  ASSERT_TRUE(bin.ok());
  const int tangent_accessor = j["meshes"][0]["primitives"][0]["attributes"]["TANGENT"].get<int>();
  const nlohmann::json a = j["accessors"][tangent_accessor];
  const nlohmann::json view = j["bufferViews"][a["bufferView"].get<int>()];
  std::vector<Vec4> file(a["count"].get<size_t>());
  std::memcpy(file.data(), bin->data() + view.value("byteOffset", 0) + a.value("byteOffset", 0), file.size() * sizeof(Vec4));
  auto import = [&](const char* name) {
    std::ofstream(dir / name) << j.dump();
    return ImportScene((dir / name).string());
  };
  for (float mirror : {1.0f, -1.0f}) {
    j["nodes"][0]["scale"] = {100.0 * mirror, 100.0, 100.0};
    auto s = import("cube.gltf");
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    const Primitive& p = s->primitives[0];
    ASSERT_EQ(p.tangents.size(), file.size());
    // The node: rotation q = (x, y, z, w) = (0, 0.7071067, -0.7071068, 0), then the scale.
    const nlohmann::json q = j["nodes"][0]["rotation"];
    const double x = q[0], y = q[1], z = q[2], w = q[3];
    const double r[3][3] = {{1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)},
                            {2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)},
                            {2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)}};
    size_t negative = 0, repaired = 0;
    for (size_t v = 0; v < file.size(); ++v) {
      const Vec4& t = p.tangents[v];
      const Vec3& n = p.normals[v];
      double e[3], len = 0;
      for (int k = 0; k < 3; ++k) {
        e[k] = r[k][0] * file[v][0] * mirror + r[k][1] * file[v][1] + r[k][2] * file[v][2];
        len += e[k] * e[k];
      }
      len = std::sqrt(len);
      // The file's tangents on its +-x faces lie along their normals (no tangent at all): those
      // get some unit vector perpendicular to the normal.
      const double along = (e[0] * n[0] + e[1] * n[1] + e[2] * n[2]) / len;
      if (std::abs(along) > 0.99) ++repaired;
      else
        for (int k = 0; k < 3; ++k) EXPECT_NEAR(t[k], e[k] / len, 1e-5) << mirror << " vertex " << v;
      EXPECT_EQ(t[3], file[v][3] * mirror) << v;
      EXPECT_NEAR(t[0] * t[0] + t[1] * t[1] + t[2] * t[2], 1.0, 1e-5);
      EXPECT_NEAR(t[0] * n[0] + t[1] * n[1] + t[2] * n[2], 0.0, 1e-5);
      negative += t[3] < 0;
    }
    EXPECT_EQ(negative, mirror < 0 ? file.size() : 0u);  // the file's are all +1
    EXPECT_EQ(repaired, 8u);
  }
  j["nodes"][0]["scale"] = {100.0, 100.0, 100.0};
  // Without normals the tangents are dropped.
  nlohmann::json keep = j;
  j["meshes"][0]["primitives"][0]["attributes"].erase("NORMAL");
  j["meshes"][0]["primitives"][0].erase("targets");
  auto no_normals = import("no_normals.gltf");
  ASSERT_TRUE(no_normals.ok()) << no_normals.status().ToString();
  EXPECT_TRUE(no_normals->primitives[0].tangents.empty());
  EXPECT_TRUE(no_normals->primitives[0].normals.empty());
  j = keep;
  // A TANGENT read as VEC3 is refused by name.
  j["accessors"][tangent_accessor]["type"] = "VEC3";
  auto vec3 = import("vec3.gltf");
  ASSERT_FALSE(vec3.ok());
  EXPECT_NE(vec3.status().message().find("TANGENT is not VEC4"), std::string::npos) << vec3.status().message();
}

TEST(ImportReal, TexturesOnASecondUvSetAreKeptAndAThirdSetIsDroppedAndNamed) {
  auto s = ImportScene(Assimp("glTF2/BoxTexcoords-glTF/boxTexcoords.gltf"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->materials.size(), 1u);
  EXPECT_TRUE(s->warnings.empty()) << s->warnings[0];
  const Material& m = s->materials[0];
  EXPECT_GE(m.base_color.texture, 0);
  EXPECT_EQ(m.base_color.uv_set, 0);
  EXPECT_GE(m.metallic_roughness.texture, 0);
  EXPECT_EQ(m.metallic_roughness.uv_set, 1);
  // The sets' values, read from the file's own accessors.
  const auto dir = test::TempDir();
  for (const char* f : {"boxTexcoords.bin", "texture.png"})
    std::filesystem::copy_file(Assimp(std::string("glTF2/BoxTexcoords-glTF/") + f), dir / f);
  nlohmann::json j = nlohmann::json::parse(std::ifstream(Assimp("glTF2/BoxTexcoords-glTF/boxTexcoords.gltf")));
  const auto bin = ReadFileCapped((dir / "boxTexcoords.bin").string(), 1 << 20);
  ASSERT_TRUE(bin.ok());
  auto values = [&](int set) {
    const auto& a = j["accessors"][j["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_" + std::to_string(set)].get<int>()];
    const auto& v = j["bufferViews"][a["bufferView"].get<int>()];
    std::vector<Vec2> out(a["count"].get<size_t>());
    std::memcpy(out.data(), bin->data() + v.value("byteOffset", 0) + a.value("byteOffset", 0), out.size() * sizeof(Vec2));
    return out;
  };
  const std::vector<Vec2> set0 = values(0), set1 = values(1);
  ASSERT_NE(set0, set1);
  EXPECT_EQ(s->primitives[0].uv0, set0);
  EXPECT_EQ(s->primitives[0].uv1, set1);
  auto& pbr = j["materials"][0]["pbrMetallicRoughness"];
  auto import = [&]() {
    std::ofstream(dir / "box.gltf") << j.dump();
    auto t = ImportScene((dir / "box.gltf").string());
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    return t;
  };
  // The base color texture's set is uv0 whatever its number: swapped sets swap the arrays.
  pbr["baseColorTexture"]["texCoord"] = 1;
  pbr["metallicRoughnessTexture"]["texCoord"] = 0;
  auto t = import();
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->primitives[0].uv0, set1);
  EXPECT_EQ(t->primitives[0].uv1, set0);
  EXPECT_EQ(t->materials[0].metallic_roughness.uv_set, 1);
  EXPECT_TRUE(t->warnings.empty());
  // The second set takes its texture's KHR_texture_transform; a texture on the same set with
  // another transform is named (the first one's is applied).
  pbr["baseColorTexture"]["texCoord"] = 0;
  pbr["metallicRoughnessTexture"]["texCoord"] = 1;
  pbr["metallicRoughnessTexture"]["extensions"]["KHR_texture_transform"] = {{"offset", {0.5, 0.25}}};
  t = import();
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->primitives[0].uv1.size(), set1.size());
  for (size_t i = 0; i < set1.size(); ++i) {
    EXPECT_FLOAT_EQ(t->primitives[0].uv1[i][0], set1[i][0] + 0.5f);
    EXPECT_FLOAT_EQ(t->primitives[0].uv1[i][1], set1[i][1] + 0.25f);
  }
  EXPECT_EQ(t->primitives[0].uv0, set0);
  EXPECT_TRUE(t->warnings.empty());
  j["materials"][0]["emissiveTexture"] = {{"index", 0}, {"texCoord", 1}};
  t = import();
  ASSERT_TRUE(t.ok());
  ASSERT_EQ(t->warnings.size(), 1u);
  EXPECT_NE(t->warnings[0].find("emissive texture(s) share a UV set with another texture but have a different KHR_texture_transform"),
            std::string::npos)
      << t->warnings[0];
  j["materials"][0].erase("emissiveTexture");
  pbr["metallicRoughnessTexture"].erase("extensions");
  // A third set: dropped and named (the two imported sets too).
  j["materials"][0]["occlusionTexture"] = {{"index", 0}, {"texCoord", 2}};
  t = import();
  ASSERT_TRUE(t.ok());
  EXPECT_GE(t->materials[0].metallic_roughness.texture, 0);
  EXPECT_EQ(t->materials[0].occlusion.texture, -1);
  ASSERT_EQ(t->warnings.size(), 1u);
  EXPECT_NE(t->warnings[0].find("occlusion (TEXCOORD_2) texture(s) dropped: they use a third UV set (TEXCOORD_0 and TEXCOORD_1"),
            std::string::npos)
      << t->warnings[0];
  // Without a base color texture, TEXCOORD_0 is still uv0 and a map on set 1 reads uv1.
  j["materials"][0].erase("occlusionTexture");
  pbr.erase("baseColorTexture");
  t = import();
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->primitives[0].uv0, set0);
  EXPECT_EQ(t->primitives[0].uv1, set1);
  EXPECT_EQ(t->materials[0].metallic_roughness.uv_set, 1);
  // No texture on set 1: the primitive still keeps it (lightmap UVs are read by the engine, not
  // by a texture of the file).
  pbr.erase("metallicRoughnessTexture");
  t = import();
  ASSERT_TRUE(t.ok());
  EXPECT_EQ(t->primitives[0].uv1, set1);
  // A material reading set 1 on a primitive without it: a copy without that texture.
  pbr["baseColorTexture"] = {{"index", 0}};
  pbr["metallicRoughnessTexture"] = {{"index", 0}, {"texCoord", 1}};
  j["meshes"][0]["primitives"][0]["attributes"].erase("TEXCOORD_1");
  t = import();
  ASSERT_TRUE(t.ok());
  EXPECT_TRUE(t->primitives[0].uv1.empty());
  const Material& copy = t->materials[t->primitives[0].material];
  EXPECT_EQ(copy.metallic_roughness.texture, -1);
  EXPECT_GE(copy.base_color.texture, 0);
  EXPECT_EQ(copy.name, "Material (without TEXCOORD_1 textures)");
  ASSERT_EQ(t->warnings.size(), 1u);
  EXPECT_NE(t->warnings[0].find("has no second UV set for some of its textures"), std::string::npos) << t->warnings[0];
  std::filesystem::remove_all(dir);
}

// Skins and the animations of their joints are carried (Khronos' SimpleSkin tutorial asset, in
// assimp's test models), and morph targets too (AnimatedMorphCube); the animation of morph
// weights is not, and is named once.
TEST(ImportReal, SkinsAnimationsAndMorphTargetsAreCarried) {
  auto has = [](const Scene& s, const std::string& what) {
    return std::any_of(s.warnings.begin(), s.warnings.end(),
                       [&](const std::string& w) { return w.find(what) != std::string::npos; });
  };
  auto skin = ImportScene(Assimp("glTF2/simple_skin/simple_skin.gltf"));
  ASSERT_TRUE(skin.ok()) << skin.status().ToString();
  EXPECT_EQ(skin->triangle_count(), 8u);
  EXPECT_TRUE(skin->warnings.empty()) << skin->warnings[0];
  // Nodes 0 (the mesh's, the skeleton's parent) -> 1 (joint 0, at y = 1) -> 2 (joint 1).
  ASSERT_EQ(skin->nodes.size(), 3u);
  EXPECT_EQ(skin->nodes[0].parent, -1);
  EXPECT_EQ(skin->nodes[1].parent, 0);
  EXPECT_EQ(skin->nodes[2].parent, 1);
  EXPECT_EQ(skin->nodes[1].translation, (std::array<double, 3>{0, 1, 0}));
  ASSERT_EQ(skin->skins.size(), 1u);
  EXPECT_EQ(skin->skins[0].joints, (std::vector<int>{1, 2}));
  ASSERT_EQ(skin->skins[0].inverse_bind.size(), 2u);
  EXPECT_EQ(skin->skins[0].inverse_bind[1][13], -1.0f);  // the file's: the inverse of y = 1
  const Primitive& p = skin->primitives.at(0);
  EXPECT_EQ(p.skin, 0);
  ASSERT_EQ(p.joints.size(), 10u);
  // The file's weights: rows at y = 0, 0.5, 1, 1.5, 2 go from joint 0 to joint 1 in quarters.
  for (size_t v = 0; v < 10; ++v) {
    const float w1 = float(v / 2) * 0.25f;
    float got = 0;
    for (int k = 0; k < 4; ++k) got += p.joints[v][k] == 1 ? p.weights[v][k] : 0;
    EXPECT_FLOAT_EQ(got, w1) << v;
    EXPECT_FLOAT_EQ(p.weights[v][0] + p.weights[v][1] + p.weights[v][2] + p.weights[v][3], 1.0f);
  }
  ASSERT_EQ(skin->animations.size(), 1u);
  ASSERT_EQ(skin->animations[0].tracks.size(), 1u);
  const AnimationTrack& t = skin->animations[0].tracks[0];
  EXPECT_EQ(t.node, 2);
  EXPECT_EQ(t.path, AnimationTrack::Path::kRotation);
  EXPECT_EQ(t.times.size(), 12u);
  EXPECT_EQ(t.values.size(), 48u);
  EXPECT_FLOAT_EQ(t.times[11], 5.5f);

  auto morph = ImportScene(Assimp("glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf"));
  ASSERT_TRUE(morph.ok()) << morph.status().ToString();
  EXPECT_EQ(morph->triangle_count(), 12u);
  EXPECT_FALSE(has(*morph, "with morph targets"));
  EXPECT_TRUE(morph->warnings.empty()) << morph->warnings[0];
  // Its mesh "Cube" has two targets (no names in the file) with weights [0, 0], each moving the
  // cube's top up by at most the file's 0.0189 and 0.0199: under the node's rotation and scale
  // of 100 the displacements are 100 times as long, and normals move along.
  ASSERT_EQ(morph->morph_sets.size(), 1u);
  EXPECT_EQ(morph->morph_sets[0].name, "Cube");
  EXPECT_EQ(morph->morph_sets[0].weights, (std::vector<float>{0, 0}));
  EXPECT_TRUE(morph->morph_sets[0].target_names.empty());
  const Primitive& cube = morph->primitives.at(0);
  EXPECT_EQ(cube.morph_set, 0);
  ASSERT_EQ(cube.targets.size(), 2u);
  const double file_max[2] = {0.01893253, 0.0198908355};
  for (size_t ti = 0; ti < 2; ++ti) {
    ASSERT_EQ(cube.targets[ti].positions.size(), cube.positions.size());
    ASSERT_EQ(cube.targets[ti].normals.size(), cube.positions.size());
    double longest = 0;
    for (const Vec3& d : cube.targets[ti].positions) longest = std::max(longest, std::sqrt(double(d[0]) * d[0] + double(d[1]) * d[1] + double(d[2]) * d[2]));
    EXPECT_NEAR(longest, 100 * file_max[ti], 1e-4) << ti;
  }

  // Its one animation drives the two weights: 127 keys of 2 values, on the cube's morph set.
  ASSERT_EQ(morph->animations.size(), 1u);
  ASSERT_EQ(morph->animations[0].tracks.size(), 1u);
  const AnimationTrack& w = morph->animations[0].tracks[0];
  EXPECT_EQ(w.path, AnimationTrack::Path::kWeights);
  EXPECT_EQ(w.node, 0);
  EXPECT_EQ(w.times.size(), 127u);
  EXPECT_EQ(w.values.size(), 254u);
  EXPECT_TRUE(morph->nodes.empty() && morph->skins.empty());
  // A static asset warns about none of them.
  auto box = ImportScene(Assimp("glTF2/BoxTextured-glTF/BoxTextured.gltf"));
  ASSERT_TRUE(box.ok()) << box.status().ToString();
  EXPECT_FALSE(has(*box, "skinned") || has(*box, "morph") || has(*box, "animation"));
  EXPECT_TRUE(box->nodes.empty() && box->skins.empty());
}

struct BadCase {
  const char* file;
  const char* message;  // a substring the error must contain
};

TEST(ImportBad, EveryAssimpInvalidInputIsRefusedQuicklyWithAClearMessage) {
  const BadCase cases[] = {
      {"glTF2/IndexOutOfRange/IndexOutOfRange.gltf", "out of range"},
      {"glTF2/IndexOutOfRange/AllIndicesOutOfRange.gltf", "out of range"},
      {"glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb", "non-finite"},
      {"glTF2/wrongTypes/badArray.gltf", "/meshes/0/primitives: expected an array"},
      {"glTF2/wrongTypes/badExtension.gltf", "KHR_texture_transform: expected an object"},
      {"glTF2/wrongTypes/badNumber.gltf", "/materials/0/normalTexture/scale: expected a number"},
      {"glTF2/wrongTypes/badObject.gltf", "/materials/0/pbrMetallicRoughness: expected an object"},
      {"glTF2/wrongTypes/badString.gltf", "name: expected a string"},
      {"glTF2/wrongTypes/badUint.gltf", "index: expected a non-negative integer"},
      {"glTF2/MissingBin/BoxTextured.gltf", "BoxTextured0.bin' is missing"},
      {"glTF2/RecursiveNodes/RecursiveNodes.gltf", "cycle"},
      {"invalid/empty.obj", "empty"},
      {"invalid/malformed.obj", "invalid OBJ"},
      {"invalid/malformed2.obj", "face with 0 vertices"},
      // OFF and 3DS go through assimp's readers, in the converter process (assimp_import.h).
      // (The sanitizer build's converter has no address-space limit: ASan stops it instead.)
      {"invalid/OutOfMemory.off", kAddressSanitizer ? "the converter (assimp)" : "ran out of its"},
      {"invalid/empty.3ds", "the file is empty"},
      // Two triangles, each repeating a vertex: nothing with area to simplify.
      {"OFF/invalid.off", "no triangles with area: all 2 repeat a vertex index"},
      {"invalid/empty.md5mesh", "unsupported format '.md5mesh'"},
      {"invalid/empty.ply", "not a PLY file"},
      {"PLY/points.ply", "face"},
      // glTF 1.0 (dictionaries instead of arrays): named by its version, not by the first
      // 2.0 schema mismatch.
      {"glTF2/glTF-Asset-Generator/Mesh_PrimitiveMode/Mesh_PrimitiveMode_00.gltf",
       "no triangles (mesh 0 primitive 0: points/lines primitive skipped)"},
      {"glTF/TwoBoxes/TwoBoxes.gltf", "glTF version 1.0 (only 2.x is supported)"},
      {"glTF/CesiumMilkTruck/CesiumMilkTruck.gltf", "glTF version 1 (only 2.x is supported)"},
      {"glTF/BoxTextured-glTF-Binary/BoxTextured.glb", "GLB version 1 (only 2 is supported)"},
  };
  for (const BadCase& c : cases) {
    const auto start = std::chrono::steady_clock::now();
    auto s = ImportScene(Assimp(c.file));
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    ASSERT_FALSE(s.ok()) << c.file;
    EXPECT_NE(s.status().message().find(c.message), std::string::npos) << c.file << ": " << s.status().message();
    // The message names the file.
    EXPECT_NE(s.status().message().find(std::filesystem::path(c.file).filename().string()), std::string::npos)
        << s.status().message();
    EXPECT_LT(secs, 1.0) << c.file;
  }
  // Everything in invalid/ is refused (the list above names the interesting ones).
  for (const auto& entry : std::filesystem::directory_iterator(Assimp("invalid"))) {
    EXPECT_FALSE(ImportScene(entry.path()).ok()) << entry.path();
  }
}

// --- Generated hostile GLBs -------------------------------------------------------------------

Bytes MakeGlb(const std::string& json, const Bytes& bin, int64_t lie_json_len = -1, int64_t lie_total = -1) {
  std::string j = json;
  while (j.size() % 4) j.push_back(' ');
  Bytes b = bin;
  while (b.size() % 4) b.push_back(0);
  Bytes out;
  auto u32 = [&](uint32_t v) {
    uint8_t x[4];
    std::memcpy(x, &v, 4);
    out.insert(out.end(), x, x + 4);
  };
  const uint32_t total = uint32_t(12 + 8 + j.size() + (b.empty() ? 0 : 8 + b.size()));
  u32(0x46546C67);
  u32(2);
  u32(lie_total >= 0 ? uint32_t(lie_total) : total);
  u32(lie_json_len >= 0 ? uint32_t(lie_json_len) : uint32_t(j.size()));
  u32(0x4E4F534A);
  out.insert(out.end(), j.begin(), j.end());
  if (!b.empty()) {
    u32(uint32_t(b.size()));
    u32(0x004E4942);
    out.insert(out.end(), b.begin(), b.end());
  }
  return out;
}

StatusOr<Scene> ImportBytes(const Bytes& bytes, const std::string& name, const ImportOptions& options = {}) {
  auto dir = test::TempDir();
  std::ofstream(dir / name, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  return ImportScene(dir / name, options);
}

// A one-triangle GLB: 3 float3 positions then 3 uint16 indices.
std::pair<std::string, Bytes> TriangleGlb(const std::string& buffer_length = "44") {
  Bytes bin(44, 0);
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), pos, 36);
  const uint16_t idx[3] = {0, 1, 2};
  std::memcpy(bin.data() + 36, idx, 6);
  std::string json = R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":6}],
    "buffers":[{"byteLength":)" + buffer_length + "}]}";
  return {json, bin};
}

TEST(ImportBad, GeneratedGlbsAreRefused) {
  auto [json, bin] = TriangleGlb();
  const Bytes good = MakeGlb(json, bin);
  auto ok = ImportBytes(good, "good.glb");
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ(ok->triangle_count(), 1u);

  // Every truncation of a valid GLB is refused, never a crash.
  for (size_t n : {size_t(0), size_t(3), size_t(12), size_t(19), size_t(20), size_t(40), good.size() / 2, good.size() - 1}) {
    Bytes t(good.begin(), good.begin() + n);
    auto s = ImportBytes(t, "trunc.glb");
    EXPECT_FALSE(s.ok()) << "truncated to " << n;
  }
  // A JSON chunk length that lies.
  auto lie = ImportBytes(MakeGlb(json, bin, 1 << 30), "lie.glb");
  ASSERT_FALSE(lie.ok());
  EXPECT_NE(lie.status().message().find("GLB"), std::string::npos) << lie.status().message();
  // A total length that lies.
  auto lie_total = ImportBytes(MakeGlb(json, bin, -1, 0x7fffffff), "lie_total.glb");
  ASSERT_FALSE(lie_total.ok());
  EXPECT_NE(lie_total.status().message().find("truncated GLB"), std::string::npos) << lie_total.status().message();
}

// --- EXT_meshopt_compression (gltfpack's output) ---------------------------------------------

// Runs Debian's gltfpack (installed by deploy/setup.sh). Returns "" or what failed.
std::string Gltfpack(const std::string& in, const std::filesystem::path& out, const std::string& flags) {
  const std::string cmd = "gltfpack -i '" + in + "' -o '" + out.string() + "' " + flags + " >/dev/null 2>&1";
  if (std::system(cmd.c_str()) == 0) return "";
  return "failed: " + cmd + " (gltfpack comes from the Debian package gltfpack, which deploy/setup.sh installs)";
}

// Order-free summaries of a scene's surface, which a repacking that renumbers and merges
// primitives keeps: area, area-weighted centroid, mean UV and mean normal.
struct SurfaceMoments {
  size_t triangles = 0;
  double area = 0;
  std::array<double, 3> centroid{}, normal{};
  std::array<double, 2> uv{};
  double uv_area = 0;
};

SurfaceMoments Moments(const Scene& s) {
  SurfaceMoments m;
  for (const Primitive& p : s.primitives) {
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      const uint32_t i[3] = {p.indices[t], p.indices[t + 1], p.indices[t + 2]};
      std::array<double, 3> a{}, b{};
      for (int k = 0; k < 3; ++k) {
        a[k] = double(p.positions[i[1]][k]) - p.positions[i[0]][k];
        b[k] = double(p.positions[i[2]][k]) - p.positions[i[0]][k];
      }
      const double area = 0.5 * std::sqrt(std::pow(a[1] * b[2] - a[2] * b[1], 2) + std::pow(a[2] * b[0] - a[0] * b[2], 2) +
                                           std::pow(a[0] * b[1] - a[1] * b[0], 2));
      ++m.triangles;
      m.area += area;
      for (int k = 0; k < 3; ++k)
        for (uint32_t v : i) {
          m.centroid[k] += area / 3 * p.positions[v][k];
          if (!p.normals.empty()) m.normal[k] += area / 3 * p.normals[v][k];
        }
      if (!p.uv0.empty()) {
        m.uv_area += area;
        for (int k = 0; k < 2; ++k)
          for (uint32_t v : i) m.uv[k] += area / 3 * p.uv0[v][k];
      }
    }
  }
  for (double& c : m.centroid) c /= m.area;
  for (double& c : m.normal) c /= m.area;
  for (double& c : m.uv) c /= std::max(m.uv_area, 1e-300);
  return m;
}

// gltfpack packs real assets (glTF with a texture, OBJ, morph targets with their animation, a
// skin with its animation) into EXT_meshopt_compression files, quantized (KHR_mesh_quantization,
// octahedral normals, quaternion rotations, KHR_texture_transform for UVs) and not, GLB and
// glTF: each imports to the original's surface within the quantization's steps.
TEST(ImportReal, GltfpackMeshoptCompressedAssetsGiveTheOriginalsSurface) {
  const auto dir = test::TempDir();
  struct Case {
    std::string path;
    bool textured;
  };
  const Case cases[] = {{Assimp("glTF2/BoxTextured-glTF/BoxTextured.gltf"), true},
                        {Assimp("OBJ/WusonOBJ.obj"), false},
                        {Data("ogre/jaiqua.obj"), true},
                        {Assimp("glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf"), false},
                        {Assimp("glTF2/simple_skin/simple_skin.gltf"), false}};
  int n = 0;
  for (const Case& c : cases) {
    auto original = ImportScene(c.path);
    ASSERT_TRUE(original.ok()) << c.path << ": " << original.status().ToString();
    const SurfaceMoments want = Moments(*original);
    const double diag = original->bounds().diagonal();
    for (const char* flags : {"-cc", "-cc -noq", "-c"}) {
      const bool exact = std::string(flags).find("-noq") != std::string::npos;
      // GLB and glTF in turn; a glTF refers to the original's images, copied beside it.
      const bool as_glb = n % 2 == 0;
      const auto out = dir / ("packed" + std::to_string(n++) + (as_glb ? ".glb" : ".gltf"));
      for (const auto& e : std::filesystem::directory_iterator(std::filesystem::path(c.path).parent_path()))
        if (!as_glb && (e.path().extension() == ".png" || e.path().extension() == ".jpg"))
          std::filesystem::copy_file(e.path(), dir / e.path().filename(), std::filesystem::copy_options::skip_existing);
      const std::string failed = Gltfpack(c.path, out, flags);
      ASSERT_EQ(failed, "");
      {
        std::ifstream f(out, std::ios::binary);
        const std::string text((std::istreambuf_iterator<char>(f)), {});
        ASSERT_NE(text.find("EXT_meshopt_compression"), std::string::npos) << out;
      }
      const std::string what = c.path + " " + flags + " -> " + out.filename().string();
      auto packed = ImportScene(out);
      ASSERT_TRUE(packed.ok()) << what << ": " << packed.status().ToString();
      const SurfaceMoments got = Moments(*packed);
      // Quantized: 14-bit positions (of the largest extent), 12-bit UVs, 8-bit octahedral normals.
      const double pos_tol = exact ? 1e-6 : 2e-4, uv_tol = exact ? 1e-6 : 1e-3, n_tol = exact ? 1e-5 : 2e-2;
      EXPECT_EQ(got.triangles, want.triangles) << what;
      EXPECT_NEAR(got.area, want.area, want.area * (exact ? 1e-5 : 2e-3)) << what;
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(got.centroid[k], want.centroid[k], pos_tol * diag) << what << " axis " << k;
        EXPECT_NEAR(got.normal[k], want.normal[k], n_tol) << what << " axis " << k;
      }
      if (c.textured) {
        ASSERT_EQ(packed->textures.size(), original->textures.size()) << what;
        for (int k = 0; k < 2; ++k) EXPECT_NEAR(got.uv[k], want.uv[k], uv_tol) << what << " uv " << k;
      }
      const Box a = original->bounds(), b = packed->bounds();
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(b.min[k], a.min[k], (exact ? 1e-6 : 1e-4) * diag) << what;
        EXPECT_NEAR(b.max[k], a.max[k], (exact ? 1e-6 : 1e-4) * diag) << what;
      }
      // Morph targets: each target's largest displacement, through the packed (quantized) deltas.
      ASSERT_EQ(packed->morph_sets.size(), original->morph_sets.size()) << what;
      for (size_t p = 0; p < original->primitives.size() && !original->morph_sets.empty(); ++p) {
        ASSERT_EQ(packed->primitives.size(), 1u) << what;
        ASSERT_EQ(packed->primitives[0].targets.size(), original->primitives[p].targets.size()) << what;
        for (size_t t = 0; t < original->primitives[p].targets.size(); ++t) {
          auto largest = [](const MorphTarget& m) {
            double d = 0;
            for (const Vec3& v : m.positions) d = std::max(d, double(std::hypot(v[0], v[1], v[2])));
            return d;
          };
          EXPECT_NEAR(largest(packed->primitives[0].targets[t]), largest(original->primitives[p].targets[t]), 1e-3 * diag)
              << what << " target " << t;
        }
      }
      // Skins and animations: the same joints, every rotation key a unit quaternion (the
      // QUATERNION filter decoded), the same time span.
      ASSERT_EQ(packed->skins.size(), original->skins.size()) << what;
      for (size_t k = 0; k < original->skins.size(); ++k)
        EXPECT_EQ(packed->skins[k].joints.size(), original->skins[k].joints.size()) << what;
      ASSERT_EQ(packed->animations.size(), original->animations.size()) << what;
      for (size_t k = 0; k < original->animations.size(); ++k) {
        ASSERT_FALSE(packed->animations[k].tracks.empty()) << what;
        for (const AnimationTrack& track : packed->animations[k].tracks) {
          ASSERT_FALSE(track.times.empty()) << what;
          EXPECT_NEAR(track.times.back() - track.times.front(),
                      original->animations[k].tracks[0].times.back() - original->animations[k].tracks[0].times.front(), 0.05)
              << what;
          if (track.path != AnimationTrack::Path::kRotation) continue;
          for (size_t q = 0; q + 3 < track.values.size(); q += 4)
            EXPECT_NEAR(std::hypot(std::hypot(track.values[q], track.values[q + 1]), std::hypot(track.values[q + 2], track.values[q + 3])),
                        1.0, 2e-3) << what << " key " << q / 4;
        }
      }
    }
  }
}

// EXT_mesh_gpu_instancing, as gltfpack -mi writes it (required, with quantized rotations through
// the QUATERNION filter): the engine's 104 instances of 21 meshes give the surface of the same
// file packed without instancing.
TEST(ImportReal, GpuInstancedMeshesExpandToEveryInstance) {
  const auto dir = test::TempDir();
  const std::string engine = Assimp("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb");
  ASSERT_EQ(Gltfpack(engine, dir / "plain.glb", "-cc"), "");
  ASSERT_EQ(Gltfpack(engine, dir / "instanced.glb", "-cc -mi"), "");
  std::ifstream f(dir / "instanced.glb", std::ios::binary);
  const std::string text((std::istreambuf_iterator<char>(f)), {});
  ASSERT_NE(text.find("EXT_mesh_gpu_instancing"), std::string::npos);
  auto plain = ImportScene(dir / "plain.glb");
  ASSERT_TRUE(plain.ok()) << plain.status().ToString();
  auto instanced = ImportScene(dir / "instanced.glb");
  ASSERT_TRUE(instanced.ok()) << instanced.status().ToString();
  const SurfaceMoments a = Moments(*plain), b = Moments(*instanced);
  const double diag = plain->bounds().diagonal();
  EXPECT_EQ(b.triangles, a.triangles);
  EXPECT_EQ(instanced->vertex_count(), plain->vertex_count());
  // Said once: the copies are what the LODs are made of, and the output has no instancing.
  const auto said = std::count_if(instanced->warnings.begin(), instanced->warnings.end(), [](const std::string& w) {
    return w.find("EXT_mesh_gpu_instancing:") != std::string::npos && w.find("instances of") != std::string::npos &&
           w.find("written without instancing") != std::string::npos;
  });
  EXPECT_EQ(said, 1) << ::testing::PrintToString(instanced->warnings);
  EXPECT_TRUE(std::none_of(plain->warnings.begin(), plain->warnings.end(),
                           [](const std::string& w) { return w.find("EXT_mesh_gpu_instancing") != std::string::npos; }));
  EXPECT_NEAR(b.area, a.area, 1e-4 * a.area);
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(b.centroid[k], a.centroid[k], 1e-5 * diag) << k;
    EXPECT_NEAR(b.normal[k], a.normal[k], 1e-3) << k;
  }
}

// `gltf` (a glTF file) written to `out` with EXT_mesh_gpu_instancing on its (last) mesh node:
// one instance per xyz of `translations`, read from instances.bin beside `out`.
void WriteInstanced(const std::string& gltf, const std::vector<float>& translations, const std::filesystem::path& out) {
  std::ifstream in(gltf);
  nlohmann::json j = nlohmann::json::parse(in);
  const size_t bytes = translations.size() * sizeof(float);
  std::ofstream(out.parent_path() / "instances.bin", std::ios::binary).write(reinterpret_cast<const char*>(translations.data()), bytes);
  j["buffers"].push_back({{"byteLength", bytes}, {"uri", "instances.bin"}});
  j["bufferViews"].push_back({{"buffer", j["buffers"].size() - 1}, {"byteLength", bytes}});
  j["accessors"].push_back({{"bufferView", j["bufferViews"].size() - 1}, {"componentType", 5126}, {"count", translations.size() / 3}, {"type", "VEC3"}});
  int mesh_node = -1;
  for (size_t n = 0; n < j["nodes"].size(); ++n)
    if (j["nodes"][n].contains("mesh")) mesh_node = int(n);
  ASSERT_GE(mesh_node, 0) << gltf;
  j["nodes"][size_t(mesh_node)]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]["TRANSLATION"] = j["accessors"].size() - 1;
  std::ofstream(out) << j.dump();
}

// Hand-made instancing: translations, scales and normalized-short rotations place each copy
// exactly; broken attributes are refused by name.
TEST(ImportBad, GpuInstancingIsPlacedExactlyAndBrokenOnesNamed) {
  const auto triangle = TriangleGlb("84");
  const std::string& json_text = triangle.first;
  Bytes bin = triangle.second;  // not a structured binding: clang 14 cannot capture those
  bin.resize(84, 0);
  const float translation[6] = {10, 0, 0, 0, 20, 0};
  std::memcpy(bin.data() + 44, translation, 24);
  const int16_t rotation[8] = {0, 0, 0, 32767, 0, 0, 23170, 23170};  // identity; 90 degrees about z
  std::memcpy(bin.data() + 68, rotation, 16);
  nlohmann::json base = nlohmann::json::parse(json_text);
  base["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 44}, {"byteLength", 24}});
  base["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 68}, {"byteLength", 16}});
  base["accessors"].push_back({{"bufferView", 2}, {"componentType", 5126}, {"count", 2}, {"type", "VEC3"}});
  base["accessors"].push_back({{"bufferView", 3}, {"componentType", 5122}, {"normalized", true}, {"count", 2}, {"type", "VEC4"}});
  base["extensionsUsed"] = {"EXT_mesh_gpu_instancing"};
  base["extensionsRequired"] = {"EXT_mesh_gpu_instancing"};
  base["nodes"][0]["scale"] = {2, 2, 2};
  base["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"] = {{"TRANSLATION", 2}, {"ROTATION", 3}};
  auto run = [&](const std::function<void(nlohmann::json&)>& change) -> StatusOr<Scene> {
    nlohmann::json j = base;
    change(j);
    return ImportBytes(MakeGlb(j.dump(), bin), "instanced.glb");
  };
  auto s = run([](auto&) {});
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->primitives.size(), 2u);
  // Node scale 2 applies after each instance's TRS: instance 0 at 2 x (10, 0, 0) unrotated,
  // instance 1 at 2 x (0, 20, 0) turned 90 degrees about z (the triangle's (1, 0, 0) corner goes
  // to (0, 1, 0)).
  const std::array<std::array<float, 3>, 3> want0 = {{{20, 0, 0}, {22, 0, 0}, {20, 2, 0}}};
  const std::array<std::array<float, 3>, 3> want1 = {{{0, 40, 0}, {0, 42, 0}, {-2, 40, 0}}};
  for (int v = 0; v < 3; ++v)
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(s->primitives[0].positions[v][k], want0[v][k], 1e-5) << v << " " << k;
      EXPECT_NEAR(s->primitives[1].positions[v][k], want1[v][k], 1e-4) << v << " " << k;
    }
  auto message = [&](const std::function<void(nlohmann::json&)>& change) {
    auto r = run(change);
    return r.ok() ? std::string("imported") : r.status().message();
  };
  auto attrs = [](nlohmann::json& j) -> nlohmann::json& { return j["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"]["attributes"]; };
  auto has = [](const std::string& m, const char* part) { return m.find(part) != std::string::npos; };
  std::string m = message([&](auto& j) { attrs(j)["SCALE"] = 2; });  // a VEC3 of 2, like TRANSLATION: fine
  EXPECT_EQ(m, "imported");
  m = message([&](auto& j) { attrs(j)["ROTATION"] = 2; });
  EXPECT_TRUE(has(m, "node 0: EXT_mesh_gpu_instancing: ROTATION has 3 components, not 4")) << m;
  m = message([&](auto& j) { attrs(j)["SCALE"] = 9; });
  EXPECT_TRUE(has(m, "node 0: EXT_mesh_gpu_instancing: SCALE accessor 9 does not exist")) << m;
  m = message([&](auto& j) { attrs(j)["TRANSLATION"] = "2"; });
  EXPECT_TRUE(has(m, "TRANSLATION is not an accessor index")) << m;
  m = message([&](auto& j) { j["accessors"][3]["count"] = 1; j["bufferViews"][3]["byteLength"] = 8; });
  EXPECT_TRUE(has(m, "its attributes have different counts (2 and 1)")) << m;
  m = message([&](auto& j) { attrs(j) = nlohmann::json::object({{"_ID", 0}}); });
  EXPECT_TRUE(has(m, "has none of TRANSLATION, ROTATION and SCALE")) << m;
  m = message([&](auto& j) { j["nodes"][0]["extensions"]["EXT_mesh_gpu_instancing"] = 1; });
  EXPECT_TRUE(has(m, "EXT_mesh_gpu_instancing")) << m;
  Bytes zero = bin;
  std::memset(zero.data() + 76, 0, 8);
  auto z = ImportBytes(MakeGlb(base.dump(), zero), "zero.glb");
  ASSERT_FALSE(z.ok());
  EXPECT_TRUE(has(z.status().message(), "instance 1 has a zero or non-finite rotation")) << z.status().message();
  // A skinned mesh is drawn once whatever its instancing says (its joints place it), said once.
  {
    const auto dir = test::TempDir();
    ASSERT_NO_FATAL_FAILURE(WriteInstanced(Assimp("glTF2/simple_skin/simple_skin.gltf"), {5, 0, 0, 0, 5, 0}, dir / "skin.gltf"));
    auto r = ImportScene(dir / "skin.gltf");
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(r->primitives.size(), 1u);
    EXPECT_EQ(r->primitives[0].skin, 0);
    const auto said = std::count_if(r->warnings.begin(), r->warnings.end(), [](const std::string& w) {
      return w.find("EXT_mesh_gpu_instancing on 1 skinned mesh instance(s) (first: node 0) is ignored") != std::string::npos;
    });
    EXPECT_EQ(said, 1) << ::testing::PrintToString(r->warnings);
  }
  // Instances of a morphed mesh share its node's weights: one morph set, its animation on all.
  {
    const std::string source = Assimp("glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.gltf");
    auto original = ImportScene(source);
    ASSERT_TRUE(original.ok()) << original.status().ToString();
    const auto dir = test::TempDir();
    std::filesystem::copy_file(Assimp("glTF2/glTF-Sample-Models/AnimatedMorphCube-glTF/AnimatedMorphCube.bin"), dir / "AnimatedMorphCube.bin");
    ASSERT_NO_FATAL_FAILURE(WriteInstanced(source, {0, 0, 0, 10, 0, 0, 0, 10, 0}, dir / "cube.gltf"));
    auto r = ImportScene(dir / "cube.gltf");
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    ASSERT_EQ(r->primitives.size(), 3u);
    EXPECT_EQ(r->morph_sets.size(), 1u);
    for (const Primitive& p : r->primitives) {
      EXPECT_EQ(p.morph_set, 0);
      ASSERT_EQ(p.targets.size(), original->primitives[0].targets.size());
      EXPECT_EQ(p.targets[1].positions, original->primitives[0].targets[1].positions);  // displacements do not move
    }
    // The copies 10 units apart along x and y under the node's similarity transform: equal offsets.
    auto offset = [&](size_t k) {
      double d2 = 0;
      for (int c = 0; c < 3; ++c) d2 += std::pow(double(r->primitives[k].positions[0][c]) - r->primitives[0].positions[0][c], 2);
      return std::sqrt(d2);
    };
    EXPECT_GT(offset(1), 0);
    EXPECT_NEAR(offset(1), offset(2), 1e-4 * offset(1));
    ASSERT_EQ(r->animations.size(), 1u);
    ASSERT_EQ(r->animations[0].tracks.size(), 1u);
    EXPECT_EQ(r->animations[0].tracks[0].path, AnimationTrack::Path::kWeights);
    EXPECT_EQ(r->animations[0].tracks[0].node, 0);
  }
  // The instances count against max_instances (here 1 of the node, 1 more allowed).
  ImportOptions few;
  few.limits.max_instances = 1;
  auto over = ImportBytes(MakeGlb(base.dump(), bin), "over.glb", few);
  ASSERT_FALSE(over.ok());
  EXPECT_TRUE(has(over.status().message(), "over the limit of 1 mesh instances") || has(over.status().message(), "more than 1 mesh instances"))
      << over.status().message();
}

// gltfpack -cf keeps an uncompressed fallback buffer in a side file beside the GLB; a reader of
// the extension never needs it, so the GLB imports without it (and the same with it).
TEST(ImportReal, AMeshoptFallbackBufferIsNeverRead) {
  const auto dir = test::TempDir();
  ASSERT_EQ(Gltfpack(Assimp("OBJ/WusonOBJ.obj"), dir / "wuson.glb", "-cc -cf"), "");
  ASSERT_TRUE(std::filesystem::exists(dir / "wuson.fallback.bin"));
  auto with = ImportScene(dir / "wuson.glb");
  ASSERT_TRUE(with.ok()) << with.status().ToString();
  std::filesystem::remove(dir / "wuson.fallback.bin");
  auto without = ImportScene(dir / "wuson.glb");
  ASSERT_TRUE(without.ok()) << without.status().ToString();
  EXPECT_EQ(without->triangle_count(), 3732u);
  ASSERT_EQ(without->primitives.size(), with->primitives.size());
  EXPECT_EQ(without->primitives[0].positions, with->primitives[0].positions);
  EXPECT_EQ(without->primitives[0].indices, with->primitives[0].indices);
}

// A gltfpack GLB's compressed views, one field at a time made wrong: each refused by name, never
// decoded out of bounds.
TEST(ImportBad, TamperedMeshoptViewsAreRefusedByName) {
  const auto dir = test::TempDir();
  ASSERT_EQ(Gltfpack(Assimp("glTF2/BoxTextured-glTF/BoxTextured.gltf"), dir / "box.glb", "-cc"), "");
  std::ifstream f(dir / "box.glb", std::ios::binary);
  const Bytes glb((std::istreambuf_iterator<char>(f)), {});
  uint32_t json_len;
  std::memcpy(&json_len, glb.data() + 12, 4);
  const nlohmann::json json = nlohmann::json::parse(glb.begin() + 20, glb.begin() + 20 + json_len);
  const Bytes bin(glb.begin() + 20 + json_len + 8, glb.end());
  // The layout gltfpack writes: buffer 0 the binary chunk (image and compressed data), buffer 1 a
  // placeholder without data that every compressed view decodes into.
  ASSERT_FALSE(json["buffers"][1].contains("uri")) << json.dump();
  int attributes = -1, triangles = -1;
  for (size_t i = 0; i < json["bufferViews"].size(); ++i) {
    const auto& v = json["bufferViews"][i];
    if (!v.contains("extensions")) continue;
    const std::string mode = v["extensions"]["EXT_meshopt_compression"]["mode"];
    if (mode == "ATTRIBUTES" && attributes < 0) attributes = int(i);
    if (mode == "TRIANGLES") triangles = int(i);
  }
  ASSERT_GE(attributes, 0);
  ASSERT_GE(triangles, 0);
  auto again = ImportBytes(MakeGlb(json.dump(), bin), "meshopt.glb");
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(again->triangle_count(), 12u);

  auto tampered = [&](int view, const std::function<void(nlohmann::json&)>& change, const Bytes& data = {}) {
    nlohmann::json j = json;
    change(view >= 0 ? j["bufferViews"][size_t(view)] : j);
    auto s = ImportBytes(MakeGlb(j.dump(), data.empty() ? bin : data), "tampered.glb");
    return s.ok() ? std::string("imported") : s.status().message();
  };
  auto ext = [](nlohmann::json& v) -> nlohmann::json& { return v["extensions"]["EXT_meshopt_compression"]; };
  auto has = [](const std::string& message, const char* part) { return message.find(part) != std::string::npos; };
  const std::string a = "bufferView " + std::to_string(attributes) + ": EXT_meshopt_compression";
  const std::string t = "bufferView " + std::to_string(triangles) + ": EXT_meshopt_compression";

  std::string m = tampered(attributes, [&](auto& v) { ext(v)["byteLength"] = int(ext(v)["byteLength"]) / 2; });
  EXPECT_TRUE(has(m, (a + ": the compressed data does not decode (truncated or malformed)").c_str())) << m;
  Bytes bad_header = bin;
  bad_header[size_t(json["bufferViews"][size_t(attributes)]["extensions"]["EXT_meshopt_compression"]["byteOffset"])] = 0x10;
  m = tampered(-1, [](auto&) {}, bad_header);
  EXPECT_TRUE(has(m, (a + ": the compressed data does not decode (unsupported version or header)").c_str())) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["byteStride"] = 6; v.erase("byteStride"); });
  EXPECT_TRUE(has(m, "byteStride 6 of ATTRIBUTES data is not a multiple of 4 up to 256")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["byteStride"] = 8; });
  EXPECT_TRUE(has(m, "do not fill the view's")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["count"] = int(ext(v)["count"]) - 1; });
  EXPECT_TRUE(has(m, (a + ": 23 elements of").c_str())) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["filter"] = "QUATERNION"; });
  EXPECT_TRUE(has(m, "the QUATERNION filter needs a byteStride of 8")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["filter"] = "BLUR"; });
  EXPECT_TRUE(has(m, "filter 'BLUR' is not NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["mode"] = "QUADS"; });
  EXPECT_TRUE(has(m, "mode 'QUADS' is not ATTRIBUTES, TRIANGLES or INDICES")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v).erase("byteStride"); });
  EXPECT_TRUE(has(m, (a + " has no valid 'byteStride'").c_str())) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["byteOffset"] = 1u << 30; });
  EXPECT_TRUE(has(m, "runs past buffer 0")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["buffer"] = 7; });
  EXPECT_TRUE(has(m, "buffer 7 does not exist")) << m;
  m = tampered(attributes, [&](auto& v) { ext(v)["buffer"] = 1, ext(v)["byteOffset"] = 0, ext(v)["byteLength"] = 16; });
  EXPECT_TRUE(has(m, "buffer 1 has no uri and holds EXT_meshopt_compression data")) << m;
  m = tampered(attributes, [&](auto& v) { v.erase("extensions"); });
  EXPECT_TRUE(has(m, "buffer 1 has no uri and a bufferView without EXT_meshopt_compression reads it")) << m;
  m = tampered(triangles, [&](auto& v) { ext(v)["filter"] = "OCTAHEDRAL"; });
  EXPECT_TRUE(has(m, (t + ": index data takes no filter (OCTAHEDRAL)").c_str())) << m;
  m = tampered(triangles, [&](auto& v) { ext(v)["count"] = 35; });
  EXPECT_TRUE(has(m, "TRIANGLES count 35 is not a multiple of 3")) << m;
  m = tampered(triangles, [&](auto& v) { ext(v)["byteStride"] = 3; });
  EXPECT_TRUE(has(m, "byteStride 3 of index data is not 2 or 4")) << m;
  m = tampered(triangles, [&](auto& v) { ext(v) = 5; });
  EXPECT_TRUE(has(m, "EXT_meshopt_compression")) << m;
  // A triangle stream read as an index sequence, and garbage in place of it: the decoder finds
  // them malformed (indices that did decode past the vertices would be the accessors' check).
  m = tampered(triangles, [&](auto& v) { ext(v)["mode"] = "INDICES"; });
  EXPECT_TRUE(has(m, (t + ": the compressed data does not decode").c_str())) << m;
  Bytes garbage = bin;
  const auto& tri = json["bufferViews"][size_t(triangles)]["extensions"]["EXT_meshopt_compression"];
  for (size_t k = 1; k < size_t(tri["byteLength"]); ++k) garbage[size_t(tri["byteOffset"]) + k] = uint8_t(k * 37 + 11);
  m = tampered(-1, [](auto&) {}, garbage);
  EXPECT_TRUE(has(m, (t + ": the compressed data does not decode").c_str())) << m;
  // A claim the codec cannot hold (more than 64 bytes per compressed byte) allocates nothing; a
  // placeholder declaring a GiB is allocated only as far as its views reach.
  m = tampered(-1, [&](auto& j) {
    auto& v = j["bufferViews"][size_t(attributes)];
    ext(v)["count"] = 1 << 22;
    v["byteLength"] = (1 << 22) * int(ext(v)["byteStride"]);
    j["buffers"][1]["byteLength"] = 1u << 30;
  });
  EXPECT_TRUE(has(m, "cannot decode to")) << m;
  const long rss = PeakRssKb();
  m = tampered(-1, [&](auto& j) { j["buffers"][1]["byteLength"] = 1u << 30; });
  EXPECT_EQ(m, "imported");
  EXPECT_LT(PeakRssKb() - rss, 200 * 1024) << "KiB more at peak";
  // A file that needs the extension without saying so in extensionsUsed still decodes.
  m = tampered(-1, [](auto& j) { j.erase("extensionsUsed"); j.erase("extensionsRequired"); });
  EXPECT_EQ(m, "imported");
}

// Draco primitives are decoded by lodsmith, every reference checked: a Draco GLB of our own
// export, then one field at a time made wrong (the first was found by fuzz_gltf).
TEST(ImportBad, TamperedDracoPrimitivesAreRefusedByName) {
  auto box = ImportScene(Assimp("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb"));
  ASSERT_TRUE(box.ok()) << box.status().ToString();
  auto glb = ExportGlb(*box);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  uint32_t json_len;
  std::memcpy(&json_len, glb->data() + 12, 4);
  const nlohmann::json json = nlohmann::json::parse(glb->begin() + 20, glb->begin() + 20 + json_len);
  const Bytes bin(glb->begin() + 20 + json_len + 8, glb->end());
  ASSERT_TRUE(json["meshes"][0]["primitives"][0]["extensions"].contains("KHR_draco_mesh_compression")) << json.dump();

  auto again = ImportBytes(MakeGlb(json.dump(), bin), "draco.glb");
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_EQ(again->triangle_count(), box->triangle_count());

  auto tampered = [&](const std::function<void(nlohmann::json&)>& change, const Bytes& data = {}) {
    nlohmann::json j = json;
    change(j["meshes"][0]["primitives"][0]);
    auto s = ImportBytes(MakeGlb(j.dump(), data.empty() ? bin : data), "tampered.glb");
    return s.ok() ? std::string("imported") : s.status().message();
  };
  auto has = [](const std::string& message, const char* part) { return message.find(part) != std::string::npos; };
  std::string m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"]["bufferView"] = 99; });
  EXPECT_TRUE(has(m, "Draco bufferView 99 does not exist")) << m;
  m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"]["bufferView"] = -1; });
  EXPECT_TRUE(has(m, "does not exist")) << m;
  m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"]["attributes"]["POSITION"] = 77; });
  EXPECT_TRUE(has(m, "Draco attribute id 77 is not in the compressed mesh")) << m;
  m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"]["attributes"]["POSITION"] = "0"; });
  EXPECT_TRUE(has(m, "is not an integer")) << m;
  m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"]["attributes"]["TEXCOORD_7"] = 0; });
  EXPECT_TRUE(has(m, "TEXCOORD_7 is not among the primitive's attributes")) << m;
  m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"] = 3; });
  EXPECT_TRUE(has(m, "KHR_draco_mesh_compression: expected an object")) << m;
  m = tampered([](auto& p) { p["extensions"]["KHR_draco_mesh_compression"].erase("bufferView"); });
  EXPECT_TRUE(has(m, "KHR_draco_mesh_compression needs an integer bufferView")) << m;
  // POSITION read through the NORMAL's Draco attribute: both VEC3, so it decodes; a VEC2 accessor
  // over a 3-component Draco attribute does not.
  m = tampered([](auto& p) {
    auto& ids = p["extensions"]["KHR_draco_mesh_compression"]["attributes"];
    ids["TEXCOORD_0"] = ids["POSITION"];
  });
  EXPECT_TRUE(has(m, "components")) << m;
  // The Draco bytes themselves garbled.
  Bytes garbled = bin;
  for (size_t i = 0; i < garbled.size(); i += 3) garbled[i] ^= 0x5a;
  m = tampered([](auto&) {}, garbled);
  EXPECT_NE(m, "imported");
  EXPECT_FALSE(m.empty());
}

// A raw Draco stream (a Draco fuzz input) imported as the harness does: wrapped in a GLB.
StatusOr<Scene> ImportDracoStream(const std::filesystem::path& path, const ImportOptions& options = {}) {
  std::ifstream f(path, std::ios::binary);
  const Bytes drc((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return ImportBytes(test::DracoGlb(drc.data(), drc.size()), "draco-stream.glb", options);
}

// Draco sizes its buffers and loops from counts in the stream, unchecked against the data, so it
// decodes under a budget proportional to the stream's size. fuzz_draco found this 323-byte stream:
// its texture-coordinate prediction declares about 2^31 orientation flags, which Draco allocated
// (256 MB) and looped over (32 s under ASan) before failing.
TEST(ImportBad, DracoStreamDeclaringMoreThanItHoldsIsRefusedByItsDecodeBudget) {
  const std::filesystem::path stream = Data("../fuzz/regressions/draco/texcoord-orientation-count");
  ASSERT_EQ(std::filesystem::file_size(stream), 323u);
  const long before = PeakRssKb();
  auto s = ImportDracoStream(stream);
  const long after = PeakRssKb();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kResourceExhausted) << s.status().ToString();
  const std::string& m = s.status().message();
  EXPECT_NE(m.find("decoding the Draco data (323 bytes) needs more than 21 MiB, out of proportion to its size"), std::string::npos) << m;
  EXPECT_NE(m.find("draco_decode_bytes_per_byte"), std::string::npos) << m;
  EXPECT_LT(after - before, 64 * 1024) << "peak RSS grew by " << (after - before) << " kB";
  // Under an absolute cap below the proportional budget, the message names that limit instead.
  ImportOptions capped;
  capped.limits.max_draco_decode_bytes = 8 << 20;
  auto c = ImportDracoStream(stream, capped);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("needs more than 8 MiB (limit max_draco_decode_bytes)"), std::string::npos)
      << c.status().message();
}

// The budget admits what Draco legitimately needs. Regular meshes need the most per compressed
// byte: a flat 1000 x 1000 grid (2 M triangles) at 11 position bits and level 10 compresses to
// about 50 kB and takes over 3 kB per byte to decode; the default (16 kB per byte) imports it, a
// budget of 1 kB per byte does not.
TEST(ImportDraco, HighlyCompressibleMeshFitsTheDefaultDecodeBudget) {
  constexpr uint32_t n = 1000;
  ExportOptions eo;
  eo.draco_options.position_bits = 11;
  eo.draco_options.level = 10;
  auto glb = ExportGlb(test::SceneOf(test::FlatGrid(n)), eo);
  ASSERT_TRUE(glb.ok()) << glb.status().ToString();
  ASSERT_LT(glb->size(), 200000u);  // the case this test is about: 2 M triangles in few bytes
  auto s = ImportBytes(*glb, "grid.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangle_count(), 2u * n * n);
  ImportOptions tight;
  tight.limits.draco_decode_bytes_per_byte = 1024;
  auto t = ImportBytes(*glb, "grid.glb", tight);
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("out of proportion to its size"), std::string::npos) << t.status().message();
}

TEST(ImportBad, BufferDeclaringFourGigabytesIsRefusedWithoutAllocating) {
  auto [json, bin] = TriangleGlb("4294967296");
  const long before = PeakRssKb();
  auto s = ImportBytes(MakeGlb(json, bin), "huge.glb");
  const long after = PeakRssKb();
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kResourceExhausted) << s.status().ToString();
  EXPECT_NE(s.status().message().find("4294967296"), std::string::npos) << s.status().message();
  EXPECT_LT(after - before, 64 * 1024) << "peak RSS grew by " << (after - before) << " kB";
  // The same in a .gltf with an external buffer (the file does not even need to exist).
  auto dir = test::TempDir();
  std::ofstream(dir / "huge.gltf") << R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":4294967296,"uri":"huge.bin"}]})";
  auto g = ImportScene(dir / "huge.gltf");
  EXPECT_EQ(g.status().code(), StatusCode::kResourceExhausted) << g.status().ToString();
}

TEST(ImportBad, ExternalUrisAreNeverResolved) {
  auto dir = test::TempDir();
  std::filesystem::create_directories(dir / "asset");
  std::ofstream(dir / "secret.bin") << std::string(44, 'x');
  for (const char* uri : {"../secret.bin", "/etc/passwd", "file:///etc/passwd", "http://127.0.0.1:1/x.bin"}) {
    std::ofstream(dir / "asset" / "a.gltf") << R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":44,"uri":")" << uri
                                           << R"("}]})";
    auto s = ImportScene(dir / "asset" / "a.gltf");
    ASSERT_FALSE(s.ok()) << uri;
    EXPECT_EQ(s.status().code(), StatusCode::kPermissionDenied) << uri << ": " << s.status().ToString();
  }
  // An image with an escaping URI is refused the same way.
  std::ofstream(dir / "asset" / "b.gltf") << R"({"asset":{"version":"2.0"},"images":[{"uri":"../x.png"}]})";
  EXPECT_EQ(ImportScene(dir / "asset" / "b.gltf").status().code(), StatusCode::kPermissionDenied);
}

TEST(ImportBad, AccessorCountOverTheLimitIsRefused) {
  auto [json, bin] = TriangleGlb();
  std::string big = json;
  const std::string from = "\"count\":3,\"type\":\"VEC3\"";
  big.replace(big.find(from), from.size(), "\"count\":4000000000,\"type\":\"VEC3\"");
  auto s = ImportBytes(MakeGlb(big, bin), "count.glb");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kResourceExhausted) << s.status().ToString();
}

TEST(ImportBad, DecompressionBombPngIsRefusedBeforeDecoding) {
  // A valid PNG header claiming 65535 x 65535 pixels, with no pixel data.
  const uint8_t png[] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13, 'I', 'H', 'D', 'R',
                         0, 0, 0xff, 0xff, 0, 0, 0xff, 0xff, 8, 2, 0, 0, 0, 0x39, 0x67, 0x4e, 0x07};
  auto dir = test::TempDir();
  std::ofstream(dir / "bomb.png", std::ios::binary).write(reinterpret_cast<const char*>(png), sizeof(png));
  std::ofstream(dir / "a.obj") << "mtllib a.mtl\nusemtl m\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n";
  std::ofstream(dir / "a.mtl") << "newmtl m\nmap_Kd bomb.png\n";
  const long before = PeakRssKb();
  auto s = ImportScene(dir / "a.obj");
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kResourceExhausted) << s.status().ToString();
  EXPECT_NE(s.status().message().find("65535 x 65535"), std::string::npos) << s.status().message();
  EXPECT_LT(PeakRssKb() - before, 64 * 1024);
}

// PNG chunks are checked before libpng reads them (fuzz_image: libpng allocated a chunk's
// declared 2 GB for a 199-byte file), and text/ICC chunks, which inflate, are dropped.
TEST(ImportBad, PngChunksPastTheFileAreRefusedAndTextChunksDropped) {
  std::ifstream f(std::string(LODSMITH_TEST_DATA) + "/ogre/steelhead.png", std::ios::binary);
  const Bytes png((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  ASSERT_GT(png.size(), 33u);
  auto with_chunk = [&](const char* type, uint32_t declared, const std::string& data) {
    Bytes b(png.begin(), png.begin() + 33);  // signature + IHDR
    for (int k = 3; k >= 0; --k) b.push_back(uint8_t(declared >> (8 * k)));
    b.insert(b.end(), type, type + 4);
    b.insert(b.end(), data.begin(), data.end());
    b.insert(b.end(), {0, 0, 0, 0});  // CRC (not checked for dropped chunks)
    b.insert(b.end(), png.begin() + 33, png.end());
    return b;
  };
  ImportLimits limits;
  auto lying = DecodeImage(with_chunk("iTXt", 0x78003826u, "XML:com.adobe"), "lying.png", limits);
  ASSERT_FALSE(lying.ok());
  EXPECT_NE(lying.status().message().find("PNG chunk 'iTXt' declares 2013280294 bytes, past the end of the file"),
            std::string::npos) << lying.status().message();
  const std::string text = std::string("Comment") + '\0' + "hello";
  auto commented = DecodeImage(with_chunk("tEXt", uint32_t(text.size()), text), "commented.png", limits);
  ASSERT_TRUE(commented.ok()) << commented.status().ToString();
  auto plain = DecodeImage(png, "plain.png", limits);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(commented->pixels, plain->pixels);
  const std::string embedded(commented->encoded.begin(), commented->encoded.end());
  EXPECT_EQ(embedded.find("tEXt"), std::string::npos);  // the embedded PNG has it dropped too
  // An Exif chunk (OpenImageIO's own Exif parser would read it) is dropped as well.
  const std::string exif = std::string("MM") + '\0' + '*' + "\xff\xff\xff\xf0";
  auto with_exif = DecodeImage(with_chunk("eXIf", uint32_t(exif.size()), exif), "exif.png", limits);
  ASSERT_TRUE(with_exif.ok()) << with_exif.status().ToString();
  EXPECT_EQ(with_exif->pixels, plain->pixels);
  EXPECT_EQ(std::string(with_exif->encoded.begin(), with_exif->encoded.end()).find("eXIf"), std::string::npos);
  Bytes truncated(png.begin(), png.begin() + png.size() / 2);
  EXPECT_FALSE(DecodeImage(truncated, "truncated.png", limits).ok());
}

// Formats without a dimension sniffer (BMP here) are checked in the codec module's header
// callback, before any pixel memory: a 54-byte BMP declaring 30000 x 30000 pixels.
TEST(ImportBad, ABmpBombIsRefusedFromItsHeader) {
  Bytes bmp(54, 0);
  auto le32 = [&](size_t at, uint32_t v) {
    for (int k = 0; k < 4; ++k) bmp[at + k] = uint8_t(v >> (8 * k));
  };
  bmp[0] = 'B', bmp[1] = 'M';
  le32(2, 54), le32(10, 54), le32(14, 40), le32(18, 30000), le32(22, 30000);
  bmp[26] = 1, bmp[28] = 24;  // one plane, 24 bits per pixel
  ImportLimits limits;
  limits.max_image_dimension = 4096;
  ASSERT_TRUE(LoadImageCodec().ok());  // its libraries mapped first: they are not the image's memory
  const long before = PeakRssKb();
  auto s = DecodeImage(bmp, "bomb.bmp", limits);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), StatusCode::kResourceExhausted) << s.status().ToString();
  EXPECT_NE(s.status().message().find("30000 x 30000"), std::string::npos) << s.status().message();
  EXPECT_LT(PeakRssKb() - before, 64 * 1024);
}

// WebP images (the 1 x 1 lossy, lossless and alpha samples of Google's WebP FAQ). A WebP bomb
// is refused from its header, before any decoder runs, whichever of the three first chunks
// declares the size.
const char kBase64Alphabet[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
Bytes Base64(const std::string& s) {
  Bytes out;
  uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    const char* at = std::strchr(kBase64Alphabet, c);
    if (c == '=' || !at || !c) break;
    acc = acc << 6 | uint32_t(at - kBase64Alphabet), bits += 6;
    if (bits >= 8) bits -= 8, out.push_back(uint8_t(acc >> bits));
  }
  return out;
}
std::string Base64Encode(const Bytes& b) {
  std::string out;
  for (size_t i = 0; i < b.size(); i += 3) {
    const size_t n = std::min<size_t>(3, b.size() - i);
    uint32_t v = 0;
    for (size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? b[i + k] : 0);
    for (size_t k = 0; k < 4; ++k) out += k <= n ? kBase64Alphabet[v >> (18 - 6 * k) & 63] : '=';
  }
  return out;
}
const char* kWebpSamples[3][2] = {{"lossy", "UklGRiIAAABXRUJQVlA4IBYAAAAwAQCdASoBAAEADsD+JaQAA3AAAAAA"},
                                  {"lossless", "UklGRhoAAABXRUJQVlA4TA0AAAAvAAAAEAcQERGIiP4HAA=="},
                                  {"alpha", "UklGRkoAAABXRUJQVlA4WAoAAAAQAAAAAAAAAAAAQUxQSAwAAAARBxAR/Q9ERP8DAABWUDggGAAAABQBAJ0BKgEAAQAAAP4AAA3AAP7mtQAAAA=="}};

// A WebP's metadata chunks (EXIF, XMP, ICCP) never reach OpenImageIO's Exif and ICC parsers:
// the alpha sample with a garbage EXIF chunk (and its VP8X flag) decodes to the sample's pixels;
// a chunk running past the file is refused by name.
TEST(ImageCodec, AWebpsMetadataIsNeverParsed) {
  const Bytes plain = Base64(kWebpSamples[2][1]);
  ASSERT_EQ(std::string(plain.begin() + 12, plain.begin() + 16), "VP8X");
  Bytes with = plain;
  with[20] |= 0x08;  // EXIF
  const char garbage[] = "Exif\0\0MM\0*\xff\xff\xff\xf0";
  const uint32_t n = sizeof garbage - 1;
  with.insert(with.end(), {'E', 'X', 'I', 'F', uint8_t(n), 0, 0, 0});
  with.insert(with.end(), garbage, garbage + n);
  if (n & 1) with.push_back(0);
  const uint32_t riff = uint32_t(with.size() - 8);
  for (int k = 0; k < 4; ++k) with[4 + k] = uint8_t(riff >> (8 * k));
  auto a = DecodeImage(plain, "plain.webp", {});
  auto b = DecodeImage(with, "exif.webp", {});
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(a->pixels, b->pixels);
  Bytes cut = with;
  cut[with.size() - n - (n & 1) - 4] = 0x7f;  // the EXIF chunk's length, now 127
  auto c = DecodeImage(cut, "cut.webp", {});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("WebP chunk 'EXIF' declares 127 bytes, past the end of the file"), std::string::npos)
      << c.status().message();
  // Bytes after the RIFF size are not chunks (libwebp ignores them): still the same pixels.
  Bytes trailing = with;
  trailing.insert(trailing.end(), {'J', 'U', 'N', 'K', 0xff, 0xff, 0xff, 0x7f, 1, 2, 3});
  auto d = DecodeImage(trailing, "trailing.webp", {});
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ(d->pixels, a->pixels);
}

TEST(ImageCodec, WebpDecodesAndAWebpBombIsRefusedFromItsHeader) {
  for (const auto& [name, b64] : kWebpSamples) {
    auto img = DecodeImage(Base64(b64), name, {});  // no extension in the name: sniffed
    ASSERT_TRUE(img.ok()) << name << ": " << img.status().ToString();
    EXPECT_EQ(img->width, 1);
    EXPECT_EQ(img->height, 1);
    EXPECT_EQ(img->channels, std::string(name) == "lossy" ? 3 : 4) << name;
    EXPECT_TRUE(img->encoded.empty());  // re-encoded as PNG on export (glTF core has no WebP)
  }
  ImportLimits limits;
  limits.max_image_dimension = 4096;
  ASSERT_TRUE(LoadImageCodec().ok());
  auto le = [](Bytes& b, size_t at, uint32_t v, int n) {
    for (int k = 0; k < n; ++k) b[at + k] = uint8_t(v >> (8 * k));
  };
  auto riff = [&](const char* chunk) {
    Bytes b(40, 0);
    std::memcpy(b.data(), "RIFF", 4), std::memcpy(&b[8], "WEBP", 4), std::memcpy(&b[12], chunk, 4);
    le(b, 4, 32, 4), le(b, 16, 20, 4);
    return b;
  };
  Bytes vp8x = riff("VP8X");
  le(vp8x, 24, 29999, 3), le(vp8x, 27, 29999, 3);  // canvas 30000 x 30000
  Bytes vp8l = riff("VP8L");
  vp8l[20] = 0x2f;
  le(vp8l, 21, 16383 | 16383u << 14, 4);  // 16384 x 16384
  Bytes vp8 = riff("VP8 ");
  vp8[23] = 0x9d, vp8[24] = 0x01, vp8[25] = 0x2a;
  le(vp8, 26, 16000, 2), le(vp8, 28, 16000, 2);
  for (const auto& [bytes, size] : {std::pair{vp8x, "30000 x 30000"}, {vp8l, "16384 x 16384"}, {vp8, "16000 x 16000"}}) {
    const long before = PeakRssKb();
    auto s = DecodeImage(bytes, "bomb", limits);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.status().code(), StatusCode::kResourceExhausted) << s.status().ToString();
    EXPECT_NE(s.status().message().find(size), std::string::npos) << s.status().message();
    EXPECT_LT(PeakRssKb() - before, 64 * 1024);
  }
}

// One triangle with TEXCOORD_0 and a base color texture (texture 0; its "textures" and "images"
// are the caller's): the glTF JSON and its binary chunk, 60 bytes of geometry and then `image`
// (bufferView 2 when given).
struct TexturedTriangle {
  nlohmann::json j;
  Bytes bin;
};
TexturedTriangle MakeTexturedTriangle(const Bytes& image = {}) {
  const float data[15] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 1};
  TexturedTriangle t;
  t.bin.resize(60);
  std::memcpy(t.bin.data(), data, 60);
  t.j = nlohmann::json::parse(R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"material":0}]}],
    "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}}}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":24}]})");
  if (!image.empty()) {
    t.j["bufferViews"].push_back({{"buffer", 0}, {"byteOffset", 60}, {"byteLength", image.size()}});
    t.bin.insert(t.bin.end(), image.begin(), image.end());
    while (t.bin.size() % 4) t.bin.push_back(0);
  }
  t.j["buffers"] = {{{"byteLength", t.bin.size()}}};
  return t;
}
// A 2 x 1 red PNG as a data URI.
std::string RedPngDataUri() {
  Image red;
  red.width = 2, red.height = 1, red.channels = 3, red.pixels = {255, 0, 0, 255, 0, 0};
  auto png = EncodeImage(red, ImageFormat::kPng);
  EXPECT_TRUE(png.ok());
  return png.ok() ? "data:image/png;base64," + Base64Encode(*png) : "";
}
// The image of material 0's base color texture, or nullptr.
const Image* BaseColorImage(const Scene& s) {
  const int t = s.materials.at(0).base_color.texture;
  return t < 0 ? nullptr : &s.images.at(size_t(s.textures.at(size_t(t)).image));
}

// EXT_texture_webp: the image named by the extension, from a bufferView or a data URI (tinygltf
// leaves WebP data URIs to us); the core source, when there is one, is the fallback and wins.
TEST(ImportGltf, WebpTexturesAreReadFromBufferViewsAndDataUris) {
  auto [j, bin] = MakeTexturedTriangle(Base64(kWebpSamples[1][1]));
  j["extensionsUsed"] = j["extensionsRequired"] = {"EXT_texture_webp"};
  j["textures"] = {{{"extensions", {{"EXT_texture_webp", {{"source", 0}}}}}}};
  j["images"] = {{{"bufferView", 2}, {"mimeType", "image/webp"}}};
  auto s = ImportBytes(MakeGlb(j.dump(), bin), "webp.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_NE(BaseColorImage(*s), nullptr);
  EXPECT_EQ(BaseColorImage(*s)->width, 1);
  EXPECT_EQ(BaseColorImage(*s)->channels, 4);
  // The same image as a data URI.
  nlohmann::json u = j;
  u["images"][0] = {{"uri", "data:image/webp;base64," + std::string(kWebpSamples[1][1])}, {"mimeType", "image/webp"}};
  auto t = ImportBytes(MakeGlb(u.dump(), bin), "webp-uri.glb");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  ASSERT_NE(BaseColorImage(*t), nullptr);
  EXPECT_EQ(BaseColorImage(*t)->pixels, BaseColorImage(*s)->pixels);
  u["images"][0]["uri"] = "data:image/webp,not-base64";
  auto bad = ImportBytes(MakeGlb(u.dump(), bin), "webp-bad.glb");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("a data URI that is not base64"), std::string::npos) << bad.status().message();
  // A PNG fallback in the core source is used instead of the WebP.
  nlohmann::json f = j;
  f["images"].push_back({{"uri", RedPngDataUri()}});
  f["textures"][0]["source"] = 1;
  auto fb = ImportBytes(MakeGlb(f.dump(), bin), "fallback.glb");
  ASSERT_TRUE(fb.ok()) << fb.status().ToString();
  ASSERT_NE(BaseColorImage(*fb), nullptr);
  EXPECT_EQ(BaseColorImage(*fb)->width, 2);
}

// KHR_texture_basisu beside a PNG fallback (valid glTF, not required): the KTX2 image, which
// lodsmith cannot decode, is not decoded at all and the fallback is used; without a fallback the
// texture is dropped with a warning naming the extension (it used to fail the whole import).
// KHR_materials_* given by factors alone (unlit, emissive strength, ior, ...) are carried into
// the LODs field by field, also when required; one with a texture, an unknown field, a value out
// of range or an unknown name is dropped, and each such extension is named once with its reason.
// The scene written as a GLB, Draco-compressed or not (empty on failure, which fails the test).
Bytes ExportedGlb(const Scene& s, bool draco) {
  ExportOptions eo;
  eo.draco = draco;
  auto glb = ExportGlb(s, eo);
  EXPECT_TRUE(glb.ok()) << glb.status().ToString();
  return glb.ok() ? *glb : Bytes{};
}

TEST(ImportGltf, MaterialExtensionsGivenByFactorsAreCarried) {
  Bytes bin(36);
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), pos, 36);
  nlohmann::json j = nlohmann::json::parse(R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],
    "extensionsUsed":["KHR_materials_unlit","KHR_materials_emissive_strength","KHR_materials_ior","KHR_materials_clearcoat",
                      "KHR_materials_specular","KHR_materials_sheen","KHR_materials_made_up"],
    "extensionsRequired":["KHR_materials_unlit"],
    "nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"material":0},{"attributes":{"POSITION":0},"material":1}]}],
    "materials":[
      {"name":"lit","extensions":{"KHR_materials_unlit":{},"KHR_materials_emissive_strength":{"emissiveStrength":5,"extras":{"a":1}},
                                  "KHR_materials_ior":{"ior":0}}},
      {"name":"bad","extensions":{"KHR_materials_ior":{"ior":0.5},"KHR_materials_clearcoat":{"clearcoatFactor":1,"clearcoatTexture":{"index":0}},
                                  "KHR_materials_made_up":{},"KHR_materials_specular":{"specularFactor":0.5,"foo":1},
                                  "KHR_materials_sheen":{"sheenColorFactor":[1,1]}}}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
    "buffers":[{"byteLength":36}]})");
  auto s = ImportBytes(MakeGlb(j.dump(), bin), "ext.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->materials.size(), 2u);
  using Ext = std::vector<std::pair<std::string, std::string>>;
  EXPECT_EQ(s->materials[0].extensions, (Ext{{"KHR_materials_emissive_strength", R"({"emissiveStrength":5.0})"},
                                             {"KHR_materials_ior", R"({"ior":0.0})"},
                                             {"KHR_materials_unlit", "{}"}}));
  EXPECT_TRUE(s->materials[1].extensions.empty());
  const std::vector<std::string> expected = {
      "KHR_materials_clearcoat on 1 material(s) (first: 'bad') is dropped: its clearcoatTexture names texture 0, which does not exist",
      "KHR_materials_ior on 1 material(s) (first: 'bad') is dropped: its ior is not a number in range",
      "KHR_materials_made_up on 1 material(s) (first: 'bad') is dropped: lodsmith does not know it",
      "KHR_materials_sheen on 1 material(s) (first: 'bad') is dropped: its sheenColorFactor is not an array of 3",
      "KHR_materials_specular on 1 material(s) (first: 'bad') is dropped: it has a field lodsmith does not know ('foo')"};
  std::erase_if(s->warnings, IsRepeatWarning);  // its primitives share one triangle
  for (const std::string& w : expected) {
    const bool found = std::any_of(s->warnings.begin(), s->warnings.end(), [&](const std::string& x) { return x.rfind(w, 0) == 0; });
    EXPECT_TRUE(found) << w << " not in " << ::testing::PrintToString(s->warnings);
  }
  EXPECT_EQ(s->warnings.size(), expected.size()) << ::testing::PrintToString(s->warnings);  // the required unlit is carried: no warning
  // Written into the LOD as they were read, listed as used (not required), and read back the same.
  for (bool draco : {false, true}) {
    const Bytes glb = ExportedGlb(*s, draco);
    ASSERT_FALSE(glb.empty());
    const auto out = test::GlbJson(glb);
    EXPECT_EQ(out["materials"][0]["extensions"], nlohmann::json::parse(R"({"KHR_materials_unlit":{},
      "KHR_materials_emissive_strength":{"emissiveStrength":5.0},"KHR_materials_ior":{"ior":0.0}})"));
    EXPECT_FALSE(out["materials"][1].contains("extensions"));
    std::set<std::string> used(out["extensionsUsed"].begin(), out["extensionsUsed"].end());
    for (const char* e : {"KHR_materials_unlit", "KHR_materials_emissive_strength", "KHR_materials_ior"}) EXPECT_TRUE(used.count(e)) << e;
    for (const auto& r : out.value("extensionsRequired", nlohmann::json::array())) EXPECT_EQ(r, "KHR_draco_mesh_compression");
    auto back = ImportBytes(glb, "back.glb");
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->materials[0].extensions, s->materials[0].extensions);
  }
}

// Core material factors outside glTF's ranges (assimp's FBX reader writes 3ds Max's emission
// intensity of pi into emissiveFactor and a roughness of -2.2): every LOD written with them failed
// gltf-validator (VALUE_NOT_IN_RANGE). Each is brought into range and named; emission above 1
// becomes KHR_materials_emissive_strength (multiplying one the material has), so the light given
// off is the same.
TEST(ImportGltf, MaterialFactorsOutOfRangeAreBroughtIntoRangeAndNamed) {
  Bytes bin(36);
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), pos, 36);
  nlohmann::json j = nlohmann::json::parse(R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],
    "extensionsUsed":["KHR_materials_emissive_strength"],
    "nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"material":0},{"attributes":{"POSITION":0},"material":1},
                             {"attributes":{"POSITION":0},"material":2}]}],
    "materials":[
      {"name":"max","emissiveFactor":[2,1,0.5],"alphaCutoff":-1,
       "pbrMetallicRoughness":{"roughnessFactor":-2.2,"metallicFactor":1.5,"baseColorFactor":[1.25,0.5,-0.5,1]}},
      {"name":"bright","emissiveFactor":[4,0,0],"extensions":{"KHR_materials_emissive_strength":{"emissiveStrength":2}}},
      {"name":"fine","emissiveFactor":[1,0.5,0],"pbrMetallicRoughness":{"roughnessFactor":0.25}}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36}],
    "buffers":[{"byteLength":36}]})");
  auto s = ImportBytes(MakeGlb(j.dump(), bin), "factors.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->materials.size(), 3u);
  const Material &max = s->materials[0], &bright = s->materials[1], &fine = s->materials[2];
  EXPECT_EQ(max.base_color_factor, (Vec4{1, 0.5f, 0, 1}));
  EXPECT_EQ(max.metallic_factor, 1.0f);
  EXPECT_EQ(max.roughness_factor, 0.0f);
  EXPECT_EQ(max.alpha_cutoff, 0.5f);
  EXPECT_EQ(max.emissive_factor, (Vec3{1, 0.5f, 0.25f}));
  using Ext = std::vector<std::pair<std::string, std::string>>;
  EXPECT_EQ(max.extensions, (Ext{{"KHR_materials_emissive_strength", R"({"emissiveStrength":2.0})"}}));
  EXPECT_EQ(bright.emissive_factor, (Vec3{1, 0, 0}));
  EXPECT_EQ(bright.extensions, (Ext{{"KHR_materials_emissive_strength", R"({"emissiveStrength":8.0})"}}));
  EXPECT_EQ(fine.roughness_factor, 0.25f);
  EXPECT_EQ(fine.emissive_factor, (Vec3{1, 0.5f, 0}));
  EXPECT_TRUE(fine.extensions.empty());
  std::erase_if(s->warnings, IsRepeatWarning);  // its primitives share one triangle
  ASSERT_EQ(s->warnings.size(), 2u) << ::testing::PrintToString(s->warnings);
  EXPECT_EQ(s->warnings[0], "material 0 ('max'): out of glTF's range: baseColorFactor[0] 1.25 -> 1, baseColorFactor[2] -0.5 -> 0, "
                            "metallicFactor 1.5 -> 1, roughnessFactor -2.2 -> 0, alphaCutoff -1 -> 0.5, emissiveFactor above 1 (2): "
                            "KHR_materials_emissive_strength 2");
  EXPECT_EQ(s->warnings[1], "material 1 ('bright'): out of glTF's range: emissiveFactor above 1 (4): KHR_materials_emissive_strength 8");
  // The LOD written with them is in range and lists the extension.
  const auto out = test::GlbJson(ExportedGlb(*s, false));
  EXPECT_EQ(out["materials"][0]["pbrMetallicRoughness"]["roughnessFactor"], 0.0);
  EXPECT_EQ(out["materials"][1]["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"], 8.0);
  std::set<std::string> used(out["extensionsUsed"].begin(), out["extensionsUsed"].end());
  EXPECT_TRUE(used.count("KHR_materials_emissive_strength"));
}

// Textured KHR_materials_* (ClearCoatTest's coat maps): each texture is carried on its UV set
// and written pointing at the same image; a coat normal map with no tangent space to use
// (neither TANGENT nor a core normal map, gltf-validator's MESH_PRIMITIVE_NO_TANGENT_SPACE) goes
// with its extension, named; so does a texture that does not exist, one on a UV set the primitive
// does not have, and a textureInfo field lodsmith does not know.
TEST(ImportReal, TexturedMaterialExtensionsKeepTheirTextures) {
  const std::string rel = "glTF2/ClearCoat-glTF/";
  nlohmann::json j = nlohmann::json::parse(std::ifstream(Assimp(rel + "ClearCoatTest.gltf")));
  auto file_image = [&](const nlohmann::json& gltf, int texture) {
    const std::string uri = gltf["images"][gltf["textures"][texture]["source"].get<int>()]["uri"];
    auto bytes = ReadFileCapped(Assimp(rel + uri), 1 << 24);
    EXPECT_TRUE(bytes.ok()) << bytes.status().ToString();
    return bytes.ok() ? *bytes : Bytes{};
  };
  auto material = [](const Scene& s, const std::string& name) -> const Material* {
    for (const Material& m : s.materials)
      if (m.name == name) return &m;
    return nullptr;
  };
  // name -> (key, the file's texture index)
  const std::map<std::string, std::pair<std::string, int>> textured = {{"Partial_Coated", {"clearcoatTexture", 0}},
                                                                       {"RoughVariations_Coated", {"clearcoatRoughnessTexture", 2}},
                                                                       {"SharedNorm_Coated", {"clearcoatNormalTexture", 7}}};
  auto s = ImportScene(Assimp(rel + "ClearCoatTest.gltf"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->warnings.size(), 1u) << ::testing::PrintToString(s->warnings);
  EXPECT_NE(s->warnings[0].find("material 13 ('CoatNorm_Coated'): KHR_materials_clearcoat is dropped on primitive"), std::string::npos)
      << s->warnings[0];
  auto check = [&](const Scene& scene, const char* what) {
    for (const auto& [name, want] : textured) {
      const Material* m = material(scene, name);
      ASSERT_NE(m, nullptr) << what << " " << name;
      ASSERT_EQ(m->extension_textures.size(), 1u) << what << " " << name;
      const Material::ExtensionTexture& t = m->extension_textures[0];
      EXPECT_EQ(t.extension, "KHR_materials_clearcoat");
      EXPECT_EQ(t.key, want.first) << what;
      EXPECT_EQ(t.ref.uv_set, 0);
      const Image& img = scene.images.at(scene.textures.at(t.ref.texture).image);
      EXPECT_EQ(img.encoded, file_image(j, want.second)) << what << " " << name;  // PNG bytes pass through
    }
    // CoatNorm_Coated's primitive has the copy without the clearcoat.
    const Material* bare = material(scene, "CoatNorm_Coated (without KHR_materials_clearcoat)");
    ASSERT_NE(bare, nullptr) << what;
    EXPECT_TRUE(bare->extensions.empty() && bare->extension_textures.empty());
  };
  check(*s, "imported");
  for (bool draco : {false, true}) {
    const Bytes glb = ExportedGlb(*s, draco);
    ASSERT_FALSE(glb.empty());
    const auto out = test::GlbJson(glb);
    for (const auto& m : out["materials"]) {
      if (m.value("name", "") == "Partial_Coated") {
        EXPECT_EQ(m["extensions"]["KHR_materials_clearcoat"], nlohmann::json::parse(R"({"clearcoatFactor":1.0,
          "clearcoatRoughnessFactor":0.03,"clearcoatTexture":{"index":0}})")) << m.dump();
      }
    }
    auto back = ImportBytes(glb, "back.glb");
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    check(*back, draco ? "draco" : "plain");
  }
  // Edited copies of the file, beside its buffer and images (ImportBytes above used the test's
  // folder: made afresh here).
  const auto dir = test::TempDir();
  for (const char* f : {"ClearCoatTest.bin", "ClearCoatLabels.png", "PartialCoating.png", "PartialCoating_Alpha.png",
                        "PlasticWrap_normals.jpg", "RibsNormal.png", "RoughnessStripes.png"})
    std::filesystem::copy_file(Assimp(rel + f), dir / f);
  auto import = [&](const nlohmann::json& gltf) {
    std::ofstream(dir / "coat.gltf") << gltf.dump();
    auto t = ImportScene((dir / "coat.gltf").string());
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    return t;
  };
  auto expect_warning = [](const StatusOr<Scene>& t, const std::string& w) {
    ASSERT_TRUE(t.ok());
    EXPECT_TRUE(std::any_of(t->warnings.begin(), t->warnings.end(), [&](const std::string& x) { return x.find(w) != std::string::npos; }))
        << w << " not in " << ::testing::PrintToString(t->warnings);
  };
  auto& coat = j["materials"][4]["extensions"]["KHR_materials_clearcoat"];  // Partial_Coated
  ASSERT_EQ(j["materials"][4]["name"], "Partial_Coated");
  coat["clearcoatTexture"]["index"] = 99;
  expect_warning(import(j), "KHR_materials_clearcoat on 1 material(s) (first: 'Partial_Coated') is dropped: its clearcoatTexture names texture 99");
  coat["clearcoatTexture"] = {{"index", 0}, {"texCoord", 1}};  // the primitive has TEXCOORD_0 only
  auto no_set = import(j);
  expect_warning(no_set, "has no second UV set");
  ASSERT_TRUE(no_set.ok());
  const Material* stripped = material(*no_set, "Partial_Coated (untextured)");
  ASSERT_NE(stripped, nullptr);
  EXPECT_TRUE(stripped->extensions.empty());
  coat["clearcoatTexture"] = {{"index", 0}, {"strength", 1}};
  expect_warning(import(j), "is dropped: its clearcoatTexture has an invalid or unknown field ('strength')");
  // A coat map on TEXCOORD_1 reads uv1; a coat normal map keeps its scale; a sheen texture; all
  // written back so (the fuzz seed, a textured triangle with both sets and tangents).
  auto seed = ImportScene(std::string(LODSMITH_TEST_DATA) + "/../fuzz/seeds/gltf/coat-textured.gltf");
  ASSERT_TRUE(seed.ok()) << seed.status().ToString();
  using Tex = Material::ExtensionTexture;
  const std::vector<Tex> want = {{"KHR_materials_clearcoat", "clearcoatNormalTexture", {0, 0.5f, 0}},
                                 {"KHR_materials_clearcoat", "clearcoatTexture", {0, 1.0f, 1}},
                                 {"KHR_materials_sheen", "sheenRoughnessTexture", {0, 1.0f, 0}}};
  EXPECT_EQ(seed->materials.at(0).extension_textures, want);
  const auto out = test::GlbJson(*ExportGlb(*seed));
  EXPECT_EQ(out["materials"][0]["extensions"]["KHR_materials_clearcoat"]["clearcoatTexture"], nlohmann::json::parse(R"({"index":0,"texCoord":1})"));
  EXPECT_EQ(out["materials"][0]["extensions"]["KHR_materials_clearcoat"]["clearcoatNormalTexture"], nlohmann::json::parse(R"({"index":0,"scale":0.5})"));
}

TEST(ImportGltf, AnImageOnlyAnUnreadExtensionNamesIsNotDecoded) {
  auto [j, bin] = MakeTexturedTriangle();
  j["extensionsUsed"] = {"KHR_texture_basisu"};
  j["textures"] = {{{"source", 1}, {"extensions", {{"KHR_texture_basisu", {{"source", 0}}}}}}};
  j["images"] = {{{"uri", "data:image/ktx2;base64,q0tUWCAyMLsNChoK"}, {"mimeType", "image/ktx2"}},
                 {{"uri", RedPngDataUri()}, {"mimeType", "image/png"}}};
  auto s = ImportBytes(MakeGlb(j.dump(), bin), "basisu.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_NE(BaseColorImage(*s), nullptr);
  EXPECT_EQ(BaseColorImage(*s)->width, 2);
  EXPECT_TRUE(s->images.at(0).pixels.empty());  // the KTX2 image, never decoded
  EXPECT_TRUE(s->warnings.empty());
  j["textures"][0].erase("source");
  auto u = ImportBytes(MakeGlb(j.dump(), bin), "basisu-only.glb");
  ASSERT_TRUE(u.ok()) << u.status().ToString();
  EXPECT_EQ(u->materials.at(0).base_color.texture, -1);
  ASSERT_EQ(u->warnings.size(), 1u);
  EXPECT_NE(u->warnings[0].find("texture 0 has no image lodsmith can read (only through KHR_texture_basisu): dropped"),
            std::string::npos)
      << u->warnings[0];
  // Required, it is refused by name.
  j["extensionsRequired"] = {"KHR_texture_basisu"};
  auto r = ImportBytes(MakeGlb(j.dump(), bin), "basisu-required.glb");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("requires extension KHR_texture_basisu"), std::string::npos) << r.status().message();
}

// EncodeImage and DecodeImage through the module: PNG is lossless for 1-4 channels, alpha kept
// straight (OpenImageIO premultiplied it on read and divided on write before); JPEG drops alpha.
TEST(ImageCodec, PngRoundTripsAndJpegDropsAlpha) {
  Image image;
  image.name = "ramp";
  image.width = 37, image.height = 11;
  for (int channels = 1; channels <= 4; ++channels) {
    image.channels = channels;
    image.pixels.resize(size_t(image.width) * image.height * channels);
    for (size_t i = 0; i < image.pixels.size(); ++i) image.pixels[i] = uint8_t((i * 7) % 251);
    auto png = EncodeImage(image, ImageFormat::kPng);
    ASSERT_TRUE(png.ok()) << png.status().ToString();
    auto back = DecodeImage(*png, "ramp.png", ImportLimits());
    ASSERT_TRUE(back.ok()) << back.status().ToString();
    EXPECT_EQ(back->width, image.width);
    EXPECT_EQ(back->channels, channels);
    EXPECT_EQ(back->pixels, image.pixels) << channels << " channels";
    EXPECT_EQ(back->mime_type, "image/png");
  }
  image.channels = 4;
  image.pixels.assign(size_t(image.width) * image.height * 4, 0);
  for (size_t i = 0; i < image.pixels.size(); i += 4) image.pixels[i] = 200, image.pixels[i + 1] = 40, image.pixels[i + 2] = 90, image.pixels[i + 3] = 7;
  auto jpeg = EncodeImage(image, ImageFormat::kJpeg, 95);
  ASSERT_TRUE(jpeg.ok()) << jpeg.status().ToString();
  auto back = DecodeImage(*jpeg, "flat.jpg", ImportLimits());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->channels, 3);
  EXPECT_EQ(back->mime_type, "image/jpeg");
  for (size_t i = 0; i < back->pixels.size(); i += 3) {
    ASSERT_NEAR(back->pixels[i], 200, 4);
    ASSERT_NEAR(back->pixels[i + 1], 40, 4);
    ASSERT_NEAR(back->pixels[i + 2], 90, 4);
  }
}

// OpenImageIO 2.4 reads a JPEG's ICC profile in ImageInput::open with shared state: two threads
// opening JPEGs at once could crash it (OpenImageIO issue #3756; a server preparing two jobs of
// the OGRE jaiqua at once died in decode_icc_profile under ASan). The module serializes its
// decodes: many at once on every core all succeed, with the same pixels.
// A JPEG's metadata segments (Exif, ICC profile, Photoshop) are never handed to OpenImageIO,
// which parsed a malformed ICC profile past its end (SEGV, found by fuzz_image): a JPEG whose
// profile is garbage decodes to the same pixels as the real one, and the fuzzer's input decodes
// or fails with a message.
TEST(ImageCodec, AJpegsMetadataIsNeverParsed) {
  auto read = ReadFileCapped(std::string(LODSMITH_TEST_DATA) + "/ogre/blue_jaiqua.jpg", 1 << 20);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  const Bytes& jpeg = *read;
  const std::string text(jpeg.begin(), jpeg.end());
  const size_t icc = text.find("ICC_PROFILE");
  ASSERT_NE(icc, std::string::npos);
  Bytes garbled = jpeg;
  const size_t end = std::min(garbled.size(), icc + 12 + 400);  // the profile header and tag table
  for (size_t i = icc + 12; i < end; ++i) garbled[i] = uint8_t(0xA5 ^ (i * 31));
  auto a = DecodeImage(jpeg, "a.jpg", {});
  auto b = DecodeImage(garbled, "b.jpg", {});
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  EXPECT_EQ(a->pixels, b->pixels);
  auto fuzzed = ReadFileCapped(std::string(LODSMITH_TEST_DATA) + "/../fuzz/regressions/image/jpeg-malformed-icc-profile.jpg", 1 << 20);
  ASSERT_TRUE(fuzzed.ok()) << fuzzed.status().ToString();
  auto c = DecodeImage(*fuzzed, "fuzzed.jpg", {});
  if (!c.ok()) {
    EXPECT_FALSE(c.status().message().empty());
  }
  // Nor after a scan: a progressive JPEG has segments between its scans, which libjpeg reads as
  // it decodes (fuzz_image: an ICC profile after the first scan). The same profile put before
  // the end marker is gone from the bytes kept for export, and the pixels are the same.
  Bytes late(jpeg.begin(), jpeg.end() - 2);
  const Bytes app2(jpeg.begin() + std::ptrdiff_t(icc - 4), jpeg.begin() + std::ptrdiff_t(icc - 2 + (size_t(jpeg[icc - 2]) << 8 | jpeg[icc - 1])));
  ASSERT_EQ(app2[0], 0xFF);
  ASSERT_EQ(app2[1], 0xE2);
  late.insert(late.end(), app2.begin(), app2.end());
  late.insert(late.end(), {0xFF, 0xD9});
  auto e = DecodeImage(late, "late.jpg", {});
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  EXPECT_EQ(e->pixels, a->pixels);
  EXPECT_EQ(std::string(e->encoded.begin(), e->encoded.end()).find("ICC_PROFILE"), std::string::npos);
  // A segment that runs past the file is refused by name.
  Bytes cut(jpeg.begin(), jpeg.begin() + std::ptrdiff_t(icc + 20));
  auto d = DecodeImage(cut, "cut.jpg", {});
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("past the end of the file"), std::string::npos) << d.status().message();
}

TEST(ImageCodec, JpegsWithIccProfilesDecodeOnManyThreadsAtOnce) {
  auto read = ReadFileCapped(std::string(LODSMITH_TEST_DATA) + "/ogre/blue_jaiqua.jpg", 1 << 20);
  ASSERT_TRUE(read.ok()) << read.status().ToString();
  const Bytes& jpeg = *read;
  ASSERT_NE(std::string(jpeg.begin(), jpeg.end()).find("ICC_PROFILE"), std::string::npos);
  ASSERT_TRUE(LoadImageCodec().ok());
  // The first decodes of the process at once (what crashed was a first use), then many more.
  constexpr int kThreads = 8, kEach = 20;
  std::vector<std::vector<uint8_t>> pixels(kThreads * kEach);
  std::atomic<int> failures{0}, ready{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      ++ready;
      while (ready.load() < kThreads) std::this_thread::yield();
      for (int i = 0; i < kEach; ++i) {
        auto img = DecodeImage(jpeg, "blue_jaiqua.jpg", ImportLimits());
        if (!img.ok()) ++failures;
        else pixels[size_t(t) * kEach + i] = std::move(img->pixels);
      }
    });
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(failures.load(), 0);
  for (const auto& p : pixels) ASSERT_EQ(p, pixels[0]);
  EXPECT_FALSE(pixels[0].empty());
}

// Only PNG, JPEG, WebP, BMP and TGA reach a decoder, each its own reader. OpenImageIO on its own
// tries every reader it has on bytes its first guess cannot open, and its TIFF reader parsed an
// ICC profile's string records past the profile (SEGV in decode_icc_profile: fuzz_image, in CI,
// on a file named .png; tests/fuzz/regressions/image/tiff-icc-profile-in-a-file-named-png.tif).
TEST(ImageCodec, OnlyTheFormatsLodsmithReadsReachADecoder) {
  // A 2 x 2 TGA (uncompressed, 24 bits, top-left origin) and a 2 x 1 BMP (bottom-up, rows padded
  // to 4 bytes), made by hand: both stored BGR.
  Bytes tga = {0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0, 2, 0, 2, 0, 24, 0x20};
  for (uint8_t v : {0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 255}) tga.push_back(v);
  auto t = DecodeImage(tga, "hand.tga", {});
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_EQ(t->width, 2);
  EXPECT_EQ(t->height, 2);
  ASSERT_EQ(t->channels, 3);
  EXPECT_EQ(t->pixels, (std::vector<uint8_t>{255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255}));
  EXPECT_TRUE(t->encoded.empty());  // re-encoded as PNG on export
  Bytes bmp(54, 0);
  auto le32 = [&](size_t at, uint32_t v) {
    for (int k = 0; k < 4; ++k) bmp[at + k] = uint8_t(v >> (8 * k));
  };
  bmp[0] = 'B', bmp[1] = 'M';
  le32(2, 62), le32(10, 54), le32(14, 40), le32(18, 2), le32(22, 1), le32(34, 8);
  bmp[26] = 1, bmp[28] = 24;
  for (uint8_t v : {0, 0, 255, 255, 0, 0, 0, 0}) bmp.push_back(v);
  auto b = DecodeImage(bmp, "hand", {});  // no extension: told by its magic number
  ASSERT_TRUE(b.ok()) << b.status().ToString();
  ASSERT_EQ(b->channels, 3);
  EXPECT_EQ(b->pixels, (std::vector<uint8_t>{255, 0, 0, 0, 0, 255}));
  // Real files of both (assimp-testmodels).
  for (const char* rel : {"SMD/holygrail.tga", "MD2/sydney.bmp"}) {
    auto read = ReadFileCapped(test::Assimp(rel), 1 << 22);
    ASSERT_TRUE(read.ok()) << read.status().ToString();
    auto img = DecodeImage(*read, rel, {});
    ASSERT_TRUE(img.ok()) << rel << ": " << img.status().ToString();
    EXPECT_GE(img->width, 64) << rel;
    EXPECT_EQ(img->pixels.size(), size_t(img->width) * size_t(img->height) * size_t(img->channels)) << rel;
  }
  // Everything else is refused by name before any reader sees it.
  // (Unimplemented when the format is known, InvalidArgument when it is not.)
  auto says = [](const Bytes& bytes, const std::string& name, const std::string& text) {
    auto s = DecodeImage(bytes, name, {});
    ASSERT_FALSE(s.ok()) << name;
    EXPECT_EQ(s.status().code(), text.find(" is not ") == std::string::npos ? StatusCode::kUnimplemented
                                                                             : StatusCode::kInvalidArgument)
        << s.status().ToString();
    EXPECT_NE(s.status().message().find(text), std::string::npos) << s.status().message();
  };
  auto tiff = ReadFileCapped(std::string(LODSMITH_TEST_DATA) + "/../fuzz/regressions/image/tiff-icc-profile-in-a-file-named-png.tif", 1 << 20);
  ASSERT_TRUE(tiff.ok()) << tiff.status().ToString();
  says(*tiff, "texture.png", "'texture.png' is TIFF, not a format lodsmith reads (PNG, JPEG, WebP, BMP or TGA)");
  says(Bytes{0, 0, 1, 0, 1, 0, 16, 16, 0, 0, 1, 0, 32, 0}, "icon.png", "is ICO");
  says(Base64("q0tUWCAyMLsNChoK"), "basis.ktx2", "is KTX2");
  says(Bytes{'8', 'B', 'P', 'S', 0, 1}, "layers.psd", "is PSD");
  says(Bytes(tga.begin(), tga.end()), "hand.png", "'hand.png' is not a format lodsmith reads");  // a TGA only by name
  says(Bytes{1, 2, 3, 4, 5, 6, 7, 8}, "noise", "'noise' is not a format");
}

// An OBJ's texture in a format lodsmith does not read (a TIFF here) is skipped with a warning
// naming it, as a missing one is: the mesh and its UVs still import. A corrupt PNG is an error.
TEST(ImportObj, ATextureOfAFormatLodsmithDoesNotReadIsSkippedWithAWarning) {
  auto dir = test::TempDir();
  auto tiff = ReadFileCapped(std::string(LODSMITH_TEST_DATA) + "/../fuzz/regressions/image/tiff-icc-profile-in-a-file-named-png.tif", 1 << 20);
  ASSERT_TRUE(tiff.ok()) << tiff.status().ToString();
  std::ofstream(dir / "tex.tif", std::ios::binary).write(reinterpret_cast<const char*>(tiff->data()), std::streamsize(tiff->size()));
  std::ofstream(dir / "bad.png") << "\x89PNG\r\n\x1a\n but nothing more";
  std::ofstream(dir / "a.mtl") << "newmtl a\nmap_Kd tex.tif\n";
  std::ofstream(dir / "b.mtl") << "newmtl b\nmap_Kd bad.png\n";
  const std::string quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
  std::ofstream(dir / "a.obj") << "mtllib a.mtl\n" << quad << "usemtl a\nf 1/1 2/2 3/3 4/4\n";
  auto s = ImportScene(dir / "a.obj");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangle_count(), 2u);
  EXPECT_EQ(s->primitives[0].uv0.size(), 4u);
  EXPECT_TRUE(s->images.empty());
  ASSERT_EQ(s->warnings.size(), 1u);
  EXPECT_NE(s->warnings[0].find("material 'a': texture skipped: image 'tex.tif' is TIFF"), std::string::npos) << s->warnings[0];
  std::ofstream(dir / "b.obj") << "mtllib b.mtl\n" << quad << "usemtl b\nf 1/1 2/2 3/3 4/4\n";
  auto b = ImportScene(dir / "b.obj");
  ASSERT_FALSE(b.ok());
  EXPECT_NE(b.status().message().find("bad.png"), std::string::npos) << b.status().message();
}

// An MTL's colours are not bounded (Kd 1.5 is common in hand-edited files); glTF's are: brought
// into [0, 1] and named, so the LODs validate.
TEST(ImportObj, MaterialColoursOutOfRangeAreClampedAndNamed) {
  auto dir = test::TempDir();
  std::ofstream(dir / "a.mtl") << "newmtl hot\nKd 1.5 0.5 -0.25\nnewmtl ok\nKd 0.25 0.5 1\n";
  std::ofstream(dir / "a.obj") << "mtllib a.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl hot\nf 1 2 3\nusemtl ok\nf 1 3 2\n";
  auto s = ImportScene(dir / "a.obj");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->materials.size(), 2u);
  EXPECT_EQ(s->materials[0].base_color_factor, (Vec4{1, 0.5f, 0, 1}));
  EXPECT_EQ(s->materials[1].base_color_factor, (Vec4{0.25f, 0.5f, 1, 1}));
  ASSERT_EQ(s->warnings.size(), 1u) << ::testing::PrintToString(s->warnings);
  EXPECT_EQ(s->warnings[0], "material 0 ('hot'): out of glTF's range: baseColorFactor[0] 1.5 -> 1, baseColorFactor[2] -0.25 -> 0");
}

// Repeats of a triangle are kept (a converter loses no triangle) and counted by name; a face in
// the opposite order (a double-sided card's back) is not one.
TEST(ImportObj, RepeatedTrianglesAreNamed) {
  auto dir = test::TempDir();
  std::ofstream(dir / "twice.obj") << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 1 0 0\nv 1 1 0\n"
                                      "f 1 2 3\nf 1 3 4\nf 2 3 1\nf 1 5 6\nf 1 3 2\n";
  auto s = ImportScene(dir / "twice.obj");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangle_count(), 5u);
  bool named = false;
  for (const std::string& w : s->warnings) named |= w.rfind("2 triangles repeat another one", 0) == 0;
  EXPECT_TRUE(named) << ::testing::PrintToString(s->warnings);
  std::ofstream(dir / "once.obj") << "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\nf 1 3 2\n";
  auto o = ImportScene(dir / "once.obj");
  ASSERT_TRUE(o.ok());
  for (const std::string& w : o->warnings) EXPECT_EQ(w.find("repeat"), std::string::npos) << w;
}

TEST(ImportObj, TriangulatesPolygonsAndFlipsV) {
  auto dir = test::TempDir();
  std::ofstream(dir / "quad.obj") << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                                     "f 1/1 2/2 3/3 4/4\n";
  auto s = ImportScene(dir / "quad.obj");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangle_count(), 2u);
  ASSERT_EQ(s->primitives[0].uv0.size(), 4u);
  // OBJ's v = 0 is the bottom row; glTF's v = 0 is the top row.
  EXPECT_FLOAT_EQ(s->primitives[0].uv0[0][1], 1.0f);
  std::ofstream(dir / "oob.obj") << "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n";
  EXPECT_FALSE(ImportScene(dir / "oob.obj").ok());
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(ImportGltf, StripsAndFansBecomeListsPointsAreSkippedQuantizedPositionsRead) {
  // 4 vertices as KHR_mesh_quantization UNSIGNED_SHORT positions (not normalized), indices 0..3.
  Bytes bin(32, 0);
  const uint16_t pos[12] = {0, 0, 0, 2, 0, 0, 0, 2, 0, 2, 2, 0};
  std::memcpy(bin.data(), pos, 24);
  const uint8_t idx[4] = {0, 1, 2, 3};
  std::memcpy(bin.data() + 24, idx, 4);
  const std::string json = R"({"asset":{"version":"2.0"},"extensionsUsed":["KHR_mesh_quantization"],
    "extensionsRequired":["KHR_mesh_quantization"],"scenes":[{"nodes":[0]}],
    "nodes":[{"mesh":0,"translation":[10,0,0]}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":5},
                             {"attributes":{"POSITION":0},"indices":1,"mode":6},
                             {"attributes":{"POSITION":0},"mode":0}]}],
    "accessors":[{"bufferView":0,"componentType":5123,"count":4,"type":"VEC3","min":[0,0,0],"max":[2,2,0]},
                 {"bufferView":1,"componentType":5121,"count":4,"type":"SCALAR"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":24},{"buffer":0,"byteOffset":24,"byteLength":4}],
    "buffers":[{"byteLength":32}]})";
  auto s = ImportBytes(MakeGlb(json, bin), "modes.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->primitives.size(), 2u);  // the points primitive is skipped
  EXPECT_EQ(s->primitives[0].triangle_count(), 2u);  // strip of 4 -> 2 triangles
  EXPECT_EQ(s->primitives[1].triangle_count(), 2u);  // fan of 4 -> 2 triangles
  // Strip winding alternates so both triangles keep the strip's orientation.
  EXPECT_EQ(s->primitives[0].indices, (std::vector<uint32_t>{0, 1, 2, 2, 1, 3}));
  EXPECT_EQ(s->primitives[1].indices, (std::vector<uint32_t>{0, 1, 2, 0, 2, 3}));
  // The node's translation is applied.
  EXPECT_FLOAT_EQ(s->primitives[0].positions[3][0], 12.0f);
  bool warned = false;
  for (const auto& w : s->warnings) warned |= w.find("points/lines primitive skipped") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST(ImportGltf, TextureTransformIsAppliedToUvs) {
  Bytes bin(56, 0);
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  std::memcpy(bin.data(), pos, 36);
  const std::string json = R"({"asset":{"version":"2.0"},"extensionsUsed":["KHR_texture_transform"],
    "scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"material":0}]}],
    "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0,
        "extensions":{"KHR_texture_transform":{"offset":[0.5,0.25],"scale":[2,3]}}}}}],
    "textures":[{}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5126,"count":3,"type":"VEC2"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":20}],
    "buffers":[{"byteLength":56}]})";
  Bytes b = bin;
  const float uv_full[6] = {0, 0, 1, 0, 0, 1};
  std::memcpy(b.data() + 36, uv_full, 20);  // 5 floats fit; the 6th would overflow the view
  auto s = ImportBytes(MakeGlb(json, b), "tt.glb");
  ASSERT_FALSE(s.ok());  // 3 VEC2 floats need 24 bytes; the view has 20: refused, not over-read
  EXPECT_EQ(s.status().code(), StatusCode::kOutOfRange) << s.status().ToString();

  Bytes ok_bin(60, 0);
  std::memcpy(ok_bin.data(), pos, 36);
  std::memcpy(ok_bin.data() + 36, uv_full, 24);
  std::string ok_json = json;
  ok_json.replace(ok_json.find("\"byteLength\":20"), 15, "\"byteLength\":24");
  ok_json.replace(ok_json.find("\"byteLength\":56"), 15, "\"byteLength\":60");
  auto t = ImportBytes(MakeGlb(ok_json, ok_bin), "tt2.glb");
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  const auto& uv0 = t->primitives[0].uv0;
  ASSERT_EQ(uv0.size(), 3u);
  // uv' = offset + scale * uv
  EXPECT_FLOAT_EQ(uv0[1][0], 2.5f);
  EXPECT_FLOAT_EQ(uv0[1][1], 0.25f);
  EXPECT_FLOAT_EQ(uv0[2][1], 3.25f);
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

TEST(ImportPlyStl, RealFilesAgreeAcrossFormats) {
  // Wuson is shipped as OBJ, PLY and STL: same triangle count and bounds in every format.
  auto ply = ImportScene(test::Assimp("PLY/Wuson.ply"));
  auto stl = ImportScene(test::Assimp("STL/Wuson.stl"));
  auto obj = ImportScene(test::Assimp("OBJ/WusonOBJ.obj"));
  ASSERT_TRUE(ply.ok()) << ply.status().ToString();
  ASSERT_TRUE(stl.ok()) << stl.status().ToString();
  ASSERT_TRUE(obj.ok());
  EXPECT_EQ(ply->triangle_count(), 3732u);
  EXPECT_EQ(stl->triangle_count(), 3732u);
  const Box a = ply->bounds(), b = stl->bounds();
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(a.min[c], b.min[c], 1e-4);
    EXPECT_NEAR(a.max[c], b.max[c], 1e-4);
  }
  // ASCII and binary STL of the same spider; an ASCII file with a tab after "solid".
  auto sa = ImportScene(test::Assimp("STL/Spider_ascii.stl"));
  auto sb = ImportScene(test::Assimp("STL/Spider_binary.stl"));
  ASSERT_TRUE(sa.ok() && sb.ok());
  EXPECT_EQ(sa->triangle_count(), sb->triangle_count());
  auto tab = ImportScene(test::Assimp("STL/sphereWithHole.stl"));
  ASSERT_TRUE(tab.ok()) << tab.status().ToString();
  EXPECT_EQ(tab->triangle_count(), 285u);
  auto cube = ImportScene(test::Assimp("PLY/cube_binary.ply"));
  ASSERT_TRUE(cube.ok());
  EXPECT_EQ(cube->triangle_count(), 12u);
}

TEST(ImportPlyStl, ABinaryStlWhoseHeaderReadsLikeAsciiIsReadAsBinary) {
  // Exporters write headers such as "solid part, 2 facets" into binary files; the file's size
  // (84 + 50 x its count) says binary whatever the header reads.
  auto binary = [](const std::string& header, const std::vector<std::array<float, 9>>& tris) {
    Bytes b(84 + 50 * tris.size(), 0);
    std::memcpy(b.data(), header.data(), std::min<size_t>(header.size(), 80));
    const uint32_t n = uint32_t(tris.size());
    std::memcpy(b.data() + 80, &n, 4);
    for (size_t t = 0; t < tris.size(); ++t) std::memcpy(b.data() + 84 + 50 * t + 12, tris[t].data(), 36);
    return b;
  };
  const std::vector<std::array<float, 9>> tris = {{0, 0, 0, 1, 0, 0, 0, 1, 0}, {1, 0, 0, 1, 1, 0, 0, 1, 0}};
  for (const std::string header : {"solid part, 2 facets", "solid x\nfacet normal 0 0 1\nouter loop\n", "binary"}) {
    auto s = ImportBytes(binary(header, tris), "part.stl");
    ASSERT_TRUE(s.ok()) << header << ": " << s.status().ToString();
    EXPECT_EQ(s->triangle_count(), 2u) << header;
    const Box box = s->bounds();
    EXPECT_EQ(box.max[0], 1.0f);
    EXPECT_EQ(box.max[1], 1.0f);
  }
  // An ASCII file is still ASCII.
  const std::string ascii =
      "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid x\n";
  auto a = ImportBytes(Bytes(ascii.begin(), ascii.end()), "a.stl");
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_EQ(a->triangle_count(), 1u);
}

TEST(ImportPlyStl, LyingCountsAreRefusedBeforeAllocating) {
  // Binary STL claiming 100 M triangles in 134 bytes.
  Bytes stl(134, 0);
  const uint32_t n = 100000000;
  std::memcpy(stl.data() + 80, &n, 4);
  auto s = ImportBytes(stl, "lie.stl");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("declares"), std::string::npos) << s.status().message();
  // Truncated binary STL: header only.
  EXPECT_FALSE(ImportBytes(Bytes(40, 0), "short.stl").ok());
  // PLY with a huge vertex count and a tiny body.
  const std::string ply =
      "ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  auto p = ImportBytes(Bytes(ply.begin(), ply.end()), "lie.ply");
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("vertices"), std::string::npos) << p.status().message();
  const std::string ply2 =
      "ply\nformat ascii 1.0\nelement vertex 3000\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n";
  auto p2 = ImportBytes(Bytes(ply2.begin(), ply2.end()), "short.ply");
  ASSERT_FALSE(p2.ok());
  EXPECT_NE(p2.status().message().find("truncated"), std::string::npos) << p2.status().message();
  // ASCII STL with a vertex missing a coordinate.
  const std::string bad = "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0\nendloop\nendfacet\n";
  EXPECT_FALSE(ImportBytes(Bytes(bad.begin(), bad.end()), "bad.stl").ok());
}

}  // namespace
}  // namespace lodsmith

namespace lodsmith {
namespace {

// Inputs that crashed a fuzz harness (tests/fuzz/regressions) fail cleanly in every build.
TEST(ImportFuzzRegressions, EveryCrashInputIsRefusedWithAMessage) {
  const std::filesystem::path root = std::filesystem::path(LODSMITH_TEST_DATA) / "../fuzz/regressions";
  size_t files = 0;
  for (const char* format : {"gltf", "glb", "obj", "ply", "stl", "draco", "image"}) {  // the import harnesses
    if (!std::filesystem::exists(root / format)) continue;
    for (const auto& f : std::filesystem::directory_iterator(root / format)) {
      ++files;
      auto s = std::string(format) == "draco" ? ImportDracoStream(f.path()) : ImportScene(f.path());
      ASSERT_FALSE(s.ok()) << f.path();
      EXPECT_FALSE(s.status().message().empty());
    }
  }
  EXPECT_GE(files, 3u);
  // What each named input's message says.
  const struct {
    const char* file;
    const char* says;
  } named[] = {
      {"draco/texcoord-orientation-count", "out of proportion to its size"},
      {"draco/bool-attribute-byte-255", "is not a number type"},
      {"glb/image-bufferview-past-buffer.glb", "runs past buffer"},
      {"ply/binary-face-index-out-of-range.ply", "references vertex"},
      // Float-typed index lists: indices outside every integer type (UBSan caught their
      // conversion for the message) and NaN.
      {"ply/ascii-face-index-1e30.ply", "references vertex 1e+30"},
      {"ply/binary-face-index-minus-1e300.ply", "references vertex -1"},
      {"ply/ascii-face-index-nan.ply", "not a whole number"},
      {"ply/duplicate-vertex-element.ply", "PLY format"},  // a garbled format line, then a repeated element
  };
  for (const auto& n : named) {
    const std::filesystem::path path = root / n.file;
    auto s = path.parent_path().filename() == "draco" ? ImportDracoStream(path) : ImportScene(path);
    ASSERT_FALSE(s.ok()) << n.file;
    EXPECT_NE(s.status().message().find(n.says), std::string::npos) << n.file << ": " << s.status().message();
  }
}

TEST(ImportPlyStl, BinaryBigEndianPolygonsAndColoursAreRead) {
  // A quad (two triangles after fan triangulation) in big-endian binary with uchar colours.
  std::string head =
      "ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  Bytes b(head.begin(), head.end());
  auto be32 = [&](uint32_t v) {
    for (int i = 3; i >= 0; --i) b.push_back(uint8_t(v >> (8 * i)));
  };
  const float pos[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  for (const auto& q : pos) {
    for (float c : q) {
      uint32_t u;
      std::memcpy(&u, &c, 4);
      be32(u);
    }
    b.insert(b.end(), {255, 0, 0});
  }
  b.push_back(4);
  for (uint32_t i : {0u, 1u, 2u, 3u}) be32(i);
  auto s = ImportBytes(b, "quad.ply");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangle_count(), 2u);
  ASSERT_EQ(s->primitives[0].colors.size(), 4u);
  EXPECT_FLOAT_EQ(s->primitives[0].colors[0][0], 1.0f);
  EXPECT_FLOAT_EQ(s->primitives[0].colors[0][1], 0.0f);
  EXPECT_FLOAT_EQ(s->primitives[0].positions[2][1], 1.0f);
}

// A triangle skinned to two joints ("root" at the origin, "tip" at y = 1, identity inverse bind
// matrices), with an animation turning the tip; the mesh's node is nobody's parent.
struct SkinnedTriangle {
  nlohmann::json good;
  Bytes bin;
};
SkinnedTriangle MakeSkinnedTriangle() {
  // Positions (36 bytes), JOINTS_0 as bytes (12), WEIGHTS_0 (48), one inverse bind matrix per
  // joint (2 x 64), keyframe times (8) and rotations (32).
  Bytes bin;
  auto put = [&](const void* data, size_t n) {
    const auto* b = static_cast<const uint8_t*>(data);
    bin.insert(bin.end(), b, b + n);
  };
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const uint8_t joints[12] = {0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0};
  const float weights[12] = {1, 0, 0, 0, 1, 0, 0, 0, 0.5f, 0.5f, 0, 0};
  const float id[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  const float times[2] = {0, 1};
  const float rot[8] = {0, 0, 0, 1, 0, 0, 0.7071068f, 0.7071068f};
  put(pos, 36), put(joints, 12), put(weights, 48), put(id, 64), put(id, 64), put(times, 8), put(rot, 32);
  nlohmann::json good = nlohmann::json::parse(R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0,1]}],
    "nodes":[{"mesh":0,"skin":0},{"name":"root","children":[2]},{"name":"tip","translation":[0,1,0]}],
    "skins":[{"joints":[1,2],"inverseBindMatrices":3}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0,"JOINTS_0":1,"WEIGHTS_0":2}}]}],
    "animations":[{"channels":[{"sampler":0,"target":{"node":2,"path":"rotation"}}],
                   "samplers":[{"input":4,"output":5}]}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5121,"count":3,"type":"VEC4"},
                 {"bufferView":2,"componentType":5126,"count":3,"type":"VEC4"},
                 {"bufferView":3,"componentType":5126,"count":2,"type":"MAT4"},
                 {"bufferView":4,"componentType":5126,"count":2,"type":"SCALAR","min":[0],"max":[1]},
                 {"bufferView":5,"componentType":5126,"count":2,"type":"VEC4"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":12},
                   {"buffer":0,"byteOffset":48,"byteLength":48},{"buffer":0,"byteOffset":96,"byteLength":128},
                   {"buffer":0,"byteOffset":224,"byteLength":8},{"buffer":0,"byteOffset":232,"byteLength":32}],
    "buffers":[{"byteLength":264}]})");
  return {good, bin};
}

// A skinned triangle whose skin, weights or keyframes are broken in one way each: the mesh still
// imports, static where its skin cannot be used, and the warning names the problem.
// Morph targets of a triangle: the file's displacements (under the node's translation, which
// they ignore, and scale), names and weights; then every broken variant fails or warns by name.
TEST(ImportBad, MorphTargetsAreReadAndBrokenOnesNamed) {
  Bytes bin(72);
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, delta[9] = {0, 0, 1, 0, 0, 0.5f, 0, 0, 0};
  std::memcpy(bin.data(), pos, 36);
  std::memcpy(bin.data() + 36, delta, 36);
  const nlohmann::json good = {
      {"asset", {{"version", "2.0"}}}, {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"translation", {5, 0, 0}}, {"scale", {2, 2, 2}}}}},
      {"meshes", {{{"name", "tri"}, {"weights", {0.25}}, {"extras", {{"targetNames", {"lift"}}}},
                   {"primitives", {{{"attributes", {{"POSITION", 0}}}, {"targets", {{{"POSITION", 1}}}}}}}}}},
      {"buffers", {{{"byteLength", 72}}}},
      {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 36}}, {{"buffer", 0}, {"byteOffset", 36}, {"byteLength", 36}}}},
      {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}, {"min", {0, 0, 0}}, {"max", {1, 1, 0}}},
                     {{"bufferView", 1}, {"componentType", 5126}, {"count", 3}, {"type", "VEC3"}, {"min", {0, 0, 0}}, {"max", {0, 0, 1}}}}}};
  auto s = ImportBytes(MakeGlb(good.dump(), bin), "morph.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(s->warnings.empty()) << s->warnings[0];
  ASSERT_EQ(s->morph_sets.size(), 1u);
  EXPECT_EQ(s->morph_sets[0].name, "tri");
  EXPECT_EQ(s->morph_sets[0].target_names, (std::vector<std::string>{"lift"}));
  EXPECT_EQ(s->morph_sets[0].weights, (std::vector<float>{0.25f}));
  ASSERT_EQ(s->primitives.at(0).targets.size(), 1u);
  EXPECT_EQ(s->primitives[0].positions[1], (Vec3{7, 0, 0}));
  EXPECT_EQ(s->primitives[0].targets[0].positions, (std::vector<Vec3>{{0, 0, 2}, {0, 0, 1}, {0, 0, 0}}));
  EXPECT_TRUE(s->primitives[0].targets[0].normals.empty());

  const struct {
    std::function<void(nlohmann::json&, Bytes&)> change;
    const char* error;
  } cases[] = {
      {[](nlohmann::json&, Bytes& b) {
         const float nan = std::nanf("");
         std::memcpy(&b[36 + 16], &nan, 4);
       }, "morph target 0 POSITION: vertex 1 has a non-finite displacement"},
      {[](nlohmann::json& j, Bytes&) { j["accessors"][1]["count"] = 2; }, "morph target 0 POSITION: 2 entries for 3 vertices"},
      {[](nlohmann::json& j, Bytes&) { j["meshes"][0]["primitives"][0]["targets"][0]["POSITION"] = 9; },
       "morph target 0 POSITION: accessor 9 does not exist"},
      {[](nlohmann::json& j, Bytes&) { j["accessors"][1]["type"] = "VEC2", j["accessors"][1]["count"] = 3; },
       "morph target 0 POSITION is not VEC3"},
  };
  for (const auto& c : cases) {
    nlohmann::json j = good;
    Bytes b = bin;
    c.change(j, b);
    auto t = ImportBytes(MakeGlb(j.dump(), b), "broken.glb");
    ASSERT_FALSE(t.ok()) << c.error;
    EXPECT_NE(t.status().message().find(c.error), std::string::npos) << t.status().message();
  }
  // Primitives of one mesh with different target counts (invalid glTF): the mesh keeps none.
  nlohmann::json unequal = good;
  nlohmann::json second = unequal["meshes"][0]["primitives"][0];
  second["targets"].push_back(second["targets"][0]);
  unequal["meshes"][0]["primitives"].push_back(second);
  auto u = ImportBytes(MakeGlb(unequal.dump(), bin), "unequal.glb");
  ASSERT_TRUE(u.ok()) << u.status().ToString();
  EXPECT_TRUE(u->morph_sets.empty());
  std::erase_if(u->warnings, IsRepeatWarning);  // its two primitives are one triangle at one spot
  ASSERT_EQ(u->warnings.size(), 1u);
  EXPECT_NE(u->warnings[0].find("mesh 'tri' has primitives with different numbers of morph targets"), std::string::npos) << u->warnings[0];
  // The limit on displacement values, charged before reading.
  ImportOptions few;
  few.limits.max_morph_values = 8;
  auto l = ImportBytes(MakeGlb(good.dump(), bin), "limit.glb", few);
  ASSERT_FALSE(l.ok());
  EXPECT_EQ(l.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(l.status().message().find("limit max_morph_values"), std::string::npos) << l.status().message();
}

TEST(ImportBad, BrokenSkinsLeaveTheMeshStaticAndSayWhy) {
  SkinnedTriangle t0 = MakeSkinnedTriangle();
  const nlohmann::json& good = t0.good;
  const Bytes& bin = t0.bin;
  auto s = ImportBytes(MakeGlb(good.dump(), bin), "skin.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(s->warnings.empty()) << s->warnings[0];
  ASSERT_EQ(s->primitives.size(), 1u);
  EXPECT_EQ(s->primitives[0].skin, 0);
  EXPECT_EQ(s->nodes.size(), 2u);  // the joints; the mesh's node is nobody's parent
  EXPECT_EQ(s->animations.size(), 1u);

  struct Case {
    std::function<void(nlohmann::json&, Bytes&)> change;
    const char* warning;  // a substring of one warning; the primitive is static when it names a skin problem
    bool is_static;
  };
  const std::vector<Case> cases = {
      {[](nlohmann::json&, Bytes& b) { b[36 + 9] = 7; }, "JOINTS_0 of vertex 2 is 7", true},
      {[](nlohmann::json&, Bytes& b) {
         const float nan = std::nanf("");
         std::memcpy(&b[48 + 16], &nan, 4);
       }, "WEIGHTS_0 of vertex 1 is nan", true},
      {[](nlohmann::json&, Bytes& b) { std::memset(&b[48 + 32], 0, 16); }, "the weights of vertex 2 are all zero", true},
      {[](nlohmann::json& j, Bytes&) { j["accessors"][3]["count"] = 1, j["bufferViews"][3]["byteLength"] = 64; },
       "1 inverse bind matrices for 2 joints", true},
      {[](nlohmann::json& j, Bytes&) { j["skins"][0]["joints"] = {1, 1}; }, "node 1 is joint 0 and 1", true},
      {[](nlohmann::json& j, Bytes&) { j["skins"][0]["joints"] = {1, 9}; }, "joint 1 is node 9, which does not exist", true},
      {[](nlohmann::json& j, Bytes&) { j["meshes"][0]["primitives"][0]["attributes"].erase("JOINTS_0"); },
       "it has no JOINTS_0 and WEIGHTS_0", true},
      {[](nlohmann::json&, Bytes& b) {
         const float t = 0;
         std::memcpy(&b[224 + 4], &t, 4);
       }, "keyframe times are not non-negative and strictly increasing (key 1)", false},
      {[](nlohmann::json& j, Bytes&) { j["animations"][0]["channels"][0]["target"]["node"] = 0; },
       "1 animation channel(s) move nodes that are not part of a carried skeleton", false},
      {[](nlohmann::json& j, Bytes&) { j["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"; },
       "2 keyframes but 2 output values", false},
  };
  for (const Case& c : cases) {
    nlohmann::json j = good;
    Bytes b = bin;
    c.change(j, b);
    auto t = ImportBytes(MakeGlb(j.dump(), b), "broken.glb");
    ASSERT_TRUE(t.ok()) << c.warning << ": " << t.status().ToString();
    EXPECT_TRUE(std::any_of(t->warnings.begin(), t->warnings.end(), [&](const std::string& w) { return w.find(c.warning) != std::string::npos; }))
        << c.warning << " not in: " << (t->warnings.empty() ? "(none)" : t->warnings[0]);
    ASSERT_EQ(t->primitives.size(), 1u);
    EXPECT_EQ(t->primitives[0].skin < 0, c.is_static) << c.warning;
    if (!c.is_static) {
      EXPECT_TRUE(t->animations.empty()) << c.warning;
    }
  }
  // Limits: the joints (with their matrices) of every carried skin, and the keyframes.
  ImportOptions few;
  few.limits.max_skin_joints = 1;
  auto u = ImportBytes(MakeGlb(good.dump(), bin), "limit.glb", few);
  ASSERT_TRUE(u.ok()) << u.status().ToString();
  EXPECT_EQ(u->primitives[0].skin, -1);
  EXPECT_NE(u->warnings.at(0).find("limit max_skin_joints"), std::string::npos) << u->warnings[0];
  few.limits.max_skin_joints = 2;
  few.limits.max_animation_values = 9;  // 2 times and 2 x 4 rotation values are 10
  u = ImportBytes(MakeGlb(good.dump(), bin), "limit.glb", few);
  ASSERT_TRUE(u.ok()) << u.status().ToString();
  EXPECT_EQ(u->primitives[0].skin, 0);
  EXPECT_TRUE(u->animations.empty());
  EXPECT_NE(u->warnings.at(0).find("limit max_animation_values"), std::string::npos) << u->warnings[0];
  // A skin that does not exist is an error in the file, not a skin problem.
  nlohmann::json j = good;
  j["nodes"][0]["skin"] = 4;
  auto t = ImportBytes(MakeGlb(j.dump(), bin), "no-skin.glb");
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("node 0 references skin 4 which does not exist"), std::string::npos) << t.status().message();
}

// A static mesh below a joint (a prop in a hand) is bound to that joint, so the skeleton carries it:
// to the skin's own joint when its inverse bind matrix undoes the joint's placement (the file's
// pose is the bind pose), else through an "attachments" skin.
TEST(ImportGltf, StaticMeshesBelowAJointAreBoundToIt) {
  SkinnedTriangle t = MakeSkinnedTriangle();
  // The triangle's positions again as a second, static mesh, placed 0.5 above the tip.
  t.good["meshes"].push_back({{"primitives", {{{"attributes", {{"POSITION", 0}}}}}}});
  t.good["nodes"].push_back({{"name", "prop"}, {"mesh", 1}, {"translation", {0, 0.5, 0}}});
  t.good["nodes"][2]["children"] = {3};
  auto s = ImportBytes(MakeGlb(t.good.dump(), t.bin), "prop.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->primitives.size(), 2u);
  const Primitive& prop = s->primitives[1];
  EXPECT_EQ(prop.positions[0], (Vec3{0, 1.5f, 0}));
  // The file's inverse bind matrices are identities, which do not undo the tip's y = 1: an
  // attachments skin holds the tip with the inverse of its placement.
  ASSERT_EQ(s->skins.size(), 2u);
  EXPECT_EQ(s->skins[1].name, "attachments");
  ASSERT_EQ(prop.skin, 1);
  ASSERT_EQ(s->skins[1].joints.size(), 1u);
  EXPECT_EQ(s->nodes[size_t(s->skins[1].joints[0])].name, "tip");
  EXPECT_FLOAT_EQ(s->skins[1].inverse_bind[0][13], -1.0f);
  for (size_t v = 0; v < prop.positions.size(); ++v) {
    EXPECT_EQ(prop.joints[v], (Joints{0, 0, 0, 0}));
    EXPECT_EQ(prop.weights[v], (Vec4{1, 0, 0, 0}));
  }
  // Turned by the tip's animation: the prop turns about the tip (90 degrees about z: y = 1.5 -> x = -0.5).
  const TriangleMesh posed = test::Posed(*s, s->skins[1].joints[0], {0, 0, 0.7071068, 0.7071068});
  const Vec3& q = posed.positions.at(s->primitives[0].positions.size());
  EXPECT_NEAR(q[0], -0.5f, 1e-5);
  EXPECT_NEAR(q[1], 1.0f, 1e-5);
  // With inverse bind matrices that undo the joints' placements the prop uses the skin's own joint.
  const float down[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, -1, 0, 1};
  std::memcpy(&t.bin[96 + 64], down, 64);
  s = ImportBytes(MakeGlb(t.good.dump(), t.bin), "prop.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->skins.size(), 1u);
  EXPECT_EQ(s->primitives[1].skin, 0);
  EXPECT_EQ(s->primitives[1].joints[0], (Joints{1, 0, 0, 0}));
  // Without a carried skeleton (the skin itself is broken) the prop still moves with the tip,
  // which the animation turns: bound to it through the attachments skin, whether the tip is no
  // joint of the broken skin or one of its (repeated) joints.
  for (const nlohmann::json& joints : {nlohmann::json{1, 1}, nlohmann::json{2, 2}}) {
    t.good["skins"][0]["joints"] = joints;
    s = ImportBytes(MakeGlb(t.good.dump(), t.bin), "prop.glb");
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    ASSERT_EQ(s->primitives[1].skin, 0) << joints;
    EXPECT_EQ(s->skins.at(0).name, "attachments");
    EXPECT_EQ(s->nodes.at(size_t(s->skins[0].joints.at(0))).name, "tip");
    EXPECT_EQ(s->primitives[0].skin, -1);  // the broken skin's own mesh is static
    ASSERT_EQ(s->animations.size(), 1u);
  }
  // ... and without the animation (a joint of no carried skeleton, that nothing moves) it is static.
  t.good.erase("animations");
  s = ImportBytes(MakeGlb(t.good.dump(), t.bin), "prop.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->primitives[1].skin, -1);
}

// Rigid animation without any skin (a wheel, a door, a turret): a static mesh at or below a node
// that an animation moves is bound to that node through the attachments skin, so the node's
// tracks are carried and the LODs move as the original does; a mesh that nothing moves stays
// static, and a track on a node with no mesh below it is still dropped and counted.
TEST(ImportGltf, MeshesBelowAnimatedNodesAreBoundToThem) {
  Bytes bin;
  auto put = [&](const void* data, size_t n) {
    const auto* b = static_cast<const uint8_t*>(data);
    bin.insert(bin.end(), b, b + n);
  };
  const float pos[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const float times[2] = {0, 1};
  const float rot[8] = {0, 0, 0, 1, 0, 0, 0.7071068f, 0.7071068f};
  put(pos, 36), put(times, 8), put(rot, 32);
  // Nodes: 0 a static mesh; 1 "hub" (animated, at x = 2) with the wheel mesh on it and child 2;
  // 2 "cap" (not animated, 1 up) with a mesh; 3 "lamp" (animated, no mesh).
  const nlohmann::json j = nlohmann::json::parse(R"({"asset":{"version":"2.0"},"scenes":[{"nodes":[0,1,3]}],
    "nodes":[{"name":"base","mesh":0},{"name":"hub","mesh":0,"translation":[2,0,0],"children":[2]},
             {"name":"cap","mesh":0,"translation":[0,1,0]},{"name":"lamp","translation":[0,5,0]}],
    "meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],
    "animations":[{"channels":[{"sampler":0,"target":{"node":1,"path":"rotation"}},
                               {"sampler":0,"target":{"node":3,"path":"rotation"}}],
                   "samplers":[{"input":1,"output":2}]}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5126,"count":2,"type":"SCALAR","min":[0],"max":[1]},
                 {"bufferView":2,"componentType":5126,"count":2,"type":"VEC4"}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},{"buffer":0,"byteOffset":36,"byteLength":8},
                   {"buffer":0,"byteOffset":44,"byteLength":32}],
    "buffers":[{"byteLength":76}]})");
  auto s = ImportBytes(MakeGlb(j.dump(), bin), "wheel.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->primitives.size(), 3u);
  const Primitive &base = s->primitives[0], &wheel = s->primitives[1], &cap = s->primitives[2];
  EXPECT_EQ(base.skin, -1);
  ASSERT_EQ(s->skins.size(), 1u);
  EXPECT_EQ(s->skins[0].name, "attachments");
  ASSERT_EQ(s->skins[0].joints.size(), 1u);  // the hub, once for both of its meshes
  const int hub = s->skins[0].joints[0];
  EXPECT_EQ(s->nodes.at(size_t(hub)).name, "hub");
  for (const Primitive* p : {&wheel, &cap}) {
    ASSERT_EQ(p->skin, 0);
    for (size_t v = 0; v < p->positions.size(); ++v) {
      EXPECT_EQ(p->joints[v], (Joints{0, 0, 0, 0}));
      EXPECT_EQ(p->weights[v], (Vec4{1, 0, 0, 0}));
    }
  }
  EXPECT_EQ(wheel.positions[1], (Vec3{3, 0, 0}));  // world space, where the file has them
  EXPECT_EQ(cap.positions[2], (Vec3{2, 2, 0}));
  EXPECT_FLOAT_EQ(s->skins[0].inverse_bind[0][12], -2.0f);
  ASSERT_EQ(s->animations.size(), 1u);
  ASSERT_EQ(s->animations[0].tracks.size(), 1u);
  EXPECT_EQ(s->animations[0].tracks[0].node, hub);
  ASSERT_EQ(s->warnings.size(), 1u) << ::testing::PrintToString(s->warnings);
  EXPECT_NE(s->warnings[0].find("1 animation channel(s) move nodes that are not part of a carried skeleton: dropped"), std::string::npos)
      << s->warnings[0];
  // The hub turned 90 degrees about z turns the wheel and the cap about x = 2 (the cap's
  // (2, 2) -> (0, 0): 1 up and its own 1 up, turned to the left), the base stays.
  const TriangleMesh posed = test::Posed(*s, hub, {0, 0, 0.7071068, 0.7071068});
  ASSERT_EQ(posed.positions.size(), 9u);
  EXPECT_EQ(posed.positions[1], (Vec3{1, 0, 0}));
  const Vec3 w1 = posed.positions[3 + 1], c2 = posed.positions[6 + 2];
  EXPECT_NEAR(w1[0], 2.0f, 1e-5);
  EXPECT_NEAR(w1[1], 1.0f, 1e-5);
  EXPECT_NEAR(c2[0], 0.0f, 1e-5);
  EXPECT_NEAR(c2[1], 0.0f, 1e-5);
  // Keyframe times that go back (1, 0): the hub's track is dropped and named (the lamp's, with
  // no mesh below, is counted as before), and nothing moves the hub, so its meshes stay static
  // (no skin that nothing animates).
  const float back[2] = {1, 0};
  std::memcpy(&bin[36], back, 8);
  s = ImportBytes(MakeGlb(j.dump(), bin), "wheel.glb");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(s->skins.empty());
  for (const Primitive& p : s->primitives) EXPECT_EQ(p.skin, -1) << p.name;
  EXPECT_TRUE(s->animations.empty());
  ASSERT_FALSE(s->warnings.empty());
  EXPECT_NE(s->warnings.back().find("1 animation channel(s) with invalid keyframes dropped (first: animation 0 channel 0: keyframe times"),
            std::string::npos)
      << ::testing::PrintToString(s->warnings);
}

}  // namespace
}  // namespace lodsmith

// --- Formats read through assimp, in the lodsmith-assimp process ----------------------------

namespace lodsmith {
namespace {

using test::Assimp;

void ExpectSameMoments(const SurfaceMoments& a, const SurfaceMoments& b, double scale, const std::string& what) {
  EXPECT_NEAR(a.area * scale * scale, b.area, 1e-4 * b.area) << what;
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.centroid[k] * scale, b.centroid[k], 1e-4 * std::sqrt(b.area)) << what;
  if (a.uv_area > 0 || b.uv_area > 0) {
    for (int k = 0; k < 2; ++k) EXPECT_NEAR(a.uv[k], b.uv[k], 1e-4) << what;
  }
}

// The assimp formats give the surface of the same model in a format lodsmith reads itself: OFF
// against PLY (positions; the OFF has no UVs), FBX against OBJ (positions at the FBX's 100x scale, UVs the right way
// up, the four textures found beside the file and embedded), COLLADA with its TGA.
// assimp's COLLADA test of 64 boxes, each turned by its node's animation (no skin): every box is
// bound to its node, and all 192 channels are carried (they used to be dropped with a warning).
TEST(ImportAssimp, NodeAnimatedBoxesKeepTheirAnimation) {
  auto s = ImportScene(Assimp("Collada/anims_with_full_rotations_between_keys.DAE"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->primitives.size(), 64u);
  ASSERT_EQ(s->skins.size(), 1u);
  EXPECT_EQ(s->skins[0].joints.size(), 64u);
  std::set<Joints> joints;
  for (const Primitive& p : s->primitives) {
    ASSERT_EQ(p.skin, 0) << p.name;
    joints.insert(p.joints.at(0));
  }
  EXPECT_EQ(joints.size(), 64u);  // each box on its own node
  ASSERT_EQ(s->animations.size(), 1u);
  EXPECT_EQ(s->animations[0].tracks.size(), 192u);
  for (const std::string& w : s->warnings) EXPECT_EQ(w.find("dropped"), std::string::npos) << w;
  // At rest every box is where the file has it. The boxes' nodes are a chain (each box a child
  // of the one before): turning the last one's node moves that box only.
  std::set<int> parents;
  for (const Node& n : s->nodes) parents.insert(n.parent);
  int leaf = -1;
  for (size_t j = 0; j < s->skins[0].joints.size(); ++j)
    if (!parents.count(s->skins[0].joints[j])) leaf = int(j);
  ASSERT_GE(leaf, 0);
  const int node = s->skins[0].joints[size_t(leaf)];
  const TriangleMesh rest = test::Posed(*s, node, s->nodes.at(size_t(node)).rotation);
  const TriangleMesh turned = test::Posed(*s, node, {0.7071068, 0, 0, 0.7071068});
  size_t v = 0;
  for (const Primitive& p : s->primitives) {
    double moved = 0, off = 0;
    for (size_t i = 0; i < p.positions.size(); ++i, ++v)
      for (int k = 0; k < 3; ++k) {
        off = std::max(off, double(std::abs(rest.positions.at(v)[k] - p.positions[i][k])));
        moved = std::max(moved, double(std::abs(turned.positions.at(v)[k] - p.positions[i][k])));
      }
    EXPECT_LT(off, 1e-3) << p.name;
    if (p.joints[0][0] == leaf) EXPECT_GT(moved, 0.1) << p.name;
    else EXPECT_LT(moved, 1e-3) << p.name;
  }
}

TEST(ImportAssimp, OffFbxAndColladaGiveTheSurfaceOfTheirTwins) {
  auto off = ImportScene(Assimp("OFF/Wuson.off"));
  auto ply = ImportScene(Assimp("PLY/Wuson.ply"));
  ASSERT_TRUE(off.ok()) << off.status().ToString();
  ASSERT_TRUE(ply.ok());
  EXPECT_EQ(off->triangle_count(), 3732u);
  EXPECT_LT(off->primitives[0].positions.size(), 2200u);  // welded (the PLY has 3 per triangle)
  SurfaceMoments ply_moments = Moments(*ply);
  ply_moments.uv_area = 0;
  ExpectSameMoments(ply_moments, Moments(*off), 1.0, "Wuson.off");

  const std::filesystem::path dir = test::TempDir();
  std::filesystem::copy_file(Assimp("FBX/spider.fbx"), dir / "spider.fbx");
  const std::vector<std::string> jpgs = {"SpiderTex.jpg", "drkwood2.jpg", "engineflare1.jpg", "wal67ar_small.jpg"};
  for (const std::string& j : jpgs) std::filesystem::copy_file(Assimp("OBJ/" + j), dir / j);
  auto fbx = ImportScene(dir / "spider.fbx");
  auto obj = ImportScene(Assimp("OBJ/spider.obj"));
  ASSERT_TRUE(fbx.ok()) << fbx.status().ToString();
  ASSERT_TRUE(obj.ok());
  EXPECT_EQ(fbx->triangle_count(), obj->triangle_count());
  ExpectSameMoments(Moments(*obj), Moments(*fbx), 100.0, "spider.fbx");
  for (const std::string& w : fbx->warnings) EXPECT_EQ(w.find("texture"), std::string::npos) << w;
  ASSERT_EQ(fbx->images.size(), 4u);
  std::set<std::string> names;
  for (const Image& i : fbx->images) {
    names.insert(i.name);
    EXPECT_GT(i.width, 0u);
  }
  for (const Material& m : fbx->materials) EXPECT_GE(m.base_color.texture, 0) << m.name;
  // What the CLI uploads with it: exactly the four textures.
  auto side = ListSideFiles(dir / "spider.fbx", {});
  ASSERT_TRUE(side.ok()) << side.status().ToString();
  EXPECT_EQ(std::set<std::string>(side->begin(), side->end()), std::set<std::string>(jpgs.begin(), jpgs.end()));

  // In its own folder, without the textures (it names them by absolute Windows paths): the mesh
  // imports, each texture is dropped with a warning naming it.
  auto bare = ImportScene(Assimp("FBX/spider.fbx"));
  ASSERT_TRUE(bare.ok()) << bare.status().ToString();
  EXPECT_TRUE(bare->images.empty());
  for (const std::string& j : jpgs) {
    bool named = false;
    for (const std::string& w : bare->warnings) named |= w.find(j) != std::string::npos && w.find("dropped") != std::string::npos;
    EXPECT_TRUE(named) << j;
  }

  auto duck = ImportScene(Assimp("Collada/duck.dae"));
  ASSERT_TRUE(duck.ok()) << duck.status().ToString();
  EXPECT_EQ(duck->triangle_count(), 4212u);
  ASSERT_EQ(duck->images.size(), 1u);
  EXPECT_EQ(duck->images[0].width, 512u);
  ASSERT_FALSE(duck->primitives[0].uv0.empty());
  const SurfaceMoments dm = Moments(*duck);
  EXPECT_GT(dm.uv[0], 0.0);
  EXPECT_LT(dm.uv[0], 1.0);
}

// Assimp is not written for hostile input, so it runs in its own process: a reader that crashes,
// runs out of its memory or its time fails that file by name and nothing else; it reads no file
// outside the asset's folder.
TEST(ImportBad, AssimpReadersFailInTheirOwnProcess) {
  // assimp 5.2.5's DirectX reader crashes on this one (SIGSEGV).
  auto crash = ImportScene(Assimp("X/anim_test.x"));
  ASSERT_FALSE(crash.ok());
  EXPECT_NE(crash.status().message().find("anim_test.x: the converter (assimp) crashed on this file"), std::string::npos)
      << crash.status().message();
  auto after = ImportScene(Assimp("X/test.x"));
  ASSERT_TRUE(after.ok()) << after.status().ToString();
  EXPECT_EQ(after->triangle_count(), 12u);

  auto garbage = ImportBytes(Bytes(4096, 0x5a), "noise.fbx");
  ASSERT_FALSE(garbage.ok());
  EXPECT_NE(garbage.status().message().find("noise.fbx: assimp cannot read it"), std::string::npos)
      << garbage.status().message();

  // A 4.5 M-triangle OFF, over a memory limit and over a time limit.
  const std::filesystem::path dir = test::TempDir();
  {
    std::ofstream f(dir / "grid.off");
    const int n = 1500;
    f << "OFF\n" << n * n << " " << 2 * (n - 1) * (n - 1) << " 0\n";
    for (int i = 0; i < n * n; ++i) f << i % n << " " << i / n << " 0\n";
    for (int i = 0; i + 1 < n; ++i)
      for (int j = 0; j + 1 < n; ++j)
        f << "3 " << i * n + j << " " << i * n + j + 1 << " " << (i + 1) * n + j << "\n3 " << i * n + j + 1 << " "
          << (i + 1) * n + j + 1 << " " << (i + 1) * n + j << "\n";
  }
  if (!kAddressSanitizer) {  // (the sanitizer build's converter has no address-space limit)
    ImportOptions small;
    small.limits.max_converter_memory_bytes = 64 << 20;
    auto oom = ImportScene(dir / "grid.off", small);
    ASSERT_FALSE(oom.ok());
    EXPECT_NE(oom.status().message().find("ran out of its 64 MiB of memory"), std::string::npos) << oom.status().message();
  }
  ImportOptions quick;
  quick.limits.max_converter_seconds = 1;
  const auto start = std::chrono::steady_clock::now();
  auto slow = ImportScene(dir / "grid.off", quick);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_FALSE(slow.ok());
  EXPECT_EQ(slow.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(slow.status().message().find("than 1 s"), std::string::npos) << slow.status().message();
  EXPECT_LT(secs, 10.0);

  // Textures outside the asset's folder are never read: a relative path out of it, and an
  // absolute one, both dropped with a warning; an absolute Windows path whose file name (in
  // another case) is in the folder finds it there.
  const std::string dae = [] {
    std::ifstream f(Assimp("Collada/duck.dae"));
    return std::string(std::istreambuf_iterator<char>(f), {});
  }();
  const std::string ref = "./duckCM.tga";
  ASSERT_NE(dae.find(ref), std::string::npos);
  std::filesystem::create_directories(dir / "outside");
  std::filesystem::create_directories(dir / "asset");
  std::filesystem::copy_file(Assimp("Collada/duckCM.tga"), dir / "outside" / "duckCM.tga");
  auto with_ref = [&](const std::string& name, const std::string& to) {
    std::string text = dae;
    text.replace(text.find(ref), ref.size(), to);
    std::ofstream(dir / "asset" / name) << text;
    return ImportScene(dir / "asset" / name);
  };
  for (const std::string& to : {std::string("../outside/duckCM.tga"), (dir / "outside" / "duckCM.tga").string()}) {
    auto s = with_ref("escape.dae", to);
    ASSERT_TRUE(s.ok()) << to << ": " << s.status().ToString();
    EXPECT_TRUE(s->images.empty()) << to;
    bool named = false;
    for (const std::string& w : s->warnings) named |= w.find("duckCM.tga") != std::string::npos && w.find("dropped") != std::string::npos;
    EXPECT_TRUE(named) << to;
    auto side = ListSideFiles(dir / "asset" / "escape.dae", {});
    ASSERT_TRUE(side.ok());
    EXPECT_TRUE(side->empty()) << to;
  }
  std::filesystem::copy_file(Assimp("Collada/duckCM.tga"), dir / "asset" / "DuckCM.TGA");
  auto windows = with_ref("windows.dae", "C:\\Users\\artist\\textures\\duckcm.tga");
  ASSERT_TRUE(windows.ok()) << windows.status().ToString();
  ASSERT_EQ(windows->images.size(), 1u);
  EXPECT_EQ(windows->images[0].width, 512u);
  auto side = ListSideFiles(dir / "asset" / "windows.dae", {});
  ASSERT_TRUE(side.ok());
  EXPECT_EQ(*side, std::vector<std::string>{"DuckCM.TGA"});
}

// A static asset far from the world's origin (a scan in survey coordinates, a level chunk placed
// in its world) keeps its millimetres: its positions are taken relative to an origin the scene
// carries (Scene::origin) and the exporter writes back as the node's translation.
TEST(ImportFar, AStaticAssetFarFromTheOriginKeepsItsDetailInEveryFormat) {
  const std::array<double, 3> where = {4500000.25, 5600000.5, 120.0};
  // An octahedron with sub-millimetre offsets on its corners.
  const std::vector<std::array<double, 3>> local = {{1.0012345, 0.0004321, 0},   {-0.9987654, 0, 0.0002},
                                                    {0.0003, 1.0001234, 0},      {0, -1.0009876, 0.0001},
                                                    {0.0002, 0.0001, 1.0005678}, {0, 0.0003, -0.9994321}};
  const std::vector<std::array<uint32_t, 3>> tris = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4},
                                                     {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  auto world = [&](size_t i, int k) { return where[k] + local[i][k]; };
  // Every vertex of the scene (one primitive) is where the file put it, within 10 micrometres.
  auto expect_in_place = [&](const Scene& sc, const std::string& what) {
    ASSERT_EQ(sc.primitives.size(), 1u) << what;
    const Primitive& pr = sc.primitives[0];
    ASSERT_EQ(pr.triangle_count(), tris.size()) << what;
    for (size_t t = 0; t < tris.size(); ++t)
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 3; ++k)
          EXPECT_NEAR(sc.origin[k] + pr.positions[pr.indices[3 * t + c]][k], world(tris[t][c], k), 1e-5)
              << what << " triangle " << t << " corner " << c;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(sc.origin[k], where[k], 1.0) << what;  // the box's middle
  };
  auto text_file = [](const std::string& t) { return Bytes(t.begin(), t.end()); };
  char line[160];

  // glTF: the mesh near zero, the node placing it.
  Bytes bin;
  for (const auto& v : local)
    for (double x : v) {
      const float f = float(x);
      bin.insert(bin.end(), reinterpret_cast<const uint8_t*>(&f), reinterpret_cast<const uint8_t*>(&f) + 4);
    }
  for (const auto& t : tris)
    for (uint32_t i : t) bin.insert(bin.end(), reinterpret_cast<const uint8_t*>(&i), reinterpret_cast<const uint8_t*>(&i) + 4);
  const std::vector<double> true_min = {-0.9987654, -1.0009876, -0.9994321}, true_max = {1.0012345, 1.0001234, 1.0005678};
  auto gltf_claiming = [&](const std::array<double, 3>& at, const std::vector<double>& min, const std::vector<double>& max) {
    nlohmann::json j = {{"asset", {{"version", "2.0"}}}, {"scenes", {{{"nodes", {0}}}}}, {"nodes", {{{"mesh", 0}, {"translation", at}}}},
                        {"meshes", {{{"primitives", {{{"attributes", {{"POSITION", 0}}}, {"indices", 1}}}}}}},
                        {"accessors", {{{"bufferView", 0}, {"componentType", 5126}, {"count", 6}, {"type", "VEC3"},
                                        {"min", min}, {"max", max}},
                                       {{"bufferView", 1}, {"componentType", 5125}, {"count", 24}, {"type", "SCALAR"}}}},
                        {"bufferViews", {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 72}}, {{"buffer", 0}, {"byteOffset", 72}, {"byteLength", 96}}}},
                        {"buffers", {{{"byteLength", bin.size()}}}}};
    return MakeGlb(j.dump(), bin);
  };
  auto gltf = [&](const std::array<double, 3>& at) { return gltf_claiming(at, true_min, true_max); };
  auto g = ImportBytes(gltf(where), "far.glb");
  ASSERT_TRUE(g.ok()) << g.status().ToString();
  expect_in_place(*g, "glb");

  // OBJ, ASCII PLY, binary PLY of doubles and ASCII STL, in world coordinates.
  std::string obj;
  for (size_t i = 0; i < local.size(); ++i) {
    std::snprintf(line, sizeof line, "v %.7f %.7f %.7f\n", world(i, 0), world(i, 1), world(i, 2));
    obj += line;
  }
  for (const auto& t : tris) obj += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " + std::to_string(t[2] + 1) + "\n";
  auto o = ImportBytes(text_file(obj), "far.obj");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  expect_in_place(*o, "obj");

  std::string ply = "ply\nformat ascii 1.0\nelement vertex 6\nproperty double x\nproperty double y\nproperty double z\n"
                    "element face 8\nproperty list uchar int vertex_indices\nend_header\n";
  for (size_t i = 0; i < local.size(); ++i) {
    std::snprintf(line, sizeof line, "%.7f %.7f %.7f\n", world(i, 0), world(i, 1), world(i, 2));
    ply += line;
  }
  for (const auto& t : tris) ply += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + "\n";
  auto pa = ImportBytes(text_file(ply), "far.ply");
  ASSERT_TRUE(pa.ok()) << pa.status().ToString();
  expect_in_place(*pa, "ascii ply");

  std::string header = "ply\nformat binary_little_endian 1.0\nelement vertex 6\nproperty double x\nproperty double y\n"
                       "property double z\nelement face 8\nproperty list uchar int vertex_indices\nend_header\n";
  Bytes pb(header.begin(), header.end());
  for (size_t i = 0; i < local.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const double x = world(i, k);
      pb.insert(pb.end(), reinterpret_cast<const uint8_t*>(&x), reinterpret_cast<const uint8_t*>(&x) + 8);
    }
  for (const auto& t : tris) {
    pb.push_back(3);
    for (uint32_t i : t) pb.insert(pb.end(), reinterpret_cast<const uint8_t*>(&i), reinterpret_cast<const uint8_t*>(&i) + 4);
  }
  auto pbin = ImportBytes(pb, "far-binary.ply");
  ASSERT_TRUE(pbin.ok()) << pbin.status().ToString();
  expect_in_place(*pbin, "binary ply");

  std::string stl = "solid far\n";
  for (const auto& t : tris) {
    stl += "facet normal 0 0 0\nouter loop\n";
    for (uint32_t i : t) {
      std::snprintf(line, sizeof line, "vertex %.7f %.7f %.7f\n", world(i, 0), world(i, 1), world(i, 2));
      stl += line;
    }
    stl += "endloop\nendfacet\n";
  }
  stl += "endsolid far\n";
  auto st = ImportBytes(text_file(stl), "far.stl");
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  ASSERT_EQ(st->primitives.size(), 1u);
  {  // STL lists corners per triangle (welded later): compare them in order
    const Primitive& pr = st->primitives[0];
    for (size_t t = 0; t < tris.size(); ++t)
      for (int c = 0; c < 3; ++c)
        for (int k = 0; k < 3; ++k)
          EXPECT_NEAR(st->origin[k] + pr.positions[pr.indices[3 * t + c]][k], world(tris[t][c], k), 1e-5) << "stl";
  }

  // Near the origin nothing changes: no origin, the file's floats exactly; also where the
  // accessor's min/max lie and claim it is far.
  for (const bool lying : {false, true}) {
    auto near = lying ? ImportBytes(gltf_claiming({0, 0, 0}, {1e9, 1e9, 1e9}, {1e9 + 1, 1e9 + 1, 1e9 + 1}), "lying.glb")
                      : ImportBytes(gltf({0, 0, 0}), "near.glb");
    ASSERT_TRUE(near.ok()) << near.status().ToString();
    EXPECT_EQ(near->origin, (std::array<double, 3>{0, 0, 0})) << lying;
    for (size_t v = 0; v < local.size(); ++v)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(near->primitives[0].positions[v][k], float(local[v][k])) << lying;
  }
  // A far asset whose min/max claim it is at the world's origin (in the mesh's space: minus the
  // node's translation), or far elsewhere, is still kept in detail.
  for (const std::array<double, 3>& claim : {std::array<double, 3>{-where[0], -where[1], -where[2]}, std::array<double, 3>{-3e9, -3e9, -3e9}}) {
    auto lied = ImportBytes(gltf_claiming(where, {claim[0] - 1, claim[1] - 1, claim[2] - 1}, {claim[0] + 1, claim[1] + 1, claim[2] + 1}), "lied.glb");
    ASSERT_TRUE(lied.ok()) << lied.status().ToString();
    expect_in_place(*lied, "glb with lying min/max " + std::to_string(claim[0]));
  }

  // The export writes the origin as the node's translation, and the file reads back in place.
  ExportOptions plain;
  plain.draco = false;
  auto out = ExportGlb(*g, plain);
  ASSERT_TRUE(out.ok()) << out.status().ToString();
  const uint32_t json_length = uint32_t((*out)[12]) | uint32_t((*out)[13]) << 8 | uint32_t((*out)[14]) << 16 | uint32_t((*out)[15]) << 24;
  const nlohmann::json written = nlohmann::json::parse(std::string(out->begin() + 20, out->begin() + 20 + json_length));
  EXPECT_EQ(written["nodes"][0]["translation"].get<std::vector<double>>(), std::vector<double>(g->origin.begin(), g->origin.end()));
  auto back = ImportBytes(*out, "back.glb");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  expect_in_place(*back, "exported and read back");

  // A scene moved to another origin (a candidate to its original's, each far file having its
  // own) keeps every vertex in place.
  Scene moved = *o;
  const std::array<double, 3> other = {g->origin[0] + 0.75, g->origin[1] - 0.5, g->origin[2] + 0.25};
  MoveToOrigin(moved, other);
  EXPECT_EQ(moved.origin, other);
  expect_in_place(moved, "obj in another frame");
}

}  // namespace
}  // namespace lodsmith
