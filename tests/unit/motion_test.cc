#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/motion/bvh.h"
#include "generator/motion/conform.h"
#include "generator/motion/constraints.h"
#include "generator/motion/representation.h"
#include "generator/motion/skeleton_map.h"
#include "duet/motion/studio_skeleton.h"

namespace duet::motion {
namespace {

namespace fs = std::filesystem;

double AngleDiff(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180) d -= 360;
  if (d < -180) d += 360;
  return std::abs(d);
}

double MatDiff(const Mat3& a, const Mat3& b) {
  double d = 0;
  for (size_t i = 0; i < 9; ++i) d = std::max(d, std::abs(a.m[i] - b.m[i]));
  return d;
}

TEST(RotationTest, EulerRoundTripsInEveryOrder) {
  const std::array<std::array<int, 3>, 6> orders = {{{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}}};
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> outer(-179.9, 179.9), middle(-89.5, 89.5);
  for (const auto& order : orders) {
    for (int i = 0; i < 500; ++i) {
      const Vec3 e{outer(rng), middle(rng), outer(rng)};
      const Mat3 r = EulerToMatrix(order, e);
      const Vec3 back = MatrixToEuler(order, r);
      for (int k = 0; k < 3; ++k) ASSERT_NEAR(back[static_cast<size_t>(k)], e[static_cast<size_t>(k)], 1e-7);
    }
  }
  // Known matrix: 90 degrees about z maps x to y.
  const Vec3 y = AxisRotation(2, 90) * Vec3{1, 0, 0};
  EXPECT_NEAR(y[1], 1, 1e-12);
}

TEST(RotationTest, ExpAndLogAreInverse) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0, 1);
  for (int i = 0; i < 1000; ++i) {
    Vec3 w{n(rng), n(rng), n(rng)};
    const double len = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    const double angle = (i % 4 == 0) ? 1e-9 : (i % 4 == 1) ? 3.14159 : std::fmod(len, 3.1);
    for (double& c : w) c *= angle / len;
    const Vec3 back = LogMap(ExpMap(w));
    for (int k = 0; k < 3; ++k) ASSERT_NEAR(back[static_cast<size_t>(k)], w[static_cast<size_t>(k)], 1e-6) << angle;
    ASSERT_LT(MatDiff(ExpMap(back), ExpMap(w)), 1e-9);
  }
}

const char* kSmallBvh =
    "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n"
    "\tJOINT Spine\n\t{\n\t\tOFFSET 0 10 0\n\t\tCHANNELS 3 Yrotation Xrotation Zrotation\n"
    "\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 5 0\n\t\t}\n\t}\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n"
    "1 90 2 0 0 0 0 0 0\n1 90 3 0 90 0 90 0 0\n";

TEST(BvhTest, ParsesTabsThreeChannelJointsAndAnyOrder) {
  auto bvh = ParseBvh(kSmallBvh);
  ASSERT_TRUE(bvh.ok()) << bvh.status();
  ASSERT_EQ(bvh->skeleton.joints.size(), 2u);
  EXPECT_EQ(bvh->skeleton.channel_count, 9);
  EXPECT_EQ(bvh->skeleton.joints[1].rotation_axes, (std::array<int, 3>{1, 0, 2}));
  EXPECT_TRUE(bvh->skeleton.joints[1].has_end_site);
  // Frame 2: the root turned 90 degrees about y; the spine yawed 90 more: its offset (0,10,0)
  // stays straight up, at the root's position.
  const auto pos = ForwardKinematics(bvh->skeleton, PoseFromFrame(bvh->skeleton, bvh->frames[1]));
  EXPECT_NEAR(pos[1][0], 1, 1e-9);
  EXPECT_NEAR(pos[1][1], 100, 1e-9);
  EXPECT_NEAR(pos[1][2], 3, 1e-9);
}

// A 120 fps clip of smooth (1-2 Hz) motion resampled to 30 fps and back: every joint's world
// position within 5 mm of where it was (linear interpolation of a 50 cm, 1 Hz sway sampled at
// 30 fps is off by 50 (pi / 30)^2 / 2 = 2.7 mm at most); frame times and counts as said.
TEST(BvhTest, ResamplingRoundTrips120To30To120) {
  Bvh clip = ParseBvh(kSmallBvh).value();
  clip.frame_time = 1.0 / 120;
  clip.frames.clear();
  for (int k = 0; k < 240; ++k) {
    const double t = k / 120.0;
    clip.frames.push_back({50 * std::sin(2 * M_PI * t), 90 + 5 * std::sin(2 * M_PI * 2 * t), 20 * t,
                           30 * std::sin(2 * M_PI * t), 170 * t, 10 * std::cos(2 * M_PI * t),  // yaw through 180 degrees
                           40 * std::sin(2 * M_PI * 1.5 * t), 20 * std::cos(2 * M_PI * t), 0});
  }
  auto at30 = ResampleBvh(clip, 1.0 / 30);
  ASSERT_TRUE(at30.ok()) << at30.status();
  EXPECT_EQ(at30->frames.size(), 60u);  // 239/120 s: frames 0..59 at 30 fps
  EXPECT_DOUBLE_EQ(at30->frame_time, 1.0 / 30);
  // Frames that fall on input frames are those frames.
  for (size_t k : {size_t{0}, size_t{17}, size_t{59}}) {
    const auto a = ForwardKinematics(clip.skeleton, PoseFromFrame(clip.skeleton, clip.frames[4 * k]));
    const auto b = ForwardKinematics(at30->skeleton, PoseFromFrame(at30->skeleton, at30->frames[k]));
    for (size_t j = 0; j < a.size(); ++j) {
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[j][c], b[j][c], 1e-6);
    }
  }
  auto back = ResampleBvh(*at30, 1.0 / 120).value();
  ASSERT_EQ(back.frames.size(), 237u);  // up to 59/30 s
  double worst = 0, worst_root = 0;
  for (size_t k = 0; k < back.frames.size(); ++k) {
    const auto a = ForwardKinematics(clip.skeleton, PoseFromFrame(clip.skeleton, clip.frames[k]));
    const auto b = ForwardKinematics(back.skeleton, PoseFromFrame(back.skeleton, back.frames[k]));
    for (size_t j = 0; j < a.size(); ++j) {
      const double d = std::hypot(a[j][0] - b[j][0], a[j][1] - b[j][1], a[j][2] - b[j][2]);
      worst = std::max(worst, d);
      if (j == 0) worst_root = std::max(worst_root, d);
    }
  }
  EXPECT_LT(worst_root, 0.35) << "cm";
  EXPECT_LT(worst, 0.5) << "cm";
  EXPECT_FALSE(ResampleBvh(clip, 0).ok());
}

// A small humanoid written with a convention's joint names, its offsets in cm times `scale`, Y up
// (or Z up when `z_up`), under an extra static root joint when `static_root` names one.
std::string Humanoid(const std::map<std::string, std::string>& n, double scale = 1, bool z_up = false,
                     const std::string& static_root = "") {
  auto off = [&](double x, double y, double z) {
    return absl::StrCat("OFFSET ", x * scale, " ", (z_up ? -z : y) * scale, " ", (z_up ? y : z) * scale);
  };
  std::string t = "HIERARCHY\n";
  if (!static_root.empty()) t += "ROOT " + static_root + "\n{\n" + off(0, 0, 0) + "\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\nJOINT ";
  else t += "ROOT ";
  t += n.at("hips") + "\n{\n" + off(0, 95, 0) + "\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
  t += "JOINT " + n.at("spine") + "\n{\n" + off(0, 30, 0) + "\nCHANNELS 3 Zrotation Xrotation Yrotation\n";
  t += "JOINT " + n.at("head") + "\n{\n" + off(0, 35, 0) + "\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\n" + off(0, 15, 0) + "\n}\n}\n";
  for (const char* side : {"left", "right"}) {
    const double x = std::string(side) == "left" ? 1 : -1;
    t += "JOINT " + n.at(std::string(side) + "_arm") + "\n{\n" + off(15 * x, 25, 0) + "\nCHANNELS 3 Zrotation Xrotation Yrotation\n";
    t += "JOINT " + n.at(std::string(side) + "_hand") + "\n{\n" + off(55 * x, 0, 0) + "\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\n" + off(10 * x, 0, 0) + "\n}\n}\n}\n";
  }
  t += "}\n";
  for (const char* side : {"left", "right"}) {
    const double x = std::string(side) == "left" ? 1 : -1;
    t += "JOINT " + n.at(std::string(side) + "_leg") + "\n{\n" + off(10 * x, -5, 0) + "\nCHANNELS 3 Zrotation Xrotation Yrotation\n";
    t += "JOINT " + n.at(std::string(side) + "_foot") + "\n{\n" + off(0, -85, 0) + "\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\n" + off(0, -5, 12) + "\n}\n}\n}\n";
  }
  t += "}\n";
  if (!static_root.empty()) t += "}\n";
  const int channels = 6 + 3 * 10 + (static_root.empty() ? 0 : 6);  // hips, then ten 3-channel joints
  t += "MOTION\nFrames: 3\nFrame Time: 0.0333333\n";
  for (int f = 0; f < 3; ++f) {
    std::vector<std::string> v(static_cast<size_t>(channels), "0");
    v[static_root.empty() ? 0 : 6] = std::to_string(f * 2.0 * scale);  // the hips walk along x
    t += absl::StrJoin(v, " ") + "\n";
  }
  return t;
}

TEST(SkeletonMapTest, EachConventionsJointsUnitsAndUpAreFound) {
  const std::map<std::string, std::string> vicon = {{"hips", "Hips"}, {"spine", "Spine"}, {"head", "Head"},
      {"left_arm", "LeftArm"}, {"left_hand", "LeftHand"}, {"right_arm", "RightArm"}, {"right_hand", "RightHand"},
      {"left_leg", "LeftUpLeg"}, {"left_foot", "LeftFoot"}, {"right_leg", "RightUpLeg"}, {"right_foot", "RightFoot"}};
  const std::map<std::string, std::string> bandai = {{"hips", "Hips"}, {"spine", "Chest"}, {"head", "Head"},
      {"left_arm", "UpperArm_L"}, {"left_hand", "Hand_L"}, {"right_arm", "UpperArm_R"}, {"right_hand", "Hand_R"},
      {"left_leg", "UpperLeg_L"}, {"left_foot", "Foot_L"}, {"right_leg", "UpperLeg_R"}, {"right_foot", "Foot_R"}};
  std::map<std::string, std::string> mixamo;
  for (const auto& [k, v] : vicon) mixamo[k] = "mixamorig:" + v;
  const std::map<std::string, std::string> cmu = {{"hips", "hip"}, {"spine", "abdomen"}, {"head", "head"},
      {"left_arm", "lShldr"}, {"left_hand", "lHand"}, {"right_arm", "rShldr"}, {"right_hand", "rHand"},
      {"left_leg", "lThigh"}, {"left_foot", "lFoot"}, {"right_leg", "rThigh"}, {"right_foot", "rFoot"}};
  struct Case {
    const char* name;
    std::string text;
    const char* units;
    const char* up;
    const char* hips;
    const char* left_hand;
  };
  const std::vector<Case> cases = {
      {"vicon/shogun in mm, Z up", Humanoid(vicon, 10, true), "mm", "+Z", "Hips", "LeftHand"},
      {"bandai under a static joint_Root", Humanoid(bandai, 1, false, "joint_Root"), "cm", "+Y", "Hips", "Hand_L"},
      {"mixamo in m", Humanoid(mixamo, 0.01), "m", "+Y", "mixamorig:Hips", "mixamorig:LeftHand"},
      {"cmu in inches", Humanoid(cmu, 1 / 2.54), "in", "+Y", "hip", "lHand"},
  };
  for (const Case& c : cases) {
    auto bvh = ParseBvh(c.text);
    ASSERT_TRUE(bvh.ok()) << c.name << ": " << bvh.status();
    auto r = ReadSkeleton(*bvh);
    ASSERT_TRUE(r.ok()) << c.name << ": " << r.status();
    EXPECT_EQ(r->units, c.units) << c.name;
    EXPECT_EQ(r->UpName(), c.up) << c.name;
    EXPECT_EQ(bvh->skeleton.joints[static_cast<size_t>(r->joint(JointRole::kHips))].name, c.hips) << c.name;
    EXPECT_EQ(bvh->skeleton.joints[static_cast<size_t>(r->joint(JointRole::kLeftHand))].name, c.left_hand) << c.name;
    EXPECT_NE(r->joint(JointRole::kRightFoot), r->joint(JointRole::kLeftFoot)) << c.name;
  }
  // The static root is said.
  auto bandai_reading = ReadSkeleton(ParseBvh(cases[1].text).value()).value();
  ASSERT_EQ(bandai_reading.warnings.size(), 1u);
  EXPECT_NE(bandai_reading.warnings[0].find("joint_Root never moves"), std::string::npos);
  // The studio skeleton reads as itself.
  Bvh studio;
  studio.skeleton = StudioSkeleton();
  studio.frames.assign(2, std::vector<double>(static_cast<size_t>(studio.skeleton.channel_count), 0.0));
  auto own = ReadSkeleton(studio);
  ASSERT_TRUE(own.ok()) << own.status();
  EXPECT_EQ(own->units, "cm");
  EXPECT_EQ(own->UpName(), "+Y");
}

TEST(SkeletonMapTest, AnUnmappableSkeletonNamesWhatIsMissingAndAMapOverridesTheTable) {
  std::map<std::string, std::string> odd = {{"hips", "Pelvis"}, {"spine", "Torso"}, {"head", "Skull"},
      {"left_arm", "ArmL"}, {"left_hand", "PalmL"}, {"right_arm", "ArmR"}, {"right_hand", "PalmR"},
      {"left_leg", "LegL"}, {"left_foot", "FootL"}, {"right_leg", "LegR"}, {"right_foot", "FootR"}};
  const Bvh bvh = ParseBvh(Humanoid(odd)).value();
  auto r = ReadSkeleton(bvh);
  ASSERT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  const std::string msg(r.status().message());
  EXPECT_NE(msg.find("head (looked for"), std::string::npos) << msg;
  EXPECT_NE(msg.find("left_hand"), std::string::npos) << msg;
  EXPECT_EQ(msg.find("hips"), std::string::npos) << msg;    // Pelvis is in the table
  EXPECT_EQ(msg.find("left_foot"), std::string::npos) << msg;  // FootL reads as foot_l
  auto mapped = ReadSkeleton(bvh, {{"head", "Skull"}, {"left_hand", "PalmL"}, {"right_hand", "PalmR"}});
  ASSERT_TRUE(mapped.ok()) << mapped.status();
  EXPECT_EQ(bvh.skeleton.joints[static_cast<size_t>(mapped->joint(JointRole::kHead))].name, "Skull");
  EXPECT_EQ(ReadSkeleton(bvh, {{"head", "Nope"}}).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadSkeleton(bvh, {{"tail", "Skull"}}).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SkeletonMapTest, TheRealBandaiClipsReadAsTheirOwnSkeleton) {
  const std::string dir = std::string(DUET_SOURCE_DIR) + "/../shared/data/mocap";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "../shared/data/mocap is not here (a clone outside the workplace)";
  int read = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".bvh") continue;
    auto bvh = ReadBvhFile(e.path().string());
    ASSERT_TRUE(bvh.ok()) << bvh.status();
    auto r = ReadSkeleton(*bvh);
    ASSERT_TRUE(r.ok()) << e.path() << ": " << r.status();
    EXPECT_EQ(bvh->skeleton.joints[static_cast<size_t>(r->joint(JointRole::kHips))].name, "Hips") << e.path();
    EXPECT_EQ(bvh->skeleton.joints[static_cast<size_t>(r->joint(JointRole::kLeftFoot))].name, "Foot_L") << e.path();
    EXPECT_EQ(r->UpName(), "+Y") << e.path();
    EXPECT_EQ(r->units, "cm") << e.path();
    ++read;
  }
  EXPECT_EQ(read, 4);
}

// World positions of every joint per frame, in centimetres (`cm_per_unit` of the file).
std::vector<std::vector<Vec3>> WorldCm(const Skeleton& s, const std::vector<std::vector<double>>& frames, double cm_per_unit = 1) {
  std::vector<std::vector<Vec3>> out;
  for (const auto& f : frames) {
    auto p = ForwardKinematics(s, PoseFromFrame(s, f));
    for (auto& v : p) v = {v[0] * cm_per_unit, v[1] * cm_per_unit, v[2] * cm_per_unit};
    out.push_back(std::move(p));
  }
  return out;
}

// Frames of `bvh` with every rotation channel set at random (within `degrees`) and the hips'
// (or the only moving joint's) position kept.
std::vector<std::vector<double>> Jiggled(const Bvh& bvh, int frames, uint32_t seed, double degrees = 60) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> angle(-degrees, degrees);
  std::vector<std::vector<double>> out;
  for (int f = 0; f < frames; ++f) {
    std::vector<double> v = bvh.frames[static_cast<size_t>(f) % bvh.frames.size()];
    for (const Joint& j : bvh.skeleton.joints) {
      if (j.parent < 0 && j.name == "joint_Root") continue;  // the static root stays static
      for (int r = 0; r < j.rotation_count; ++r) v[static_cast<size_t>(j.first_channel + j.rotation_channel[static_cast<size_t>(r)])] = angle(rng);
    }
    out.push_back(std::move(v));
  }
  return out;
}

TEST(SkeletonConformerTest, TheStudioSkeletonIsTheIdentity) {
  Bvh studio;
  studio.skeleton = StudioSkeleton();
  studio.frames.assign(1, std::vector<double>(static_cast<size_t>(studio.skeleton.channel_count), 0.0));
  studio.frames[0][1] = 93;
  studio.frames = Jiggled(studio, 20, 5);
  auto c = SkeletonConformer::Make(studio, ReadSkeleton(studio).value());
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_TRUE(c->identity());
  EXPECT_EQ(c->ToModel(studio.frames), studio.frames);
  EXPECT_EQ(c->ToSource(studio.frames), studio.frames);
  EXPECT_EQ(c->model().joints[static_cast<size_t>(c->model_joint(JointRole::kHead))].name, "Head");
  // Over poses near the rest pose, the head faces the body's forward, +Z.
  studio.frames = Jiggled(studio, 20, 5, 10);
  EXPECT_EQ(SkeletonConformer::Make(studio, ReadSkeleton(studio).value())->head_forward(), (Vec3{0, 0, 1}));
}

TEST(SkeletonConformerTest, EveryConventionComesToCentimetresYUpHipsFirstAndGoesBackUnchanged) {
  const std::map<std::string, std::string> names = {{"hips", "Hips"}, {"spine", "Spine"}, {"head", "Head"},
      {"left_arm", "LeftArm"}, {"left_hand", "LeftHand"}, {"right_arm", "RightArm"}, {"right_hand", "RightHand"},
      {"left_leg", "LeftUpLeg"}, {"left_foot", "LeftFoot"}, {"right_leg", "RightUpLeg"}, {"right_foot", "RightFoot"}};
  // The reference: the same humanoid in centimetres, Y up, hips at the root.
  const Bvh plain = ParseBvh(Humanoid(names)).value();
  struct Case {
    const char* name;
    double scale;
    bool z_up;
    const char* root;
  };
  for (const Case& k : {Case{"mm, Z up", 10, true, ""}, Case{"m, Y up", 0.01, false, ""}, Case{"in, Z up, static root", 1 / 2.54, true, "joint_Root"},
                        Case{"cm, static root", 1, false, "joint_Root"}}) {
    const Bvh src = ParseBvh(Humanoid(names, k.scale, k.z_up, k.root)).value();
    const SkeletonReading reading = ReadSkeleton(src).value();
    auto c = SkeletonConformer::Make(src, reading);
    ASSERT_TRUE(c.ok()) << k.name << ": " << c.status();
    EXPECT_FALSE(c->identity()) << k.name;
    const Skeleton& m = c->model();
    EXPECT_EQ(m.joints[0].name, "Hips") << k.name;
    EXPECT_EQ(m.joints.size(), plain.skeleton.joints.size()) << k.name;
    // The file's own frames (no rotation, the hips walking along x) land where the plain
    // humanoid's do, joint for joint (to the file's six printed digits).
    const auto model = WorldCm(m, c->ToModel(src.frames));
    const auto want = WorldCm(plain.skeleton, plain.frames);
    for (size_t f = 0; f < want.size(); ++f) {
      for (size_t j = 0; j < want[f].size(); ++j) {
        for (size_t a = 0; a < 3; ++a) EXPECT_NEAR(model[f][j][a], want[f][j][a], 1e-3) << k.name << " frame " << f << " joint " << j;
      }
    }
    // Any pose goes there and back to the same joint positions, the static root untouched.
    const auto frames = Jiggled(src, 30, 9);
    const auto back = c->ToSource(c->ToModel(frames));
    const auto a = WorldCm(src.skeleton, frames), b = WorldCm(src.skeleton, back);
    double worst = 0;
    for (size_t f = 0; f < a.size(); ++f) {
      for (size_t j = 0; j < a[f].size(); ++j) {
        for (size_t x = 0; x < 3; ++x) worst = std::max(worst, std::abs(a[f][j][x] - b[f][j][x]));
      }
    }
    EXPECT_LT(worst, 1e-6) << k.name;
    if (std::string(k.root) == "joint_Root") {
      for (const auto& f : back) {
        for (int ch = 0; ch < 6; ++ch) EXPECT_EQ(f[static_cast<size_t>(ch)], 0.0) << k.name;
      }
    }
    // Saved and rebuilt, it converts the same way.
    auto again = SkeletonConformer::FromSaved(c->Save());
    ASSERT_TRUE(again.ok()) << again.status();
    EXPECT_EQ(again->ToModel(frames), c->ToModel(frames)) << k.name;
  }
}

// Skeletons the model frame cannot take are errors that say why.
TEST(SkeletonConformerTest, SkeletonsWithNoWayBackAreErrorsThatSayWhy) {
  // The hips carry no position channels and a moving root above them does: the way back could
  // not put the motion anywhere.
  const std::string moving_root =
      "HIERARCHY\nROOT Reference\n{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "JOINT Hips\n{\nOFFSET 0 95 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
      "JOINT Spine\n{\nOFFSET 0 30 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT Head\n{\nOFFSET 0 35 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 15 0\n}\n}\n"
      "JOINT LeftArm\n{\nOFFSET 15 25 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT LeftHand\n{\nOFFSET 55 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 10 0 0\n}\n}\n}\n"
      "JOINT RightArm\n{\nOFFSET -15 25 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT RightHand\n{\nOFFSET -55 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET -10 0 0\n}\n}\n}\n}\n"
      "JOINT LeftUpLeg\n{\nOFFSET 10 -5 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT LeftFoot\n{\nOFFSET 0 -85 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 -5 12\n}\n}\n}\n"
      "JOINT RightUpLeg\n{\nOFFSET -10 -5 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nJOINT RightFoot\n{\nOFFSET 0 -85 0\nCHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0 -5 12\n}\n}\n}\n}\n}\n"
      "MOTION\nFrames: 2\nFrame Time: 0.0333333\n";
  std::string frames;
  for (int f = 0; f < 2; ++f) {
    std::vector<std::string> v(6 + 3 * 11, "0");  // Reference, then eleven 3-channel joints
    v[0] = std::to_string(5.0 * f);
    frames += absl::StrJoin(v, " ") + "\n";
  }
  const Bvh bvh = ParseBvh(moving_root + frames).value();
  auto reading = ReadSkeleton(bvh, {{"hips", "Hips"}});
  ASSERT_TRUE(reading.ok()) << reading.status();
  auto c = SkeletonConformer::Make(bvh, *reading);
  ASSERT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("the hips (Hips) have no position channels and Reference above them has"), std::string::npos)
      << c.status();
  // A saved skeleton that names no hips is refused.
  SkeletonConformer::Saved saved = SkeletonConformer::Make(ParseBvh(Humanoid({{"hips", "Hips"}, {"spine", "Spine"}, {"head", "Head"},
      {"left_arm", "LeftArm"}, {"left_hand", "LeftHand"}, {"right_arm", "RightArm"}, {"right_hand", "RightHand"},
      {"left_leg", "LeftUpLeg"}, {"left_foot", "LeftFoot"}, {"right_leg", "RightUpLeg"}, {"right_foot", "RightFoot"}})).value(),
      ReadSkeleton(ParseBvh(Humanoid({{"hips", "Hips"}, {"spine", "Spine"}, {"head", "Head"},
      {"left_arm", "LeftArm"}, {"left_hand", "LeftHand"}, {"right_arm", "RightArm"}, {"right_hand", "RightHand"},
      {"left_leg", "LeftUpLeg"}, {"left_foot", "LeftFoot"}, {"right_leg", "RightUpLeg"}, {"right_foot", "RightFoot"}})).value()).value()).value().Save();
  saved.joints.erase("hips");
  EXPECT_EQ(SkeletonConformer::FromSaved(saved).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(SkeletonConformerTest, TheRealBandaiClipsStandUpInTheModelFrame) {
  const std::string dir = std::string(DUET_SOURCE_DIR) + "/../shared/data/mocap";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "../shared/data/mocap is not here (a clone outside the workplace)";
  for (const char* clip : {"bandai1_walk_normal_001", "bandai1_call_normal_001"}) {
    const Bvh bvh = ReadBvhFile(dir + "/" + clip + ".bvh").value();
    auto c = SkeletonConformer::Make(bvh, ReadSkeleton(bvh).value());
    ASSERT_TRUE(c.ok()) << c.status();
    const Skeleton& m = c->model();
    EXPECT_EQ(m.joints[0].name, "Hips");
    EXPECT_EQ(m.Find("joint_Root"), -1);
    const auto frames = c->ToModel(bvh.frames);
    const size_t head = static_cast<size_t>(c->model_joint(JointRole::kHead));
    const size_t lf = static_cast<size_t>(c->model_joint(JointRole::kLeftFoot));
    const size_t lh = static_cast<size_t>(c->model_joint(JointRole::kLeftHand));
    const size_t rh = static_cast<size_t>(c->model_joint(JointRole::kRightHand));
    double hips_lo = 1e9, hips_hi = -1e9;
    int facing_right_way = 0;
    for (const auto& f : frames) {
      const Pose p = PoseFromFrame(m, f);
      const auto w = ForwardKinematics(m, p);
      hips_lo = std::min(hips_lo, w[0][1]);
      hips_hi = std::max(hips_hi, w[0][1]);
      EXPECT_GT(w[head][1], w[0][1] + 15) << clip;  // the head above the hips (the call clip bows)
      EXPECT_LT(w[lf][1], w[0][1] - 50) << clip;    // the feet well below
      // The root's axes: +X to the actor's left, so the left hand lies on the root's +X side.
      const Vec3 side = Transpose(p.rotation[0]) * (w[lh] - w[rh]);
      if (side[0] > 0) ++facing_right_way;
    }
    EXPECT_GT(hips_lo, 70) << clip;
    EXPECT_LT(hips_hi, 110) << clip;
    EXPECT_GT(facing_right_way, static_cast<int>(frames.size()) * 9 / 10) << clip;
    // And back: joint_Root at its zeros, every joint where the file had it.
    const auto back = c->ToSource(frames);
    const auto a = WorldCm(bvh.skeleton, bvh.frames), b = WorldCm(bvh.skeleton, back);
    double worst = 0;
    for (size_t f = 0; f < a.size(); ++f) {
      for (size_t j = 0; j < a[f].size(); ++j) {
        for (size_t x = 0; x < 3; ++x) worst = std::max(worst, std::abs(a[f][j][x] - b[f][j][x]));
      }
      for (size_t ch = 0; ch < 6; ++ch) EXPECT_NEAR(back[f][ch], bvh.frames[f][ch], 1e-9);
    }
    EXPECT_LT(worst, 1e-6) << clip;
  }
}

// A root that drifts 2 cm a frame and sinks while the labels say STAND is held near where it stood
// and near standing height; the same motion labelled WALK or SIT is left as it was.
TEST(MotionTest, ConstraintsHoldAStandingRootAndLeaveWalkingAlone) {
  const Skeleton& s = StudioSkeleton();
  std::vector<std::vector<double>> frames;
  for (int t = 0; t < 300; ++t) {
    std::vector<double> f(static_cast<size_t>(s.channel_count), 0.0);
    f[0] = 2.0 * t;          // x
    f[1] = 93 - 0.2 * t;     // y: sinks to 33 cm
    f[2] = std::sin(t * 0.1);
    frames.push_back(std::move(f));
  }
  std::vector<Action> labels(300, Action::kStand);
  for (int t = 200; t < 300; ++t) labels[static_cast<size_t>(t)] = Action::kWalk;
  auto held = frames;
  ConstrainToActions(s, &held, labels, 93, {.return_per_frame = 0.05, .hip_band_cm = 12, .max_step_cm = 0.5});
  for (int t = 0; t < 200; ++t) {
    const auto& f = held[static_cast<size_t>(t)];
    EXPECT_LE(std::hypot(f[0] - held[0][0], f[2] - held[0][2]), 0.5 / 0.05 + 1e-9) << t;  // the step limit over the leak
    EXPECT_LT(std::abs(f[1] - 93), 12) << t;
  }
  // Walking: the sampled steps and heights from where standing left the root.
  for (int t = 201; t < 300; ++t) {
    EXPECT_NEAR(held[static_cast<size_t>(t)][0] - held[static_cast<size_t>(t - 1)][0], 2.0, 1e-9);
    EXPECT_EQ(held[static_cast<size_t>(t)][1], frames[static_cast<size_t>(t)][1]);
  }
  // Without a standing height: the STAND frames' median as generated.
  auto median = frames;
  ConstrainToActions(s, &median, std::vector<Action>(300, Action::kStand), 0);
  EXPECT_NEAR(median[149][1], frames[149][1], 1e-9);  // the median frame itself is not moved
}

TEST(BvhTest, MalformedFilesNameTheLine) {
  for (const char* bad : {"", "HIERARCHY\nROOT a\n{\nOFFSET 0 0\n", "HIERARCHY\nROOT a\n{\nCHANNELS 1 Xposition\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n",
                          "HIERARCHY\nROOT a\n{\nCHANNELS 2 Xrotation Xrotation\n}\n"}) {
    auto r = ParseBvh(bad);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  auto r = ParseBvh("HIERARCHY\nROOT a\n{\n  OFFSET 0 0 x\n}\n");
  EXPECT_NE(r.status().message().find("line 4"), std::string::npos) << r.status();
}

// Found by the BVH fuzzer: a ROOT whose name ran on without its '{' became a joint of its own,
// and the file read back differently once written.
TEST(BvhTest, AJointOpensItsBlockAtOnceAndItsNameIsPrintable) {
  const std::string tail = "{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\nMOTION\nFrames: 1\nFrame Time: 0.1\n0 0 0\n";
  EXPECT_TRUE(ParseBvh("HIERARCHY\nROOT a\n" + tail).ok());
  auto no_brace = ParseBvh("HIERARCHY\nROOT a junk\nROOT b\n" + tail);
  EXPECT_EQ(no_brace.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(no_brace.status().message().find("expected '{'"), std::string::npos) << no_brace.status();
  auto control = ParseBvh(std::string("HIERARCHY\nROOT a\0b\n", 19) + tail);
  EXPECT_EQ(control.status().code(), absl::StatusCode::kInvalidArgument);
  // And a frame count that is whole and can be held (the fuzzer gave 3.4e37).
  const std::string head = "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n}\nMOTION\n";
  for (const char* frames : {"Frames: 3.4e37\n", "Frames: 1.5\n", "Frames: nan\n"}) {
    EXPECT_EQ(ParseBvh(head + frames + "Frame Time: 0.1\n0 0 0\n").status().code(), absl::StatusCode::kInvalidArgument)
        << frames;
  }
  // A claim the text cannot hold is an error when the data runs out, not an allocation of its
  // claim (the fuzzer gave 4.5 million frames in 127 bytes), and frames need channels.
  auto claims = ParseBvh(head + "Frames: 10000000\nFrame Time: 0.1\n0 0 0\n");
  EXPECT_EQ(claims.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(claims.status().message().find("ends early"), std::string::npos) << claims.status();
  auto no_channels = ParseBvh("HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n}\nMOTION\nFrames: 4504400\nFrame Time: 4\n");
  EXPECT_EQ(no_channels.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(no_channels.status().message().find("no joint has channels"), std::string::npos) << no_channels.status();
}

// The shared real-mocap clips (Bandai Namco Research Motion Dataset 1, CC BY-NC 4.0).
std::vector<std::string> SharedClips() {
  std::vector<std::string> out;
  const fs::path dir = fs::path(DUET_SOURCE_DIR) / ".." / "shared" / "data" / "mocap";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().extension() == ".bvh") out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

TEST(BvhTest, RealClipsRoundTripThroughTheRepresentation) {
  const auto clips = SharedClips();
  if (clips.empty()) GTEST_SKIP() << "../shared/data/mocap is not here (a clone outside the workplace)";
  ASSERT_EQ(clips.size(), 4u);
  for (const std::string& path : clips) {
    SCOPED_TRACE(path);
    auto bvh = ReadBvhFile(path);
    ASSERT_TRUE(bvh.ok()) << bvh.status();
    EXPECT_EQ(bvh->skeleton.joints.size(), 22u);  // joint_Root + 21 joints
    const MotionCodec codec(bvh->skeleton);
    const MotionFeatures f = codec.Encode(bvh->frames);
    ASSERT_EQ(f.frames.size(), bvh->frames.size());
    EXPECT_EQ(static_cast<int>(f.frames[0].size()), codec.dims());
    EXPECT_EQ(codec.FeatureNames().size(), static_cast<size_t>(codec.dims()));
    Bvh decoded = *bvh;
    decoded.frames = codec.Decode(f);
    auto reparsed = ParseBvh(WriteBvh(decoded));
    ASSERT_TRUE(reparsed.ok()) << reparsed.status();
    ASSERT_EQ(reparsed->frames.size(), bvh->frames.size());
    double worst_angle = 0, worst_pos = 0, worst_fk = 0;
    for (size_t t = 0; t < bvh->frames.size(); ++t) {
      for (const Joint& j : bvh->skeleton.joints) {
        for (size_t c = 0; c < j.channels.size(); ++c) {
          const size_t k = static_cast<size_t>(j.first_channel) + c;
          const double a = bvh->frames[t][k], b = reparsed->frames[t][k];
          if (j.channels[c] >= ChannelType::kXrotation) worst_angle = std::max(worst_angle, AngleDiff(a, b));
          else worst_pos = std::max(worst_pos, std::abs(a - b));
        }
      }
      const auto p0 = ForwardKinematics(bvh->skeleton, PoseFromFrame(bvh->skeleton, bvh->frames[t]));
      const auto p1 = ForwardKinematics(reparsed->skeleton, PoseFromFrame(reparsed->skeleton, reparsed->frames[t]));
      for (size_t j = 0; j < p0.size(); ++j) {
        for (size_t a = 0; a < 3; ++a) worst_fk = std::max(worst_fk, std::abs(p0[j][a] - p1[j][a]));
      }
    }
    EXPECT_LT(worst_angle, 1e-4);  // degrees
    EXPECT_LT(worst_pos, 1e-4);    // BVH units (cm)
    EXPECT_LT(worst_fk, 1e-4);
  }
}

TEST(RepresentationTest, DeltasAreRelativeToThePreviousFrame) {
  auto bvh = ParseBvh(kSmallBvh).value();
  const MotionCodec codec(bvh.skeleton);
  const MotionFeatures f = codec.Encode(bvh.frames);
  // Spine (first joint after the root): frame 0 from identity is 0; frame 1 turned 90 degrees
  // about y relative to frame 0: exp map (0, pi/2, 0).
  EXPECT_NEAR(f.frames[1][7 + 1], M_PI / 2, 1e-9);
  EXPECT_NEAR(f.frames[1][7], 0, 1e-9);
  // Root: heading turned by 90 degrees (yaw rate), moved 1 unit along +z in the world, which in
  // the new heading frame (facing +x) is sideways.
  EXPECT_NEAR(f.frames[1][3], M_PI / 2, 1e-9);
  EXPECT_NEAR(std::hypot(f.frames[1][1], f.frames[1][2]), 1, 1e-9);
  EXPECT_NEAR(f.frames[0][0], 90, 1e-9);  // hip height
  EXPECT_NEAR(f.z0, 2, 1e-12);
}

}  // namespace
}  // namespace duet::motion
