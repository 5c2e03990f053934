// Helpers shared by the tests: paths to test data and tiny hand-built meshes.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/scene.h"

namespace lodsmith::test {

inline std::string Assimp(const std::string& rel) { return std::string(LODSMITH_ASSIMP_MODELS) + "/" + rel; }
inline std::string Data(const std::string& rel) { return std::string(LODSMITH_TEST_DATA) + "/" + rel; }

// A fresh empty folder under the system temp dir, unique per test.
inline std::filesystem::path TempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  auto dir = std::filesystem::temp_directory_path() / ("lodsmith-test-" + std::string(info->test_suite_name()) + "-" +
                                                      info->name() + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Axis-aligned box [lo, hi]^3 as 12 outward-facing triangles on 8 shared vertices.
inline Primitive BoxPrimitive(Vec3 lo, Vec3 hi) {
  Primitive p;
  for (int i = 0; i < 8; ++i) p.positions.push_back({i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]});
  p.indices = {0, 2, 1, 1, 2, 3,  4, 5, 6, 5, 7, 6,  0, 1, 4, 1, 5, 4,
               2, 6, 3, 3, 6, 7,  0, 4, 2, 2, 4, 6,  1, 3, 5, 3, 7, 5};
  return p;
}

inline Scene SceneOf(Primitive p) {
  Scene s;
  s.primitives.push_back(std::move(p));
  return s;
}

}  // namespace lodsmith::test
