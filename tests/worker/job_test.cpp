// SweepJob: the entry point the CLI, the server's pool and remote workers share.
#include "job/job.h"

#include <gtest/gtest.h>

#include <cstring>

#include <nlohmann/json.hpp>

namespace lodsmith {
namespace {

const std::filesystem::path kJaiqua = std::filesystem::path(LODSMITH_TEST_DATA) / "ogre" / "jaiqua.obj";

v1::SweepSpec Spec() {
  v1::SweepSpec s;
  s.add_methods(v1::DIRECT);
  s.add_methods(v1::VOXEL);
  s.mutable_voxel()->set_grid(48);
  s.mutable_voxel()->add_open(0);
  s.mutable_voxel()->add_open(1);
  s.add_lods()->set_ratio(0.5);
  auto* fewest = s.add_lods();
  fewest->set_ratio(0.3);
  fewest->set_min_score(0.9);
  fewest->set_selection(v1::FEWEST_TRIANGLES);
  s.set_score_grid(64);
  s.set_curve_points(3);
  s.set_adaptive(true);
  s.set_adaptive_keep(2);
  return s;
}

std::map<std::string, std::string> Artifacts(const JobOutput& out) {
  std::map<std::string, std::string> m;
  for (const JobArtifact& a : out.artifacts) {
    if (a.name == "report.html") continue;  // shows wall times
    if (a.name == "report.json") {
      nlohmann::json j = nlohmann::json::parse(a.bytes);
      j.erase("seconds");
      for (auto& c : j["candidates"]) c.erase("seconds");
      m[a.name] = j.dump();
    } else {
      m[a.name] = a.bytes;
    }
  }
  return m;
}

// A remote worker runs every task of a job to bytes; the server merges them into its own job:
// the artifacts are the ones of a job that ran everything itself.
TEST(SweepJob, TasksRunElsewhereAndMergedGiveTheSameArtifacts) {
  auto local = SweepJob::Create(kJaiqua, Spec(), {});
  auto worker = SweepJob::Create(kJaiqua, Spec(), {});
  auto server = SweepJob::Create(kJaiqua, Spec(), {});
  ASSERT_TRUE(local.ok() && worker.ok() && server.ok()) << local.status().message();
  const size_t n = (*local)->setting_count();
  ASSERT_EQ(n, 3u);
  for (size_t si = 0; si < n; ++si) {
    ASSERT_TRUE((*local)->Rank(si, 1).ok());
    auto bytes = (*worker)->RunToBytes(si, /*ranking=*/true, 1);
    ASSERT_TRUE(bytes.ok()) << bytes.status().message();
    ASSERT_TRUE((*server)->Merge(*bytes).ok());
  }
  const std::vector<bool> run = (*local)->SettingsToRun();
  ASSERT_EQ((*server)->SettingsToRun(), run);
  for (size_t k = n; k-- > 0;) {  // results arrive in another order
    if (!run[k]) continue;
    auto cands = (*local)->Run(k, 1);
    ASSERT_TRUE(cands.ok()) << cands.status().message();
    auto bytes = (*worker)->RunToBytes(k, false, 2);
    ASSERT_TRUE(bytes.ok()) << bytes.status().message();
    auto merged = (*server)->Merge(*bytes);
    ASSERT_TRUE(merged.ok()) << merged.status().message();
    ASSERT_EQ(merged->size(), cands->size());
    ASSERT_TRUE((*server)->Merge(*bytes).ok());  // a duplicate delivery counts once
  }
  auto a = (*local)->Finish();
  auto b = (*server)->Finish();
  ASSERT_TRUE(a.ok() && b.ok()) << b.status().message();
  EXPECT_EQ(Artifacts(*a), Artifacts(*b));
  EXPECT_EQ(a->candidates, b->candidates);
  // A result that is not one is refused with a reason.
  EXPECT_FALSE((*server)->Merge("garbage").ok());
  v1::TaskResult bad;
  bad.set_setting(99);
  EXPECT_FALSE((*server)->Merge(bad.SerializeAsString()).ok());
}

// texture_format: a bad value is refused by name; JPEG embeds the baked atlas as JPEG and leaves
// the rest of the artifacts as they were.
TEST(SweepJob, TextureFormatIsValidatedAndJpegEmbedsTheAtlasAsJpeg) {
  v1::SweepSpec bad = Spec();
  bad.set_texture_format(static_cast<v1::TextureFormat>(7));
  const Status st = ValidateSpec(bad);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("texture_format"), std::string::npos) << st.message();

  v1::SweepSpec spec;
  spec.add_methods(v1::VOXEL);
  spec.mutable_voxel()->set_grid(48);
  spec.add_lods()->set_ratio(0.2);
  spec.set_score_grid(64);
  spec.set_texture_size(128);
  std::map<std::string, std::string> files[2];
  for (int jpeg = 0; jpeg < 2; ++jpeg) {
    if (jpeg) spec.set_texture_format(v1::TEXTURE_JPEG);
    // (SweepJob::Create applies the defaults and validates.)
    auto job = SweepJob::Create(kJaiqua, spec, {});
    ASSERT_TRUE(job.ok()) << job.status().message();
    for (size_t si = 0; si < (*job)->setting_count(); ++si) ASSERT_TRUE((*job)->Run(si, 1).ok());
    auto out = (*job)->Finish();
    ASSERT_TRUE(out.ok()) << out.status().message();
    files[jpeg] = Artifacts(*out);
  }
  auto mime_of = [](const std::string& glb) {
    uint32_t n = 0;
    std::memcpy(&n, glb.data() + 12, 4);
    return nlohmann::json::parse(glb.substr(20, n))["images"][0]["mimeType"].get<std::string>();
  };
  EXPECT_EQ(mime_of(files[0].at("lod1.glb")), "image/png");
  EXPECT_EQ(mime_of(files[1].at("lod1.glb")), "image/jpeg");
  EXPECT_LT(files[1].at("lod1.glb").size(), files[0].at("lod1.glb").size());
}

}  // namespace
}  // namespace lodsmith
