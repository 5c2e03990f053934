// Peak memory of a 512^3 remesh (voxelize, open 1 + close 1, marching cubes): the bound
// is 1 GB. Its own executable, so the process peak (ru_maxrss) measures only this run.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include "core/triangle_mesh.h"
#include "io/import.h"
#include "test_util.h"
#include "volume/marching_cubes.h"
#include "volume/morphology.h"
#include "volume/voxelize.h"

namespace lodsmith {
namespace {

size_t PeakRssBytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return size_t(u.ru_maxrss) * 1024;  // Linux reports KiB
}

TEST(Memory, Remesh512StaysUnderOneGigabyte) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "ASan shadow memory makes the peak meaningless";
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
  GTEST_SKIP() << "ASan shadow memory makes the peak meaningless";
#endif
#endif
  ImportOptions io;
  io.decode_images = false;
  auto scene = ImportScene(test::Assimp("OBJ/WusonOBJ.obj"), io);
  ASSERT_TRUE(scene.ok()) << scene.status().message();
  const TriangleMesh mesh = FlattenScene(*scene);
  auto grid = MakeGrid(BoundsOf(mesh.positions), 512);
  ASSERT_TRUE(grid.ok());
  auto vox = Voxelize(mesh, *grid);
  ASSERT_TRUE(vox.ok());
  auto solid = OpenClose(vox->solid, 1, 1);
  ASSERT_TRUE(solid.ok());
  auto mc = MarchingCubes(*solid, *grid, &vox->hits);
  ASSERT_TRUE(mc.ok());
  EXPECT_GT(mc->triangle_count(), 100000u);
  const size_t peak = PeakRssBytes();
  RecordProperty("peak_rss_bytes", std::to_string(peak));
  std::printf("512^3 remesh: %zu triangles, peak RSS %.1f MiB\n", mc->triangle_count(), peak / 1048576.0);
  EXPECT_LT(peak, size_t(1) << 30);
}

}  // namespace
}  // namespace lodsmith
