#include "sim/sim.h"

#include <atomic>
#include <cmath>
#include <numbers>
#include <random>

#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "duet/base/arkit.h"
#include "duet/drivers/frame_pool.h"
#include "duet/motion/studio_skeleton.h"
#include "sim/burnin.h"
#include "sim/lies.h"
#include "sim/sim_thread.h"
#include "sim/udp_source.h"
#include "spdlog/spdlog.h"

namespace duet::sim {
namespace {


// ---------------------------------------------------------------------------------------------
class SimTimecode final : public TimecodeDevice {
 public:
  explicit SimTimecode(std::shared_ptr<const SimWorld> world)
      : world_(std::move(world)), thread_(world_->clock()) {
    info_.id = "house-tc";
    info_.kind = "timecode";
    info_.backend = "sim";
    info_.timestamps = TimestampKind::kStamped;  // it stands in for an LTC reader
  }
  ~SimTimecode() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(TimecodeOutput* out) override {
    thread_.Start([this, out] {
      Noise jitter(world_->config().seed * 7 + 1, 0.0, world_->config().house.jitter_ms,
                   world_->config().hostility);
      int64_t f = static_cast<int64_t>(
                      std::ceil(world_->HouseFrameAtTrueTime(static_cast<double>(world_->clock()->Now())))) ;
      for (;; ++f) {
        const auto t = static_cast<MonoNs>(world_->TrueTimeOfHouseFrame(static_cast<double>(f)));
        const MonoNs stamp = t + jitter.Next();
        if (!thread_.SleepUntil(stamp)) return;
        out->PushTimecode(f, stamp);
      }
    });
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }

 private:
  std::shared_ptr<const SimWorld> world_;
  DeviceInfo info_;
  SimThread thread_;
};

// ---------------------------------------------------------------------------------------------
// The face tracker on an actor's rig (standing in for a phone): genlocked to the colour
// camera's frames, stamped later than it (a device on the network), its one-byte frame counter
// wrapping every few seconds.
class SimFaceTracker final : public Device {
 public:
  SimFaceTracker(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index)
      : world_(std::move(world)), config_(std::move(config)), actor_index_(actor_index), thread_(world_->clock()) {
    info_.id = config_.actor + "/face";
    info_.kind = "face_tracker";
    info_.backend = "sim";
    StreamDescriptor face{config_.actor + "/face", StreamKind::kFace, config_.actor, info_.id,
                          config_.color_rate, 0, 0, "arkit-61", {}};
    face.timestamps = TimestampKind::kStamped;
    face.counter_bits = 8;
    info_.streams = {face};
  }
  ~SimFaceTracker() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs& outputs) override {
    auto out = outputs.For(info_.streams[0].name);
    if (!out.ok()) return out.status();
    thread_.Start([this, out = *out] { Loop(out); });
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }

 private:
  void Loop(StreamOutput* out) {
    const double r = RatioToHouse(config_.color_rate, world_->house_rate());
    const double now = static_cast<double>(world_->clock()->Now());
    int64_t k = static_cast<int64_t>(std::ceil(world_->HouseFrameAtTrueTime(now) * r));
    const Hostility& h = world_->config().hostility;
    const uint32_t seed = world_->config().seed * 101 + static_cast<uint32_t>(actor_index_) * 7;
    Noise noise(seed + 3, config_.frame_latency_ms * 1.3, config_.frame_jitter_ms, h);
    Counter counter(seed + 6, 8, 20, 0, 256, h, now);
    bool out_now = false;
    for (;; ++k) {
      const double t_true = world_->TrueTimeOfHouseFrame(static_cast<double>(k) / r);
      const MonoNs stamp = static_cast<MonoNs>(t_true) + noise.Next();
      const uint64_t sequence = counter.Next(t_true);
      if (!thread_.SleepUntil(stamp)) return;
      // A dropout of the rig takes the tracker with it; its counter runs on.
      const bool dropped = world_->DroppedOut(actor_index_, static_cast<double>(stamp));
      if (dropped != out_now) out->ReportFault(dropped ? "unplugged (simulated)" : "back (simulated)", dropped);
      out_now = dropped;
      if (dropped) continue;
      auto face = std::make_shared<FaceFrame>();
      face->sequence = sequence;
      face->timestamp_ns = stamp;
      const std::vector<float> weights = FaceWeights(*world_, actor_index_, config_.voice_pitch_hz, t_true);
      std::copy_n(weights.begin(), std::min(weights.size(), kFaceValues), face->weights.begin());
      out->PushFace(std::move(face));
    }
  }

  std::shared_ptr<const SimWorld> world_;
  RigConfig config_;
  int actor_index_;
  DeviceInfo info_;
  SimThread thread_;
};

}  // namespace

DeviceInfo LegacySimRigInfo(const RigConfig& config) {
  DeviceInfo info;
  info.id = config.actor + (config.video ? "/rig" : "/mics");
  info.kind = config.video ? "head_rig" : "mics";
  info.backend = "sim";
  StreamDescriptor color{config.actor + "/color", StreamKind::kColor, config.actor, info.id,
                         config.color_rate, config.color_width, config.color_height, "jpeg", {}};
  StreamDescriptor depth{config.actor + "/depth", StreamKind::kDepth, config.actor, info.id,
                         config.depth_rate, config.depth_width, config.depth_height, "16UC1", {}};
  StreamDescriptor audio{config.actor + "/audio", StreamKind::kAudio, config.actor, info.id,
                         Rational{config.audio_rate, 1}, 0, 0, SampleFormatStreamName(kSimAudioFormat), {"main", "backup"}};
  audio.sample_format = kSimAudioFormat;
  StreamDescriptor face{config.actor + "/face", StreamKind::kFace, config.actor, info.id,
                        config.color_rate, 0, 0, "arkit-61", {}};
  color.timestamps = depth.timestamps = audio.timestamps = face.timestamps = TimestampKind::kStamped;
  depth.counter_bits = 16;  // the sim's depth camera counted frames in 16 bits
  face.counter_bits = 8;
  if (config.video) info.streams = {color, depth, face};
  if (config.video && !config.face) info.streams = {color, depth};
  if (config.audio) info.streams.push_back(audio);
  return info;
}

namespace {

DeviceInfo SimMocapInfo() {
  DeviceInfo info;
  info.id = "mocap-sim";
  info.kind = "mocap";
  info.backend = "sim";
  return info;
}

class SimMocap final : public UdpSourceDevice {
 public:
  SimMocap(std::shared_ptr<const SimWorld> world, MocapConfig config, std::function<uint16_t()> target_port)
      : UdpSourceDevice(world->clock(), SimMocapInfo(), std::move(target_port)), world_(std::move(world)),
        config_(std::move(config)) {}
  ~SimMocap() override { Stop(); }

 private:
  void Run() override {
    const double r = RatioToHouse(config_.rate, world_->house_rate());
    int64_t j = static_cast<int64_t>(
        std::ceil(world_->HouseFrameAtTrueTime(static_cast<double>(world_->clock()->Now())) * r));
    const Hostility& h = world_->config().hostility;
    Noise jitter(world_->config().seed * 53, config_.latency_ms, config_.packet_jitter_ms, h);
    // Tracker's frame numbers: from anywhere, restarting from 0 when the server restarts.
    Counter counter(world_->config().seed * 59, 32, 1'000'000, 0, uint64_t{1} << 31, h,
                    static_cast<double>(world_->clock()->Now()));
    for (;; ++j) {
      const double t = world_->TrueTimeOfHouseFrame(j / r);
      // Nothing is sent before the frame exists.
      if (!SleepUntil(static_cast<MonoNs>(t) + std::max<int64_t>(0, jitter.Next()))) return;
      auto datagrams = EncodeViconObjectStream(static_cast<uint32_t>(counter.Next(t)), Pose(t));
      if (!datagrams.ok()) continue;
      for (const std::string& d : *datagrams) Send(d);
    }
  }

  // Every joint of every actor as a Vicon object: world position in mm, Euler XYZ in radians
  // (R = Rz Ry Rx), in Vicon's Z-up world.
  std::vector<MocapObject> Pose(double t_ns) const {
    std::vector<MocapObject> objs;
    const motion::Skeleton& sk = motion::StudioSkeleton();
    for (size_t a = 0; a < config_.actors.size(); ++a) {
      const motion::WorldPose w = motion::ForwardKinematicsWorld(
          sk, ActorPose(*world_, static_cast<int>(a), kActorPitchHz[a % 2], t_ns));
      for (size_t j = 0; j < sk.joints.size(); ++j) {
        MocapObject o;
        o.name = config_.actors[a] + "_" + sk.joints[j].name;
        const motion::Vec3 p = motion::BvhToViconPosition(w.position[j]);
        const motion::Vec3 zyx = motion::MatrixToEuler({2, 1, 0}, motion::BvhToViconRotation(w.rotation[j]));
        for (int k = 0; k < 3; ++k) o.translation_mm[k] = p[static_cast<size_t>(k)];
        o.rotation_rad[0] = zyx[2] * std::numbers::pi / 180;
        o.rotation_rad[1] = zyx[1] * std::numbers::pi / 180;
        o.rotation_rad[2] = zyx[0] * std::numbers::pi / 180;
        objs.push_back(std::move(o));
      }
    }
    return objs;
  }

  std::shared_ptr<const SimWorld> world_;
  MocapConfig config_;
};

}  // namespace

std::unique_ptr<TimecodeDevice> MakeSimTimecodeGenerator(std::shared_ptr<const SimWorld> world) {
  return std::make_unique<SimTimecode>(std::move(world));
}

std::unique_ptr<Device> MakeSimFaceTracker(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index) {
  return std::make_unique<SimFaceTracker>(std::move(world), std::move(config), actor_index);
}

std::unique_ptr<Device> MakeSimMocapServer(std::shared_ptr<const SimWorld> world,
                                           MocapConfig config,
                                           std::function<uint16_t()> target_port) {
  return std::make_unique<SimMocap>(std::move(world), std::move(config), std::move(target_port));
}

}  // namespace duet::sim
