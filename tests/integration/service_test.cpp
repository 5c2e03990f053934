// lodsmith-server as users meet it: real processes on loopback, the wire API and the CLI.
#include <gtest/gtest.h>
#include <sys/statvfs.h>

#include <fstream>

#include <atomic>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <set>

#include "integration/health.grpc.pb.h"
#include "server_process.h"

namespace lodsmith::test {
namespace {

const fs::path kJaiqua = fs::path(LODSMITH_TEST_DATA) / "ogre" / "jaiqua.obj";
const fs::path kBox = fs::path(LODSMITH_ASSIMP_MODELS) / "glTF2" / "BoxTextured-glTF" / "BoxTextured.gltf";

v1::SweepSpec SmallSpec() {
  v1::SweepSpec s;
  s.add_methods(v1::DIRECT);
  s.add_methods(v1::MESHOPT);
  s.add_lods()->set_ratio(0.5);
  s.add_lods()->set_ratio(0.2);
  s.set_score_grid(64);
  return s;
}

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

// Several seconds of work on two cores (12 voxel settings; smaller grids under ASan, which is
// several times slower), long enough to cancel, kill or fill the queue while it runs.
v1::SweepSpec SlowSpec() {
  v1::SweepSpec s;
  s.add_methods(v1::VOXEL);
  s.mutable_voxel()->set_grid(kSanitized ? 128 : 256);
  for (double d : {0, 1, 2, 3}) s.mutable_voxel()->add_open(d);
  for (double d : {0, 1, 2}) s.mutable_voxel()->add_close(d);
  s.set_score_grid(kSanitized ? 96 : 192);
  s.set_curve_points(10);
  return s;
}

int Shell(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string WithoutTimes(const std::string& report_json) {
  // report.json differs between runs only in wall times.
  nlohmann::json j = nlohmann::json::parse(report_json);
  j.erase("seconds");
  for (auto& c : j["candidates"]) c.erase("seconds");
  return j.dump();
}

TEST(Service, UploadsAreContentAddressedAndVerified) {
  const fs::path dir = TempDir("upload");
  ServerProcess server(dir / "data", {"--max-upload-bytes", "2000000"});
  auto stub = server.Stub();
  auto bundle = PackBundle(kBox, JobLimits{});
  ASSERT_TRUE(bundle.ok()) << bundle.status().message();
  EXPECT_EQ(bundle->files_size(), 3);  // .gltf, .bin, .png
  const std::string bytes = bundle->SerializeAsString();

  v1::UploadResponse first, second;
  ASSERT_TRUE(UploadRaw(*stub, bytes, Sha256Hex(bytes), bytes.size(), &first).ok());
  EXPECT_EQ(first.sha256(), Sha256Hex(bytes));
  EXPECT_FALSE(first.already_stored());
  ASSERT_TRUE(UploadRaw(*stub, bytes, Sha256Hex(bytes), bytes.size(), &second).ok());
  EXPECT_TRUE(second.already_stored());
  size_t blobs = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir / "data" / "blobs"))
    blobs += e.is_regular_file();
  EXPECT_EQ(blobs, 1u) << "an identical upload is stored once";

  // A wrong digest, a short upload, an over-size one, a non-bundle: refused, nothing stored.
  v1::UploadResponse r;
  const std::string other = bytes + "x";
  grpc::Status st = UploadRaw(*stub, other, Sha256Hex(bytes), other.size(), &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("SHA-256"), std::string::npos) << st.error_message();
  st = UploadRaw(*stub, bytes.substr(0, 100), Sha256Hex(bytes), bytes.size(), &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  const std::string big(3000000, 'a');
  st = UploadRaw(*stub, big, Sha256Hex(big), big.size(), &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  const std::string junk = "not a bundle at all \xff\xff\xff";
  st = UploadRaw(*stub, junk, Sha256Hex(junk), junk.size(), &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << st.error_message();
  const std::string escaping = BundleOf("../../etc/passwd", "x");
  st = UploadRaw(*stub, escaping, Sha256Hex(escaping), escaping.size(), &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::PERMISSION_DENIED) << st.error_message();
  blobs = 0;
  for (const auto& e : fs::recursive_directory_iterator(dir / "data" / "blobs"))
    blobs += e.is_regular_file();
  EXPECT_EQ(blobs, 1u) << "a refused upload stored something";
}

TEST(Service, SubmitWatchFetchGivesTheBytesOfALocalSweep) {
  const fs::path dir = TempDir("same");
  ServerProcess server(dir / "data");
  const std::string flags = " --methods direct,voxel,meshopt --voxel-grid 64 --open 0,1 --lods 0.5,0.2 --score-grid 64 --curve 4";
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " submit " + kJaiqua.string() + " --server " + server.address() + " -o " +
                (dir / "remote").string() + flags + " > " + (dir / "submit.txt").string() + " 2>&1"), 0)
      << ReadAll(dir / "submit.txt");
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " sweep " + kJaiqua.string() + " -o " + (dir / "local").string() + flags + " > /dev/null"), 0);
  for (const char* f : {"lod1.glb", "lod2.glb", "lods.glb"}) {
    const std::string remote = ReadAll(dir / "remote" / f), local = ReadAll(dir / "local" / f);
    ASSERT_FALSE(remote.empty()) << f;
    EXPECT_EQ(remote, local) << f << " differs from lodsmith sweep's";
  }
  EXPECT_EQ(WithoutTimes(ReadAll(dir / "remote" / "report.json")), WithoutTimes(ReadAll(dir / "local" / "report.json")));
  EXPECT_TRUE(fs::exists(dir / "remote" / "report.html"));
  // The score table the user sees.
  const std::string out = ReadAll(dir / "submit.txt");
  EXPECT_NE(out.find("lod1.glb"), std::string::npos) << out;
  EXPECT_NE(out.find("candidates"), std::string::npos) << out;
  // `jobs` lists it; `fetch` gets the same files again.
  EXPECT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " jobs --server " + server.address() + " > " + (dir / "jobs.txt").string()), 0);
  EXPECT_NE(ReadAll(dir / "jobs.txt").find("succeeded"), std::string::npos);
  // A skinned asset's LODs come back skinned from the server (its skeleton, joints, weights and
  // animation), and no warning says otherwise (the strip's one warning is that it encloses no
  // volume to score). A morphed asset's LODs come back with their morph targets and the
  // animation of their weights, with nothing to warn about (the warnings of a job's report reach
  // the user: the flat card below; one budget, 6 of its 12 triangles, which the cube can meet).
  const fs::path skin = fs::path(LODSMITH_ASSIMP_MODELS) / "glTF2" / "simple_skin" / "simple_skin.gltf";
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " submit " + skin.string() + " --server " + server.address() + " -o " +
                  (dir / "skin").string() + " --methods direct --score-grid 64 > /dev/null 2> " + (dir / "skin.txt").string()),
            0)
      << ReadAll(dir / "skin.txt");
  EXPECT_EQ(ReadAll(dir / "skin.txt").find("skinned"), std::string::npos) << ReadAll(dir / "skin.txt");
  for (const char* file : {"lod1.glb", "lods.glb"}) {
    const std::string glb = ReadAll(dir / "skin" / file);
    for (const char* key : {"\"skins\"", "\"animations\"", "\"JOINTS_0\"", "\"WEIGHTS_0\""})
      EXPECT_NE(glb.find(key), std::string::npos) << file << " has no " << key;
  }
  const fs::path morph = fs::path(LODSMITH_ASSIMP_MODELS) / "glTF2" / "glTF-Sample-Models" / "AnimatedMorphCube-glTF" / "AnimatedMorphCube.gltf";
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " submit " + morph.string() + " --server " + server.address() + " -o " +
                  (dir / "morph").string() + " --methods direct --lods 0.5 --score-grid 64 > /dev/null 2> " + (dir / "morph.txt").string()),
            0)
      << ReadAll(dir / "morph.txt");
  EXPECT_EQ(ReadAll(dir / "morph.txt").find("warning:"), std::string::npos) << ReadAll(dir / "morph.txt");
  for (const char* file : {"lod1.glb", "lods.glb"})
    for (const char* key : {"\"targets\"", "\"weights\""})
      EXPECT_NE(ReadAll(dir / "morph" / file).find(key), std::string::npos) << file << " has no " << key;
  // An FBX (read through the lodsmith-assimp converter) with its textures beside it, named by
  // the artist's absolute Windows paths: submit uploads the FBX and the four it names, the LODs
  // come back with them.
  fs::create_directories(dir / "fbx");
  fs::copy_file(fs::path(LODSMITH_ASSIMP_MODELS) / "FBX" / "spider.fbx", dir / "fbx" / "spider.fbx");
  for (const char* jpg : {"SpiderTex.jpg", "drkwood2.jpg", "engineflare1.jpg", "wal67ar_small.jpg", "wal69ar_small.jpg"})
    fs::copy_file(fs::path(LODSMITH_ASSIMP_MODELS) / "OBJ" / jpg, dir / "fbx" / jpg);
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " submit " + (dir / "fbx" / "spider.fbx").string() + " --server " +
                  server.address() + " -o " + (dir / "fbx_out").string() + " --methods direct,meshopt --score-grid 64 > " +
                  (dir / "fbx.txt").string() + " 2>&1"),
            0)
      << ReadAll(dir / "fbx.txt");
  EXPECT_NE(ReadAll(dir / "fbx.txt").find(": 5 files"), std::string::npos) << "the FBX and its four textures: " << ReadAll(dir / "fbx.txt");
  EXPECT_EQ(ReadAll(dir / "fbx.txt").find("dropped"), std::string::npos) << ReadAll(dir / "fbx.txt");
  EXPECT_NE(ReadAll(dir / "fbx_out" / "lod1.glb").find("\"images\""), std::string::npos);
  EXPECT_EQ(ReadAll(dir / "submit.txt").find("warning:"), std::string::npos) << "jaiqua has nothing to warn about";
  EXPECT_EQ(out.find("surface distance"), std::string::npos) << "jaiqua is ranked by its volumetric score";
  // A flat card has no inside to score: the job ranks by surface distance, and the user's table
  // and warnings say so.
  {
    std::ofstream card(dir / "card.obj");
    card << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 0.5 0\nf 1 2 5\nf 2 3 5\nf 3 4 5\nf 4 1 5\n";
  }
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " submit " + (dir / "card.obj").string() + " --server " + server.address() +
                  " -o " + (dir / "card").string() + " --methods direct,meshopt --score-grid 64 > " + (dir / "card.txt").string() +
                  " 2> " + (dir / "card.err").string()),
            0)
      << ReadAll(dir / "card.err");
  EXPECT_NE(ReadAll(dir / "card.err").find("selected by mean surface distance instead"), std::string::npos) << ReadAll(dir / "card.err");
  EXPECT_NE(ReadAll(dir / "card.txt").find("selected by mean surface distance"), std::string::npos) << ReadAll(dir / "card.txt");
  EXPECT_NE(ReadAll(dir / "card.txt").find("mean/diag"), std::string::npos) << ReadAll(dir / "card.txt");
}

// The embedded pool shares its threads among the settings of a job's pass: with two threads, a
// job of one setting runs it on both, a job of two settings each on one; the LODs are the bytes
// of the same sweep run locally (the results do not depend on the thread count).
TEST(Service, APassWithFewerSettingsThanThreadsGivesEachSeveral) {
  const fs::path dir = TempDir("threads");
  ServerProcess server(dir / "data", {"--workers", "2"});
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  auto threads_of = [&](const v1::SweepSpec& spec, std::map<std::string, std::string>* files) {
    v1::SubmitJobResponse job;
    EXPECT_TRUE(Submit(*stub, asset, spec, &job).ok());
    std::set<uint32_t> threads;
    const auto events = Events(*stub, job.job_id());
    EXPECT_TRUE(!events.empty() && events.back().has_finished()) << (events.empty() ? "no events" : events.back().DebugString());
    for (const v1::JobEvent& e : events)
      if (e.has_setting_started()) threads.insert(e.setting_started().threads());
    if (files) *files = Fetch(*stub, job.job_id());
    return threads;
  };
  v1::SweepSpec one;
  one.add_methods(v1::DIRECT);
  one.add_lods()->set_ratio(0.5);
  one.add_lods()->set_ratio(0.2);
  one.set_score_grid(64);
  std::map<std::string, std::string> remote;
  EXPECT_EQ(threads_of(one, &remote), std::set<uint32_t>{2});
  EXPECT_EQ(threads_of(SmallSpec(), nullptr), std::set<uint32_t>{1});
  ASSERT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " sweep " + kJaiqua.string() + " -o " + (dir / "local").string() +
                  " --methods direct --lods 0.5,0.2 --score-grid 64 > /dev/null"),
            0);
  for (const char* f : {"lod1.glb", "lod2.glb"}) {
    ASSERT_FALSE(remote[f].empty()) << f;
    EXPECT_EQ(remote[f], ReadAll(dir / "local" / f)) << f;
  }
}

TEST(Service, SubmitIsIdempotentAndFinishedWorkIsReused) {
  const fs::path dir = TempDir("idem");
  ServerProcess server(dir / "data");
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse a, b, c, d;
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &a, "req-1").ok());
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &b, "req-1").ok());
  EXPECT_EQ(a.job_id(), b.job_id());
  EXPECT_TRUE(b.existing());
  auto ev = Events(*stub, a.job_id());
  ASSERT_FALSE(ev.empty());
  ASSERT_TRUE(ev.back().has_finished()) << ev.back().DebugString();
  // Same asset and spec, new request id: the finished job's results, nothing recomputed.
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &c, "req-2").ok());
  EXPECT_EQ(c.job_id(), a.job_id());
  EXPECT_TRUE(c.existing());
  EXPECT_EQ(c.state(), v1::SUCCEEDED);
  // Defaults spelled out are the same spec.
  v1::SweepSpec explicit_spec = SmallSpec();
  ApplySpecDefaults(&explicit_spec);
  ASSERT_TRUE(Submit(*stub, asset, explicit_spec, &d).ok());
  EXPECT_EQ(d.job_id(), a.job_id());
  // Unknown asset, bad spec: refused with the reason.
  v1::SubmitJobResponse e;
  grpc::Status st = Submit(*stub, std::string(64, 'a'), SmallSpec(), &e);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND);
  v1::SweepSpec bad = SmallSpec();
  bad.set_score_grid(4);
  st = Submit(*stub, asset, bad, &e);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("score_grid"), std::string::npos) << st.error_message();
  bad = SmallSpec();
  bad.set_score_grid(1024);  // valid for the pipeline, over this server's limit (512)
  st = Submit(*stub, asset, bad, &e);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
}

TEST(Service, AReconnectingWatcherSeesEveryEventExactlyOnce) {
  const fs::path dir = TempDir("watch");
  ServerProcess server(dir / "data");
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SweepSpec spec = SmallSpec();
  spec.add_methods(v1::VOXEL);
  spec.mutable_voxel()->set_grid(96);
  spec.set_curve_points(12);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, spec, &job).ok());
  // Disconnect after every 5 events, reconnect with the last sequence number seen.
  std::vector<v1::JobEvent> seen;
  uint64_t last = 0;
  for (int round = 0; round < 1000 && (seen.empty() || !Terminal(seen.back())); ++round) {
    auto part = Events(*server.Stub(), job.job_id(), last, 5);
    for (auto& e : part) seen.push_back(e);
    if (!part.empty()) last = part.back().sequence();
  }
  ASSERT_FALSE(seen.empty());
  ASSERT_TRUE(seen.back().has_finished()) << seen.back().DebugString();
  for (size_t i = 0; i < seen.size(); ++i) ASSERT_EQ(seen[i].sequence(), i + 1) << "a gap or a repeat at " << i;
  // The same events as one uninterrupted watch from the start.
  auto all = Events(*stub, job.job_id());
  ASSERT_EQ(all.size(), seen.size());
  size_t candidates = 0;
  for (size_t i = 0; i < all.size(); ++i) {
    EXPECT_EQ(all[i].SerializeAsString(), seen[i].SerializeAsString());
    candidates += all[i].has_candidate_scored();
  }
  EXPECT_EQ(candidates, all.back().finished().candidates());
  EXPECT_GT(candidates, 3u * 14u - 1);  // 3 settings x (2 LODs + 12 curve points)
}

TEST(Service, CancelStopsWorkWithinTwoSecondsAndFreesIt) {
  const fs::path dir = TempDir("cancel");
  ServerProcess server(dir / "data");
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, SlowSpec(), &job).ok());
  auto first = Events(*stub, job.job_id(), 0, 3);  // queued, started, started: tasks are running
  ASSERT_EQ(first.size(), 3u);
  EXPECT_GE(server.Metric("lodsmith_tasks_running"), 1);
  const auto t0 = std::chrono::steady_clock::now();
  grpc::ClientContext ctx;
  v1::CancelJobRequest req;
  req.set_job_id(job.job_id());
  v1::Job cancelled;
  ASSERT_TRUE(stub->CancelJob(&ctx, req, &cancelled).ok());
  EXPECT_EQ(cancelled.state(), v1::CANCELLED);
  double idle_after = -1, running = -1, in_memory = -1;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10)) {
    running = server.Metric("lodsmith_tasks_running");
    in_memory = server.Metric("lodsmith_jobs_in_memory");
    if (running == 0 && in_memory == 0) {
      idle_after = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_GE(idle_after, 0) << "the cancelled job's tasks kept running: " << running << " running, " << in_memory
                            << " jobs in memory (" << server.metrics_error() << ")\n" << server.log();
  EXPECT_LT(idle_after, 2.0) << "cancel took " << idle_after << " s to reach the running tasks (" << server.metrics_error() << ")";
  auto ev = Events(*stub, job.job_id());
  ASSERT_TRUE(ev.back().has_cancelled());
  EXPECT_EQ(server.Metric("lodsmith_task_slots_reserved"), 0);
  grpc::Status st;
  Fetch(*stub, job.job_id(), &st);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  // The server goes on serving.
  v1::SubmitJobResponse next;
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &next).ok());
  EXPECT_TRUE(Events(*stub, next.job_id()).back().has_finished());
}

TEST(Service, AJobSurvivesSigkillAndFinishedJobsStayFetchable) {
  const fs::path dir = TempDir("kill");
  auto server = std::make_unique<ServerProcess>(dir / "data");
  auto stub = server->Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse done, running;
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &done).ok());
  ASSERT_TRUE(Events(*stub, done.job_id()).back().has_finished());
  const auto before = Fetch(*stub, done.job_id());
  ASSERT_EQ(before.count("lod1.glb"), 1u);
  ASSERT_TRUE(Submit(*stub, asset, SlowSpec(), &running).ok());
  auto seen = Events(*stub, running.job_id(), 0, 12);  // some candidates scored
  ASSERT_EQ(seen.size(), 12u);
  server->Kill(SIGKILL);

  server = std::make_unique<ServerProcess>(dir / "data");
  stub = server->Stub();
  // The watcher resumes where it was: the restart is announced, then the job runs to the end.
  auto rest = Events(*stub, running.job_id(), seen.back().sequence());
  ASSERT_FALSE(rest.empty());
  EXPECT_EQ(rest.front().sequence(), seen.back().sequence() + 1);
  bool requeued = false;
  for (const auto& e : rest) requeued |= e.has_requeued();
  EXPECT_TRUE(requeued);
  ASSERT_TRUE(rest.back().has_finished()) << rest.back().DebugString();
  EXPECT_EQ(GetJob(*stub, running.job_id()).attempts(), 2u);
  EXPECT_EQ(Fetch(*stub, done.job_id()), before) << "a finished job's results changed across the restart";
  EXPECT_EQ(Fetch(*stub, running.job_id()).count("lods.glb"), 1u);
}

TEST(Service, SigtermDrainsAndUnfinishedJobsRunAfterRestart) {
  const fs::path dir = TempDir("term");
  auto server = std::make_unique<ServerProcess>(dir / "data", std::vector<std::string>{"--shutdown-grace", "1"});
  auto stub = server->Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, SlowSpec(), &job).ok());
  ASSERT_EQ(Events(*stub, job.job_id(), 0, 3).size(), 3u);
  const double took = server->Kill(SIGTERM);
  EXPECT_LT(took, 30.0);
  EXPECT_TRUE(WIFEXITED(server->exit_status()) && WEXITSTATUS(server->exit_status()) == 0) << server->log();
  EXPECT_NE(server->log().find("draining"), std::string::npos);
  server = std::make_unique<ServerProcess>(dir / "data");
  stub = server->Stub();
  EXPECT_TRUE(Events(*stub, job.job_id()).back().has_finished());
}

TEST(Service, ASecondServerOnTheSameDataFolderIsRefusedAndTheFirstLosesNothing) {
  // Two servers on one folder would both resume its unfinished jobs, and the second's start-up
  // would delete the work files of the first's running job. The second exits naming the holder.
  const fs::path dir = TempDir("twice");
  auto server = std::make_unique<ServerProcess>(dir / "data");
  auto stub = server->Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, SlowSpec(), &job).ok());
  ASSERT_EQ(Events(*stub, job.job_id(), 0, 3).size(), 3u);  // tasks are running
  const std::string second = "timeout 30 " + std::string(LODSMITH_SERVER_BIN) + " --listen 127.0.0.1:0 --data " + (dir / "data").string() +
                             " --port-file " + (dir / "second.port").string() + " > " + (dir / "second.txt").string() + " 2>&1";
  EXPECT_EQ(Shell(second), 2);  // not 124: a second server that starts serves until the timeout
  const std::string said = ReadAll(dir / "second.txt");
  EXPECT_NE(said.find("data folder " + (dir / "data").string() + " is in use by another lodsmith-server (pid " +
                      std::to_string(server->pid()) + " on "),
            std::string::npos)
      << said;
  EXPECT_FALSE(fs::exists(dir / "second.port")) << "the second server started serving";
  auto events = Events(*stub, job.job_id());
  ASSERT_TRUE(events.back().has_finished()) << events.back().DebugString();
  for (const auto& e : events) EXPECT_FALSE(e.has_requeued()) << e.DebugString();
  EXPECT_EQ(Fetch(*stub, job.job_id()).count("lods.glb"), 1u);
  // The lock dies with its holder, however it ends: a SIGKILLed server's folder is free at once.
  server->Kill(SIGKILL);
  server = std::make_unique<ServerProcess>(dir / "data");
  stub = server->Stub();
  EXPECT_EQ(Fetch(*stub, job.job_id()).count("lods.glb"), 1u);
}

TEST(Service, EightClientsAtOnceAllFinish) {
  const fs::path dir = TempDir("eight");
  ServerProcess server(dir / "data");
  const std::vector<fs::path> assets = {kJaiqua, fs::path(LODSMITH_TEST_DATA) / "ogre" / "penguin.obj",
                                        fs::path(LODSMITH_TEST_DATA) / "ogre" / "fish.obj", kBox};
  std::vector<std::thread> clients;
  std::atomic<int> finished{0};
  std::vector<std::string> errors(8);
  for (int i = 0; i < 8; ++i)
    clients.emplace_back([&, i] {
      auto stub = server.Stub();  // a channel per client
      const std::string asset = UploadFile(*stub, assets[size_t(i) % assets.size()]);
      v1::SweepSpec spec = SmallSpec();
      spec.add_lods()->set_ratio(0.1 + 0.05 * i);  // eight different jobs
      v1::SubmitJobResponse job;
      grpc::Status st = Submit(*stub, asset, spec, &job);
      if (!st.ok()) {
        errors[size_t(i)] = st.error_message();
        return;
      }
      auto ev = Events(*stub, job.job_id());
      if (!ev.empty() && ev.back().has_finished() && Fetch(*stub, job.job_id()).count("lods.glb")) ++finished;
      else errors[size_t(i)] = ev.empty() ? "no events" : ev.back().DebugString();
    });
  for (auto& t : clients) t.join();
  for (const auto& e : errors) EXPECT_EQ(e, "");
  EXPECT_EQ(finished.load(), 8);
}

TEST(Service, AFullQueueIsRefusedAtOnce) {
  const fs::path dir = TempDir("full");
  // 14 task slots: the slow job takes 2 + 12, nothing else fits until it is done.
  ServerProcess server(dir / "data", {"--queue-capacity", "14"});
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse slow, refused, later;
  ASSERT_TRUE(Submit(*stub, asset, SlowSpec(), &slow).ok());
  const auto t0 = std::chrono::steady_clock::now();
  grpc::Status st = Submit(*stub, asset, SmallSpec(), &refused);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_NE(st.error_message().find("queue is full"), std::string::npos) << st.error_message();
  EXPECT_LT(took, 2.0) << "a full queue must answer at once";
  EXPECT_TRUE(Events(*stub, slow.job_id()).back().has_finished());
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &later).ok());
  EXPECT_TRUE(Events(*stub, later.job_id()).back().has_finished());
  EXPECT_GE(server.Metric("lodsmith_jobs_rejected_total"), 1);
}

TEST(Service, AuthRefusesWithoutATokenAndHealthStillAnswers) {
  const fs::path dir = TempDir("auth");
  std::ofstream(dir / "tokens") << "# farm tokens\nfarm s3cr3t-token-for-the-farm\n";
  ServerProcess server(dir / "data", {"--tokens-file", (dir / "tokens").string()});
  auto stub = server.Stub();
  grpc::ClientContext c1;
  v1::ListJobsRequest lr;
  v1::ListJobsResponse lresp;
  EXPECT_EQ(stub->ListJobs(&c1, lr, &lresp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::ClientContext c2;
  Auth(&c2, "wrong-token-wrong-token");
  EXPECT_EQ(stub->ListJobs(&c2, lr, &lresp).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  v1::UploadResponse ur;
  const std::string b = BundleOf("a.obj", "v 0 0 0\n");
  EXPECT_EQ(UploadRaw(*stub, b, Sha256Hex(b), b.size(), &ur).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  v1::SubmitJobResponse sr;
  EXPECT_EQ(Submit(*stub, std::string(64, 'a'), SmallSpec(), &sr).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::Status watch;
  Events(*stub, "j1", 0, 1, 5, &watch);
  EXPECT_EQ(watch.error_code(), grpc::StatusCode::UNAUTHENTICATED);

  const std::string token = "s3cr3t-token-for-the-farm";
  grpc::ClientContext c3;
  Auth(&c3, token);
  EXPECT_TRUE(stub->ListJobs(&c3, lr, &lresp).ok());
  const std::string asset = UploadFile(*stub, kJaiqua, token);
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &sr, "", token).ok());
  // The CLI with the token from the environment.
  EXPECT_EQ(Shell("LODSMITH_TOKEN=" + token + " " + LODSMITH_CLI_BIN + " jobs --server " + server.address() + " > /dev/null"), 0);
  EXPECT_NE(Shell(std::string(LODSMITH_CLI_BIN) + " jobs --server " + server.address() + " 2> /dev/null > /dev/null"), 0);

  auto health = grpc::health::v1::Health::NewStub(grpc::CreateChannel(server.address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext hc;
  grpc::health::v1::HealthCheckRequest hreq;
  grpc::health::v1::HealthCheckResponse hresp;
  ASSERT_TRUE(health->Check(&hc, hreq, &hresp).ok());
  EXPECT_EQ(hresp.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

TEST(Service, ServesOverTls) {
  const fs::path dir = TempDir("tls");
  ASSERT_EQ(Shell("openssl req -x509 -newkey rsa:2048 -nodes -keyout " + (dir / "key.pem").string() + " -out " + (dir / "cert.pem").string() +
                " -days 1 -subj /CN=localhost -addext subjectAltName=DNS:localhost 2> /dev/null"), 0);
  ServerProcess server(dir / "data", {"--tls-cert", (dir / "cert.pem").string(), "--tls-key", (dir / "key.pem").string()}, "localhost");
  grpc::SslCredentialsOptions ssl;
  ssl.pem_root_certs = ReadAll(dir / "cert.pem");
  auto stub = server.Stub(grpc::SslCredentials(ssl));
  grpc::ClientContext c;
  v1::ListJobsRequest lr;
  v1::ListJobsResponse lresp;
  EXPECT_TRUE(stub->ListJobs(&c, lr, &lresp).ok());
  // Plaintext to a TLS port fails; the CLI with --tls-ca works.
  auto plain = server.Stub();
  grpc::ClientContext c2;
  c2.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(3));
  EXPECT_FALSE(plain->ListJobs(&c2, lr, &lresp).ok());
  EXPECT_EQ(Shell(std::string(LODSMITH_CLI_BIN) + " jobs --server " + server.address() + " --tls-ca " + (dir / "cert.pem").string() + " > /dev/null"), 0);
}

TEST(Service, BadUploadsFailTheirJobsByNameAndTheServerKeepsServing) {
  const fs::path dir = TempDir("bad");
  ServerProcess server(dir / "data");
  auto stub = server.Stub();
  struct Case {
    std::string main, bytes, expect;
  };
  std::vector<Case> cases;
  for (const auto& e : fs::directory_iterator(fs::path(LODSMITH_ASSIMP_MODELS) / "invalid"))
    if (e.path().filename() != "readme.txt") cases.push_back({e.path().filename().string(), ReadAll(e.path()), ""});
  const std::string glb = ReadAll(fs::path(LODSMITH_ASSIMP_MODELS) / "glTF2" / "BoxTextured-glTF-Binary" / "BoxTextured.glb");
  cases.push_back({"truncated.glb", glb.substr(0, glb.size() / 2), "truncated.glb"});
  cases.push_back({"escape.gltf",
                   R"({"asset":{"version":"2.0"},"buffers":[{"uri":"../../../../etc/passwd","byteLength":10}]})", "leaves the asset's folder"});
  cases.push_back({"inf.glb", ReadAll(fs::path(LODSMITH_ASSIMP_MODELS) / "glTF2" / "BoxWithInfinites-glTF-Binary" / "BoxWithInfinites.glb"),
                   "non-finite"});
  cases.push_back({"range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "range.obj"});
  cases.push_back({"huge.glb", std::string("glTF\x02\x00\x00\x00\xff\xff\xff\x7f", 12) + std::string(64, '\0'), "huge.glb"});
  // assimp 5.2.5 crashes on this DirectX file: the converter process dies, the job fails.
  cases.push_back({"anim_test.x", ReadAll(fs::path(LODSMITH_ASSIMP_MODELS) / "X" / "anim_test.x"), "crashed on this file"});
  for (const Case& c : cases) {
    const std::string asset = UploadBundle(*stub, BundleOf(c.main, c.bytes));
    v1::SubmitJobResponse job;
    ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &job).ok()) << c.main;
    auto ev = Events(*stub, job.job_id(), 0, SIZE_MAX, 60);
    ASSERT_FALSE(ev.empty()) << c.main;
    ASSERT_TRUE(ev.back().has_failed()) << c.main << ": " << ev.back().DebugString();
    const std::string& reason = ev.back().failed().reason();
    EXPECT_FALSE(reason.empty());
    if (!c.expect.empty()) {
      EXPECT_NE(reason.find(c.expect), std::string::npos) << c.main << ": " << reason;
    }
  }
  // Every input that ever crashed a fuzz harness: each job ends (failed or, for inputs the
  // importer repairs, finished), none takes the server down.
  size_t corpus = 0;
  for (const auto& fmt : fs::directory_iterator(fs::path(LODSMITH_SOURCE_DIR) / "tests" / "fuzz" / "regressions")) {
    if (fmt.path().filename() == "request" || fmt.path().filename() == "pipeline") continue;  // not assets
    for (const auto& f : fs::directory_iterator(fmt.path())) {
      const std::string main = "input." + fmt.path().filename().string();
      const std::string asset = UploadBundle(*stub, BundleOf(main, ReadAll(f.path())));
      v1::SubmitJobResponse job;
      ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &job).ok()) << f.path();
      auto ev = Events(*stub, job.job_id(), 0, SIZE_MAX, 60);
      ASSERT_FALSE(ev.empty()) << f.path();
      EXPECT_TRUE(ev.back().has_failed() || ev.back().has_finished()) << f.path() << ": " << ev.back().DebugString();
      ++corpus;
    }
  }
  EXPECT_GT(corpus, 0u);
  // Still serving: a normal job completes.
  const std::string asset = UploadFile(*stub, kBox);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &job).ok());
  EXPECT_TRUE(Events(*stub, job.job_id()).back().has_finished());
  // Every job left memory (the last one a moment after its finished event).
  double in_memory = -1;
  for (int i = 0; i < 100 && (in_memory = server.Metric("lodsmith_jobs_in_memory")) != 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(in_memory, 0);
}

// Blob files under the data folder's blobs/ (tmp/ excluded).
size_t BlobFiles(const fs::path& data) {
  size_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(data / "blobs"))
    if (e.is_regular_file() && e.path().parent_path().filename() != "tmp") ++n;
  return n;
}

TEST(Service, RetentionDeletesOldFinishedJobsAndTheBlobsNoJobNames) {
  // 7.2 s of retention, a pass every 0.2 s: a finished job, its asset, its results and an
  // upload no job used all go once that long has passed; the server then serves as before.
  const fs::path dir = TempDir("retention");
  ServerProcess server(dir / "data", {"--retention-hours", "0.002", "--gc-interval", "0.2"});
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse job;
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &job).ok());
  auto ev = Events(*stub, job.job_id());
  ASSERT_FALSE(ev.empty());
  ASSERT_TRUE(ev.back().has_finished()) << ev.back().DebugString();
  const std::string unused = UploadFile(*stub, kBox);  // after the job: its clock starts with the job's
  grpc::Status st;
  const auto files = Fetch(*stub, job.job_id(), &st);
  ASSERT_TRUE(st.ok()) << st.error_message();
  EXPECT_GE(BlobFiles(dir / "data"), files.size() + 2);  // results, the asset, the unused upload
  // Expired: the job is gone (GetJob, WatchJob, GetResult say NOT_FOUND), and so are the blobs.
  grpc::StatusCode code = grpc::StatusCode::OK;
  for (int i = 0; i < 300 && code == grpc::StatusCode::OK; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    grpc::ClientContext ctx;
    v1::GetJobRequest req;
    req.set_job_id(job.job_id());
    v1::Job j;
    code = stub->GetJob(&ctx, req, &j).error_code();
  }
  EXPECT_EQ(code, grpc::StatusCode::NOT_FOUND);
  Fetch(*stub, job.job_id(), &st);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message();
  EXPECT_TRUE(Events(*stub, job.job_id(), 0, SIZE_MAX, 10, &st).empty());
  EXPECT_EQ(st.error_code(), grpc::StatusCode::NOT_FOUND) << st.error_message();
  for (int i = 0; i < 50 && BlobFiles(dir / "data") > 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(BlobFiles(dir / "data"), 0u);
  EXPECT_GE(server.Metric("lodsmith_jobs_expired_total"), 1);
  EXPECT_GE(server.Metric("lodsmith_blobs_expired_total"), double(files.size() + 2));
  EXPECT_NE(server.log().find("retention:"), std::string::npos);
  // A submit of the removed asset names it; uploaded again, the same spec runs anew.
  v1::SubmitJobResponse again;
  EXPECT_EQ(Submit(*stub, asset, SmallSpec(), &again).error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(UploadFile(*stub, kJaiqua), asset);
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &again).ok());
  EXPECT_FALSE(again.existing());
  EXPECT_NE(again.job_id(), job.job_id());
  ev = Events(*stub, again.job_id());
  ASSERT_FALSE(ev.empty());
  EXPECT_TRUE(ev.back().has_finished()) << ev.back().DebugString();
  auto lods = [](std::map<std::string, std::string> f) {  // the reports hold wall times
    std::erase_if(f, [](const auto& kv) { return kv.first.rfind("report", 0) == 0; });
    return f;
  };
  EXPECT_EQ(lods(Fetch(*stub, again.job_id(), &st)), lods(files));
  EXPECT_FALSE(unused.empty());
}

TEST(Service, RetentionFlagsAreValidated) {
  const fs::path dir = TempDir("retention-flags");
  for (const char* bad : {"--retention-hours -1", "--gc-interval 0"})
    EXPECT_NE(Shell(std::string(LODSMITH_SERVER_BIN) + " " + bad + " --data " + (dir / "d").string() + " --listen 127.0.0.1:0 > " +
                    (dir / "log").string() + " 2>&1"),
              0)
        << bad;
}

TEST(Service, ATaskThatThrowsFailsOnlyItsJob) {
  // The first prepare task throws (a test hook standing in for an allocation failure or a
  // library's exception): that job fails naming it, the next one finishes.
  const fs::path dir = TempDir("throw");
  ::setenv("LODSMITH_TEST_THROW_ONCE", "prepare", 1);
  ServerProcess server(dir / "data");
  ::unsetenv("LODSMITH_TEST_THROW_ONCE");
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kBox);
  v1::SubmitJobResponse first, second;
  ASSERT_TRUE(Submit(*stub, asset, SmallSpec(), &first).ok());
  auto ev = Events(*stub, first.job_id(), 0, SIZE_MAX, 60);
  ASSERT_FALSE(ev.empty());
  ASSERT_TRUE(ev.back().has_failed()) << ev.back().DebugString();
  EXPECT_NE(ev.back().failed().reason().find("prepare task failed: injected"), std::string::npos) << ev.back().failed().reason();
  v1::SweepSpec other = SmallSpec();
  other.set_score_grid(72);  // not the failed job's spec again
  ASSERT_TRUE(Submit(*stub, asset, other, &second).ok());
  EXPECT_TRUE(Events(*stub, second.job_id()).back().has_finished());
}

TEST(Service, ConfigFileFlagsOverrideItAndBadConfigStopsStartUp) {
  const fs::path dir = TempDir("config");
  std::ofstream(dir / "server.toml") << "queue-capacity = 64\nmax-jobs-per-client = 1\nlog-format = \"json\"\nworkers = 1\n";
  // The flag overrides the file's per-client limit of 1.
  ServerProcess server(dir / "data", {"--config", (dir / "server.toml").string(), "--max-jobs-per-client", "2"});
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse a, b, c;
  ASSERT_TRUE(Submit(*stub, asset, SlowSpec(), &a).ok());
  v1::SweepSpec other = SlowSpec();
  other.set_curve_points(11);
  ASSERT_TRUE(Submit(*stub, asset, other, &b).ok());
  other.set_curve_points(12);
  grpc::Status st = Submit(*stub, asset, other, &c);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_NE(st.error_message().find("limit 2"), std::string::npos) << st.error_message();
  EXPECT_EQ(server.Metric("lodsmith_workers"), 1);
  // The data folder's disk, as statvfs sees it (other processes write meanwhile: a margin).
  struct statvfs disk;
  ASSERT_EQ(::statvfs(dir.c_str(), &disk), 0);
  const double free_bytes = double(disk.f_bavail) * double(disk.f_frsize);
  EXPECT_NEAR(server.Metric("lodsmith_data_free_bytes"), free_bytes, 0.05 * free_bytes + (256 << 20)) << server.metrics_error();
  EXPECT_EQ(server.Metric("lodsmith_data_size_bytes"), double(disk.f_blocks) * double(disk.f_frsize));
  // JSON logs: one object per line.
  std::istringstream log(server.log());
  size_t lines = 0;
  for (std::string line; std::getline(log, line);) {
    if (line.empty()) continue;
    const nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << line;
    EXPECT_TRUE(j.contains("msg") && j.contains("level") && j.contains("time")) << line;
    ++lines;
  }
  EXPECT_GE(lines, 3u);
  // Start-up refuses a bad config with a message (and a non-zero exit).
  std::ofstream(dir / "bad.toml") << "queue-capacity = 2\n";
  EXPECT_NE(Shell(std::string(LODSMITH_SERVER_BIN) + " --config " + (dir / "bad.toml").string() + " --data " + (dir / "d2").string() +
                  " > " + (dir / "bad.txt").string() + " 2>&1"), 0);
  EXPECT_NE(ReadAll(dir / "bad.txt").find("queue-capacity"), std::string::npos) << ReadAll(dir / "bad.txt");
  std::ofstream(dir / "unknown.toml") << "queue_capasity = 20\n";
  EXPECT_NE(Shell(std::string(LODSMITH_SERVER_BIN) + " --config " + (dir / "unknown.toml").string() + " --data " + (dir / "d3").string() +
                  " > /dev/null 2>&1"), 0);
}

// A refusal for the moment (the client's job limit, a full queue) carries the server's retry hint
// (trailing metadata, service.proto), and `submit --retry-busy` waits it out: it keeps asking,
// and once a slot frees (here: the job holding it is cancelled) its job is taken and runs to the
// end. Without --retry-busy, submit exits 4 at once; a spec over the server's limits (a grid, more
// tasks than the whole queue holds) has no hint and is never retried.
TEST(Service, ABusyServerSaysWhenToAskAgainAndSubmitWaitsForRoom) {
  const fs::path dir = TempDir("busy");
  ServerProcess server(dir / "data", {"--max-jobs-per-client", "1", "--queue-capacity", "20"});
  auto stub = server.Stub();
  const std::string asset = UploadFile(*stub, kJaiqua);
  v1::SubmitJobResponse slow;
  v1::SweepSpec blocker = SlowSpec();  // far longer than the test (it is cancelled at the end)
  blocker.set_curve_points(100);
  ASSERT_TRUE(Submit(*stub, asset, blocker, &slow).ok());
  auto submit = [&](const v1::SweepSpec& spec, std::string* hint) {
    v1::SubmitJobResponse resp;
    return Submit(*stub, asset, spec, &resp, "", "", hint);
  };
  std::string hint;
  grpc::Status st = submit(SmallSpec(), &hint);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_NE(st.error_message().find("limit 1"), std::string::npos) << st.error_message();
  EXPECT_EQ(hint, "1000");
  v1::SweepSpec over = SmallSpec();
  over.set_score_grid(1024);
  st = submit(over, &hint);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_EQ(hint, "");
  v1::SweepSpec wide = SmallSpec();  // 2 + 2 + 10 x 2 voxel settings: more than 20 slots
  wide.add_methods(v1::VOXEL);
  for (double d = 0; d < 10; ++d) wide.mutable_voxel()->add_open(d);
  for (double d : {0, 1}) wide.mutable_voxel()->add_close(d);
  st = submit(wide, &hint);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << st.error_message();
  EXPECT_NE(st.error_message().find("more than this server's work queue holds (20 task slots"), std::string::npos) << st.error_message();
  EXPECT_EQ(hint, "");

  const std::string cli = std::string(LODSMITH_CLI_BIN) + " submit " + kJaiqua.string() + " --server " + server.address() +
                          " --methods direct --lods 0.5";
  EXPECT_EQ(Shell(cli + " --score-grid 64 -o " + (dir / "now").string() + " > " + (dir / "now.txt").string() + " 2>&1"), 4) << ReadAll(dir / "now.txt");
  EXPECT_NE(ReadAll(dir / "now.txt").find("give --retry-busy"), std::string::npos) << ReadAll(dir / "now.txt");
  EXPECT_EQ(Shell(cli + " --score-grid 1024 --retry-busy 300 -o " + (dir / "over").string() + " > " + (dir / "over.txt").string() + " 2>&1"), 1)
      << ReadAll(dir / "over.txt");
  EXPECT_EQ(ReadAll(dir / "over.txt").find("retrying"), std::string::npos) << ReadAll(dir / "over.txt");

  const pid_t pid = ::fork();
  if (pid == 0) {
    const std::string cmd = cli + " --score-grid 64 --retry-busy 300 -o " + (dir / "waited").string() + " > " + (dir / "waited.txt").string() + " 2>&1";
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), (char*)nullptr);
    ::_exit(127);
  }
  for (int i = 0; i < 300 && ReadAll(dir / "waited.txt").find("retrying in") == std::string::npos; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_NE(ReadAll(dir / "waited.txt").find("server busy, retrying in"), std::string::npos) << ReadAll(dir / "waited.txt");
  {
    grpc::ClientContext ctx;
    v1::CancelJobRequest req;
    req.set_job_id(slow.job_id());
    v1::Job cancelled;
    ASSERT_TRUE(stub->CancelJob(&ctx, req, &cancelled).ok());
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status << ReadAll(dir / "waited.txt");
  EXPECT_TRUE(fs::exists(dir / "waited" / "lod1.glb")) << ReadAll(dir / "waited.txt");
}

TEST(Service, CtrlCOnSubmitCancelsTheJob) {
  const fs::path dir = TempDir("ctrlc");
  ServerProcess server(dir / "data");
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open((dir / "submit.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    const std::string addr = server.address(), out = (dir / "out").string(), in = kJaiqua.string();
    ::execl(LODSMITH_CLI_BIN, LODSMITH_CLI_BIN, "submit", in.c_str(), "--server", addr.c_str(), "-o", out.c_str(), "--methods", "voxel",
            "--voxel-grid", "256", "--open", "0,1,2,3", "--close", "0,1,2", "--score-grid", "192", (char*)nullptr);
    ::_exit(127);
  }
  // Wait until the job runs, then Ctrl-C the client.
  auto stub = server.Stub();
  std::string job;
  for (int i = 0; i < 200 && job.empty(); ++i) {
    grpc::ClientContext ctx;
    v1::ListJobsRequest req;
    v1::ListJobsResponse resp;
    if (stub->ListJobs(&ctx, req, &resp).ok() && resp.jobs_size() && resp.jobs(0).state() == v1::RUNNING) job = resp.jobs(0).id();
    else std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_FALSE(job.empty()) << ReadAll(dir / "submit.txt");
  ::kill(pid, SIGINT);
  int status = 0;
  ::waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 130) << ReadAll(dir / "submit.txt");
  EXPECT_EQ(GetJob(*stub, job).state(), v1::CANCELLED) << ReadAll(dir / "submit.txt");
}

}  // namespace
}  // namespace lodsmith::test
