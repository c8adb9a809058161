// The generator end to end on small synthetic takes: both data layouts, the facing flag, pose
// vectors, the denoisers' shapes and biases, a short training run, resume, seeded generation,
// in-painting between windows, and the preview files.

#include <gtest/gtest.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "absl/strings/str_join.h"
#include "daemon/bundle/bwf.h"
#include "generator/data/conversation.h"
#include "generator/features/blinks.h"
#include "generator/data/dataset.h"
#include "generator/data/inspect.h"
#include "generator/data/pose_vector.h"
#include "generator/generator.h"
#include "duet/motion/studio_skeleton.h"
#include "generator/render/png.h"
#include "generator/render/preview.h"
#include "generator/torch/common.h"
#include "generator/torch/diffusion.h"
#include "generator/torch/models.h"
#include "tests/support/synthetic_take.h"
#include "tests/support/temp_dir.h"

namespace duet::gen {
namespace {

using duet::testing::TempDir;

TEST(GeneratorDataTest, BundleAndInteractLayoutsLoadTheSameTake) {
  TempDir dir;
  const auto take = duet::testing::MakeSyntheticTake(150);
  duet::testing::WriteSyntheticBundle(dir.File("roots/day/take_001"), take);
  duet::testing::WriteSyntheticInteract(dir.File("interact"), take, "007");
  auto bundle = LoadExamples({dir.File("roots")}, {});
  auto interact = LoadExamples({dir.File("interact")}, {.text_dims = 8, .require_face = true});
  ASSERT_TRUE(bundle.ok()) << bundle.status();
  ASSERT_TRUE(interact.ok()) << interact.status();
  ASSERT_EQ(bundle->size(), 1u);
  ASSERT_EQ(interact->size(), 1u);
  const Example& b = (*bundle)[0];
  const Example& i = (*interact)[0];
  EXPECT_EQ(b.frames, 150);
  EXPECT_EQ(i.frames, 150);
  EXPECT_EQ(i.actors[0].name, "001");
  EXPECT_EQ(i.actors[1].name, "002");
  for (size_t a = 0; a < 2; ++a) {
    ASSERT_EQ(b.actors[a].mel.size(), 150u);
    for (size_t t = 0; t < 150; t += 17) {
      for (size_t k = 0; k < 27; ++k) EXPECT_NEAR(b.actors[a].mel[t][k], i.actors[a].mel[t][k], 1e-4);
      EXPECT_NEAR(b.actors[a].bvh[t][5], take.bvh[a][t][5], 1e-6);
      EXPECT_NEAR(b.actors[a].face[t][24], i.actors[a].face[t][24], 1e-5);  // JawOpen
      EXPECT_EQ(b.actors[a].action[t], motion::Action::kStand);
      EXPECT_EQ(i.actors[a].action[t], motion::Action::kStand);
    }
    EXPECT_EQ(i.actors[a].face[0].size(), 52u);  // 51 columns, TongueOut appended as 0
    EXPECT_EQ(b.actors[a].text[0], std::vector<float>(8, 0.0f));  // no sidecar: zeros
  }
}

// A take recorded at 60 fps is conformed to the model's 30 on load: half the frames, each the
// motion, face and label of the 60 fps frame at the same time.
TEST(GeneratorDataTest, ATakeAt60FpsIsConformedToTheModels30) {
  TempDir dir;
  const auto take = duet::testing::MakeSyntheticTake(300);
  const std::string bundle_dir = dir.File("roots/day/take_001");
  duet::testing::WriteSyntheticBundle(bundle_dir, take);
  // The same frames, told as a 60 fps take.
  auto retime = [](const std::string& path, const std::string& from, const std::string& to) {
    std::string text = ReadFileToString(path).value();
    const size_t at = text.find(from);
    ASSERT_NE(at, std::string::npos) << path;
    text.replace(at, text.find('\n', at) - at, to);
    ASSERT_TRUE(WriteFileAtomically(path, text).ok());
  };
  retime(bundle_dir + "/export/scenario.json", "\"house_rate\": \"30\"", "\"house_rate\": \"60\", \"start_timecode\": \"01:00:00:00\"}");
  for (const char* actor : {"A", "B"}) retime(bundle_dir + "/export/" + actor + ".bvh", "Frame Time:", "Frame Time: 0.016666666666666666");
  auto loaded = LoadExamples({dir.File("roots")}, {});
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  const Example& e = (*loaded)[0];
  ASSERT_EQ(e.frames, 150);  // frames 0..299 at 60 fps span 299/60 s: 0..149 at 30
  for (size_t a = 0; a < 2; ++a) {
    ASSERT_EQ(e.actors[a].bvh.size(), 150u);
    ASSERT_EQ(e.actors[a].face.size(), 150u);
    for (size_t t = 0; t < 150; t += 13) {
      for (size_t c : {size_t{0}, size_t{1}, size_t{2}, size_t{5}}) EXPECT_NEAR(e.actors[a].bvh[t][c], take.bvh[a][2 * t][c], 1e-4) << t;
      EXPECT_NEAR(e.actors[a].face[t][24], take.face[a][2 * t][24], 1e-5);
    }
  }
}

// `duet generate --stereo`: one two-channel recording, A left and B right, gives the inputs the
// two mono files give; another channel count is refused by name.
TEST(GeneratorDataTest, AStereoRecordingIsActorALeftAndBRight) {
  TempDir dir;
  const auto take = duet::testing::MakeSyntheticTake(90);
  const auto& a = take.audio[0];
  const auto& b = take.audio[1];
  std::vector<int32_t> both;
  for (size_t i = 0; i < a.size(); ++i) {
    both.push_back(a[i]);
    both.push_back(b[i]);
  }
  ASSERT_TRUE(WriteWav(dir.File("a.wav"), take.sample_rate, 1, a, nullptr).ok());
  ASSERT_TRUE(WriteWav(dir.File("b.wav"), take.sample_rate, 1, b, nullptr).ok());
  ASSERT_TRUE(WriteWav(dir.File("ab.wav"), take.sample_rate, 2, both, nullptr).ok());
  auto mono = InputsFromAudio(dir.File("a.wav"), dir.File("b.wav"), "", 8);
  auto stereo = InputsFromStereo(dir.File("ab.wav"), "", 8);
  ASSERT_TRUE(mono.ok() && stereo.ok()) << stereo.status();
  ASSERT_EQ(stereo->frames, mono->frames);
  for (size_t i = 0; i < 2; ++i) {
    for (size_t t = 0; t < static_cast<size_t>(mono->frames); t += 7) {
      for (size_t k = 0; k < 27; ++k) EXPECT_NEAR(stereo->actors[i].mel[t][k], mono->actors[i].mel[t][k], 1e-5);
    }
  }
  // The two actors' mels differ (A speaks first): the channels were not mixed.
  EXPECT_GT(std::abs(stereo->actors[0].mel[15][5] - stereo->actors[1].mel[15][5]), 0.1);
  auto refused = InputsFromStereo(dir.File("a.wav"), "", 8);
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(refused.status().message().find("1 channels"), std::string::npos) << refused.status();
}

// `duet inspect`: per take and actor, the joints, units, rates, audio and action counts the
// loader sees; a file off the layout and a take without its partner are reported, not fatal.
TEST(GeneratorDataTest, InspectSaysWhatTheLoaderUnderstands) {
  TempDir dir;
  const auto take = duet::testing::MakeSyntheticTake(150);
  duet::testing::WriteSyntheticBundle(dir.File("data/roots/day/take_001"), take);
  duet::testing::WriteSyntheticInteract(dir.File("data/interact"), take, "007");
  duet::testing::WriteText(dir.File("data/interact/bvhs/notes.bvh"), "not a take");
  std::filesystem::copy_file(dir.File("data/interact/bvhs/20231119_001_007.bvh"), dir.File("data/interact/bvhs/20231120_003_009.bvh"));
  auto in = InspectData({dir.File("data")});
  ASSERT_TRUE(in.ok()) << in.status();
  const nlohmann::json j = InspectionJson(*in);
  ASSERT_EQ(j["takes"].size(), 3u);  // the bundle, the InterAct take, the one without a partner
  const nlohmann::json& bundle = j["takes"][0];
  EXPECT_EQ(bundle["layout"], "bundle");
  ASSERT_EQ(bundle["actors"].size(), 2u);
  const nlohmann::json& a = bundle["actors"][0];
  EXPECT_EQ(a["joints"]["hips"], "Hips");
  EXPECT_EQ(a["joints"]["left_foot"], "LeftFoot");
  EXPECT_EQ(a["units"], "cm");
  EXPECT_EQ(a["up"], "+Y");
  EXPECT_EQ(a["source_frames"], 150);
  EXPECT_EQ(a["audio_rate"], take.sample_rate);
  EXPECT_EQ(a["actions_from"], "labels");
  EXPECT_EQ(a["actions"]["SIT"].get<int64_t>() + a["actions"]["WALK"].get<int64_t>() + a["actions"]["STAND"].get<int64_t>(), 150);
  EXPECT_EQ(a["actions"]["STAND"], 150);
  bool partner_missing = false;
  for (const auto& t : j["takes"]) {
    for (const auto& w : t["warnings"]) partner_missing |= w.get<std::string>().find("partner is missing") != std::string::npos;
  }
  EXPECT_TRUE(partner_missing) << j.dump(1);
  ASSERT_EQ(j["skipped"].size(), 1u);
  EXPECT_NE(j["skipped"][0].get<std::string>().find("notes.bvh"), std::string::npos);
  EXPECT_NE(InspectionText(*in).find("1 files skipped"), std::string::npos);
  EXPECT_EQ(InspectData({dir.File("none")}).status().code(), absl::StatusCode::kNotFound);
}

// The loader passes over what does not fit its layout and says why, and loads the rest; loose
// BVH files are not a layout, and the error says what one is.
TEST(GeneratorDataTest, TheLoaderSkipsWhatDoesNotFitAndSaysWhy) {
  TempDir dir;
  const auto take = duet::testing::MakeSyntheticTake(150);
  duet::testing::WriteSyntheticInteract(dir.File("data/interact"), take, "007");
  duet::testing::WriteText(dir.File("data/interact/bvhs/notes.bvh"), "not a take");
  duet::testing::WriteText(dir.File("data/interact/bvhs/README.txt"), "about the takes");
  std::filesystem::copy_file(dir.File("data/interact/bvhs/20231119_001_007.bvh"), dir.File("data/interact/bvhs/20231120_003_009.bvh"));
  std::filesystem::copy_file(dir.File("data/interact/wav/20231119_001_007.wav"), dir.File("data/interact/wav/20231120_003_009.wav"));
  std::filesystem::copy_file(dir.File("data/interact/bvhs/20231119_001_007.bvh"), dir.File("data/interact/bvhs/20231121_004_010.bvh"));
  LoadReport report;
  auto loaded = LoadExamples({dir.File("data")}, {}, &report);
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ(loaded->size(), 1u);
  ASSERT_EQ(report.skipped.size(), 4u) << absl::StrJoin(report.skipped, "\n");
  auto said = [&](const std::string& what) {
    for (const std::string& s : report.skipped) {
      if (s.find(what) != std::string::npos) return true;
    }
    return false;
  };
  EXPECT_TRUE(said("notes.bvh: not <date>_<actor>_<scenario>.bvh"));
  EXPECT_TRUE(said("README.txt: not <date>_<actor>_<scenario>.bvh"));
  EXPECT_TRUE(said("20231120_009: 1 actors (003), a take needs two: its partner is missing"));
  EXPECT_TRUE(said("20231121_004_010.bvh: no wav/20231121_004_010.wav"));
  // A take whose file fits the layout but does not parse is an error naming the file.
  duet::testing::WriteText(dir.File("data/interact/bvhs/20231122_005_011.bvh"), "HIERARCHY\nROOT x\n{\n");
  std::filesystem::copy_file(dir.File("data/interact/bvhs/20231119_002_007.bvh"), dir.File("data/interact/bvhs/20231122_006_011.bvh"));
  for (const char* stem : {"20231122_005_011", "20231122_006_011"}) {
    std::filesystem::copy_file(dir.File("data/interact/wav/20231119_001_007.wav"), dir.File(std::string("data/interact/wav/") + stem + ".wav"));
  }
  auto broken = LoadExamples({dir.File("data")}, {});
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(broken.status().message().find("20231122_005_011.bvh"), std::string::npos) << broken.status();
  // Loose clips.
  std::filesystem::create_directories(dir.File("loose"));
  std::filesystem::copy_file(dir.File("data/interact/bvhs/20231119_001_007.bvh"), dir.File("loose/walk.bvh"));
  auto loose = LoadExamples({dir.File("loose")}, {});
  EXPECT_EQ(loose.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(loose.status().message().find("1 loose .bvh files are not a layout"), std::string::npos) << loose.status();
}

TEST(GeneratorDataTest, TextSidecarIsReadAndCheckedAgainstTheModelsWidth) {
  TempDir dir;
  duet::testing::WriteText(dir.File("t.csv"), "frame,t0,t1\n0,0.5,-1\n3,2,3\n");
  auto text = ReadTextSidecar(dir.File("t.csv"), 5, 4);
  ASSERT_TRUE(text.ok()) << text.status();
  EXPECT_EQ((*text)[0], (std::vector<float>{0.5f, -1.0f, 0, 0}));
  EXPECT_EQ((*text)[1], (std::vector<float>(4, 0.0f)));
  EXPECT_EQ((*text)[3], (std::vector<float>{2, 3, 0, 0}));
  EXPECT_FALSE(ReadTextSidecar(dir.File("t.csv"), 5, 1).ok());  // wider than the model takes
  duet::testing::WriteText(dir.File("bad.csv"), "frame,t0\nx,1\n");
  EXPECT_FALSE(ReadTextSidecar(dir.File("bad.csv"), 5, 4).ok());
}

TEST(GeneratorDataTest, MalformedInputsAreNamedErrors) {
  TempDir dir;
  duet::testing::WriteText(dir.File("bad.npy"), "not numpy");
  EXPECT_EQ(ReadNpy(dir.File("bad.npy")).status().code(), absl::StatusCode::kInvalidArgument);
  duet::testing::WriteText(dir.File("a.csv"), "action\nSIT\nJUMP\n");
  auto a = ReadActionsCsv(dir.File("a.csv"), "A");
  EXPECT_FALSE(a.ok());
  EXPECT_NE(a.status().message().find("JUMP"), std::string::npos);
  EXPECT_EQ(LoadExamples({dir.File("nothing")}, {}).status().code(), absl::StatusCode::kNotFound);
}

// Two actors 2 m apart on X; B's heading varies.
std::vector<double> Standing(double x, double yaw_deg) {
  const motion::Skeleton& sk = motion::StudioSkeleton();
  motion::Pose p;
  p.rotation.assign(sk.joints.size(), motion::Mat3::Identity());
  p.translation.resize(sk.joints.size());
  for (size_t j = 0; j < sk.joints.size(); ++j) p.translation[j] = sk.joints[j].offset;
  p.translation[0] = {x, 93, 0};
  p.rotation[0] = motion::EulerToMatrix({2, 0, 1}, {0, 0, yaw_deg});
  return motion::FrameFromPose(sk, p);
}

TEST(GeneratorDataTest, FacingFlagIsTheSixtyDegreeArc) {
  const motion::Skeleton& sk = motion::StudioSkeleton();
  const std::vector<std::vector<double>> a = {Standing(-100, 90), Standing(-100, 90 + 25), Standing(-100, 90 - 35),
                                              Standing(-100, -90)};
  const std::vector<std::vector<double>> b(4, Standing(100, -90));
  EXPECT_EQ(FacingFlags(sk, a, b), (std::vector<uint8_t>{1, 1, 0, 0}));
  EXPECT_EQ(FacingFlags(sk, b, a), (std::vector<uint8_t>{1, 1, 1, 1}));
}

TEST(GeneratorDataTest, PoseVectorsDecodeBackToTheSameMotion) {
  const auto take = duet::testing::MakeSyntheticTake(90);
  const motion::Skeleton& sk = motion::StudioSkeleton();
  PoseVectorCodec codec(sk);
  RootTrack track;
  const auto v = codec.Encode(take.bvh[1], &track);
  ASSERT_EQ(static_cast<int>(v[0].size()), codec.dims());
  EXPECT_NEAR(track.x[0], 100, 1e-9);
  EXPECT_NEAR(track.yaw[0], -std::numbers::pi / 2, 1e-9);
  const auto back = codec.Decode(v, track.x[0], track.z[0], track.yaw[0]);
  for (size_t t = 0; t < v.size(); t += 7) {
    const auto p0 = motion::ForwardKinematics(sk, motion::PoseFromFrame(sk, take.bvh[1][t]));
    const auto p1 = motion::ForwardKinematics(sk, motion::PoseFromFrame(sk, back[t]));
    for (size_t j = 0; j < p0.size(); ++j) {
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(p0[j][static_cast<size_t>(k)], p1[j][static_cast<size_t>(k)], 1e-3);
    }
  }
}

TEST(GeneratorModelTest, DenoisersTakeAndReturnTheConfiguredShapes) {
  BodyConfig body;
  body.pose_dims = 10;
  body.cond_dims = 7;
  body.layers = 3;
  body.channels = 16;
  BodyDenoiser joint(body);
  EXPECT_EQ(joint->forward(torch::randn({2, 40, 20}), torch::tensor({0L, 149L}), torch::randn({2, 40, 18})).sizes(),
            (std::vector<int64_t>{2, 40, 20}));
  body.partner = false;
  BodyDenoiser solo(body);
  EXPECT_EQ(solo->forward(torch::randn({1, 33, 10}), torch::tensor({5L}), torch::randn({1, 33, 7})).sizes(),
            (std::vector<int64_t>{1, 33, 10}));
  FaceConfig face;
  face.channels = 16;
  face.layers = 1;
  FaceDenoiser f(face);
  const auto out = f->forward(torch::randn({2, 50, 52}), torch::tensor({1L, 2L}), torch::randn({2, 50, 54}),
                              torch::tensor({0L, 1L}), torch::tensor({1.0f, 0.0f}));
  EXPECT_EQ(out.sizes(), (std::vector<int64_t>{2, 50, 52}));
  // Prefix tokens are unbiased; frames get the periodic bias; audio attention is a band.
  const torch::Tensor self = f->SelfBias(70);
  EXPECT_EQ(self.sizes(), (std::vector<int64_t>{4, 70, 73}));
  EXPECT_EQ(self.narrow(2, 0, 3).abs().max().item<float>(), 0.0f);
  EXPECT_EQ(self[0][0][3].item<float>(), 0.0f);
  EXPECT_LT(self[0][0][3 + 65].item<float>(), 0.0f);
  const torch::Tensor band = f->AlignmentBias(10);
  EXPECT_EQ(band[0][5][7].item<float>(), 0.0f);
  EXPECT_TRUE(std::isinf(band[0][5][8].item<float>()));
}

TEST(GeneratorModelTest, InpaintingPinsTheKnownFramesExactly) {
  const NoiseSchedule s = NoiseSchedule::Linear(150, 0.01, 0.7);
  DdimOptions o;
  o.steps = 10;
  o.known = torch::full({1, 20, 3}, 0.7f);
  o.known_mask = torch::zeros({1, 20, 3}, torch::kBool);
  o.known_mask.narrow(1, 0, 5).fill_(true);
  at::Generator gen = at::detail::createCPUGenerator(3);
  const Denoiser zero = [](const torch::Tensor& x, int64_t) { return torch::zeros_like(x); };
  const torch::Tensor x = SampleDdim(s, zero, Prediction::kSample, {1, 20, 3}, o, gen);
  EXPECT_TRUE(torch::equal(x.narrow(1, 0, 5), o.known.narrow(1, 0, 5)));
  EXPECT_LT(x.narrow(1, 5, 15).abs().max().item<float>(), 1e-4);  // x0 = 0 elsewhere
}

class GeneratorTrainingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    for (int k = 0; k < 3; ++k) {
      duet::testing::WriteSyntheticBundle(dir_->File("data/take_" + std::to_string(k)), duet::testing::MakeSyntheticTake(240, 1.3 * k));
    }
  }
  static void TearDownTestSuite() { delete dir_; }
  static TrainOptions Options(const std::string& model, const std::string& out, int64_t steps) {
    TrainOptions o;
    o.model = model;
    o.data = {dir_->File("data")};
    o.out = dir_->File(out);
    o.steps = steps;
    o.batch = 8;
    o.window = 64;
    o.warmup = 10;
    o.learning_rate = 1e-3;
    o.checkpoint_every = 1000;
    o.progress = false;
    o.threads = 1;  // one thread: CPU kernels then reduce in a fixed order
    o.config_json = model == "face" ? R"({"channels": 32, "layers": 1, "diffusion_steps": 100})"
                                    : R"({"channels": 32, "layers": 2, "heads": 2})";
    return o;
  }
  static TempDir* dir_;
};
TempDir* GeneratorTrainingTest::dir_ = nullptr;

TEST_F(GeneratorTrainingTest, ShortRunsLowerTheLoss) {
  for (const char* model : {"body", "body-solo", "face"}) {
    auto r = Train(Options(model, std::string(model) + ".pt", 400));
    ASSERT_TRUE(r.ok()) << model << ": " << r.status();
    EXPECT_LT(r->fixed_loss_after, 0.8 * r->fixed_loss_before) << model << " " << r->fixed_loss_before << " -> " << r->fixed_loss_after;
    auto meta = ReadCheckpointMeta(dir_->File(std::string(model) + ".pt"));
    ASSERT_TRUE(meta.ok());
    EXPECT_EQ((*meta)["step"], 400);
    EXPECT_EQ((*meta)["kind"], model);
    EXPECT_TRUE((*meta)["scalers"].contains("pose"));
    EXPECT_NE((*meta)["skeleton_bvh"].get<std::string>().find("HIERARCHY"), std::string::npos);
  }
}

TEST_F(GeneratorTrainingTest, ResumingGivesTheSameModelAsOneRun) {
  ASSERT_TRUE(Train(Options("body", "straight.pt", 40)).ok());
  ASSERT_TRUE(Train(Options("body", "resumed.pt", 20)).ok());
  TrainOptions more = Options("body", "resumed.pt", 40);
  more.resume = true;
  auto r = Train(more);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->steps, 20);
  auto a = Generator::Load(dir_->File("straight.pt"), "");
  auto b = Generator::Load(dir_->File("resumed.pt"), "");
  ASSERT_TRUE(a.ok() && b.ok());
  Example in = LoadExamples({dir_->File("data")}, {}).value()[0];
  GenerateOptions o;
  o.body_steps = 5;
  const auto ra = (*a)->Generate(in, DefaultPlacement(), o).value();
  const auto rb = (*b)->Generate(in, DefaultPlacement(), o).value();
  for (size_t t = 0; t < ra.bvh[0].size(); t += 11) {
    for (size_t c = 0; c < ra.bvh[0][t].size(); ++c) EXPECT_NEAR(ra.bvh[0][t][c], rb.bvh[0][t][c], 1e-3);
  }
  // A config that differs from the checkpoint's is refused rather than mixed.
  TrainOptions other = more;
  other.config_json = R"({"channels": 48, "layers": 2, "heads": 2})";
  EXPECT_EQ(Train(other).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(GeneratorTrainingTest, ASeedReproducesAPreviewBitForBitAcrossWindows) {
  ASSERT_TRUE(Train(Options("body", "gen_body.pt", 30)).ok());
  ASSERT_TRUE(Train(Options("face", "gen_face.pt", 30)).ok());
  auto g = Generator::Load(dir_->File("gen_body.pt"), dir_->File("gen_face.pt"));
  ASSERT_TRUE(g.ok()) << g.status();
  Example in = LoadExamples({dir_->File("data")}, {}).value()[0];
  GenerateOptions o;
  o.seed = 42;
  o.body_steps = 4;
  o.face_steps = 4;
  o.window = 100;  // 240 frames: three windows with in-painted overlaps
  o.overlap = 30;
  const auto r1 = (*g)->Generate(in, DefaultPlacement(), o).value();
  const auto r2 = (*g)->Generate(in, DefaultPlacement(), o).value();
  o.seed = 43;
  const auto r3 = (*g)->Generate(in, DefaultPlacement(), o).value();
  ASSERT_EQ(r1.bvh[0].size(), 240u);
  ASSERT_EQ(r1.face[1].size(), 240u);
  EXPECT_EQ(r1.bvh, r2.bvh);
  EXPECT_EQ(r1.face, r2.face);
  EXPECT_NE(r1.bvh, r3.bvh);
  EXPECT_EQ(r1.stats.body_calls, 3 * 4);
  EXPECT_EQ(r1.stats.face_calls, 3 * 4);
  // Placement: the first frame starts where it was asked to.
  const Placement p = PlacementFromFrame(r1.skeleton, r1.bvh[1][0]);
  EXPECT_NEAR(p.x, 100, 1e-6);
  // Cancelling stops the sampler.
  std::atomic<bool> cancel{true};
  o.cancel = &cancel;
  EXPECT_EQ((*g)->Generate(in, DefaultPlacement(), o).status().code(), absl::StatusCode::kCancelled);

  TempDir out;
  auto files = WritePreview(out.File("preview"), r1, in, 108000, FrameRate(), {{"seed", 42}});
  ASSERT_TRUE(files.ok()) << files.status();
  auto bvh = motion::ReadBvhFile(out.File("preview/A.bvh"));
  ASSERT_TRUE(bvh.ok());
  EXPECT_EQ(bvh->frames.size(), 240u);
  auto face = ReadLiveLinkCsv(out.File("preview/B_face.csv"));
  ASSERT_TRUE(face.ok());
  EXPECT_EQ(face->size(), 240u);
  auto csv = ReadFileToString(out.File("preview/A_face.csv")).value();
  EXPECT_NE(csv.find("\n01:00:00:00.000,61,"), std::string::npos);
  auto png = ReadFileToString(out.File("preview/preview.png")).value();
  EXPECT_EQ(png.substr(0, 8), "\x89PNG\r\n\x1a\n");
  auto gen_json = ReadFileToString(out.File("preview/generation.json")).value();
  EXPECT_NE(gen_json.find("\"seed\": 42"), std::string::npos);
  EXPECT_NE(gen_json.find("\"start_timecode\": \"01:00:00:00\""), std::string::npos);

  // A 25 fps take's preview is at 25 fps: 240 generated frames are 8 s, 200 house frames.
  const FrameRate pal = FrameRate::Parse("25").value();
  ASSERT_TRUE(WritePreview(out.File("p25"), r1, in, 90000, pal, {}, 200).ok());
  auto bvh25 = motion::ReadBvhFile(out.File("p25/A.bvh"));
  ASSERT_TRUE(bvh25.ok());
  EXPECT_NEAR(bvh25->frame_time, 0.04, 1e-9);
  ASSERT_EQ(bvh25->frames.size(), 200u);
  // House frame 50 (2 s) is generated frame 60, resampled exactly onto it.
  const auto own = SourceBvh(r1, 0);
  for (size_t c = 0; c < own.frames[60].size(); ++c) EXPECT_NEAR(bvh25->frames[50][c], own.frames[60][c], 1e-6) << c;
  auto face25 = ReadLiveLinkCsv(out.File("p25/B_face.csv"));
  ASSERT_TRUE(face25.ok());
  ASSERT_EQ(face25->size(), 200u);
  EXPECT_NEAR((*face25)[50][24], r1.face[1][60][24], 1e-5);  // JawOpen
  const std::string csv25 = ReadFileToString(out.File("p25/B_face.csv")).value();
  EXPECT_NE(csv25.find("\n01:00:02:00.000,61,"), std::string::npos);  // row 50: 2 s in, at 25 fps
}

// The face keeps its training data's blinks: the synthetic takes blink every 3 s (left eye), so
// the face file carries that process and a preview blinks both eyes together, 90 frames apart;
// without it (data_blinks off) only the eyelid channels change.
TEST_F(GeneratorTrainingTest, TheFaceBlinksAsItsTrainingDataDid) {
  ASSERT_TRUE(Train(Options("body", "blink_body.pt", 20)).ok());
  ASSERT_TRUE(Train(Options("face", "blink_face.pt", 20)).ok());
  const nlohmann::json meta = ReadCheckpointMeta(dir_->File("blink_face.pt")).value();
  ASSERT_TRUE(meta.contains("blinks"));
  const features::BlinkModel fitted = features::BlinkModel::FromJson(meta["blinks"]).value();
  EXPECT_NEAR(fitted.per_minute(), 20, 0.5);
  auto g = Generator::Load(dir_->File("blink_body.pt"), dir_->File("blink_face.pt"));
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_NE((*g)->Info().face_summary.find("blinks drawn from its data's (20.0 a minute)"), std::string::npos)
      << (*g)->Info().face_summary;
  Example in = LoadExamples({dir_->File("data")}, {}).value()[0];
  GenerateOptions o;
  o.body_steps = 3;
  o.face_steps = 3;
  const GenerateResult with = (*g)->Generate(in, DefaultPlacement(), o).value();
  o.data_blinks = false;
  const GenerateResult without = (*g)->Generate(in, DefaultPlacement(), o).value();
  const auto left = static_cast<size_t>(ArkitIndex("EyeBlinkLeft"));
  const auto right = static_cast<size_t>(ArkitIndex("EyeBlinkRight"));
  for (size_t a = 0; a < 2; ++a) {
    auto eye = [&](const GenerateResult& r, size_t k) {
      std::vector<float> w;
      for (const auto& f : r.face[a]) w.push_back(f[k]);
      return w;
    };
    const std::vector<int64_t> blinks = features::FindBlinks(eye(with, left));
    EXPECT_EQ(blinks, features::FindBlinks(eye(with, right))) << "both eyes together";
    // 240 frames at one blink every 90: two or three.
    EXPECT_GE(blinks.size(), 2u) << a;
    EXPECT_LE(blinks.size(), 3u) << a;
    for (size_t i = 1; i < blinks.size(); ++i) EXPECT_NEAR(static_cast<double>(blinks[i] - blinks[i - 1]), 90, 1) << a;
    for (size_t t = 0; t < with.face[a].size(); ++t) {
      for (size_t k = 0; k < with.face[a][t].size(); ++k) {
        if (k == left || k == right) continue;
        ASSERT_EQ(with.face[a][t][k], without.face[a][t][k]) << a << " " << t << " " << k;
      }
    }
  }
  EXPECT_EQ(with.bvh, without.bvh);
}

// The two-person body listens to both voices: A's motion changes when B's audio changes and when
// A's own audio is silenced. The single-person ablation is the control: B's audio cannot reach A.
TEST_F(GeneratorTrainingTest, TheBodyFollowsItsOwnAudioAndItsPartnersAndTheSoloModelOnlyItsOwn) {
  ASSERT_TRUE(Train(Options("body", "dep_body.pt", 30)).ok());
  ASSERT_TRUE(Train(Options("body-solo", "dep_solo.pt", 30)).ok());
  Example in = LoadExamples({dir_->File("data")}, {}).value()[0];
  Example partner = in, silent = in;
  std::reverse(partner.actors[1].mel.begin(), partner.actors[1].mel.end());
  const std::vector<float> quiet(kMelBands, static_cast<float>(std::log(1e-10)));
  for (auto& row : silent.actors[0].mel) row = quiet;
  GenerateOptions o;
  o.seed = 5;
  o.body_steps = 4;
  o.action_constraints = false;  // the sampler's own output
  auto change = [](const GenerateResult& a, const GenerateResult& b, size_t actor) {
    double sum = 0;
    int64_t n = 0;
    for (size_t t = 0; t < a.bvh[actor].size(); ++t) {
      for (size_t c = 0; c < a.bvh[actor][t].size(); ++c, ++n) sum += std::abs(a.bvh[actor][t][c] - b.bvh[actor][t][c]);
    }
    return sum / static_cast<double>(std::max<int64_t>(1, n));
  };
  auto joint = Generator::Load(dir_->File("dep_body.pt"), "").value();
  const auto base = joint->Generate(in, DefaultPlacement(), o).value();
  EXPECT_GT(change(base, joint->Generate(partner, DefaultPlacement(), o).value(), 0), 1e-3);
  EXPECT_GT(change(base, joint->Generate(silent, DefaultPlacement(), o).value(), 0), 1e-3);
  auto solo = Generator::Load(dir_->File("dep_solo.pt"), "").value();
  const auto solo_base = solo->Generate(in, DefaultPlacement(), o).value();
  EXPECT_EQ(change(solo_base, solo->Generate(partner, DefaultPlacement(), o).value(), 0), 0);
  EXPECT_GT(change(solo_base, solo->Generate(silent, DefaultPlacement(), o).value(), 0), 1e-3);
}

// STAND labels hold through a real generation: with the label constraints the root stays near
// where it stood and the hips near the training data's standing height (the model files keep
// both). The constraints themselves: MotionTest.ConstraintsHoldAStandingRootAndLeaveWalkingAlone.
TEST_F(GeneratorTrainingTest, LabelConstraintsKeepAStandingActorInPlace) {
  ASSERT_TRUE(Train(Options("body", "stand_body.pt", 30)).ok());
  auto g = Generator::Load(dir_->File("stand_body.pt"), "").value();
  Example in = LoadExamples({dir_->File("data")}, {}).value()[0];
  for (ActorTrack& a : in.actors) a.action.assign(static_cast<size_t>(in.frames), motion::Action::kStand);
  GenerateOptions o;
  o.body_steps = 4;
  const auto held = g->Generate(in, DefaultPlacement(), o).value();
  const auto meta = ReadCheckpointMeta(dir_->File("stand_body.pt")).value();
  const double standing = meta["standing_hips"][""].get<double>();
  const double step = meta["standing_step_p95_cm"].get<double>();
  for (size_t a = 0; a < 2; ++a) {
    const auto first = motion::PoseFromFrame(held.skeleton, held.bvh[a][0]).translation[0];
    for (size_t t = 0; t < held.bvh[a].size(); ++t) {
      const auto p = motion::PoseFromFrame(held.skeleton, held.bvh[a][t]).translation[0];
      EXPECT_LE(std::hypot(p[0] - first[0], p[2] - first[2]), step * static_cast<double>(t) + 1e-9) << t;
      EXPECT_LT(std::abs(p[1] - standing), 12 + 1e-9) << t;
    }
  }
}

// Real data through the pipeline: the Bandai Namco clips paired with the two voices of the real
// conversation (duet pair-clips) load as their own skeleton in the model frame, the walk labelled
// WALK and the rest STAND; a short training run and a generation write BVH on each actor's own
// Bandai skeleton: joint_Root static at its zeros, the hierarchy and channel orders as the clips'.
TEST(GeneratorRealDataTest, BandaiClipsWithARealConversationTrainAndGenerateOnTheBandaiSkeleton) {
  const std::string shared = std::string(DUET_SOURCE_DIR) + "/../shared/data";
  if (!std::filesystem::exists(shared + "/mocap")) GTEST_SKIP() << "../shared/data is not here (a clone outside the workplace)";
  TempDir dir;
  auto pairs = MakeClipPairs({.mocap = shared + "/mocap", .audio = shared + "/audio/conversation_16k.wav",
                              .rttm = shared + "/audio/conversation_16k.rttm", .out = dir.File("real")});
  ASSERT_TRUE(pairs.ok()) << pairs.status();
  ASSERT_EQ(pairs->takes.size(), 4u);
  auto examples = LoadExamples({dir.File("real")}, {});
  ASSERT_TRUE(examples.ok()) << examples.status();
  ASSERT_EQ(examples->size(), 4u);
  const motion::Bvh walk = motion::ReadBvhFile(shared + "/mocap/bandai1_walk_normal_001.bvh").value();
  int walkers = 0;
  for (const Example& e : *examples) {
    EXPECT_EQ(e.skeleton.joints[0].name, "Hips") << e.name;
    for (const ActorTrack& a : e.actors) {
      ASSERT_TRUE(a.source) << e.name;
      int walking = 0;
      for (motion::Action x : a.action) walking += x == motion::Action::kWalk ? 1 : 0;
      // The walk clip is the only one whose first frame walks away from its origin.
      const bool is_walk = std::abs(a.source->source().joints[1].offset[2] - walk.skeleton.joints[1].offset[2]) < 1e-9 &&
                           std::abs(a.source->source().joints[1].offset[0] - walk.skeleton.joints[1].offset[0]) < 1e-9;
      if (is_walk) {
        ++walkers;
        EXPECT_GT(walking, e.frames * 8 / 10) << e.name << " " << a.name;
      } else {
        EXPECT_LT(walking, e.frames / 10) << e.name << " " << a.name;
      }
    }
  }
  EXPECT_EQ(walkers, 2);  // the walk clip is in two pairs

  TrainOptions o;
  o.model = "body";
  o.data = {dir.File("real")};
  o.out = dir.File("real_body.pt");
  o.steps = 20;
  o.batch = 4;
  o.window = 64;
  o.warmup = 5;
  o.progress = false;
  o.threads = 1;
  o.config_json = R"({"channels": 32, "layers": 1, "heads": 2})";
  auto trained = Train(o);
  ASSERT_TRUE(trained.ok()) << trained.status();
  auto g = Generator::Load(dir.File("real_body.pt"), "");
  ASSERT_TRUE(g.ok()) << g.status();
  const Example& in = (*examples)[0];
  GenerateOptions go;
  go.body_steps = 3;
  auto r = (*g)->Generate(in, DefaultPlacement(), go);
  ASSERT_TRUE(r.ok()) << r.status();
  auto files = WritePreview(dir.File("preview"), *r, in, 0, FrameRate(), {});
  ASSERT_TRUE(files.ok()) << files.status();
  for (size_t a = 0; a < 2; ++a) {
    auto out = motion::ReadBvhFile(dir.File("preview/" + in.actors[a].name + ".bvh"));
    ASSERT_TRUE(out.ok()) << out.status();
    const motion::Skeleton& own = in.actors[a].source->source();
    ASSERT_EQ(out->skeleton.joints.size(), own.joints.size());
    for (size_t j = 0; j < own.joints.size(); ++j) {
      EXPECT_EQ(out->skeleton.joints[j].name, own.joints[j].name);
      EXPECT_EQ(out->skeleton.joints[j].channels, own.joints[j].channels);
      for (size_t c = 0; c < 3; ++c) EXPECT_NEAR(out->skeleton.joints[j].offset[c], own.joints[j].offset[c], 1e-6);  // this actor's bones
    }
    EXPECT_EQ(out->skeleton.joints[0].name, "joint_Root");
    ASSERT_EQ(out->frames.size(), static_cast<size_t>(in.frames));
    for (const auto& f : out->frames) {
      for (size_t ch = 0; ch < 6; ++ch) ASSERT_EQ(f[ch], 0.0);
    }
    // Read back and brought to the model frame, it is the motion generated.
    const auto model = in.actors[a].source->ToModel(out->frames);
    for (size_t t = 0; t < model.size(); t += 13) {
      const auto w = motion::ForwardKinematics(r->skeleton, motion::PoseFromFrame(r->skeleton, model[t]));
      const auto want = motion::ForwardKinematics(r->skeleton, motion::PoseFromFrame(r->skeleton, r->bvh[a][t]));
      for (size_t j = 0; j < w.size(); ++j) {
        for (size_t c = 0; c < 3; ++c) EXPECT_NEAR(w[j][c], want[j][c], 1e-4) << "frame " << t << " joint " << j;
      }
    }
  }
  // The two actors of a pair keep their own clips' bones (Bandai's hips offsets differ by clip).
  EXPECT_NE(in.actors[0].source->source().joints[1].offset, in.actors[1].source->source().joints[1].offset);
}

TEST(PngTest, DecodesBackToTheSamePixels) {
  Raster r(37, 11, {1, 2, 3});
  r.Line(0, 0, 36, 10, {200, 100, 50}, 2);
  const std::string png = r.EncodePng();
  // IHDR: width, height, 8-bit RGB; IDAT inflates to filter byte + RGB rows.
  ASSERT_EQ(png.substr(12, 4), "IHDR");
  EXPECT_EQ(static_cast<unsigned char>(png[19]), 37);
  EXPECT_EQ(static_cast<unsigned char>(png[23]), 11);
  const size_t idat = png.find("IDAT");
  ASSERT_NE(idat, std::string::npos);
  const uint32_t len = (static_cast<uint32_t>(static_cast<unsigned char>(png[idat - 4])) << 24) |
                       (static_cast<uint32_t>(static_cast<unsigned char>(png[idat - 3])) << 16) |
                       (static_cast<uint32_t>(static_cast<unsigned char>(png[idat - 2])) << 8) |
                       static_cast<unsigned char>(png[idat - 1]);
  std::string raw(11 * (37 * 3 + 1), '\0');
  uLongf raw_len = raw.size();
  ASSERT_EQ(uncompress(reinterpret_cast<Bytef*>(raw.data()), &raw_len, reinterpret_cast<const Bytef*>(png.data() + idat + 4), len), Z_OK);
  ASSERT_EQ(raw_len, raw.size());
  for (int y = 0; y < 11; ++y) {
    for (int x = 0; x < 37; ++x) {
      const size_t i = static_cast<size_t>(y) * (37 * 3 + 1) + 1 + static_cast<size_t>(x) * 3;
      const Rgb c = r.Get(x, y);
      EXPECT_EQ(static_cast<unsigned char>(raw[i]), c.r);
      EXPECT_EQ(static_cast<unsigned char>(raw[i + 2]), c.b);
    }
  }
  EXPECT_EQ(r.Get(0, 0).r, 200);
  EXPECT_EQ(r.Get(20, 0).r, 1);
}

}  // namespace
}  // namespace duet::gen
