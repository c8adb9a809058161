#include "sim/sim.h"

#include <cmath>
#include <numbers>
#include <tuple>
#include <vector>

#include "duet/base/arkit.h"
#include "duet/motion/studio_skeleton.h"

// The simulated studio's ground truth: the house clock against true time, the actors' voices,
// poses and faces, the scripted dropouts, dead microphones and actions. What the sim devices
// (sim.cc) render and what the tests check the bundles against; no device code here.

namespace duet::sim {
namespace {

constexpr double kTwoPi = 2 * std::numbers::pi;

// Whether one of `windows` (actor, from, to) holds actor `index` at t.
bool Covers(const std::vector<std::tuple<int, double, double>>& windows, int index, double t_ns) {
  for (const auto& [i, from, to] : windows) {
    if (i == index && t_ns >= from && t_ns < to) return true;
  }
  return false;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// An actor's joint angles at true time t: the speaker gestures with the voice's envelope and
// turns a little; the listener turns to face the speaker (following them when they walk) and
// nods while they talk. Poses live on the studio skeleton (duet/motion/studio_skeleton.h),
// so export/ BVHs recover exactly these angles.
namespace {
// Hips on the ground plane (BVH X, Z in cm): A stands at x = -100, B at +100; walking moves
// an actor along +Z at 0.8 m/s, and they stay where they got to.
std::pair<double, double> GroundPosition(const SimWorld& world, int index, double ts, double t_ns) {
  const double side = index == 0 ? -1.0 : 1.0;
  return {side * 100 + 1.5 * std::sin(0.7 * ts + index), 2.0 * std::sin(0.3 * ts) + 80 * world.WalkedSeconds(index, t_ns)};
}
}  // namespace

motion::Pose ActorPose(const SimWorld& world, int index, double pitch_hz, double t_ns) {
  const motion::Skeleton& sk = motion::StudioSkeleton();
  motion::Pose p;
  p.rotation.assign(sk.joints.size(), motion::Mat3::Identity());
  p.translation.resize(sk.joints.size());
  for (size_t i = 0; i < sk.joints.size(); ++i) p.translation[i] = sk.joints[i].offset;
  const double ts = (t_ns - static_cast<double>(world.epoch_ns())) * 1e-9;
  double env = 0;
  Voice(world, index, pitch_hz, t_ns, &env);
  const int speaker = world.SpeakerAt(t_ns);
  const bool speaking = speaker == index;
  const bool listening = speaker == 1 - index;
  // Facing the partner: yaw 0 faces +Z, so the heading towards them is atan2(dx, dz)
  // (A at x = -100 facing B at +100 is yaw +90).
  const auto [x, z] = GroundPosition(world, index, ts, t_ns);
  const auto [px, pz] = GroundPosition(world, 1 - index, ts, t_ns);
  const double towards = std::atan2(px - x, pz - z) * 180 / std::numbers::pi;
  const double yaw = towards + (speaking ? 12.0 * std::sin(0.8 * ts + index) : 0.0);
  p.translation[0] = {x, 93 + 0.8 * std::sin(1.3 * ts), z};
  auto set = [&](const char* joint, double z_deg, double x_deg, double y_deg) {
    p.rotation[static_cast<size_t>(sk.Find(joint))] = motion::EulerToMatrix({2, 0, 1}, {z_deg, x_deg, y_deg});
  };
  set("Hips", 0, 0, yaw);
  set("Chest", 0, speaking ? 6 * env : 2 * std::sin(0.5 * ts), 0);
  const double nod = listening ? 10.0 * std::max(0.0, std::sin(kTwoPi * 0.4 * ts)) * std::sin(kTwoPi * 1.6 * ts) : 0.0;
  set("Head", 0, nod + (speaking ? 4 * env : 0), speaking ? 8 * std::sin(1.1 * ts) : 0);
  // Arms hang at rest; the speaker lifts and bends them with speech energy.
  const double lift = speaking ? 25 + 30 * env : 8;
  const double bend = speaking ? 35 + 45 * env : 10;
  set("LeftArm", lift, 0, 0);
  set("RightArm", -lift * (0.8 + 0.2 * std::sin(2.3 * ts)), 0, 0);
  set("LeftForeArm", 0, bend, 0);
  set("RightForeArm", 0, bend * (0.7 + 0.3 * std::sin(1.7 * ts)), 0);
  // Scripted actions move the hips and legs.
  const auto [action, since_ns] = world.ActionAt(index, t_ns);
  if (action == SimWorld::Action::kSit) {
    p.translation[0][1] = 50;       // on a chair
    set("LeftUpLeg", 0, -90, 0);    // thighs forward
    set("RightUpLeg", 0, -90, 0);
    set("LeftLeg", 0, 90, 0);       // shins down
    set("RightLeg", 0, 90, 0);
  } else if (action == SimWorld::Action::kWalk) {
    const double walked_s = (t_ns - since_ns) * 1e-9;
    const double swing = 25 * std::sin(kTwoPi * 0.9 * walked_s);
    set("LeftUpLeg", 0, swing, 0);
    set("RightUpLeg", 0, -swing, 0);
    set("LeftLeg", 0, std::max(0.0, swing), 0);
    set("RightLeg", 0, std::max(0.0, -swing), 0);
  }
  return p;
}

std::vector<float> FaceWeights(const SimWorld& world, int index, double pitch_hz, double t_ns) {
  std::vector<float> w(kArkitBlendshapes.size() + kLiveLinkHeadColumns.size(), 0.0f);
  double env = 0;
  Voice(world, index, pitch_hz, t_ns, &env);
  const bool speaking = world.SpeakerAt(t_ns) == index;
  const double ts = (t_ns - static_cast<double>(world.epoch_ns())) * 1e-9;
  auto set = [&](const char* name, double v) {
    w[static_cast<size_t>(ArkitIndex(name))] = static_cast<float>(std::clamp(v, 0.0, 1.0));
  };
  set("JawOpen", speaking ? 0.05 + 0.85 * env : 0.03);
  set("MouthClose", speaking ? 0.25 * (1 - env) : 0.1);
  set("MouthFunnel", speaking ? 0.3 * env * (0.5 + 0.5 * std::sin(5.3 * ts)) : 0);
  // A blink of 150 ms every 3.7 s, the two actors out of phase.
  const double phase = std::fmod(std::max(0.0, ts) + 1.9 * index, 3.7);
  const double blink = phase < 0.15 ? std::sin(std::numbers::pi * phase / 0.15) : 0.0;
  set("EyeBlinkLeft", blink);
  set("EyeBlinkRight", blink);
  // Brows rise on emphasised syllables.
  const double emphasis = speaking && std::sin(kTwoPi * 0.45 * ts + index) > 0.6 ? env : 0.0;
  set("BrowInnerUp", 0.7 * emphasis);
  set("BrowOuterUpLeft", 0.5 * emphasis);
  set("BrowOuterUpRight", 0.5 * emphasis);
  const double smile = speaking ? 0.1 : 0.25 + 0.1 * std::sin(0.6 * ts + index);
  set("MouthSmileLeft", smile);
  set("MouthSmileRight", smile);
  // Head angles from the same pose the mocap system sees (Euler Z X Y on the head joint).
  const motion::Pose pose = ActorPose(world, index, pitch_hz, t_ns);
  const motion::Skeleton& sk = motion::StudioSkeleton();
  const motion::Vec3 zxy = motion::MatrixToEuler({2, 0, 1}, pose.rotation[static_cast<size_t>(sk.Find("Head"))]);
  const size_t head = kArkitBlendshapes.size();
  w[head + 0] = static_cast<float>(zxy[2] * std::numbers::pi / 180);  // yaw
  w[head + 1] = static_cast<float>(zxy[1] * std::numbers::pi / 180);  // pitch
  w[head + 2] = static_cast<float>(zxy[0] * std::numbers::pi / 180);  // roll
  return w;
}


// ---------------------------------------------------------------------------------------------
SimWorld::SimWorld(const Clock* clock, WorldConfig config, int64_t start_frame)
    : clock_(clock), config_(std::move(config)), start_frame_(start_frame) {
  epoch_ns_ = (clock_->Now() / kNsPerMs + 1) * kNsPerMs;
  ns_per_house_frame_ = 1e9 * static_cast<double>(config_.house.rate.den()) /
                        static_cast<double>(config_.house.rate.num()) /
                        (1 + config_.house.drift_ppm * 1e-6);
}

double SimWorld::TrueTimeOfHouseFrame(double frame) const {
  return static_cast<double>(epoch_ns_) + (frame - static_cast<double>(start_frame_)) * ns_per_house_frame_;
}

double SimWorld::HouseFrameAtTrueTime(double t_ns) const {
  return static_cast<double>(start_frame_) + (t_ns - static_cast<double>(epoch_ns_)) / ns_per_house_frame_;
}

int SimWorld::SpeakerAt(double t_ns) const {
  const double ts = (t_ns - static_cast<double>(epoch_ns_)) * 1e-9;
  if (ts < 0) return -1;
  const double turn = config_.turn_seconds;
  const double in_turn = std::fmod(ts, turn);
  if (in_turn > turn - 0.4) return -1;  // a breath between turns
  return static_cast<int>(std::fmod(std::floor(ts / turn), 2.0));
}

std::vector<double> SimWorld::ClapsBetween(double t0_ns, double t1_ns) const {
  std::vector<double> out;
  const int64_t period = std::max<int64_t>(config_.clap_period_frames, 1);
  int64_t f = static_cast<int64_t>(std::floor(HouseFrameAtTrueTime(t0_ns)));
  f += ((config_.clap_phase_frames - f) % period + period) % period;
  for (; TrueTimeOfHouseFrame(static_cast<double>(f)) < t1_ns; f += period) {
    const double t = TrueTimeOfHouseFrame(static_cast<double>(f));
    if (t >= t0_ns) out.push_back(t);
  }
  return out;
}

void SimWorld::ScheduleDropout(int index, double from_ns, double to_ns) {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  dropouts_.emplace_back(index, from_ns, to_ns);
}

bool SimWorld::DroppedOut(int index, double t_ns) const {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  return Covers(dropouts_, index, t_ns);
}

void SimWorld::ScheduleMainMicDead(int index, double from_ns, double to_ns) {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  dead_mains_.emplace_back(index, from_ns, to_ns);
}

bool SimWorld::MainMicDead(int index, double t_ns) const {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  return Covers(dead_mains_, index, t_ns);
}

void SimWorld::ScheduleAction(int index, Action action, double from_ns, double to_ns) {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  actions_.emplace_back(index, action, from_ns, to_ns);
}

std::pair<SimWorld::Action, double> SimWorld::ActionAt(int index, double t_ns) const {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  for (const auto& [i, action, from, to] : actions_) {
    if (i == index && t_ns >= from && t_ns < to) return {action, from};
  }
  return {Action::kStand, 0};
}

void SimWorld::PublishAudioClock(int index, AudioClock clock) const {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  audio_clocks_[index] = clock;
}

std::optional<SimWorld::AudioClock> SimWorld::AudioClockOf(int index) const {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  auto it = audio_clocks_.find(index);
  if (it == audio_clocks_.end()) return std::nullopt;
  return it->second;
}

double SimWorld::WalkedSeconds(int index, double t_ns) const {
  std::lock_guard<std::mutex> lock(dropout_mu_);
  double walked = 0;
  for (const auto& [i, action, from, to] : actions_) {
    if (i == index && action == Action::kWalk) walked += std::clamp(t_ns - from, 0.0, to - from) * 1e-9;
  }
  return walked;
}

double Voice(const SimWorld& world, int index, double pitch_hz, double t_ns, double* envelope) {
  const double ts = (t_ns - static_cast<double>(world.epoch_ns())) * 1e-9;
  const bool speaking = world.SpeakerAt(t_ns) == index;
  // Syllables at about 4 Hz, words separated by short pauses.
  const double syl = 0.5 * (1 - std::cos(kTwoPi * 4.1 * ts + index));
  const double word = std::sin(kTwoPi * 0.9 * ts + 1.3 * index) > -0.6 ? 1.0 : 0.0;
  const double env = speaking ? syl * word : 0.0;
  *envelope = env;
  if (env <= 0) return 0.0;
  const double phase = kTwoPi * pitch_hz * ts - 40.0 * std::cos(std::numbers::pi * ts);
  double v = 0;
  for (int h = 1; h <= 6; ++h) v += std::sin(h * phase) / h;
  return env * v / 2.45;
}


void Calm(WorldConfig* world) {
  world->house.drift_ppm = 0;
  world->house.jitter_ms = 0.25;
  world->hostility.two_sided = false;
  world->hostility.outlier_rate = 0;
  world->hostility.early_rate = 0;
  world->hostility.counter_jump_s = 0;
  world->hostility.random_counters = false;
}

void Calm(RigLies* rig) {
  rig->audio_jitter_ms = 0.25;
  rig->frame_jitter_ms = 2.0;
  rig->frame_latency_ms = 0;
}

void Calm(MocapConfig* mocap) {
  mocap->latency_ms = 0;
  mocap->packet_jitter_ms = 2.0;
}

const std::vector<std::string>& SkeletonSegments() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v;
    for (const motion::Joint& j : motion::StudioSkeleton().joints) v.push_back(j.name);
    return v;
  }();
  return names;
}

}  // namespace duet::sim
