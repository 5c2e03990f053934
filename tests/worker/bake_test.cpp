// Texture transfer steps 2-4: unwrap, pack and bake the colour grid onto a mesh.
#include "texture/bake.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "core/color.h"
#include "core/triangle_grid.h"
#include "io/import.h"
#include "pipeline/lod_methods.h"
#include "simplify/simplify.h"
#include "test_util.h"
#include "volume/remesh.h"

namespace lodsmith {
namespace {

// The UV at the point nearest to q of the triangles q projects into (barycentrics >= -1e-6),
// and that point's squared distance to q (infinity when q projects into none).
double NearestUv(const Primitive& p, const Vec3& q, Vec2* uv) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t t = 0; t < p.indices.size(); t += 3) {
    const Vec3 &a = p.positions[p.indices[t]], &b = p.positions[p.indices[t + 1]], &c = p.positions[p.indices[t + 2]];
    double e0[3], e1[3], e2[3];
    for (int k = 0; k < 3; ++k) e0[k] = b[k] - a[k], e1[k] = c[k] - a[k], e2[k] = q[k] - a[k];
    auto dot = [](const double* x, const double* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
    const double d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1), d20 = dot(e2, e0), d21 = dot(e2, e1);
    const double den = d00 * d11 - d01 * d01;
    if (!(den > 0)) continue;
    const double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den, u = 1 - v - w;
    if (u < -1e-6 || v < -1e-6 || w < -1e-6) continue;
    double off[3];
    for (int k = 0; k < 3; ++k) off[k] = a[k] + v * e0[k] + w * e1[k] - q[k];
    if (dot(off, off) >= best) continue;
    best = dot(off, off);
    const Vec2 &ua = p.uv0[p.indices[t]], &ub = p.uv0[p.indices[t + 1]], &uc = p.uv0[p.indices[t + 2]];
    *uv = {float(u * ua[0] + v * ub[0] + w * uc[0]), float(u * ua[1] + v * ub[1] + w * uc[1])};
  }
  return best;
}

// UV at a 3D point on the baked mesh (a triangle contains it).
bool UvAt(const Primitive& p, const Vec3& q, Vec2* uv) { return NearestUv(p, q, uv) <= 1e-10; }

// The baked colour (linear) at the centre of face `face` (axis face / 2, side face % 2) of the
// unit cube, read through the mesh's UVs; false when no triangle lies there.
bool ColourAtFaceCentre(const Scene& baked, int face, std::array<float, 4>* colour) {
  Vec3 q{0.5f, 0.5f, 0.5f};
  q[face / 2] = float(face % 2);
  Vec2 uv;
  if (!(NearestUv(baked.primitives[0], q, &uv) < 1e-6)) return false;
  Sampler clamp;
  clamp.wrap_s = clamp.wrap_t = 33071;
  *colour = SampleBaseColor(baked.images[0], clamp, uv[0], uv[1]);
  return true;
}

// The UV layout's facts, from the texels whose centres lie strictly inside some triangle: how
// many lie inside two (overlapping charts), how many of them the bake left at the background
// (alpha 0), and how many UVs fall outside [0, 1].
struct AtlasCheck {
  size_t overlapping = 0, background_inside = 0, uv_outside = 0, inside = 0;
};
AtlasCheck CheckAtlas(const Scene& baked) {
  AtlasCheck r;
  const Image& img = baked.images.at(0);
  const int W = img.width, H = img.height;
  std::vector<uint8_t> hits(size_t(W) * H, 0);
  for (const Primitive& p : baked.primitives) {
    for (const Vec2& uv : p.uv0)
      if (!(uv[0] >= 0 && uv[0] <= 1 && uv[1] >= 0 && uv[1] <= 1)) ++r.uv_outside;
    for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
      double x[3], y[3];
      for (int k = 0; k < 3; ++k) x[k] = p.uv0[p.indices[t + k]][0] * W, y[k] = p.uv0[p.indices[t + k]][1] * H;
      const double den = (x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0]);
      if (std::fabs(den) < 1e-12) continue;
      for (int py = std::max(0, int(std::min({y[0], y[1], y[2]}))); py <= std::min(H - 1, int(std::max({y[0], y[1], y[2]}))); ++py)
        for (int px = std::max(0, int(std::min({x[0], x[1], x[2]}))); px <= std::min(W - 1, int(std::max({x[0], x[1], x[2]}))); ++px) {
          const double cx = px + 0.5, cy = py + 0.5;
          const double w1 = ((cx - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (cy - y[0])) / den;
          const double w2 = ((x[1] - x[0]) * (cy - y[0]) - (cx - x[0]) * (y[1] - y[0])) / den;
          const double w0 = 1 - w1 - w2, m = 1e-6;
          if (w0 <= m || w1 <= m || w2 <= m) continue;
          uint8_t& h = hits[size_t(py) * W + px];
          if (h == 1) ++r.overlapping;
          if (h == 0) {
            ++r.inside;
            if (img.pixels[(size_t(py) * W + px) * 4 + 3] == 0) ++r.background_inside;
          }
          h = uint8_t(std::min(2, h + 1));
        }
    }
  }
  return r;
}

// What every unwrap must keep: no texel inside two triangles, every UV in [0, 1], no texel
// inside a triangle left at the background.
void ExpectOneToOne(const Scene& baked, const BakeStats& stats) {
  const AtlasCheck check = CheckAtlas(baked);
  EXPECT_EQ(check.overlapping, 0u) << stats.charts << " charts";
  EXPECT_EQ(check.uv_outside, 0u);
  EXPECT_EQ(check.background_inside, 0u);
}

// The two colours of the checker cubes below.
constexpr uint8_t kDark[3] = {30, 60, 150}, kLight[3] = {230, 200, 40};

// A unit cube (UVs 0..1 per face) textured with a `cells` x `cells` checkerboard of kDark and
// kLight squares `texels` texels wide, the same on every face.
Scene CheckerCube(int cells, int texels) {
  Image tex;
  tex.width = tex.height = cells * texels;
  tex.channels = 4;
  tex.pixels.resize(size_t(tex.width) * tex.height * 4);
  for (int y = 0; y < tex.height; ++y)
    for (int x = 0; x < tex.width; ++x) {
      const uint8_t* c = ((x / texels + y / texels) % 2) ? kDark : kLight;
      uint8_t* px = &tex.pixels[(size_t(y) * tex.width + x) * 4];
      std::copy(c, c + 3, px);
      px[3] = 255;
    }
  Primitive cube = test::FacetedCube([](Primitive& q, int, int i, int j) { q.uv0.push_back({float(i), float(j)}); });
  cube.material = 0;
  Scene source = test::SceneOf(cube);
  source.images.push_back(tex);
  source.samplers.push_back({});
  source.textures.push_back({0, 0});
  Material mat;
  mat.base_color.texture = 0;
  source.materials.push_back(mat);
  return source;
}

TEST(Bake, ACheckerboardCubeBakedOntoItselfAndOntoARemeshKeepsItsColours) {
  // A cube with a 3 x 3 checkerboard on every face, so every face centre lies in the middle of a
  // square.
  const Scene source = CheckerCube(3, 32);
  const Primitive& cube = source.primitives[0];
  const uint8_t* light = kLight;
  auto grid = BuildColorGrid(source);  // default 128^3
  ASSERT_TRUE(grid.ok()) << grid.status().message();

  Primitive bare;
  bare.positions = cube.positions;
  bare.indices = cube.indices;
  TriangleMesh cube_mesh;
  cube_mesh.positions = cube.positions;
  cube_mesh.indices = cube.indices;
  auto remesher = VoxelRemesher::Create(cube_mesh, 40);
  ASSERT_TRUE(remesher.ok());
  auto remeshed = remesher->Remesh(0, 0);
  ASSERT_TRUE(remeshed.ok());
  ASSERT_GT(remeshed->triangle_count(), 1000u);
  Primitive remesh;
  remesh.positions = remeshed->positions;
  remesh.indices = remeshed->indices;

  for (const Primitive* target : {&bare, &remesh}) {
    SCOPED_TRACE(target == &bare ? "onto itself" : "onto the remesh");
    BakeOptions bo;
    bo.texture_size = 512;
    BakeStats stats;
    auto baked = BakeTexture(test::SceneOf(*target), *grid, bo, &stats);
    ASSERT_TRUE(baked.ok()) << baked.status().message();
    const Image& img = baked->images[0];
    EXPECT_EQ(img.width, 512);
    EXPECT_EQ(stats.width, img.width);
    EXPECT_EQ(stats.height, img.height);
    const AtlasCheck check = CheckAtlas(*baked);
    EXPECT_EQ(check.uv_outside, 0u);
    EXPECT_EQ(check.overlapping, 0u);
    EXPECT_EQ(check.background_inside, 0u) << "of " << check.inside << " texels inside charts";
    EXPECT_GE(stats.atlas_use, 0.7) << stats.charts << " charts";
    std::printf("checker cube %s: %zu charts, atlas %dx%d, use %.3f\n", target == &bare ? "self" : "remesh", stats.charts,
                stats.width, stats.height, stats.atlas_use);
    for (int face = 0; face < 6; ++face) {
      std::array<float, 4> c;
      ASSERT_TRUE(ColourAtFaceCentre(*baked, face, &c)) << "face " << face;  // the remesh's faces are flat
      // The original's colour there: the centre square of a 3 x 3 board is light.
      for (int k = 0; k < 3; ++k)
        EXPECT_NEAR(LinearToSrgb(c[k]) * 255, light[k], 2.0) << "face " << face << " channel " << k;
    }
  }
}

TEST(Bake, ColoursAreReadOffTheSurfaceFinerThanTheColourGrid) {
  // A unit cube whose faces carry a 64 x 64 checkerboard (cells of 1/64: under two voxels of the
  // default 128^3 colour grid), baked onto itself at 1024^2 (several texels a cell). Read off the
  // surface, every cell centre keeps its colour; from the grid alone (METHOD step 6 as written)
  // they blur toward the two colours' mean. A triangle far from the cube (past the reach) takes
  // the grid's colour either way.
  const Scene source = CheckerCube(64, 2);
  const Primitive& cube = source.primitives[0];
  const uint8_t *dark = kDark, *light = kLight;
  auto grid = BuildColorGrid(source);
  auto surface = SurfaceSource::Build(source);
  ASSERT_TRUE(grid.ok() && surface.ok());
  Primitive target;
  target.positions = cube.positions;
  target.indices = cube.indices;
  const uint32_t far = uint32_t(target.positions.size());  // 0.5 past the +x face, facing +x
  target.positions.insert(target.positions.end(), {Vec3{1.5f, 0.4f, 0.4f}, Vec3{1.5f, 0.6f, 0.4f}, Vec3{1.5f, 0.5f, 0.6f}});
  target.indices.insert(target.indices.end(), {far, far + 1, far + 2});
  BakeOptions bo;
  bo.texture_size = 1024;
  bo.normal_map = false;
  auto from_surface = BakeTexture(test::SceneOf(target), *grid, bo, nullptr, surface->get());
  bo.surface_colors = false;
  auto from_grid = BakeTexture(test::SceneOf(target), *grid, bo, nullptr, surface->get());
  ASSERT_TRUE(from_surface.ok() && from_grid.ok());
  EXPECT_EQ(from_surface->images.size(), 1u);  // no normal map asked for
  Sampler clamp;
  clamp.wrap_s = clamp.wrap_t = 33071;
  auto baked_at = [&](const Scene& baked, const Vec3& q) {
    Vec2 uv;
    EXPECT_LT(NearestUv(baked.primitives[0], q, &uv), 1e-6);
    const auto c = SampleBaseColor(baked.images[0], clamp, uv[0], uv[1]);
    return std::array<double, 3>{LinearToSrgb(c[0]) * 255.0, LinearToSrgb(c[1]) * 255.0, LinearToSrgb(c[2]) * 255.0};
  };
  double surface_error = 0, grid_error = 0;
  int count = 0;
  for (int face = 0; face < 6; ++face)
    for (int ci = 3; ci < 64; ci += 7)
      for (int cj = 5; cj < 64; cj += 9) {
        const int axis = face / 2, ua = (axis + 1) % 3, va = (axis + 2) % 3;
        Vec3 q{};
        q[axis] = float(face % 2), q[ua] = (ci + 0.5f) / 64, q[va] = (cj + 0.5f) / 64;
        // The texture's cell there: u = q[ua], v = q[va], 2-texel cells of a 128 texture.
        const uint8_t* want = ((ci + cj) % 2) ? dark : light;
        const auto s = baked_at(*from_surface, q), g = baked_at(*from_grid, q);
        for (int k = 0; k < 3; ++k) surface_error += std::abs(s[k] - want[k]), grid_error += std::abs(g[k] - want[k]);
        ++count;
      }
  surface_error /= 3.0 * count, grid_error /= 3.0 * count;
  std::printf("64 x 64 checker cube baked onto itself: mean error %.2f of 255 read off the surface, %.2f from the grid\n", surface_error,
              grid_error);
  EXPECT_LT(surface_error, 2.0);
  EXPECT_GT(grid_error, 10 * surface_error);
  const Vec3 centre{1.5f, 0.5f, 0.4667f};
  const auto want = grid->Sample(centre);
  for (const Scene* baked : {&*from_surface, &*from_grid}) {
    const auto c = baked_at(*baked, centre);
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c[k], LinearToSrgb(want[k]) * 255, 2.0) << k;
  }
}

TEST(Bake, TheBakedMeshKeepsItsNormalsOrGetsSmoothOnesWithCreases) {
  // A sphere with its exact normals keeps them bit for bit (vertices split on chart borders get
  // copies); generated normals would differ in the last bits.
  Primitive sphere = PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 16, 32), "sphere");
  for (const Vec3& q : sphere.positions) {
    const float len = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    sphere.normals.push_back({q[0] / len, q[1] / len, q[2] / len});
  }
  auto grid = BuildColorGrid(test::SceneOf(sphere));
  ASSERT_TRUE(grid.ok()) << grid.status().message();
  BakeOptions bo;
  bo.texture_size = 256;
  auto kept = BakeTexture(test::SceneOf(sphere), *grid, bo);
  ASSERT_TRUE(kept.ok()) << kept.status().message();
  const Primitive& kp = kept->primitives[0];
  ASSERT_EQ(kp.normals.size(), kp.positions.size());
  std::map<Vec3, Vec3> normal_at;
  for (size_t v = 0; v < sphere.positions.size(); ++v) normal_at[sphere.positions[v]] = sphere.normals[v];
  for (size_t v = 0; v < kp.positions.size(); ++v) EXPECT_EQ(kp.normals[v], normal_at.at(kp.positions[v])) << v;
  // Without normals (a remesh, another tool's LOD) the bake makes them: a box is split at its
  // 90-degree edges, each corner copy with its face's normal, not shaded flat by the viewer nor
  // smoothed round.
  const Primitive box = test::BoxPrimitive({0, 0, 0}, {1, 2, 3});
  auto box_grid = BuildColorGrid(test::SceneOf(box));
  ASSERT_TRUE(box_grid.ok());
  auto made = BakeTexture(test::SceneOf(box), *box_grid, bo);
  ASSERT_TRUE(made.ok()) << made.status().message();
  const Primitive& mp = made->primitives[0];
  ASSERT_EQ(mp.normals.size(), mp.positions.size());
  EXPECT_GE(mp.positions.size(), 24u);
  for (size_t t = 0; t < mp.indices.size(); t += 3) {
    const Vec3 &a = mp.positions[mp.indices[t]], &b = mp.positions[mp.indices[t + 1]], &c = mp.positions[mp.indices[t + 2]];
    const double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double face[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
    const double len = std::sqrt(face[0] * face[0] + face[1] * face[1] + face[2] * face[2]);
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 3; ++j) EXPECT_NEAR(mp.normals[mp.indices[t + k]][j], face[j] / len, 1e-6) << "triangle " << t / 3;
  }
}

using D3 = std::array<double, 3>;
D3 Unit(D3 a) {
  const double l = std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
  for (double& x : a) x /= l;
  return a;
}
double AngleDegrees(const D3& a, const D3& b) {
  const double c = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  return std::acos(std::clamp(c, -1.0, 1.0)) * 180 / M_PI;
}

// What a glTF renderer shows at barycentric `w` of the baked mesh's triangle starting at index
// `t`: the normal map's texel under the point (nearest) in the frame it interpolates (T, B =
// cross(N, T) * w, N; each normalized); or, with `use_map` false, the interpolated NORMAL alone.
// `at` gets the point.
D3 ShownNormal(const Scene& baked, size_t t, const double w[3], bool use_map, D3* at = nullptr) {
  const Primitive& p = baked.primitives.at(0);
  const Image& map = baked.images.at(size_t(baked.textures.at(size_t(baked.materials.at(0).normal.texture)).image));
  auto cross = [](const D3& a, const D3& b) { return D3{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]}; };
  D3 q{0, 0, 0}, n{0, 0, 0}, tg{0, 0, 0}, b{0, 0, 0};
  double u = 0, v = 0;
  for (int c = 0; c < 3; ++c) {
    const uint32_t id = p.indices[t + c];
    const D3 nv{p.normals[id][0], p.normals[id][1], p.normals[id][2]}, tv{p.tangents[id][0], p.tangents[id][1], p.tangents[id][2]};
    const D3 bv = cross(nv, tv);
    for (int k = 0; k < 3; ++k) {
      q[k] += w[c] * p.positions[id][k];
      n[k] += w[c] * nv[k];
      tg[k] += w[c] * tv[k];
      b[k] += w[c] * bv[k] * p.tangents[id][3];
    }
    u += w[c] * p.uv0[id][0], v += w[c] * p.uv0[id][1];
  }
  if (at) *at = q;
  n = Unit(n), tg = Unit(tg), b = Unit(b);
  if (!use_map) return n;
  const int x = std::clamp(int(u * map.width), 0, map.width - 1), y = std::clamp(int(v * map.height), 0, map.height - 1);
  const uint8_t* px = &map.pixels[(size_t(y) * map.width + x) * map.channels];
  const double m[3] = {px[0] / 255.0 * 2 - 1, px[1] / 255.0 * 2 - 1, px[2] / 255.0 * 2 - 1};
  D3 shown;
  for (int k = 0; k < 3; ++k) shown[k] = tg[k] * m[0] + b[k] * m[1] + n[k] * m[2];
  return Unit(shown);
}

// ShownNormal at a lattice of 15 points inside each of the baked mesh's triangles, against
// `truth(point)`. Mean and largest angle in degrees.
template <typename Truth>
std::pair<double, double> ShadingError(const Scene& baked, bool use_map, Truth&& truth) {
  const Primitive& p = baked.primitives.at(0);
  double sum = 0, worst = 0;
  size_t count = 0;
  for (size_t t = 0; t + 2 < p.indices.size(); t += 3) {
    for (int i = 1; i <= 4; ++i)
      for (int j = 1; i + j <= 5; ++j) {
        const double w[3] = {1 - (i + j) / 6.0, i / 6.0, j / 6.0};
        D3 q;
        const D3 shown = ShownNormal(baked, t, w, use_map, &q);
        const double angle = AngleDegrees(shown, Unit(truth(q)));
        sum += angle, worst = std::max(worst, angle);
        ++count;
      }
  }
  return {sum / double(std::max<size_t>(count, 1)), worst};
}

// What a viewer sees, independent of how the bake picks its source points: orthographic views
// from the 6 axis and 8 diagonal directions, 96 x 96 rays each over the original's bounding
// sphere; where a ray meets both meshes, the angle between the original's interpolated NORMAL
// at its first surface and the normal the baked mesh shows at its own. Mean in degrees.
double ViewShadingError(const Primitive& original, const Scene& baked, bool use_map) {
  const Primitive& lod = baked.primitives.at(0);
  const TriangleMesh om{original.positions, original.indices}, lm{lod.positions, lod.indices};
  const TriangleGrid og(om), lg(lm);
  const Box box = BoundsOf(original.positions);
  D3 c;
  for (int k = 0; k < 3; ++k) c[k] = 0.5 * (double(box.min[k]) + box.max[k]);
  const double r = 0.5 * box.diagonal();
  double sum = 0;
  size_t count = 0;
  for (int view = 0; view < 14; ++view) {
    D3 d{0, 0, 0};
    if (view < 6) d[view / 2] = view % 2 ? -1 : 1;
    else d = Unit({view & 1 ? 1.0 : -1.0, view & 2 ? 1.0 : -1.0, view & 4 ? 1.0 : -1.0});
    const D3 a = std::abs(d[0]) < 0.9 ? D3{1, 0, 0} : D3{0, 1, 0};
    const D3 right = Unit({d[1] * a[2] - d[2] * a[1], d[2] * a[0] - d[0] * a[2], d[0] * a[1] - d[1] * a[0]});
    const D3 up = {d[1] * right[2] - d[2] * right[1], d[2] * right[0] - d[0] * right[2], d[0] * right[1] - d[1] * right[0]};
    const D3 toward = {-d[0], -d[1], -d[2]};  // from the scene to the camera
    for (int y = 0; y < 96; ++y)
      for (int x = 0; x < 96; ++x) {
        const double sx = r * ((x + 0.5) / 48 - 1), sy = r * ((y + 0.5) / 48 - 1);
        D3 eye;
        for (int k = 0; k < 3; ++k) eye[k] = c[k] + sx * right[k] + sy * up[k] + 2 * r * toward[k];
        // The first surface along the view: the crossing nearest the eye among surfaces facing it.
        const TriangleGrid::Hit oh = og.Along(eye, toward, 4 * r), lh = lg.Along(eye, toward, 4 * r);
        if (oh.triangle == UINT32_MAX || lh.triangle == UINT32_MAX) continue;
        D3 want{0, 0, 0};
        for (int v = 0; v < 3; ++v)
          for (int k = 0; k < 3; ++k) want[k] += oh.bary[v] * original.normals[original.indices[3 * oh.triangle + v]][k];
        const double w[3] = {lh.bary[0], lh.bary[1], lh.bary[2]};
        sum += AngleDegrees(ShownNormal(baked, 3 * size_t(lh.triangle), w, use_map), Unit(want));
        ++count;
      }
  }
  return sum / double(std::max<size_t>(count, 1));
}

TEST(Bake, ANormalMapGivesALowPolyMeshItsOriginalsShading) {
  // A corrugated sheet, z = A sin(2 pi x / L) (L a quarter of its width, slopes up to 27 degrees),
  // baked onto a flat square of two triangles: the square's own normal is +z everywhere, the
  // map must bring back the ridges' normals (-h'(x), 0, 1).
  const double A = 0.02, L = 0.25;
  Primitive sheet = test::FlatGrid(200);
  for (Vec3& q : sheet.positions) q[2] = float(A * std::sin(2 * M_PI * q[0] / L));
  for (const Vec3& q : sheet.positions)
    sheet.normals.push_back({float(-A * 2 * M_PI / L * std::cos(2 * M_PI * q[0] / L)), 0, 1});
  for (Vec3& n : sheet.normals) {
    const float l = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    for (float& x : n) x /= l;
  }
  const Scene original = test::SceneOf(sheet);
  auto colors = BuildColorGrid(original);
  auto normals = SurfaceSource::Build(original);
  ASSERT_TRUE(colors.ok() && normals.ok());
  const Primitive square = test::FlatGrid(1);
  BakeOptions bo;
  bo.texture_size = 256;
  auto baked = BakeTexture(test::SceneOf(square), *colors, bo, nullptr, normals->get());
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  ASSERT_EQ(baked->images.size(), 2u);
  ASSERT_EQ(baked->materials[0].normal.texture, 1);
  const Primitive& bp = baked->primitives[0];
  ASSERT_EQ(bp.tangents.size(), bp.positions.size());
  auto truth = [&](const std::array<double, 3>& q) {
    return std::array<double, 3>{-A * 2 * M_PI / L * std::cos(2 * M_PI * q[0] / L), 0, 1};
  };
  const auto [flat_mean, flat_worst] = ShadingError(*baked, false, truth);
  const auto [mapped_mean, mapped_worst] = ShadingError(*baked, true, truth);
  std::printf("corrugated sheet on a square: shading error mean %.2f max %.2f deg without the map, %.2f / %.2f with it\n", flat_mean,
              flat_worst, mapped_mean, mapped_worst);
  EXPECT_GT(flat_mean, 15.0);
  EXPECT_LT(mapped_mean, 1.0);  // texels and 8 bits: a ridge period is 64 texels
  EXPECT_LT(mapped_worst, 2.0);
  // Read at the nearest point instead of along the square's normal, a point on a slope takes the
  // normal of a point to its side, nearer the ridge: ridges spread and valleys shrink.
  SurfaceSourceOptions nearest_only;
  nearest_only.along_normal = false;
  auto nearest_normals = SurfaceSource::Build(original, nearest_only);
  ASSERT_TRUE(nearest_normals.ok());
  auto baked_nearest = BakeTexture(test::SceneOf(square), *colors, bo, nullptr, nearest_normals->get());
  ASSERT_TRUE(baked_nearest.ok());
  const auto [nearest_mean, nearest_worst] = ShadingError(*baked_nearest, true, truth);
  std::printf("  read at the nearest point instead: %.2f / %.2f\n", nearest_mean, nearest_worst);
  EXPECT_LT(mapped_mean, 0.5 * nearest_mean);

  // A sphere's coarse LOD (a UV sphere of 8 x 16, smooth normals made by the bake): many charts,
  // turned and mirrored by the packer, every one must shade radially.
  Primitive fine = PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 64, 128), "fine");
  for (const Vec3& q : fine.positions) {
    const float l = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    fine.normals.push_back({q[0] / l, q[1] / l, q[2] / l});
  }
  const Scene fine_scene = test::SceneOf(fine);
  auto sphere_colors = BuildColorGrid(fine_scene);
  auto sphere_normals = SurfaceSource::Build(fine_scene);
  ASSERT_TRUE(sphere_colors.ok() && sphere_normals.ok());
  BakeStats stats;
  auto coarse = BakeTexture(test::SceneOf(PrimitiveFromMesh(test::Sphere({0, 0, 0}, 1, 8, 16), "coarse")), *sphere_colors, bo, &stats,
                            sphere_normals->get());
  ASSERT_TRUE(coarse.ok()) << coarse.status().message();
  auto radial = [](const std::array<double, 3>& q) { return q; };
  const auto [smooth_mean, smooth_worst] = ShadingError(*coarse, false, radial);
  const auto [sphere_mean, sphere_worst] = ShadingError(*coarse, true, radial);
  std::printf("sphere 8 x 16 (%zu charts): shading error mean %.2f max %.2f deg from its normals, %.2f / %.2f with the map\n",
              stats.charts, smooth_mean, smooth_worst, sphere_mean, sphere_worst);
  // (8-bit texels are about half a degree apart.)
  EXPECT_GT(stats.charts, 1u);
  EXPECT_LT(sphere_mean, 0.5 * smooth_mean);
  EXPECT_LT(sphere_worst, 1.0);
  // Every tangent is unit, perpendicular to its normal, with w = +-1, and follows glTF's
  // convention for normal textures (+x right, +y up the image): xyz along increasing u, and the
  // bitangent cross(normal, xyz) * w against increasing v (glTF's v runs down), on every chart
  // however the packer turned or mirrored it, so the map reads right in a tool that shows it or
  // re-derives the frame.
  const Primitive& cp = coarse->primitives[0];
  for (size_t v = 0; v < cp.tangents.size(); ++v) {
    const Vec4& t = cp.tangents[v];
    const Vec3& n = cp.normals[v];
    EXPECT_NEAR(t[0] * t[0] + t[1] * t[1] + t[2] * t[2], 1.0, 1e-5);
    EXPECT_NEAR(t[0] * n[0] + t[1] * n[1] + t[2] * n[2], 0.0, 1e-5);
    EXPECT_EQ(std::fabs(t[3]), 1.0f);
  }
  int mirrored = 0;
  for (size_t t = 0; t + 2 < cp.indices.size(); t += 3) {
    const uint32_t i0 = cp.indices[t], i1 = cp.indices[t + 1], i2 = cp.indices[t + 2];
    double e1[3], e2[3];
    for (int k = 0; k < 3; ++k) e1[k] = cp.positions[i1][k] - cp.positions[i0][k], e2[k] = cp.positions[i2][k] - cp.positions[i0][k];
    const double s1 = cp.uv0[i1][0] - cp.uv0[i0][0], s2 = cp.uv0[i2][0] - cp.uv0[i0][0];
    const double t1 = cp.uv0[i1][1] - cp.uv0[i0][1], t2 = cp.uv0[i2][1] - cp.uv0[i0][1];
    const double det = s1 * t2 - s2 * t1;
    if (std::fabs(det) < 1e-12) continue;
    double du[3], dv[3];
    for (int k = 0; k < 3; ++k) du[k] = (t2 * e1[k] - t1 * e2[k]) / det, dv[k] = (s1 * e2[k] - s2 * e1[k]) / det;
    const Vec4& tg = cp.tangents[i0];
    const Vec3& n = cp.normals[i0];
    const double b[3] = {(n[1] * tg[2] - n[2] * tg[1]) * tg[3], (n[2] * tg[0] - n[0] * tg[2]) * tg[3], (n[0] * tg[1] - n[1] * tg[0]) * tg[3]};
    EXPECT_GT(tg[0] * du[0] + tg[1] * du[1] + tg[2] * du[2], 0) << "triangle " << t / 3;
    EXPECT_LT(b[0] * dv[0] + b[1] * dv[1] + b[2] * dv[2], 0) << "triangle " << t / 3;
    mirrored += tg[3] < 0;
  }
  std::printf("%d of %zu triangles on mirrored charts\n", mirrored, cp.indices.size() / 3);
}

TEST(Bake, TheOriginalsOwnNormalMapIsPartOfItsShading) {
  // A flat sheet (+z) whose normal texture holds one tangent-space normal, (0, 0.5, 0.87): half
  // way up the image. Its UVs put the image's up along +y (v = 1 - y), once with TANGENT given
  // and mirrored (u = 1 - x) without TANGENT, where the frame is the one a renderer derives (its
  // handedness from dP/dv), and mirrored with TANGENT (-x, w = -1). Each way the sheet shows
  // (0, 0.5, 0.87) in world space, and a plain square baked from it must show the same.
  for (int variant = 0; variant < 3; ++variant) {
    const bool mirrored = variant > 0, tangents = variant != 1;
    SCOPED_TRACE(variant == 0 ? "TANGENT given" : variant == 1 ? "mirrored, derived frame" : "mirrored, TANGENT given");
    Primitive sheet = test::FlatGrid(8);
    for (const Vec3& q : sheet.positions) {
      sheet.normals.push_back({0, 0, 1});
      sheet.uv0.push_back({mirrored ? 1 - q[0] : q[0], 1 - q[1]});
      if (tangents) sheet.tangents.push_back(mirrored ? Vec4{-1, 0, 0, -1} : Vec4{1, 0, 0, 1});
    }
    sheet.material = 0;
    Scene original = test::SceneOf(sheet);
    Image map;
    map.width = map.height = 4;
    map.channels = 3;
    for (int i = 0; i < 16; ++i) map.pixels.insert(map.pixels.end(), {128, 191, 238});  // (0, 0.5, 0.87) encoded
    original.images.push_back(map);
    original.textures.push_back({0, -1});
    Material m;
    m.normal.texture = 0;
    original.materials.push_back(m);
    auto colors = BuildColorGrid(original);
    auto normals = SurfaceSource::Build(original);
    ASSERT_TRUE(colors.ok() && normals.ok());
    BakeOptions bo;
    bo.texture_size = 64;
    auto baked = BakeTexture(test::SceneOf(test::FlatGrid(2)), *colors, bo, nullptr, normals->get());
    ASSERT_TRUE(baked.ok()) << baked.status().message();
    const std::array<double, 3> want{0, 191 / 127.5 - 1, 238 / 127.5 - 1};
    const auto [mean, worst] = ShadingError(*baked, true, [&](const std::array<double, 3>&) { return want; });
    EXPECT_LT(worst, 1.5) << "mean " << mean;
  }
}

TEST(Bake, ANormalMapBringsARealLodsShadingCloserToItsOriginal) {
  // jaiqua (4,130 triangles, smooth normals) simplified to 10% and baked: at points of the LOD,
  // the normal a renderer shows against the original's interpolated normal at its nearest point;
  // and as views of both see them.
  auto jaiqua = ImportScene(test::Data("ogre/jaiqua.obj"));
  ASSERT_TRUE(jaiqua.ok());
  const Primitive& original = jaiqua->primitives.at(0);
  ASSERT_EQ(original.normals.size(), original.positions.size());
  MethodOptions mo;
  auto run = RunMethod(*jaiqua, {413}, mo);
  ASSERT_TRUE(run.ok()) << run.status().message();
  const Scene lod = LodScene(*jaiqua, run->lods[0], run->textured);
  auto colors = BuildColorGrid(*jaiqua);
  auto normals = SurfaceSource::Build(*jaiqua);
  ASSERT_TRUE(colors.ok() && normals.ok());
  BakeOptions bo;
  bo.texture_size = 512;
  auto baked = BakeTexture(lod, *colors, bo, nullptr, normals->get());
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  const TriangleMesh original_mesh{original.positions, original.indices};
  const TriangleGrid nearest(original_mesh);
  auto truth = [&](const std::array<double, 3>& q) {
    const TriangleGrid::Hit hit = nearest.Nearest(q);
    std::array<double, 3> n{0, 0, 0};
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) n[k] += hit.bary[c] * original.normals[original.indices[3 * hit.triangle + c]][k];
    return n;
  };
  const auto [plain_mean, plain_worst] = ShadingError(*baked, false, truth);
  const auto [mapped_mean, mapped_worst] = ShadingError(*baked, true, truth);
  std::printf("jaiqua at 10%% (%zu triangles): shading error mean %.2f deg (max %.1f) from its normals, %.2f (max %.1f) with the map\n",
              baked->triangle_count(), plain_mean, plain_worst, mapped_mean, mapped_worst);
  EXPECT_LT(mapped_mean, 0.35 * plain_mean);
  SurfaceSourceOptions nearest_only;
  nearest_only.along_normal = false;
  auto nearest_normals = SurfaceSource::Build(*jaiqua, nearest_only);
  ASSERT_TRUE(nearest_normals.ok());
  auto baked_nearest = BakeTexture(lod, *colors, bo, nullptr, nearest_normals->get());
  ASSERT_TRUE(baked_nearest.ok());
  const double view_plain = ViewShadingError(original, *baked, false), view_ray = ViewShadingError(original, *baked, true),
               view_nearest = ViewShadingError(original, *baked_nearest, true);
  std::printf("jaiqua at 10%%, as 14 views see it: %.2f deg from its normals, %.2f with the map (rays), %.2f (nearest points)\n",
              view_plain, view_ray, view_nearest);
  // As the views see it, the rays are no worse than the nearest points here (what is left is
  // mostly where the LOD's surface is off the original's: a view ray meets a different point).
  EXPECT_LT(view_ray, 0.5 * view_plain);
  EXPECT_LT(view_ray, 1.05 * view_nearest);

  // And a voxel LOD of it (grid 128, closed by a voxel, at 10%): a new surface, off the
  // original's by up to a voxel or two everywhere.
  MethodOptions vo;
  vo.method = LodMethod::kVoxel;
  vo.voxel_grid = 128;
  vo.close = 1;
  auto voxel = RunMethod(*jaiqua, {413}, vo);
  ASSERT_TRUE(voxel.ok()) << voxel.status().message();
  const Scene voxel_lod = LodScene(*jaiqua, voxel->lods[0], voxel->textured);
  auto voxel_ray = BakeTexture(voxel_lod, *colors, bo, nullptr, normals->get());
  auto voxel_nearest = BakeTexture(voxel_lod, *colors, bo, nullptr, nearest_normals->get());
  ASSERT_TRUE(voxel_ray.ok() && voxel_nearest.ok());
  const double vplain = ViewShadingError(original, *voxel_ray, false), vray = ViewShadingError(original, *voxel_ray, true),
               vnearest = ViewShadingError(original, *voxel_nearest, true);
  std::printf("its voxel LOD (%zu triangles), as the views see it: %.2f deg from its normals, %.2f with the map (rays), %.2f (nearest points)\n",
              voxel_ray->triangle_count(), vplain, vray, vnearest);
  EXPECT_LT(vray, 0.6 * vplain);
  EXPECT_LT(vray, 1.05 * vnearest);
}

TEST(Bake, RealTexturedAssetsBakeAfter50And10PercentSimplification) {
  // Every textured asset the tests have: the OGRE models, the assimp OBJ with map_Kd, BoxTextured.
  const std::vector<std::string> assets = {test::Data("ogre/jaiqua.obj"), test::Data("ogre/fish.obj"),
                                           test::Data("ogre/penguin.obj"), test::Assimp("OBJ/spider.obj"),
                                           test::Assimp("glTF2/BoxTextured-glTF-Binary/BoxTextured.glb")};
  for (const std::string& path : assets) {
    auto original = ImportScene(path);
    ASSERT_TRUE(original.ok()) << path << ": " << original.status().message();
    auto grid = BuildColorGrid(*original);
    ASSERT_TRUE(grid.ok());
    const size_t tris = original->triangle_count();
    auto lods = Simplify(original->primitives, TargetsFromRatios(tris, {0.5, 0.1}));
    ASSERT_TRUE(lods.ok()) << lods.status().message();
    for (const Lod& lod : *lods) {
      SCOPED_TRACE(path + " at " + std::to_string(lod.triangles) + " triangles");
      BakeStats stats;
      auto baked = BakeTexture(LodScene(*original, lod, false), *grid, {}, &stats);
      ASSERT_TRUE(baked.ok()) << baked.status().message();
      EXPECT_EQ(baked->triangle_count(), lod.triangles);
      ExpectOneToOne(*baked, stats);
      // Measured 0.72 (fish at 10%) to 0.82 (BoxTextured); spider 0.73 (docs/NOTES.md).
      EXPECT_GE(stats.atlas_use, 0.7) << stats.charts << " charts";
      std::printf("%s %zu tris: %zu charts, atlas %dx%d, use %.3f\n", path.c_str(), lod.triangles, stats.charts, stats.width,
                  stats.height, stats.atlas_use);
    }
  }
}

// A mesh's own colours (32^3 grid) baked back onto it at 512: the unwrap under test.
StatusOr<Scene> BakeOntoItself(const Scene& scene, BakeStats* stats) {
  ColorGridOptions go;
  go.grid = 32;
  ASSIGN_OR_RETURN(ColorGrid grid, BuildColorGrid(scene, go));
  BakeOptions bo;
  bo.texture_size = 512;
  return BakeTexture(scene, grid, bo, stats);
}

TEST(Bake, NoisyAndCurvedSurfacesUnwrapWithoutOverlaps) {
  // Saddles, bumps and a torus's negative curvature are where an unfolding overlaps itself:
  // every chart must still be one-to-one, so no texel lies inside two triangles.
  std::vector<TriangleMesh> meshes = {test::Torus(1.0f, 0.35f, 64, 32), test::Sphere({0, 0, 0}, 1.0f, 40, 80)};
  uint32_t seed = 12345;
  for (Vec3& p : meshes[1].positions) {  // bumps: a deterministic radial jitter of up to 8%
    seed = seed * 1664525u + 1013904223u;
    const float r = 1.0f + 0.08f * (float(seed >> 8) / float(1 << 24) - 0.5f);
    for (float& c : p) c *= r;
  }
  const double min_use[2] = {0.6, 0.45};  // measured 0.64, 0.49: the jitter turns every few triangles into a chart of their own
  for (size_t i = 0; i < meshes.size(); ++i) {
    const TriangleMesh& m = meshes[i];
    Primitive p;
    p.positions = m.positions;
    p.indices = m.indices;
    BakeStats stats;
    auto baked = BakeOntoItself(test::SceneOf(p), &stats);
    ASSERT_TRUE(baked.ok()) << baked.status().message();
    ExpectOneToOne(*baked, stats);
    EXPECT_GT(stats.atlas_use, min_use[i]) << stats.charts << " charts";
    std::printf("surface %zu: %zu triangles, %zu charts, use %.3f\n", i, m.triangle_count(), stats.charts, stats.atlas_use);
  }
}

TEST(Bake, BrokenMeshesStillUnwrapOneToOne) {
  // What a LOD of a messy original can be: a soup of random triangles (intersecting, unshared),
  // repeated triangles, zero-area ones, an edge shared by four triangles, a bowtie vertex.
  Primitive p;
  uint32_t seed = 7;
  auto rnd = [&] {
    seed = seed * 1664525u + 1013904223u;
    return float(seed >> 8) / float(1 << 24);
  };
  for (int t = 0; t < 400; ++t) {
    const uint32_t base = uint32_t(p.positions.size());
    const Vec3 c{rnd(), rnd(), rnd()};
    for (int k = 0; k < 3; ++k) p.positions.push_back({c[0] + 0.1f * rnd(), c[1] + 0.1f * rnd(), c[2] + 0.1f * rnd()});
    p.indices.insert(p.indices.end(), {base, base + 1, base + 2});
  }
  const uint32_t b = uint32_t(p.positions.size());
  p.positions.insert(p.positions.end(), {{0, 0, 2}, {1, 0, 2}, {0, 1, 2}, {0, -1, 2}, {0.5f, 0.5f, 3}, {0.5f, 0.5f, 1}, {2, 2, 2}});
  p.indices.insert(p.indices.end(), {b, b + 1, b + 2, b, b + 1, b + 2, b, b + 1, b + 2,  // repeated
                                     b, b + 1, b + 3, b, b + 1, b + 4, b, b + 1, b + 5,   // one edge, four triangles
                                     b, b + 6, b + 6, b + 2, b + 2, b + 2,                // zero area
                                     b + 6, b + 2, b + 4});
  BakeStats stats;
  auto baked = BakeOntoItself(test::SceneOf(p), &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_EQ(baked->triangle_count(), p.indices.size() / 3);
  ExpectOneToOne(*baked, stats);
}

// An open tube of `sides` flat facets, `length` long, radius 0.1 (a low-poly limb).
Primitive Tube(int sides, float length) {
  Primitive p;
  for (int i = 0; i < sides; ++i) {
    const float a = float(2 * M_PI * i / sides);
    p.positions.push_back({0.1f * std::cos(a), 0.1f * std::sin(a), 0});
    p.positions.push_back({0.1f * std::cos(a), 0.1f * std::sin(a), length});
  }
  for (int i = 0; i < sides; ++i) {
    const uint32_t a = uint32_t(2 * i), b = uint32_t(2 * ((i + 1) % sides));
    p.indices.insert(p.indices.end(), {a, b, b + 1, a, b + 1, a + 1});
  }
  return p;
}

TEST(Bake, AFacetedLimbsStripsAreMergedIntoBands) {
  // Facets 60 degrees apart: normal-cone growth makes one chart per facet, each paying its own
  // gutter; unfolded across their long shared edges, strips pack as fewer, wider bands.
  BakeStats stats;
  auto baked = BakeOntoItself(test::SceneOf(Tube(6, 2.0f)), &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  ExpectOneToOne(*baked, stats);
  EXPECT_LE(stats.charts, 3u);
  EXPECT_GT(stats.atlas_use, 0.7);
  std::printf("tube: %zu charts, atlas %dx%d, use %.3f\n", stats.charts, stats.width, stats.height, stats.atlas_use);
}

TEST(Bake, ABentStripIsCutAtItsCorner) {
  // A flat L, arms 1 long and 0.1 wide: one chart (it is planar) whose bounding square is 81%
  // empty; cut at the corner, its two arms pack side by side.
  Primitive p;
  const int n = 10;  // segments per arm
  auto quad = [&](int x0, int y0) {  // a 0.1 square at (x0, y0) tenths (same floats for shared corners)
    const uint32_t b = uint32_t(p.positions.size());
    const float xa = 0.1f * float(x0), xb = 0.1f * float(x0 + 1), ya = 0.1f * float(y0), yb = 0.1f * float(y0 + 1);
    p.positions.insert(p.positions.end(), {{xa, ya, 0}, {xb, ya, 0}, {xb, yb, 0}, {xa, yb, 0}});
    p.indices.insert(p.indices.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
  };
  quad(0, 0);  // the corner
  for (int i = 1; i < n; ++i) quad(i, 0), quad(0, i);
  BakeStats stats;
  auto baked = BakeOntoItself(test::SceneOf(p), &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  ExpectOneToOne(*baked, stats);
  EXPECT_GE(stats.charts, 2u);
  EXPECT_LE(stats.charts, 3u);
  EXPECT_GT(stats.atlas_use, 0.5);  // uncut, the square's fill bounds it by 0.19
  std::printf("L strip: %zu charts, atlas %dx%d, use %.3f\n", stats.charts, stats.width, stats.height, stats.atlas_use);
}

TEST(Bake, InconsistentWindingIsNeverFoldedOntoItself) {
  // A flat kite whose second triangle is wound the other way (the shared edge runs the same
  // direction in both): laid out across that edge, the second folds onto the first, inside it,
  // where no border crosses. A merge must see the fold and keep them apart.
  Primitive p;
  p.positions = {{0, 0, 0}, {4, 0, 0}, {2, 4, 0}, {2, -1, 0}};
  p.indices = {0, 1, 2, 0, 1, 3};
  BakeStats stats;
  auto baked = BakeOntoItself(test::SceneOf(p), &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  const AtlasCheck check = CheckAtlas(*baked);
  EXPECT_EQ(check.overlapping, 0u) << stats.charts << " charts";
  EXPECT_EQ(check.background_inside, 0u);
  EXPECT_EQ(stats.charts, 2u);
}

TEST(Bake, NeedleThinMeshesBakeWithoutOverflow) {
  // Little area, long extent (found by fuzz_pipeline): the area alone would ask a density at
  // which the needle is billions of texels long. The longest chart bounds the density instead.
  for (float width : {1e-3f, 1e-12f}) {
    Primitive p;
    p.positions = {{0, 0, 0}, {100, 0, 0}, {100, width, 0}, {0, width, 0}};
    p.indices = {0, 1, 2, 0, 2, 3};
    BakeStats stats;
    auto baked = BakeOntoItself(test::SceneOf(p), &stats);
    ASSERT_TRUE(baked.ok()) << baked.status().message();
    EXPECT_EQ(CheckAtlas(*baked).uv_outside, 0u);
    EXPECT_LE(stats.texels_per_unit * 100, 512.0) << width;  // the needle fits the atlas's width
  }
}

TEST(Bake, AColourCubeBakedOntoItselfKeepsItsColours) {
  // Six solid faces, one colour each (vertex colours; no texture needed for the source).
  const std::array<std::array<float, 3>, 6> colors = {{{0.8f, 0.1f, 0.1f}, {0.1f, 0.8f, 0.1f}, {0.1f, 0.1f, 0.8f},
                                                       {0.8f, 0.8f, 0.1f}, {0.1f, 0.8f, 0.8f}, {0.6f, 0.2f, 0.8f}}};
  const Primitive p = test::FacetedCube([&](Primitive& q, int face, int, int) {
    q.colors.push_back({colors[face][0], colors[face][1], colors[face][2], 1});
  });
  const Scene source = test::SceneOf(p);
  ColorGridOptions go;
  go.grid = 64;
  auto grid = BuildColorGrid(source, go);
  ASSERT_TRUE(grid.ok());
  // Bake onto the geometry alone (no colours, no UVs).
  Primitive bare;
  bare.positions = p.positions;
  bare.indices = p.indices;
  BakeOptions bo;
  bo.texture_size = 256;
  BakeStats stats;
  auto baked = BakeTexture(test::SceneOf(bare), *grid, bo, &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_EQ(stats.charts, 6u);  // one per face (90 degree creases exceed the 60 degree cone)
  const Primitive& out = baked->primitives[0];
  ASSERT_EQ(out.uv0.size(), out.positions.size());
  EXPECT_EQ(out.positions.size(), 24u);  // split only on chart borders: 4 per face
  for (const Vec2& uv : out.uv0) {
    EXPECT_GE(uv[0], 0.0f);
    EXPECT_LE(uv[0], 1.0f);
    EXPECT_GE(uv[1], 0.0f);
    EXPECT_LE(uv[1], 1.0f);
  }
  const Image& img = baked->images[0];
  for (int face = 0; face < 6; ++face) {
    std::array<float, 4> c;
    ASSERT_TRUE(ColourAtFaceCentre(*baked, face, &c)) << face;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(c[k], colors[face][k], 0.01) << "face " << face << " channel " << k;
  }
  // No texel inside a chart is left at the background (alpha 0): sample a grid of points on
  // each face away from the edges.
  for (int face = 0; face < 6; ++face)
    for (float s = 0.05f; s < 1; s += 0.1f)
      for (float t = 0.05f; t < 1; t += 0.1f) {
        const int axis = face / 2, side = face % 2;
        Vec3 q{};
        q[axis] = float(side), q[(axis + 1) % 3] = s, q[(axis + 2) % 3] = t;
        Vec2 uv;
        ASSERT_TRUE(UvAt(out, q, &uv));
        const int x = std::min(img.width - 1, int(uv[0] * img.width)), y = std::min(img.height - 1, int(uv[1] * img.height));
        EXPECT_GT(img.pixels[(size_t(y) * img.width + x) * 4 + 3], 0) << "background texel inside a chart";
      }
  EXPECT_GT(stats.atlas_use, 0.85);  // six squares, the atlas trimmed to them
}

TEST(Bake, RealTexturedAssetBakesOntoItsSimplifiedMesh) {
  auto jaiqua = ImportScene(test::Data("ogre/jaiqua.obj"));
  ASSERT_TRUE(jaiqua.ok());
  auto grid = BuildColorGrid(*jaiqua);
  ASSERT_TRUE(grid.ok());
  Scene geometry;
  for (const Primitive& p : jaiqua->primitives) {
    Primitive q;
    q.positions = p.positions;
    q.indices = p.indices;
    geometry.primitives.push_back(q);
  }
  BakeStats stats;
  BakeOptions bo;
  bo.texture_size = 512;
  auto baked = BakeTexture(geometry, *grid, bo, &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_GT(stats.charts, 1u);
  EXPECT_EQ(baked->triangle_count(), jaiqua->triangle_count());
  EXPECT_GT(stats.atlas_use, 0.6) << stats.charts << " charts";  // 0.64 at 512^2, where the gutters weigh more
  std::printf("jaiqua at 512: %zu charts, use %.3f\n", stats.charts, stats.atlas_use);
  // The same bytes whatever the thread count (packing searches turns side by side, the bake
  // runs rows in bands).
  BakeOptions one = bo, two = bo;
  one.threads = 1, two.threads = 2;
  auto normals = SurfaceSource::Build(*jaiqua);
  ASSERT_TRUE(normals.ok());
  auto a = BakeTexture(geometry, *grid, one, nullptr, normals->get()), b = BakeTexture(geometry, *grid, two, nullptr, normals->get());
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_EQ(a->images.size(), 2u);
  EXPECT_EQ(a->images[0].pixels, b->images[0].pixels);
  EXPECT_EQ(a->images[1].pixels, b->images[1].pixels);
  EXPECT_EQ(a->primitives[0].tangents, b->primitives[0].tangents);
  EXPECT_EQ(a->primitives[0].uv0, b->primitives[0].uv0);
  EXPECT_EQ(a->primitives[0].indices, b->primitives[0].indices);
  BakeOptions bad;
  bad.texture_size = 8;
  EXPECT_FALSE(BakeTexture(geometry, *grid, bad).ok());
}

// The unit cube, each face its own primitive and material (UVs 0..1 per face): `material(f)`
// gives face f's (axis f / 2, side f % 2).
template <typename MaterialOf>
Scene MaterialCube(MaterialOf material) {
  const Primitive cube = test::FacetedCube([](Primitive& q, int, int i, int j) { q.uv0.push_back({float(i), float(j)}); });
  Scene s;
  for (int f = 0; f < 6; ++f) {
    Primitive p;
    p.positions.assign(cube.positions.begin() + 4 * f, cube.positions.begin() + 4 * f + 4);
    p.uv0.assign(cube.uv0.begin() + 4 * f, cube.uv0.begin() + 4 * f + 4);
    for (int k = 0; k < 6; ++k) p.indices.push_back(cube.indices[6 * f + k] - 4 * f);
    p.material = f;
    s.primitives.push_back(std::move(p));
    s.materials.push_back(material(f));
  }
  return s;
}

// The point at (u, v) of face f of the unit cube.
Vec3 CubePoint(int f, float u, float v) {
  const int axis = f / 2, ua = (axis + 1) % 3, va = (axis + 2) % 3;
  Vec3 q{};
  q[axis] = float(f % 2), q[ua] = u, q[va] = v;
  return q;
}

// Texture `texture` of a baked scene at its mesh's point q (8-bit values / 255, not decoded).
std::array<float, 4> BakedTexel(const Scene& baked, int texture, const Vec3& q) {
  Vec2 uv;
  EXPECT_LT(NearestUv(baked.primitives[0], q, &uv), 1e-6);
  Sampler clamp;
  clamp.wrap_s = clamp.wrap_t = 33071;
  return SampleTexture(baked.images.at(baked.textures.at(texture).image), clamp, uv[0], uv[1], false);
}

// `s` baked onto its own geometry at 256^2, read off its own surface (and colour grid).
StatusOr<Scene> BakedOntoItself(const Scene& s, BakeOptions bo, BakeStats* stats = nullptr) {
  auto grid = BuildColorGrid(s);
  if (!grid.ok()) return grid.status();
  auto surface = SurfaceSource::Build(s);
  if (!surface.ok()) return surface.status();
  bo.texture_size = 256;
  return BakeTexture(SceneFromMesh(FlattenScene(s)), *grid, bo, stats, surface->get());
}

TEST(Bake, MetallicRoughnessOcclusionAndEmissionAreBakedWhereTheyVary) {
  // Six materials, one per cube face, differing in metallic, roughness and emission: the baked
  // material reads them from an ORM texture (occlusion 1: no face has an occlusion map) and an
  // emissive one, each texel the value of the face it lies on.
  const Scene cube = MaterialCube([](int f) {
    Material m;
    m.metallic_factor = float(f) / 5;
    m.roughness_factor = 1 - float(f) / 10;
    m.emissive_factor = {0, float(f) / 10, 0.5f};
    return m;
  });
  BakeOptions bo;
  BakeStats stats;
  auto baked = BakedOntoItself(cube, bo, &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_TRUE(stats.orm && stats.emissive);
  ASSERT_EQ(baked->images.size(), 4u);  // base colour, normal, ORM, emissive
  const Material& m = baked->materials.at(0);
  EXPECT_EQ(m.metallic_factor, 1.0f);
  EXPECT_EQ(m.roughness_factor, 1.0f);
  EXPECT_EQ(m.occlusion.texture, -1);
  EXPECT_EQ(m.emissive_factor, (Vec3{1, 1, 1}));
  ASSERT_GE(m.metallic_roughness.texture, 0);
  ASSERT_GE(m.emissive.texture, 0);
  for (int f = 0; f < 6; ++f)
    for (float u : {0.2f, 0.5f, 0.8f}) {
      const Vec3 q = CubePoint(f, u, 0.4f);
      const auto orm = BakedTexel(*baked, m.metallic_roughness.texture, q);
      EXPECT_NEAR(orm[0], 1, 0.5 / 255) << "face " << f;
      EXPECT_NEAR(orm[1], 1 - f / 10.0, 0.6 / 255) << "face " << f;
      EXPECT_NEAR(orm[2], f / 5.0, 0.6 / 255) << "face " << f;
      const auto e = BakedTexel(*baked, m.emissive.texture, q);
      EXPECT_NEAR(SrgbToLinear(e[1]), f / 10.0, 0.01) << "face " << f;
      EXPECT_NEAR(SrgbToLinear(e[2]), 0.5, 0.01) << "face " << f;
    }
  // Turned off: a rough dielectric, as without a surface to read.
  bo.material_maps = false;
  auto plain = BakedOntoItself(cube, bo);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->images.size(), 2u);
  EXPECT_EQ(plain->materials[0].metallic_factor, 0.0f);
}

TEST(Bake, TextureMapsOfTheMaterialAreReadAtThePointAndConstantsStayFactors) {
  // One material on every face with a metallic-roughness texture (left half: roughness 0.2,
  // metallic 1; right half: roughness 0.8, metallic 0) and an occlusion map (R 128, strength
  // 0.5): an ORM texture that is the occlusion texture too.
  Scene cube = MaterialCube([](int) {
    Material m;
    m.metallic_roughness.texture = 0;
    m.occlusion.texture = 1;
    m.occlusion.scale = 0.5f;
    return m;
  });
  for (Material& m : cube.materials) m = cube.materials[0];
  Image mr;
  mr.width = 2, mr.height = 1, mr.channels = 3, mr.pixels = {0, 51, 255, 0, 204, 0};
  Image occ;
  occ.width = occ.height = 1, occ.channels = 1, occ.pixels = {128};
  cube.images = {mr, occ};
  Sampler clamp;
  clamp.wrap_s = clamp.wrap_t = 33071;
  cube.samplers = {clamp};
  cube.textures = {{0, 0}, {1, 0}};
  BakeOptions bo;
  bo.normal_map = false;
  BakeStats stats;
  auto baked = BakedOntoItself(cube, bo, &stats);
  ASSERT_TRUE(baked.ok()) << baked.status().message();
  EXPECT_TRUE(stats.orm);
  EXPECT_FALSE(stats.emissive);
  const Material& m = baked->materials.at(0);
  ASSERT_GE(m.metallic_roughness.texture, 0);
  EXPECT_EQ(m.occlusion.texture, m.metallic_roughness.texture);
  EXPECT_EQ(m.emissive_factor, (Vec3{0, 0, 0}));
  const double occlusion = 1 + 0.5 * (128 / 255.0 - 1);
  for (int f = 0; f < 6; ++f) {
    const auto left = BakedTexel(*baked, m.metallic_roughness.texture, CubePoint(f, 0.2f, 0.5f));
    const auto right = BakedTexel(*baked, m.metallic_roughness.texture, CubePoint(f, 0.8f, 0.5f));
    EXPECT_NEAR(left[0], occlusion, 0.6 / 255);
    EXPECT_NEAR(left[1], 0.2, 0.6 / 255);
    EXPECT_NEAR(left[2], 1, 0.6 / 255);
    EXPECT_NEAR(right[1], 0.8, 0.6 / 255);
    EXPECT_NEAR(right[2], 0, 0.6 / 255);
  }
  // Constant metallic, roughness and emission (no textures, equal factors): factors, no texture.
  const Scene plain = MaterialCube([](int) {
    Material same;
    same.metallic_factor = 0.3f;
    same.roughness_factor = 0.6f;
    same.emissive_factor = {0.1f, 0.2f, 0.3f};
    same.double_sided = true;
    same.extensions = {{"KHR_materials_emissive_strength", "{\"emissiveStrength\":4}"}, {"KHR_materials_unlit", "{}"}};
    return same;
  });
  auto constant = BakedOntoItself(plain, bo, &stats);
  ASSERT_TRUE(constant.ok());
  EXPECT_FALSE(stats.orm || stats.emissive);
  EXPECT_EQ(constant->images.size(), 1u);
  const Material& c = constant->materials.at(0);
  EXPECT_EQ(c.metallic_factor, 0.3f);
  EXPECT_EQ(c.roughness_factor, 0.6f);
  EXPECT_EQ(c.emissive_factor, (Vec3{0.1f, 0.2f, 0.3f}));
  EXPECT_TRUE(c.double_sided);
  // Extensions every material has alike hold for the whole surface (an unlit asset stays unlit);
  // one some material lacks, or has with other factors, or with a texture, does not.
  EXPECT_EQ(c.extensions, plain.materials[0].extensions);
  Scene mixed = plain;
  mixed.materials[3].extensions.pop_back();  // face 3 is lit
  mixed.materials[4].extension_textures = {{"KHR_materials_emissive_strength", "nothing", TextureRef{0}}};
  auto partly = BakedOntoItself(mixed, bo);
  ASSERT_TRUE(partly.ok());
  EXPECT_TRUE(partly->materials.at(0).extensions.empty());
}

TEST(Bake, AMaskedMaterialKeepsItsCutoutAndOpaqueOnesStayOpaque) {
  // Face 0 is a cut-out (MASK at 0.3, alpha 0.2: cut away); the others are opaque with an alpha
  // of 0.1 in their factor, which glTF ignores for OPAQUE. The baked material masks; the opaque
  // faces' texels have alpha 1, the cut-out's its own.
  const Scene cube = MaterialCube([](int f) {
    Material m;
    m.base_color_factor = {0.5f, 0.5f, 0.5f, f == 0 ? 0.2f : 0.1f};
    if (f == 0) m.alpha_mode = AlphaMode::kMask, m.alpha_cutoff = 0.3f;
    return m;
  });
  BakeOptions bo;
  bo.normal_map = false;
  auto baked = BakedOntoItself(cube, bo);
  ASSERT_TRUE(baked.ok());
  const Material& m = baked->materials.at(0);
  EXPECT_EQ(m.alpha_mode, AlphaMode::kMask);
  EXPECT_EQ(m.alpha_cutoff, 0.3f);
  for (int f = 0; f < 6; ++f) {
    const auto c = BakedTexel(*baked, 0, CubePoint(f, 0.5f, 0.5f));
    EXPECT_NEAR(c[3], f == 0 ? 0.2 : 1.0, 0.6 / 255) << "face " << f;
  }
  // Colours from the grid alone: the opaque faces' texels are still opaque.
  bo.surface_colors = false;
  auto from_grid = BakedOntoItself(cube, bo);
  ASSERT_TRUE(from_grid.ok());
  for (int f = 1; f < 6; ++f) EXPECT_EQ(BakedTexel(*from_grid, 0, CubePoint(f, 0.5f, 0.5f))[3], 1.0f) << "face " << f;
}

}  // namespace
}  // namespace lodsmith
