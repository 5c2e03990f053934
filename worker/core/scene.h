// The plain-data scene model every pipeline stage works on: a flattened list of indexed triangle
// primitives in world space (node transforms applied, instances expanded), plus the materials,
// textures, images and samplers the exporter needs to write them back, and for skinned
// primitives their skeletons (nodes, skins) and the animations that move them.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace lodsmith {

using Vec2 = std::array<float, 2>;
using Vec3 = std::array<float, 3>;
using Vec4 = std::array<float, 4>;

// A decoded image. `pixels` is 8-bit, row-major, top row first, `channels` interleaved (1..4).
// `encoded`/`mime_type` keep the original PNG/JPEG bytes so export can embed them unchanged.
struct Image {
  std::string name;
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint8_t> pixels;
  std::string mime_type;  // "image/png" or "image/jpeg" when `encoded` is set
  std::vector<uint8_t> encoded;
};

// glTF sampler values (the GL enums glTF uses); 0 = unset / implementation default.
struct Sampler {
  int mag_filter = 0;
  int min_filter = 0;
  int wrap_s = 10497;  // REPEAT
  int wrap_t = 10497;
  bool operator==(const Sampler&) const = default;
};

struct Texture {
  int image = -1;    // index into Scene::images
  int sampler = -1;  // index into Scene::samplers, -1 = default sampler
};

// A reference from a material to a texture. KHR_texture_transform is applied to the
// primitive's UV sets on import, so references here use untransformed UVs.
struct TextureRef {
  int texture = -1;  // index into Scene::textures, -1 = none
  float scale = 1.0f;  // normalTexture.scale or occlusionTexture.strength
  int uv_set = 0;      // 0: the primitive's uv0 (TEXCOORD_0), 1: its uv1 (TEXCOORD_1)
  bool operator==(const TextureRef&) const = default;
};

enum class AlphaMode { kOpaque, kMask, kBlend };

struct Material {
  std::string name;
  Vec4 base_color_factor = {1, 1, 1, 1};
  TextureRef base_color;
  float metallic_factor = 1.0f;
  float roughness_factor = 1.0f;
  TextureRef metallic_roughness;
  TextureRef normal;
  TextureRef occlusion;
  TextureRef emissive;
  Vec3 emissive_factor = {0, 0, 0};
  AlphaMode alpha_mode = AlphaMode::kOpaque;
  float alpha_cutoff = 0.5f;
  bool double_sided = false;
  // KHR_materials_* extensions (unlit, emissive strength, ior, clearcoat, sheen, specular,
  // transmission, volume, ...), carried into the LODs: the extension's name and its factors as a
  // JSON object's text, each field checked on import. In name order.
  std::vector<std::pair<std::string, std::string>> extensions;
  // Their textures (a clearcoat's normal map, a transmission map, ...): the extension, the
  // textureInfo's key in it, and the reference (`scale` is a normal texture's, 1 otherwise).
  struct ExtensionTexture {
    std::string extension, key;
    TextureRef ref;
    // A normal map (clearcoatNormalTexture): it has a scale and needs a tangent space.
    static bool IsNormalMap(std::string_view key) { return key.ends_with("NormalTexture"); }
    bool normal_map() const { return IsNormalMap(key); }
    bool operator==(const ExtensionTexture&) const = default;
  };
  std::vector<ExtensionTexture> extension_textures;
  bool operator==(const Material&) const = default;
};

// A node of the skeleton a skinned primitive moves with (a joint, or an ancestor of one), with
// its local transform: `matrix` when `has_matrix` (column-major), else translation, rotation
// (quaternion x, y, z, w) and scale. Parents come before their children.
struct Node {
  std::string name;
  int parent = -1;  // index into Scene::nodes, -1 = a root
  bool has_matrix = false;
  std::array<double, 16> matrix = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  std::array<double, 3> translation = {0, 0, 0};
  std::array<double, 4> rotation = {0, 0, 0, 1};
  std::array<double, 3> scale = {1, 1, 1};
};

// A glTF skin. `inverse_bind` (column-major, one per joint) maps the scene's world-space bind
// positions (Primitive::positions, node transforms applied) to each joint's space.
struct Skin {
  std::string name;
  std::vector<int> joints;  // indices into Scene::nodes, no repeats
  std::vector<std::array<float, 16>> inverse_bind;
  int skeleton = -1;  // the skeleton's root node, -1 = unset
};

// Keyframes of one animated node property (glTF animation sampler and channel in one):
// `times` strictly increasing seconds; `values` has `components` floats (3: translation or
// scale, 4: rotation, one per morph target: weights) per key, three times as many for cubic
// splines (in-tangent, value, out-tangent).
struct AnimationTrack {
  int node = -1;  // index into Scene::nodes; for kWeights, into Scene::morph_sets (the mesh instance's)
  enum class Path { kTranslation, kRotation, kScale, kWeights } path = Path::kTranslation;
  enum class Interpolation { kLinear, kStep, kCubicSpline } interpolation = Interpolation::kLinear;
  std::vector<float> times;
  std::vector<float> values;
};

struct Animation {
  std::string name;
  std::vector<AnimationTrack> tracks;
};

using Joints = std::array<uint16_t, 4>;

// One morph target (blend shape) of a primitive: per vertex, the displacement its weight scales
// and adds to the position (and to the normal, before renormalizing), in the scene's world space
// as the positions are. `normals` is empty or has one entry per vertex.
struct MorphTarget {
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;
};

// The morph targets of one glTF mesh instance, which its primitives share: the targets' names
// (mesh.extras.targetNames, which engines address blend shapes by) and default weights.
struct MorphSet {
  std::string name;
  std::vector<std::string> target_names;  // empty, or one per target
  std::vector<float> weights;             // one per target
};

// An indexed triangle list. Attribute arrays are either empty or have positions.size() entries.
struct Primitive {
  std::string name;  // "<mesh name>/<primitive index>" of the source
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;
  std::vector<Vec2> uv0;     // TEXCOORD_0, glTF convention (origin top-left)
  std::vector<Vec2> uv1;     // TEXCOORD_1: a second UV set (lightmaps, occlusion, detail maps)
  std::vector<Vec4> colors;  // COLOR_0 as linear RGBA
  // TANGENT (normal maps): xyz a unit vector perpendicular to the vertex's normal, w = +1 or -1
  // the bitangent's sign (bitangent = cross(normal, xyz) * w). Only with normals (glTF ignores
  // tangents without them).
  std::vector<Vec4> tangents;
  // Skinning (JOINTS_0 / WEIGHTS_0): with `skin` >= 0, four influences per vertex, indices into
  // that skin's joints, weights non-negative and summing to 1 (unused slots: joint 0, weight 0).
  int skin = -1;  // index into Scene::skins, -1 = a static primitive
  std::vector<Joints> joints;
  std::vector<Vec4> weights;
  // Morph targets: with `morph_set` >= 0, that set's number of targets, each with one delta per
  // vertex.
  int morph_set = -1;  // index into Scene::morph_sets, -1 = no morph targets
  std::vector<MorphTarget> targets;
  std::vector<uint32_t> indices;  // 3 per triangle
  int material = -1;              // index into Scene::materials, -1 = default material

  size_t triangle_count() const { return indices.size() / 3; }
  size_t vertex_count() const { return positions.size(); }
};

struct Box {
  Vec3 min = {0, 0, 0};
  Vec3 max = {0, 0, 0};
  bool empty() const { return min[0] > max[0]; }
  float diagonal() const;
  float max_extent() const;
};

struct Scene {
  std::vector<Primitive> primitives;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<Image> images;
  std::vector<Sampler> samplers;
  std::vector<Node> nodes;  // the skeletons of skinned primitives (empty for static scenes)
  std::vector<Skin> skins;
  std::vector<Animation> animations;  // of those nodes
  std::vector<MorphSet> morph_sets;
  std::vector<std::string> warnings;  // non-fatal import notes (skipped primitives, ...)
  // The world point the positions are relative to: the asset's world coordinates are origin +
  // positions. The importers set it (SceneOrigin) for a static asset far from the world's origin
  // compared with its size (a scan in survey coordinates, a level chunk placed in its world),
  // whose float positions would otherwise lose the detail; every scene made from this one
  // carries it, and the exporter writes it as the mesh nodes' translation. Zero otherwise.
  std::array<double, 3> origin = {0, 0, 0};

  size_t triangle_count() const;
  size_t vertex_count() const;
  Box bounds() const;  // empty box (min > max) when there are no vertices
};

// Box of a set of points; empty (min > max) when `points` is empty.
Box BoundsOf(const std::vector<Vec3>& points);

// The origin an importer gives a scene whose world-space bounds (in double) are [lo, hi]: their
// centre (rounded to a power-of-two step of about a sixteenth of the longest side) when the
// farthest coordinate is more than 256 times the box's longest side from zero
// (float positions there keep fewer than 16 of their 24 bits for the shape, less than Draco's
// default 14-bit quantization plus margin), else zero, so assets near the origin keep their
// coordinates exactly. Zero for an empty or non-finite box.
std::array<double, 3> SceneOrigin(const std::array<double, 3>& lo, const std::array<double, 3>& hi);
// SceneOrigin of a float box (zero when it is empty).
std::array<double, 3> SceneOrigin(const Box& box);
// SceneOrigin of the box of `count` points (x, y, z interleaved); points with a non-finite
// coordinate are left out (the importers refuse or drop them).
std::array<double, 3> SceneOriginOfPoints(const double* xyz, size_t count);

// Re-expresses `scene`'s positions relative to `origin` (in double, then rounded once), so two
// scenes imported separately (an original and a candidate) share one frame.
void MoveToOrigin(Scene& scene, const std::array<double, 3>& origin);

// A valid glTF tangent for unit normal n from a tangent direction t: t's xyz made perpendicular
// to n and unit (Gram-Schmidt), w its sign (+1 unless t[3] < 0). Where xyz has no part
// perpendicular to n (or is not finite), some unit vector perpendicular to n.
Vec4 OrthonormalTangent(const Vec3& n, const Vec4& t);

}  // namespace lodsmith
