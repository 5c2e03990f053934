// Voxelizer and score on analytic shapes with known answers.
#include "volume/voxelize.h"

#include <cmath>
#include <random>

#include "io/import.h"
#include "test_util.h"
#include "volume/score.h"

namespace lodsmith {
namespace {

VoxelGrid UnitGrid(int n, double lo, double hi) {
  VoxelGrid g;
  g.n = n;
  g.voxel_size = (hi - lo) / n;
  g.origin = {lo, lo, lo};
  return g;
}

TEST(Voxelize, SphereVolumeWithinOnePercentAt128) {
  const float r = 1.0f;
  TriangleMesh s = test::Sphere({0, 0, 0}, r, 128, 256);
  auto grid = MakeGrid(BoundsOf(s.positions), 128);
  ASSERT_TRUE(grid.ok());
  auto v = Voxelize(s, *grid);
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  const double voxel_volume = std::pow(grid->voxel_size, 3);
  const double volume = double(v->solid.count()) * voxel_volume;
  const double exact = 4.0 / 3.0 * M_PI * r * r * r;
  EXPECT_NEAR(volume / exact, 1.0, 0.01);
  EXPECT_EQ(v->rays_discarded, 0u);
}

TEST(Voxelize, BoxAlignedToVoxelCentresCountsExactly) {
  // A box whose faces lie halfway between voxel centres covers exactly 10 x 10 x 10 voxels.
  TriangleMesh b = test::BoxMesh({2, 2, 2}, {12, 12, 12});
  auto v = Voxelize(b, UnitGrid(16, 0, 16));
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(v->solid.count(), 1000u);
  EXPECT_TRUE(v->solid.get(2, 2, 2));
  EXPECT_FALSE(v->solid.get(1, 2, 2));
  EXPECT_FALSE(v->solid.get(12, 2, 2));
}

TEST(Voxelize, RaysThroughSharedEdgesAndVerticesCountOnce) {
  // The box's edges and corners lie exactly on voxel-centre rays (integer + 0.5 coordinates):
  // every ray that touches the surface must see an even number of hits, none discarded.
  TriangleMesh b = test::BoxMesh({2.5f, 2.5f, 2.5f}, {10.5f, 10.5f, 10.5f});
  auto v = Voxelize(b, UnitGrid(16, 0, 16));
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(v->rays_discarded, 0u);
  // Voxels with centres strictly inside are filled (3..9 per axis); those whose centres lie
  // exactly on a face are filled or not by the fill convention, never beyond it.
  EXPECT_GE(v->solid.count(), 343u);
  EXPECT_LE(v->solid.count(), 729u);
  for (int x = 3; x <= 9; ++x) EXPECT_TRUE(v->solid.get(x, 6, 6));
  EXPECT_FALSE(v->solid.get(1, 6, 6));
  EXPECT_FALSE(v->solid.get(11, 6, 6));
  // An octahedron with vertices on ray centres: rays through its vertices hit fans of 4 triangles.
  TriangleMesh o;
  o.positions = {{8.5f, 8.5f, 3.5f}, {8.5f, 8.5f, 13.5f}, {3.5f, 8.5f, 8.5f}, {13.5f, 8.5f, 8.5f}, {8.5f, 3.5f, 8.5f}, {8.5f, 13.5f, 8.5f}};
  o.indices = {0, 2, 4, 0, 4, 3, 0, 3, 5, 0, 5, 2, 1, 4, 2, 1, 3, 4, 1, 5, 3, 1, 2, 5};
  auto vo = Voxelize(o, UnitGrid(17, 0, 17));
  ASSERT_TRUE(vo.ok());
  EXPECT_EQ(vo->rays_discarded, 0u);
}

TEST(Voxelize, IndependentOfTriangleOrderAndWinding) {
  TriangleMesh s = test::Sphere({0.1f, -0.2f, 0.3f}, 1.0f, 24, 48);
  auto grid = MakeGrid(BoundsOf(s.positions), 64);
  auto a = Voxelize(s, *grid);
  TriangleMesh t = s;
  std::mt19937 rng(7);
  std::vector<size_t> order(t.triangle_count());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::shuffle(order.begin(), order.end(), rng);
  for (size_t i = 0; i < order.size(); ++i) {
    for (int k = 0; k < 3; ++k) t.indices[i * 3 + k] = s.indices[order[i] * 3 + k];
    if (i % 2) std::swap(t.indices[i * 3 + 1], t.indices[i * 3 + 2]);  // flip half the windings
  }
  auto b = Voxelize(t, *grid);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->solid, b->solid);
  VoxelizeOptions one;
  one.threads = 1;
  auto c = Voxelize(s, *grid, one);
  EXPECT_EQ(a->solid, c->solid);
}

TEST(Voxelize, RotatedCubeVolumeWithinPointOnePercent) {
  TriangleMesh c = test::BoxMesh({-1, -1, -1}, {1, 1, 1});
  const double ax = 0.3, ay = 0.5;
  for (Vec3& p : c.positions) {
    const double y = p[1] * std::cos(ax) - p[2] * std::sin(ax), z = p[1] * std::sin(ax) + p[2] * std::cos(ax);
    const double x = p[0] * std::cos(ay) + z * std::sin(ay), z2 = -p[0] * std::sin(ay) + z * std::cos(ay);
    p = {float(x), float(y), float(z2)};
  }
  auto grid = MakeGrid(BoundsOf(c.positions), 256);
  auto v = Voxelize(c, *grid);
  ASSERT_TRUE(v.ok());
  const double volume = double(v->solid.count()) * std::pow(grid->voxel_size, 3);
  EXPECT_NEAR(volume / 8.0, 1.0, 0.001);
}

TEST(Voxelize, RepeatedTrianglesCountOnceFacesOfTouchingSolidsStay) {
  // Listed twice (the same corners in the same order), the surface would cancel itself out
  // along every ray: a mesh placed twice at one spot encloses what it encloses once.
  const TriangleMesh s = test::Sphere({0.1f, -0.2f, 0.3f}, 1.0f, 24, 48);
  auto grid = MakeGrid(BoundsOf(s.positions), 64);
  auto once = Voxelize(s, *grid);
  TriangleMesh twice = s;
  const uint32_t base = uint32_t(s.positions.size());
  twice.positions.insert(twice.positions.end(), s.positions.begin(), s.positions.end());
  for (uint32_t i : s.indices) twice.indices.push_back(base + i);
  auto v = Voxelize(twice, *grid);
  ASSERT_TRUE(once.ok() && v.ok());
  EXPECT_GT(once->solid.count(), 0u);
  EXPECT_EQ(v->solid, once->solid);
  EXPECT_EQ(v->repeated_triangles, s.triangle_count());
  EXPECT_EQ(v->rays_discarded, 0u);
  // Two boxes touching at a face triangulated alike (its triangles in opposite orders): the
  // shared face's triangles are not repeats, and the union is filled.
  TriangleMesh a = test::BoxMesh({4, 2, 2}, {8, 12, 12}), b = a;
  for (Vec3& p : b.positions) p[0] = 16 - p[0];
  for (size_t t = 0; t < b.indices.size(); t += 3) std::swap(b.indices[t + 1], b.indices[t + 2]);
  TriangleMesh both = a;
  for (uint32_t i : b.indices) both.indices.push_back(uint32_t(a.positions.size()) + i);
  both.positions.insert(both.positions.end(), b.positions.begin(), b.positions.end());
  auto u = Voxelize(both, UnitGrid(16, 0, 16));
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->repeated_triangles, 0u);
  EXPECT_EQ(u->rays_discarded, 0u);
  EXPECT_EQ(u->solid.count(), 800u);
  EXPECT_TRUE(u->solid.get(7, 5, 5) && u->solid.get(8, 5, 5));
}

// `m` and a reversed copy of each of its triangles after it (half on vertices of their own).
TriangleMesh DoubleSided(const TriangleMesh& m) {
  TriangleMesh d = m;
  const uint32_t base = uint32_t(m.positions.size());
  d.positions.insert(d.positions.end(), m.positions.begin(), m.positions.end());
  for (size_t t = 0; t < m.indices.size(); t += 3) {
    const uint32_t o = (t / 3) % 2 ? base : 0;
    d.indices.insert(d.indices.end(), {o + m.indices[t], o + m.indices[t + 2], o + m.indices[t + 1]});
  }
  return d;
}

TriangleMesh Joined(const TriangleMesh& a, const TriangleMesh& b) {
  TriangleMesh j = a;
  for (uint32_t i : b.indices) j.indices.push_back(uint32_t(a.positions.size()) + i);
  j.positions.insert(j.positions.end(), b.positions.begin(), b.positions.end());
  return j;
}

TEST(Voxelize, ClosedShellsExportedDoubleSidedEncloseTheirInsideTouchingSolidsAndCardsStay) {
  // Every face again with the opposite winding: counted both ways the shell cancels itself along
  // every ray. kAuto (the scoring and remeshing voxelizations) counts one of each face.
  const TriangleMesh s = test::Sphere({0.1f, -0.2f, 0.3f}, 1.0f, 24, 48);
  const VoxelGrid grid = UnitGrid(64, -1.5, 1.5);
  auto once = Voxelize(s, grid);
  ASSERT_TRUE(once.ok());
  ASSERT_GT(once->solid.count(), 10000u);
  const TriangleMesh d = DoubleSided(s);
  VoxelizeOptions keep, skip, automatic;
  skip.reversed_copies = ReversedCopies::kSkip;
  automatic.reversed_copies = ReversedCopies::kAuto;
  auto k = Voxelize(d, grid, keep), o = Voxelize(d, grid, skip), a = Voxelize(d, grid, automatic);
  ASSERT_TRUE(k.ok() && o.ok() && a.ok());
  EXPECT_EQ(k->solid.count(), 0u);
  EXPECT_FALSE(k->reversed_copies_skipped);
  EXPECT_EQ(o->solid, once->solid);
  EXPECT_EQ(a->solid, once->solid);
  EXPECT_TRUE(a->reversed_copies_skipped);
  EXPECT_EQ(a->reversed_copies, s.triangle_count());
  EXPECT_EQ(a->rays_discarded, 0u);
  // With a single-sided solid beside it: both enclose their inside.
  const TriangleMesh box = test::BoxMesh({-1.4f, -1.4f, -1.4f}, {-1.1f, 1.4f, 1.4f});
  auto with_box = Voxelize(Joined(d, box), grid, automatic), box_alone = Voxelize(box, grid);
  ASSERT_TRUE(with_box.ok() && box_alone.ok());
  EXPECT_TRUE(with_box->reversed_copies_skipped);
  EXPECT_EQ(with_box->solid.count(), once->solid.count() + box_alone->solid.count());

  // Boxes touching at faces triangulated alike (the shared faces are reversed copies): the
  // shared faces cancel and the union fills, so kAuto keeps them; a row of three too.
  TriangleMesh left = test::BoxMesh({4, 2, 2}, {8, 12, 12});
  auto mirrored = [](TriangleMesh m, float at) {
    for (Vec3& p : m.positions) p[0] = 2 * at - p[0];
    for (size_t t = 0; t < m.indices.size(); t += 3) std::swap(m.indices[t + 1], m.indices[t + 2]);
    return m;
  };
  const TriangleMesh pair = Joined(left, mirrored(left, 8));
  auto p = Voxelize(pair, UnitGrid(16, 0, 16), automatic);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->reversed_copies, 2u);
  EXPECT_FALSE(p->reversed_copies_skipped);
  EXPECT_EQ(p->solid.count(), 800u);
  EXPECT_EQ(p->rays_discarded, 0u);
  TriangleMesh row = Joined(test::BoxMesh({0, 2, 2}, {4, 12, 12}), test::BoxMesh({4, 2, 2}, {8, 12, 12}));
  row = Joined(row, test::BoxMesh({8, 2, 2}, {12, 12, 12}));
  auto r = Voxelize(row, UnitGrid(16, 0, 16), automatic);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->reversed_copies, 4u);
  EXPECT_FALSE(r->reversed_copies_skipped);
  EXPECT_EQ(r->solid.count(), 1200u);

  // A double-sided card encloses nothing either way: both copies stay, and no ray is dropped.
  TriangleMesh card;
  card.positions = {{-1, -1, 0.05f}, {1, -1, 0.05f}, {-1, 1, 0.05f}, {1, 1, 0.05f}};
  card.indices = {0, 1, 2, 2, 1, 3};
  auto c = Voxelize(DoubleSided(card), grid, automatic);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->reversed_copies, 2u);
  EXPECT_FALSE(c->reversed_copies_skipped);
  EXPECT_EQ(c->solid.count(), 0u);
  EXPECT_EQ(c->rays_discarded, 0u);
}

TEST(Score, ADoubleSidedOriginalIsScoredOnOneCopyOfEveryFaceAndSoAreItsCandidates) {
  const TriangleMesh big = test::Sphere({0, 0, 0}, 1.0f, 32, 64), small = test::Sphere({0, 0, 0}, 0.8f, 32, 64);
  ScoreOptions o;
  o.grid = 96;
  auto ref = MakeScoreReference(DoubleSided(big), o);
  ASSERT_TRUE(ref.ok());
  EXPECT_EQ(ref->reversed_copies, big.triangle_count());
  EXPECT_TRUE(ScoreReferenceWarning(ref->filled, ref->rays_hit, ref->rays_discarded).empty());
  // The same shell, single- or double-sided, scores 1; a smaller one by its volume either way.
  auto same = ScoreAgainst(*ref, big, o), same2 = ScoreAgainst(*ref, DoubleSided(big), o);
  auto smaller = ScoreAgainst(*ref, small, o), smaller2 = ScoreAgainst(*ref, DoubleSided(small), o);
  ASSERT_TRUE(same.ok() && same2.ok() && smaller.ok() && smaller2.ok());
  EXPECT_EQ(same->score, 1.0);
  EXPECT_EQ(same2->score, 1.0);
  EXPECT_NEAR(smaller->score, 0.512, 0.03);
  EXPECT_EQ(smaller2->score, smaller->score);
  // Candidates known to repeat nothing still have their reversed copies left out.
  o.candidates_without_repeats = true;
  auto fast = ScoreAgainst(*ref, DoubleSided(small), o);
  ASSERT_TRUE(fast.ok());
  EXPECT_EQ(fast->score, smaller->score);
  // A single-sided original keeps every copy of its candidates: a double-sided one encloses nothing.
  auto plain = MakeScoreReference(big, o);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(plain->reversed_copies, 0u);
  auto doubled = ScoreAgainst(*plain, DoubleSided(big), o);
  ASSERT_TRUE(doubled.ok());
  EXPECT_EQ(doubled->both, 0u);
}

ScoreOptions GridOf(int n) {
  ScoreOptions o;
  o.grid = n;
  return o;
}

TEST(Voxelize, OpenMeshDiscardsRaysAndReportsThem) {
  TriangleMesh b = test::BoxMesh({2, 2, 2}, {12, 12, 12});
  b.indices.resize(b.indices.size() - 6);  // drop the +x face
  auto v = Voxelize(b, UnitGrid(16, 0, 16));
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(v->rays_discarded, 100u);  // the 10 x 10 x-rays through the missing face
  EXPECT_EQ(v->rays_hit, 300u);        // 10 x 10 rays per axis meet the box
  EXPECT_EQ(v->solid.count(), 1000u);  // the y and z rays still fill the box
}

// When the volumetric score can be trusted: a closed box yes; the box without a face loses a
// third of its rays (warned); a flat square has no inside (every candidate would score 1).
TEST(Score, ReferenceWarningsNameOpenAndFlatOriginals) {
  const TriangleMesh closed = test::BoxMesh({2, 2, 2}, {12, 12, 12});
  TriangleMesh open = closed;
  open.indices.resize(open.indices.size() - 6);
  TriangleMesh flat;
  flat.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  flat.indices = {0, 1, 2, 0, 2, 3};
  auto warning = [](const TriangleMesh& m) {
    auto ref = MakeScoreReference(m, GridOf(64));
    EXPECT_TRUE(ref.ok());
    if (!ref.ok()) return std::string("error");
    EXPECT_EQ(ref->filled, ref->solid.count());
    return ScoreReferenceWarning(ref->filled, ref->rays_hit, ref->rays_discarded);
  };
  EXPECT_EQ(warning(closed), "");
  EXPECT_NE(warning(open).find("33% of the scoring voxelizer's rays"), std::string::npos) << warning(open);
  EXPECT_NE(warning(flat).find("encloses no volume"), std::string::npos) << warning(flat);
  // The threshold: a fifth of the rays dropped is still trusted, a little more is not.
  EXPECT_EQ(ScoreReferenceWarning(100, 1000, 200), "");
  EXPECT_NE(ScoreReferenceWarning(100, 1000, 201), "");
  // The flat square scores 1 against anything flat: the number the warning is about.
  auto r = Score(flat, flat, GridOf(64));
  ASSERT_TRUE(r.ok());
  EXPECT_DOUBLE_EQ(r->score, 1.0);
  EXPECT_EQ(r->both + r->only_a + r->only_b, 0u);
}

TEST(Score, KnownAnswers) {
  TriangleMesh a = test::BoxMesh({0, 0, 0}, {1, 1, 1});
  auto self = Score(a, a, GridOf(64));
  ASSERT_TRUE(self.ok());
  EXPECT_DOUBLE_EQ(self->score, 1.0);
  // Two unit boxes overlapping by half along x, in a grid covering both: 1/2 / (3/2) = 1/3.
  TriangleMesh b = test::BoxMesh({0.5f, 0, 0}, {1.5f, 1, 1});
  TriangleMesh both = a;
  for (auto p : b.positions) both.positions.push_back(p);
  for (auto i : b.indices) both.indices.push_back(i + 8);
  // Voxel faces aligned with the box faces: the discrete answer is exact.
  const VoxelGrid grid = UnitGrid(32, -0.25, 1.75);
  auto va = Voxelize(a, grid), vb = Voxelize(b, grid);
  ASSERT_TRUE(va.ok() && vb.ok());
  const ScoreResult r = CompareVolumes(va->solid, vb->solid);
  EXPECT_DOUBLE_EQ(r.score, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(CompareVolumes(vb->solid, va->solid).score, r.score);  // symmetric in a shared box
  // Disjoint.
  TriangleMesh d = test::BoxMesh({3, 3, 3}, {4, 4, 4});
  auto far = Score(a, d, GridOf(64));
  ASSERT_TRUE(far.ok());
  EXPECT_DOUBLE_EQ(far->score, 0.0);
  EXPECT_EQ(far->both, 0u);
}

TEST(Score, ClosedRealAssetsScoreOneAgainstThemselves) {
  for (const char* f : {"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", "OBJ/WusonOBJ.obj"}) {
    auto s = ImportScene(test::Assimp(f));
    ASSERT_TRUE(s.ok());
    const TriangleMesh m = FlattenScene(*s);
    auto r = Score(m, m, GridOf(128));
    ASSERT_TRUE(r.ok());
    EXPECT_DOUBLE_EQ(r->score, 1.0) << f;
    EXPECT_GT(r->both, 1000u) << f;
  }
  auto e = ImportScene(test::Assimp("glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"));
  ASSERT_TRUE(e.ok());
  const TriangleMesh em = FlattenScene(*e);
  auto grid = MakeGrid(BoundsOf(em.positions), 128);
  auto v = Voxelize(em, *grid);
  ASSERT_TRUE(v.ok());
  EXPECT_GT(v->solid.count(), 0u);
  std::printf("2CylinderEngine at 128^3: %llu of %llu rays discarded\n", (unsigned long long)v->rays_discarded,
              (unsigned long long)v->rays);
}

// A closed tetrahedron anywhere: its voxels are exactly those whose centres lie inside it.
// Slivers spanning the grid take the per-row spans, corners 10^4 to 10^8 voxels away the 128-bit
// edge functions (a candidate's stray vertex: int64 overflowed there, caught by UBSan).
TEST(Voxelize, TetrahedraFillExactlyTheVoxelCentresInsideWhereverTheirCornersLie) {
  const int n = 32;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> in(0.5, n - 0.5), unit(-1, 1);
  size_t checked = 0, filled = 0, nonempty = 0;
  for (int k = 0; k < 60; ++k) {
    Vec3 c[4];
    for (Vec3& p : c) p = {float(in(rng)), float(in(rng)), float(in(rng))};
    if (k % 3 == 1) {  // a sliver: two corners near opposite ends of the grid, two near their line
      c[0] = {float(0.3 + 0.1 * unit(rng)), float(0.5 + 0.2 * unit(rng)), float(1 + 0.2 * unit(rng))};
      c[1] = {float(n - 0.4 + 0.1 * unit(rng)), float(n - 1.5 + 0.2 * unit(rng)), float(n - 0.7 + 0.2 * unit(rng))};
      for (int i = 2; i < 4; ++i) {
        const double t = 0.2 + 0.3 * (i - 2) + 0.1 * unit(rng);
        for (int a = 0; a < 3; ++a) c[i][a] = float(c[0][a] + t * (c[1][a] - c[0][a]) + 4 * unit(rng));
      }
    } else if (k % 3 == 2) {  // one corner far away
      const double far = std::pow(10.0, 4 + (k / 3) % 5);
      c[3] = {float(n / 2 + far * unit(rng)), float(n / 2 + far * unit(rng)), float(n / 2 + far * unit(rng))};
    }
    TriangleMesh t;
    t.positions.assign(c, c + 4);
    t.indices = {0, 1, 2, 0, 3, 1, 1, 3, 2, 2, 3, 0};
    auto v = Voxelize(t, UnitGrid(n, 0, n));
    ASSERT_TRUE(v.ok()) << v.status().ToString();
    EXPECT_EQ(v->rays_discarded, 0u) << "tetrahedron " << k;
    // Inside: on the same side of every face as the opposite corner.
    const int faces[4][4] = {{0, 1, 2, 3}, {0, 3, 1, 2}, {1, 3, 2, 0}, {2, 3, 0, 1}};
    size_t mismatched = 0, inside_count = 0;
    for (int z = 0; z < n; ++z)
      for (int y = 0; y < n; ++y)
        for (int x = 0; x < n; ++x) {
          const double p[3] = {x + 0.5, y + 0.5, z + 0.5};
          bool inside = true, near = false;
          for (const auto& f : faces) {
            double a[3], b[3], q[3], o[3];
            for (int i = 0; i < 3; ++i) {
              a[i] = double(c[f[1]][i]) - c[f[0]][i];
              b[i] = double(c[f[2]][i]) - c[f[0]][i];
              q[i] = p[i] - c[f[0]][i];
              o[i] = double(c[f[3]][i]) - c[f[0]][i];
            }
            const double nrm[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
            const double len = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
            const double dq = (nrm[0] * q[0] + nrm[1] * q[1] + nrm[2] * q[2]) / len;
            const double dop = nrm[0] * o[0] + nrm[1] * o[1] + nrm[2] * o[2];
            near |= std::abs(dq) < 1e-3;
            inside &= (dq > 0) == (dop > 0);
          }
          if (near) continue;
          ++checked;
          filled += inside;
          inside_count += inside;
          mismatched += inside != v->solid.get(x, y, z);
        }
    nonempty += inside_count > 0;
    EXPECT_EQ(mismatched, 0u) << "tetrahedron " << k << " (" << (k % 3 == 0 ? "inside" : k % 3 == 1 ? "sliver" : "far corner") << ")";
  }
  EXPECT_GE(nonempty, 50u);  // the shapes are not all empty
}

// Triangles piled on one another cross every ray thousands of times and would take gigabytes of
// hits; the voxelizer refuses them before storing one, naming the problem.
TEST(Voxelize, ATangleOfOverlappingTrianglesIsRefusedBeforeItsHitsAreStored) {
  const int n = 32;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> in(0, float(n));
  TriangleMesh soup;
  for (int i = 0; i < 3 * 20000; ++i) {
    soup.positions.push_back({in(rng), in(rng), in(rng)});
    soup.indices.push_back(uint32_t(i));
  }
  auto v = Voxelize(soup, UnitGrid(n, 0, n));
  ASSERT_FALSE(v.ok());
  EXPECT_EQ(v.status().code(), StatusCode::kResourceExhausted);
  EXPECT_NE(v.status().message().find("crosses the voxel rays along x more than 1048576 times"), std::string::npos)
      << v.status().message();
  EXPECT_NE(v.status().message().find("triangle soup"), std::string::npos) << v.status().message();
  // The budget is the option's: raised, the same soup voxelizes (its 20k triangles are a few
  // million hits here), and a closed sphere is far below the default.
  VoxelizeOptions generous;
  generous.max_mean_crossings = 1e5;
  auto w = Voxelize(soup, UnitGrid(n, 0, n), generous);
  ASSERT_TRUE(w.ok()) << w.status().ToString();
  EXPECT_GT(w->hits_total, 3u * (1u << 20));
  const TriangleMesh sphere = test::Sphere({16, 16, 16}, 12, 64, 128);
  EXPECT_TRUE(Voxelize(sphere, UnitGrid(n, 0, n)).ok());
}

TEST(Voxelize, RejectsBadGrids) {
  TriangleMesh a = test::BoxMesh({0, 0, 0}, {1, 1, 1});
  EXPECT_FALSE(MakeGrid(BoundsOf(a.positions), 1).ok());
  EXPECT_FALSE(MakeGrid(BoundsOf(a.positions), 1025).ok());
  EXPECT_FALSE(MakeGrid(BoundsOf({}), 64).ok());
}

}  // namespace
}  // namespace lodsmith
