// AssetBundle refuses every way out of the asset's folder.
#include "io/bundle.h"

#include <fstream>

#include "test_util.h"

namespace lodsmith {
namespace {

TEST(PercentDecode, DecodesEscapesAndRejectsMalformedOnes) {
  EXPECT_EQ(*PercentDecode("a%20b.png"), "a b.png");
  EXPECT_EQ(*PercentDecode("%2e%2E/x"), "../x");
  EXPECT_FALSE(PercentDecode("bad%2").ok());
  EXPECT_FALSE(PercentDecode("bad%zz").ok());
}

TEST(CheckBundlePath, RefusesSchemesAbsolutePathsAndParentDirs) {
  EXPECT_TRUE(CheckBundlePath("tex/diffuse.png").ok());
  EXPECT_TRUE(CheckBundlePath("my file..png").ok());
  for (const char* bad : {"../secret.bin", "a/../../b", "/etc/passwd", "file:///etc/passwd", "http://example.com/x.bin",
                          "C:/x.bin", "a\\..\\b", "~/x", ".."}) {
    Status st = CheckBundlePath(bad);
    EXPECT_EQ(st.code(), StatusCode::kPermissionDenied) << bad;
  }
  EXPECT_FALSE(CheckBundlePath("").ok());
}

TEST(AssetBundle, ReadsInsideAndRefusesSymlinkEscape) {
  auto dir = test::TempDir();
  std::filesystem::create_directories(dir / "asset");
  std::ofstream(dir / "asset" / "inside.bin") << "ok";
  std::ofstream(dir / "outside.bin") << "secret";
  std::filesystem::create_symlink(dir / "outside.bin", dir / "asset" / "link.bin");
  AssetBundle bundle(dir / "asset", ImportLimits{});
  auto inside = bundle.Read("inside.bin");
  ASSERT_TRUE(inside.ok()) << inside.status().ToString();
  EXPECT_EQ(std::string(inside->begin(), inside->end()), "ok");
  EXPECT_EQ(bundle.Read("link.bin").status().code(), StatusCode::kPermissionDenied);
  EXPECT_EQ(bundle.Read("../outside.bin").status().code(), StatusCode::kPermissionDenied);
  EXPECT_EQ(bundle.Read("missing.bin").status().code(), StatusCode::kNotFound);
}

TEST(AssetBundle, EnforcesTheFileSizeLimit) {
  auto dir = test::TempDir();
  std::ofstream(dir / "big.bin") << std::string(1000, 'x');
  ImportLimits limits;
  limits.max_file_bytes = 999;
  AssetBundle bundle(dir, limits);
  EXPECT_EQ(bundle.Read("big.bin").status().code(), StatusCode::kResourceExhausted);
}

}  // namespace
}  // namespace lodsmith
