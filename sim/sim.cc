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
#include "sim/sim_thread.h"
#include "spdlog/spdlog.h"

namespace duet::sim {
namespace {


// What a device adds to a true event time before stamping it, in ns: a constant latency, jitter
// uniform in [-jitter, +jitter] around it (calm: [0, jitter]), and the hostile outliers.
class Noise {
 public:
  Noise(uint32_t seed, double latency_ms, double jitter_ms, const Hostility& h)
      : rng_(seed), latency_ns_(latency_ms * 1e6), jitter_ns_(jitter_ms * 1e6), h_(h) {}
  int64_t Next() {
    const double lo = h_.two_sided ? -jitter_ns_ : 0.0;
    double v = latency_ns_ + std::uniform_real_distribution<double>(lo, jitter_ns_)(rng_);
    const double r = unit_(rng_);
    if (r < h_.outlier_rate) {
      v += std::uniform_real_distribution<double>(5e6, 30e6)(rng_);
    } else if (r < h_.outlier_rate + h_.early_rate) {
      v -= std::uniform_real_distribution<double>(1e6, 3e6)(rng_);
    }
    return std::llround(v);
  }

 private:
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> unit_{0.0, 1.0};
  double latency_ns_, jitter_ns_;
  Hostility h_;
};

// A device's frame counter: starts at `start` (anywhere, when hostile), wraps at 2^bits and
// restarts from 0 every `counter_jump_s` or so (a re-plugged camera), losing no frame.
class Counter {
 public:
  // Hostile: starts `random_from` + [0, random_span); calm: at `fixed_start`.
  Counter(uint32_t seed, int bits, uint64_t fixed_start, uint64_t random_from, uint64_t random_span,
          const Hostility& h, double t0_ns)
      : rng_(seed), mask_(bits >= 64 ? ~uint64_t{0} : (uint64_t{1} << bits) - 1), jump_s_(h.counter_jump_s) {
    value_ = h.random_counters
                 ? random_from + std::uniform_int_distribution<uint64_t>(0, random_span - 1)(rng_)
                 : fixed_start;
    value_ &= mask_;
    ScheduleRestart(t0_ns);
  }
  // The counter for a frame captured at true time t.
  uint64_t Next(double t_ns) {
    if (jump_s_ > 0 && t_ns >= next_restart_ns_) {
      value_ = 0;
      ScheduleRestart(t_ns);
    }
    const uint64_t v = value_;
    value_ = (value_ + 1) & mask_;
    return v;
  }

 private:
  void ScheduleRestart(double from_ns) {
    next_restart_ns_ = from_ns + jump_s_ * 1e9 * std::uniform_real_distribution<double>(0.5, 1.5)(rng_);
  }
  std::mt19937_64 rng_;
  uint64_t mask_;
  double jump_s_;
  uint64_t value_ = 0;
  double next_restart_ns_ = 0;
};

// Stream rate over house rate, as a double (exact for the ratios the studio allows).
double RatioToHouse(const Rational& r, const FrameRate& house) {
  return (static_cast<double>(r.num) * house.den()) / (static_cast<double>(r.den) * house.num());
}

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
class SimHeadRig final : public Device {
 public:
  SimHeadRig(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index)
      : world_(std::move(world)), config_(std::move(config)), actor_index_(actor_index),
        video_thread_(world_->clock()), audio_thread_(world_->clock()) {
    info_.id = config_.actor + (config_.video ? "/rig" : "/mics");
    info_.kind = config_.video ? "head_rig" : "mics";
    info_.backend = "sim";
    StreamDescriptor color{config_.actor + "/color", StreamKind::kColor, config_.actor, info_.id,
                           config_.color_rate, config_.color_width, config_.color_height, "jpeg", {}};
    StreamDescriptor depth{config_.actor + "/depth", StreamKind::kDepth, config_.actor, info_.id,
                           config_.depth_rate, config_.depth_width, config_.depth_height, "16UC1", {}};
    StreamDescriptor audio{config_.actor + "/audio", StreamKind::kAudio, config_.actor, info_.id,
                           Rational{config_.audio_rate, 1}, 0, 0, SampleFormatStreamName(kSimAudioFormat), {"main", "backup"}};
    audio.sample_format = kSimAudioFormat;
    // The rig's phone tracks the face at the color camera's rate (Live Link Face).
    StreamDescriptor face{config_.actor + "/face", StreamKind::kFace, config_.actor, info_.id,
                          config_.color_rate, 0, 0, "arkit-61", {}};
    color.timestamps = depth.timestamps = audio.timestamps = face.timestamps = TimestampKind::kStamped;
    depth.counter_bits = 16;  // some depth cameras count frames in 16 bits
    face.counter_bits = 8;    // the face tracker's one-byte frame counter
    if (config_.video) info_.streams = {color, depth, face};
    if (config_.video && !config_.face) info_.streams = {color, depth};
    if (config_.audio) info_.streams.push_back(audio);
    // The base picture: a grey ramp with the actor's index as a tint band.
    base_.resize(static_cast<size_t>(config_.color_width) * config_.color_height);
    for (int y = 0; y < config_.color_height; ++y) {
      for (int x = 0; x < config_.color_width; ++x) {
        base_[static_cast<size_t>(y) * config_.color_width + x] =
            static_cast<uint8_t>(40 + (x * 160) / std::max(1, config_.color_width) +
                                 (y > config_.color_height / 2 ? 20 * actor_index_ : 0));
      }
    }
  }
  ~SimHeadRig() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs& outputs) override {
    std::vector<StreamOutput*> out;
    for (const StreamDescriptor& d : info_.streams) {
      auto o = outputs.For(d.name);
      if (!o.ok()) return o.status();
      out.push_back(*o);
    }
    // info_.streams is color, depth, face (with video), then audio (with the microphones).
    if (config_.video) {
      StreamOutput* face = config_.face ? out[2] : nullptr;
      video_thread_.Start([this, color = out[0], depth = out[1], face] { VideoLoop(color, depth, face); });
    }
    if (config_.audio) audio_thread_.Start([this, audio = out.back()] { AudioLoop(audio); });
    return absl::OkStatus();
  }
  void Stop() override {
    video_thread_.Stop();
    audio_thread_.Stop();
  }

 private:
  // Genlocked: frame k of a stream at rate r starts exactly at house position k * R / r.
  void VideoLoop(StreamOutput* color_out, StreamOutput* depth_out, StreamOutput* face_out) {
    const FrameRate& house = world_->house_rate();
    const double rc = RatioToHouse(config_.color_rate, house);
    const double rd = RatioToHouse(config_.depth_rate, house);
    const double now_frame = world_->HouseFrameAtTrueTime(static_cast<double>(world_->clock()->Now()));
    int64_t kc = static_cast<int64_t>(std::ceil(now_frame * rc));
    int64_t kd = static_cast<int64_t>(std::ceil(now_frame * rd));
    const Hostility& h = world_->config().hostility;
    const uint32_t seed = world_->config().seed * 101 + static_cast<uint32_t>(actor_index_) * 7;
    // Each camera has its own latency: the face tracker (a phone on the network) the longest.
    Noise jc(seed + 1, config_.frame_latency_ms, config_.frame_jitter_ms, h);
    Noise jd(seed + 2, config_.frame_latency_ms * 0.8, config_.frame_jitter_ms, h);
    Noise jf(seed + 3, config_.frame_latency_ms * 1.3, config_.frame_jitter_ms, h);
    const double t0 = static_cast<double>(world_->clock()->Now());
    // Colour counts in 32 bits from just before the wrap; depth in 16 bits from anywhere; the
    // face tracker's counter is one byte and wraps every few seconds.
    Counter cc(seed + 4, 32, 5000 + 1000 * static_cast<uint64_t>(actor_index_), (uint64_t{1} << 32) - 400, 340, h, t0);
    Counter cd(seed + 5, 16, 9000, 0, uint64_t{1} << 16, h, t0);
    Counter cf(seed + 6, 8, 20, 0, 256, h, t0);
    int64_t next_c_stamp = -1, next_d_stamp = -1;
    for (;;) {
      if (next_c_stamp < 0) {
        next_c_stamp = static_cast<int64_t>(world_->TrueTimeOfHouseFrame(kc / rc)) + jc.Next();
      }
      if (next_d_stamp < 0) {
        next_d_stamp = static_cast<int64_t>(world_->TrueTimeOfHouseFrame(kd / rd)) + jd.Next();
      }
      const bool color_next = next_c_stamp <= next_d_stamp;
      const MonoNs stamp = color_next ? next_c_stamp : next_d_stamp;
      if (!video_thread_.SleepUntil(stamp)) return;
      if (Unplugged(static_cast<double>(stamp), color_out)) {
        // The counters run on while nothing arrives.
        if (color_next) {
          const double t = world_->TrueTimeOfHouseFrame(kc / rc);
          cc.Next(t);
          cf.Next(t);
          ++kc;
          next_c_stamp = -1;
        } else {
          cd.Next(world_->TrueTimeOfHouseFrame(kd / rd));
          ++kd;
          next_d_stamp = -1;
        }
        continue;
      }
      std::shared_ptr<ImageFrame> frame = color_next ? color_pool_.Acquire() : depth_pool_.Acquire();
      frame->timestamp_ns = stamp;
      if (color_next) {
        const double t_true = world_->TrueTimeOfHouseFrame(kc / rc);
        frame->sequence = cc.Next(t_true);
        luma_ = base_;  // same size: a copy into the kept buffer, no allocation
        BurnIn(luma_.data(), config_.color_width, config_.color_height, config_.color_width,
               static_cast<uint32_t>(kc), static_cast<uint32_t>(std::floor(kc / rc + 1e-9)));
        auto face = std::make_shared<FaceFrame>();
        face->sequence = cf.Next(t_true);
        face->timestamp_ns = static_cast<MonoNs>(t_true) + jf.Next();
        if (face_out != nullptr) {
          const std::vector<float> weights = FaceWeights(*world_, actor_index_, config_.voice_pitch_hz, t_true);
          std::copy_n(weights.begin(), std::min(weights.size(), kFaceValues), face->weights.begin());
          face_out->PushFace(std::move(face));
        }
        if (absl::Status jpeg = jpeg_.Encode(luma_.data(), config_.color_width, config_.color_height, 80, &frame->data);
            !jpeg.ok()) {
          color_out->ReportFault(std::string(jpeg.message()), false);
        } else {
          color_out->PushImage(std::move(frame));
        }
        ++kc;
        next_c_stamp = -1;
      } else {
        frame->sequence = cd.Next(world_->TrueTimeOfHouseFrame(kd / rd));
        FillDepthFrame(kd, &frame->data);
        depth_out->PushImage(std::move(frame));
        ++kd;
        next_d_stamp = -1;
      }
    }
  }

  // Z16 in millimetres: a slanted plane 1.5-2.5 m away with a sensor's noise on top (a few
  // millimetres either way, different in every frame, so the files compress the way real depth
  // does rather than like a synthetic ramp); the first two pixels hold the frame index (low, high
  // 16 bits) so a reader can check which frame it has. Rendered from two tables made once (the
  // ramp, and a noise field read at an offset that moves every frame): a row is one add of two
  // arrays, so the sim does not spend the writer's cores on depth at 1280x720@60 (a per-pixel
  // random generator cost about 4 ms a frame there, 0.8 ms this way).
  void FillDepthFrame(int64_t k, std::string* d) {
    const int w = config_.depth_width, h = config_.depth_height;
    const size_t pixels = static_cast<size_t>(w) * static_cast<size_t>(h);
    constexpr size_t kNoiseSpan = 4099;  // prime: frame offsets do not repeat with the ramp's period
    if (depth_ramp_.empty()) {
      depth_ramp_.resize(1000 + static_cast<size_t>(w));
      for (size_t i = 0; i < depth_ramp_.size(); ++i) depth_ramp_[i] = static_cast<uint16_t>(1497 + i % 1000);
      depth_noise_.resize(pixels + kNoiseSpan);
      uint32_t noise = 0x9e3779b9u ^ static_cast<uint32_t>(actor_index_ + 1) * 2654435761u;
      for (uint16_t& v : depth_noise_) {
        noise ^= noise << 13, noise ^= noise >> 17, noise ^= noise << 5;
        v = static_cast<uint16_t>(noise & 7);  // with the ramp's 1497: -3..+4 mm about the plane
      }
    }
    d->resize(pixels * 2);  // a recycled frame already has the size
    auto* px = reinterpret_cast<uint16_t*>(d->data());
    const uint16_t* noise = depth_noise_.data() + (static_cast<uint64_t>(k) * 2654435761u) % kNoiseSpan;
    for (int y = 0; y < h; ++y) {
      const uint16_t* ramp = depth_ramp_.data() + static_cast<size_t>((y + k) % 1000);
      const uint16_t* n = noise + static_cast<size_t>(y) * w;
      uint16_t* row = px + static_cast<size_t>(y) * w;
      for (int x = 0; x < w; ++x) row[x] = static_cast<uint16_t>(ramp[x] + n[x]);
    }
    px[0] = static_cast<uint16_t>(k & 0xFFFF);
    px[1] = static_cast<uint16_t>((k >> 16) & 0xFFFF);
  }

  // The audio clock is free-running: sample i is captured at dev_epoch + i / (rate * (1+ppm)).
  void AudioLoop(StreamOutput* out) {
    const double ns_per_sample = 1e9 / (config_.audio_rate * (1 + config_.audio_drift_ppm * 1e-6));
    const Hostility& h = world_->config().hostility;
    std::mt19937_64 phase_rng(world_->config().seed * 47 + static_cast<uint32_t>(actor_index_));
    const int period = config_.audio_period_frames;
    // The interface's sample clock has its own phase against house frames, and its sample
    // counter starts where the driver's pointer happened to be.
    const double phase_ns = h.random_counters
                                ? std::uniform_real_distribution<double>(0, period * ns_per_sample)(phase_rng)
                                : 3.7e6;
    const double dev_epoch = static_cast<double>(world_->clock()->Now()) + phase_ns;
    const int64_t counter_start =
        h.random_counters ? std::uniform_int_distribution<int64_t>(0, int64_t{1} << 31)(phase_rng) : 0;
    Noise jitter(world_->config().seed * 41 + static_cast<uint32_t>(actor_index_), 0.0, config_.audio_jitter_ms, h);
    world_->PublishAudioClock(actor_index_, {dev_epoch, ns_per_sample, counter_start});
    std::mt19937 noise_rng(world_->config().seed * 43 + actor_index_);
    std::normal_distribution<double> noise(0.0, 1.0);
    const int other = 1 - actor_index_;
    const double other_pitch = actor_index_ == 0 ? config_.voice_pitch_hz * 1.5 : config_.voice_pitch_hz / 1.5;
    for (int64_t first = 0;; first += period) {
      const double t_first = dev_epoch + first * ns_per_sample;
      const double t_end = dev_epoch + (first + period) * ns_per_sample;
      const MonoNs stamp = static_cast<MonoNs>(t_first) + jitter.Next();
      if (!audio_thread_.SleepUntil(std::max<MonoNs>(stamp, static_cast<MonoNs>(t_end)))) return;
      if (Unplugged(t_first, out)) continue;
      std::shared_ptr<CapturedAudio> block = audio_pool_.Acquire();
      block->first_sample = counter_start + first;
      block->timestamp_ns = stamp;
      block->channels = 2;
      block->format = kSimAudioFormat;
      block->data.resize(static_cast<size_t>(period) * 2 * BytesPerSample(kSimAudioFormat));
      clap_.assign(static_cast<size_t>(period), 0.0);
      std::vector<double>& clap = clap_;
      // Claps land on the sample nearest their true time, at full amplitude, then decay.
      for (double tc : world_->ClapsBetween(t_first - 30e6, t_end)) {
        const int64_t ic = std::llround((tc - dev_epoch) / ns_per_sample);
        for (int64_t i = std::max<int64_t>(ic, first); i < first + period && i < ic + 1440; ++i) {
          const double decay = std::exp(-static_cast<double>(i - ic) / 240.0);
          // The onset is the loudest sample (louder than any speech under it), so a reader
          // can find the clap's sample by its peak.
          const double shape = i == ic ? 1.0 : 0.4 * std::sin(static_cast<double>(i - ic) * 1.7);
          clap[static_cast<size_t>(i - first)] += 0.95 * decay * shape;
        }
      }
      // A dead main is judged per period (a cable is pulled once, not sample by sample).
      const bool main_dead = world_->MainMicDead(actor_index_, t_first);
      for (int i = 0; i < period; ++i) {
        const double t = dev_epoch + (first + i) * ns_per_sample;
        double env_self = 0, env_other = 0;
        const double self = Voice(*world_, actor_index_, config_.voice_pitch_hz, t, &env_self);
        const double partner = Voice(*world_, other, other_pitch, t, &env_other);
        const double c = clap[static_cast<size_t>(i)];
        const double main_noise = 0.002 * noise(noise_rng);
        const double main = main_dead ? main_noise / 100 : 0.20 * self + 0.02 * partner + c + main_noise;
        const double backup = 0.12 * self + 0.04 * partner + 0.8 * c + 0.003 * noise(noise_rng);
        const int32_t pair[2] = {ToPcm(main), ToPcm(backup)};
        ConvertFromInt32(kSimAudioFormat, pair, 2, block->data.data() + 2 * static_cast<size_t>(i) * BytesPerSample(kSimAudioFormat));
      }
      out->PushAudio(std::move(block));
    }
  }

  // True while a scripted dropout covers t; reports the fault once on `out` when it begins.
  bool Unplugged(double t_ns, StreamOutput* out) {
    const bool now_out = world_->DroppedOut(actor_index_, t_ns);
    bool expected = !now_out;
    if (unplugged_.compare_exchange_strong(expected, now_out) && now_out) {
      out->ReportFault("unplugged (simulated)", true);
    }
    return now_out;
  }

  static int32_t ToPcm(double v) {
    v = std::clamp(v, -1.0, 1.0 - 1.0 / 8388608.0);
    return static_cast<int32_t>(std::lround(v * 8388608.0)) * 256;  // 24-bit in full-scale int32
  }

  std::shared_ptr<const SimWorld> world_;
  RigConfig config_;
  int actor_index_;
  DeviceInfo info_;
  std::vector<uint8_t> base_;
  // The video thread's buffers, reused frame after frame (only it touches them).
  std::vector<uint8_t> luma_;
  GreyJpegEncoder jpeg_;
  FramePool<ImageFrame> color_pool_, depth_pool_;
  std::vector<uint16_t> depth_ramp_, depth_noise_;  // FillDepthFrame's tables
  // The audio thread's.
  std::vector<double> clap_;
  FramePool<CapturedAudio> audio_pool_;
  std::atomic<bool> unplugged_{false};
  SimThread video_thread_;
  SimThread audio_thread_;
};

}  // namespace

namespace {

class SimMocap final : public Device {
 public:
  SimMocap(std::shared_ptr<const SimWorld> world, MocapConfig config,
           std::function<uint16_t()> target_port)
      : world_(std::move(world)), config_(std::move(config)), target_port_(std::move(target_port)),
        thread_(world_->clock()) {
    info_.id = "mocap-sim";
    info_.kind = "mocap";
    info_.backend = "sim";
  }
  ~SimMocap() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs&) override {
    port_ = target_port_();
    if (port_ == 0) return absl::FailedPreconditionError("sim mocap: receiver has no port");
    thread_.Start([this] { Loop(); });
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }

 private:
  void Loop() {
    asio::io_context io;
    asio::ip::udp::socket socket(io, asio::ip::udp::v4());
    const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), port_);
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
      if (!thread_.SleepUntil(static_cast<MonoNs>(t) + std::max<int64_t>(0, jitter.Next()))) return;
      auto datagrams = EncodeViconObjectStream(static_cast<uint32_t>(counter.Next(t)), Pose(t));
      if (!datagrams.ok()) continue;
      for (const std::string& d : *datagrams) {
        asio::error_code ec;
        socket.send_to(asio::buffer(d), to, 0, ec);
      }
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
  std::function<uint16_t()> target_port_;
  uint16_t port_ = 0;
  DeviceInfo info_;
  SimThread thread_;
};

}  // namespace

std::unique_ptr<TimecodeDevice> MakeSimTimecodeGenerator(std::shared_ptr<const SimWorld> world) {
  return std::make_unique<SimTimecode>(std::move(world));
}

std::unique_ptr<Device> MakeSimHeadRig(std::shared_ptr<const SimWorld> world, RigConfig config,
                                       int actor_index) {
  return std::make_unique<SimHeadRig>(std::move(world), std::move(config), actor_index);
}

std::unique_ptr<Device> MakeSimMocapServer(std::shared_ptr<const SimWorld> world,
                                           MocapConfig config,
                                           std::function<uint16_t()> target_port) {
  return std::make_unique<SimMocap>(std::move(world), std::move(config), std::move(target_port));
}

}  // namespace duet::sim
