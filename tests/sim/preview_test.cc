// The post-take preview in the daemon's core: a finished take gets preview/ from the committed
// default model, while the next take is armed, started and recorded during the generation
// without losing a frame or a sample.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "daemon/preview/preview_worker.h"
#include "daemon/service/server.h"
#include "generator/data/dataset.h"
#include "generator/loader.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

TEST(PreviewTest, FinishedTakeGetsAPreviewWhileTheNextTakeRecords) {
  duet::testing::TempDir dir;
  auto studio = duet::testing::StartLockedStudio(duet::testing::SmallStudioConfig(dir.path()));
  ASSERT_NE(studio, nullptr);
  const std::string models = std::string(DUET_SOURCE_DIR) + "/generator/models/default";
  // Through the shared module, as duetd loads it.
  auto generator = gen::LoadGeneratorFromModule(models + "/body.pt", models + "/face.pt");
  ASSERT_TRUE(generator.ok()) << generator.status();
  // Full-length sampling so the job is still running when the second take starts.
  PreviewWorker previews(studio.get(), std::move(*generator), {.body_steps = 150, .face_steps = 150});

  ASSERT_TRUE(studio->Arm({.slate = "first"}).ok());
  auto first = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(first.ok()) << first.status();
  ASSERT_TRUE(studio->StopTake({.after_seconds = 6}).ok());
  auto done = studio->WaitForTake(first->id, 30000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;

  // The job was queued by the take's completion event; wait until it runs.
  std::optional<PreviewJob> job;
  for (int i = 0; i < 100 && !(job && job->state == JobState::kRunning); ++i) {
    job = previews.WaitForChange(first->id, job ? job->version : 0, 100);
  }
  ASSERT_TRUE(job && job->state == JobState::kRunning) << (job ? job->stage : "no job");

  ASSERT_TRUE(studio->Arm({.slate = "second"}).ok());
  auto second = studio->StartTake(std::nullopt, 300);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(previews.Job(first->id)->state, JobState::kRunning);  // generation overlaps capture
  ASSERT_TRUE(studio->StopTake({.after_seconds = 3}).ok());
  auto done2 = studio->WaitForTake(second->id, 30000);
  ASSERT_TRUE(done2.ok());
  ASSERT_EQ(done2->state, TakeState::kComplete) << done2->failure;

  auto finished = previews.WaitForJob(first->id, 120000);
  ASSERT_TRUE(finished.has_value());
  ASSERT_EQ(finished->state, JobState::kDone) << finished->error;

  // The second take: every stream exact, nothing dropped, no gaps.
  const TakeManifest m2 = ReadManifest(done2->path).value();
  for (const StreamRecord& r : m2.streams) {
    EXPECT_TRUE(r.gaps.empty()) << r.name;
    for (const auto& [cause, n] : r.drops) EXPECT_EQ(n, 0) << r.name << " " << cause;
    if (r.kind != "audio") EXPECT_EQ(r.count, r.expected_count) << r.name;
  }
  EXPECT_TRUE(VerifyBundle(done2->path).value().ok);

  // The first take's preview: frame counts match the take, the files parse.
  const TakeManifest m1 = ReadManifest(done->path).value();
  const int64_t frames = m1.stop_frame - m1.start_frame;
  const std::string p = done->path + "/preview";
  for (const std::string actor : {"A", "B"}) {
    auto bvh = motion::ReadBvhFile(p + "/" + actor + ".bvh");
    ASSERT_TRUE(bvh.ok()) << bvh.status();
    EXPECT_EQ(static_cast<int64_t>(bvh->frames.size()), frames) << actor;
    auto face = gen::ReadLiveLinkCsv(p + "/" + actor + "_face.csv");
    ASSERT_TRUE(face.ok()) << face.status();
    EXPECT_EQ(static_cast<int64_t>(face->size()), frames) << actor;
  }
  EXPECT_TRUE(std::filesystem::exists(p + "/preview.png"));
  const std::string g = ReadFileToString(p + "/generation.json").value();
  EXPECT_NE(g.find("\"body_steps\": 150"), std::string::npos);
  EXPECT_NE(g.find("\"start_timecode\": \"" + m1.start_timecode + "\""), std::string::npos);
  // Verify covers preview/ through its files.json (finding 6 of the commands issue): every file
  // checked, a changed one caught, one not listed caught.
  {
    auto v = VerifyBundle(done->path);
    ASSERT_TRUE(v.ok());
    EXPECT_TRUE(v->ok) << (v->problems.empty() ? "" : v->problems[0]);
    int preview_lines = 0;
    for (const std::string& c : v->checked) preview_lines += c.rfind("preview/", 0) == 0;
    EXPECT_EQ(preview_lines, 6);  // two BVHs, two face CSVs, the PNG, generation.json
    const std::string csv = p + "/B_face.csv";
    const std::string kept = ReadFileToString(csv).value();
    ASSERT_TRUE(WriteFileAtomically(csv, kept + "0\n").ok());
    ASSERT_TRUE(WriteFileAtomically(p + "/extra.txt", "x").ok());
    auto bad = VerifyBundle(done->path);
    ASSERT_TRUE(bad.ok());
    EXPECT_FALSE(bad->ok);
    std::string all;
    for (const std::string& q : bad->problems) all += q + "\n";
    EXPECT_NE(all.find("preview/B_face.csv"), std::string::npos) << all;
    EXPECT_NE(all.find("preview/extra.txt: not in files.json"), std::string::npos) << all;
    ASSERT_TRUE(WriteFileAtomically(csv, kept).ok());
    std::filesystem::remove(p + "/extra.txt");
    EXPECT_TRUE(VerifyBundle(done->path)->ok);
  }

  // Asking again is refused while a preview exists, and a regenerate can be cancelled.
  EXPECT_EQ(previews.Enqueue(first->id, false).status().code(), absl::StatusCode::kAlreadyExists);
  {
    // Through the API, regenerating over a preview is an admin's call, and the take says who.
    const std::string tokens = dir.path() + "/tokens";
    auto op = MakeToken(Role::kOperator, "op");
    auto boss = MakeToken(Role::kAdmin, "boss");
    ASSERT_TRUE(AppendTokenLine(tokens, op->line).ok() && AppendTokenLine(tokens, boss->line).ok());
    ServerSecurity sec;
    sec.access = AccessPolicy::FromTokenFile(tokens).value();
    auto server = StudioServer::Start(studio.get(), "127.0.0.1:0", &previews, sec);
    ASSERT_TRUE(server.ok()) << server.status();
    auto stub = v1::Generator::NewStub(
        grpc::CreateChannel(absl::StrCat("127.0.0.1:", (*server)->port()), grpc::InsecureChannelCredentials()));
    v1::GenerateRequest r;
    r.set_take_id(first->id);
    r.set_regenerate(true);
    v1::PreviewJob job;
    for (const auto& [token, code] : {std::pair{op->token, grpc::StatusCode::PERMISSION_DENIED}, std::pair{boss->token, grpc::StatusCode::OK}}) {
      grpc::ClientContext ctx;
      ctx.AddMetadata("authorization", "Bearer " + token);
      grpc::Status st = stub->Generate(&ctx, r, &job);
      EXPECT_EQ(st.error_code(), code) << st.error_message();
    }
    const TakeManifest m = ReadManifest(done->path).value();
    ASSERT_FALSE(m.history.empty());
    EXPECT_EQ(m.history.back().command, "preview");
    EXPECT_EQ(m.history.back().who, "boss");
    EXPECT_NE(m.history.back().detail.find("over the existing"), std::string::npos) << m.history.back().detail;
    (*server)->Shutdown(0);
  }
  ASSERT_TRUE(previews.Cancel(first->id).ok());
  auto cancelled = previews.WaitForJob(first->id, 60000);
  ASSERT_TRUE(cancelled.has_value());
  EXPECT_EQ(cancelled->state, JobState::kCancelled);
  EXPECT_TRUE(std::filesystem::exists(p + "/generation.json"));  // the old preview stays
  EXPECT_FALSE(std::filesystem::exists(done->path + "/preview.partial"));
  studio->Shutdown();
}

}  // namespace
}  // namespace duet
