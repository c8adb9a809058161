#pragma once
// The simulated studio: devices behind the real drivers' seams where a driver has one (the
// camera behind V4L2's syscalls, sim_camera.h; the audio interface behind ALSA's capture seam,
// sim_pcm.h; the phone and the Tracker as UDP on loopback, sim_phone.h and here), and real
// implementations of the device interfaces where none has (the house generator, the face
// tracker), all driven by an injectable clock. A SimWorld holds the ground truth (when each house frame really starts,
// how each device's own clock drifts), so tests can compare what the daemon recorded with what
// really happened.
//
// The default studio is hostile, as real ones are: the house generator and every audio
// interface run on their own free-running clocks (drift in parts per million against true
// time); video, depth, face and mocap follow house sync (genlock) but stamp their frames late
// by a constant latency of a few ms, with jitter both ways around it and outliers (1 % of
// timestamps 5-30 ms late, a few 1-3 ms early); frame counters start anywhere, wrap at their
// width and now and then restart from 0 (a re-plugged camera) without losing a frame; audio
// clocks have a phase of their own. `Calm()` gives the studio of earlier versions for comparison:
// latency-only jitter, no outliers, no counter jumps, counters from fixed values.

#include <cstdint>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <tuple>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/base/timecode.h"
#include "duet/drivers/device.h"
#include "duet/motion/actions.h"
#include "duet/motion/bvh.h"

namespace duet::sim {

struct HouseConfig {
  FrameRate rate;
  double drift_ppm = 35;    // house generator against true time
  double jitter_ms = 0.05;  // half-width of the reading times' spread (an LTC reader's fit)
};

// How badly the simulated devices lie (the whole studio's).
struct Hostility {
  bool two_sided = true;         // jitter both ways around the latency (false: latency only)
  double outlier_rate = 0.01;    // timestamps 5-30 ms late
  double early_rate = 0.003;     // timestamps 1-3 ms early
  double counter_jump_s = 6;     // mean seconds between a frame counter's restarts (0: never)
  bool random_counters = true;   // counters start anywhere (false: fixed starts)
};

// The simulated microphones' sample format (24-bit, as the InterAct rigs' interfaces).
inline constexpr SampleFormat kSimAudioFormat = SampleFormat::kS24_3Le;

// How one actor's simulated rig lies: the actor's flat keys of the same names in the config.
struct RigLies {
  double audio_drift_ppm = 50;    // the head rig's audio clock is not genlocked
  double audio_jitter_ms = 0.1;   // htimestamps latched up to this late (with the hw pointer)
  double frame_jitter_ms = 1.0;   // video/depth/face timestamp spread around the latency
  double frame_latency_ms = 3.0;  // video/depth/face timestamps this much after the exposure
  double voice_pitch_hz = 140;
};

// One simulated head rig: the actor's streams (from the studio's config) and its lies.
struct RigConfig : RigLies {
  std::string actor;              // "A"
  bool audio = true;              // the rig carries the microphones (false: another backend does)
  bool video = true;              // color, depth and face (false: the microphones alone)
  bool face = true;               // the simulated face tracker (false: a phone gives the face)
  int color_width = 640, color_height = 480;
  Rational color_rate{60, 1};
  int depth_width = 640, depth_height = 480;
  Rational depth_rate{30, 1};
  int audio_rate = 48000;
  int audio_period_frames = 480;
};

struct MocapConfig {
  Rational rate{120, 1};
  double latency_ms = 2.0;        // send delay after the frame's time
  double packet_jitter_ms = 0.5;  // spread of the send delay around it
  std::vector<std::string> actors{"A", "B"};
};

struct WorldConfig {
  HouseConfig house;
  uint32_t seed = 1;
  // A slate clap is heard on every microphone at the true start of each house frame f with
  // f % clap_period_frames == clap_phase_frames.
  int64_t clap_period_frames = 120;
  int64_t clap_phase_frames = 15;
  double turn_seconds = 3.0;      // dialogue: actor A, then B, each speaking this long
  std::string start_timecode;     // the generator's label at start-up; empty: the time of day
  Hostility hostility;
};

// The calm studio of earlier versions: latency-only jitter (house 0.25 ms, frames 2 ms, mocap
// packets 2 ms, audio 0.25 ms), no latency, no outliers, no counter jumps, fixed counter
// starts, an undrifting house generator.
void Calm(WorldConfig* world);
void Calm(RigLies* rig);
void Calm(MocapConfig* mocap);

// Ground truth shared by all sim devices. Immutable after construction; thread-safe.
class SimWorld {
 public:
  // The house clock reads `start_frame` at clock->Now() rounded up to the next millisecond.
  SimWorld(const Clock* clock, WorldConfig config, int64_t start_frame);

  const Clock* clock() const { return clock_; }
  const WorldConfig& config() const { return config_; }
  const FrameRate& house_rate() const { return config_.house.rate; }
  // True monotonic time at which house frame position `frame` (fractional) begins.
  double TrueTimeOfHouseFrame(double frame) const;
  double HouseFrameAtTrueTime(double t_ns) const;
  // Index of the actor ("A" = 0) speaking at true time t, or -1 in the pause between turns.
  int SpeakerAt(double t_ns) const;
  // True times of the claps in [t0, t1).
  std::vector<double> ClapsBetween(double t0_ns, double t1_ns) const;
  MonoNs epoch_ns() const { return epoch_ns_; }
  int64_t start_frame() const { return start_frame_; }

  // Scripted unplug: actor `index`'s head rig delivers nothing captured in [from, to) (true
  // monotonic ns). Its counters keep running, as when a USB transfer is lost; the rig reports
  // the fault when it starts.
  void ScheduleDropout(int index, double from_ns, double to_ns);
  bool DroppedOut(int index, double t_ns) const;
  // Scripted dead microphone: actor `index`'s main microphone hears only its own noise floor
  // (about -95 dBFS, a pulled lavalier) during [from, to); the backup and the rig carry on.
  void ScheduleMainMicDead(int index, double from_ns, double to_ns);
  bool MainMicDead(int index, double t_ns) const;

  // Scripted action: actor `index` sits or walks during [from, to) (true monotonic ns) and
  // stands otherwise. Walking goes along +Z at 0.8 m/s from `from`. The labels are the
  // generator's (one Action enum for the studio).
  using Action = motion::Action;
  void ScheduleAction(int index, Action action, double from_ns, double to_ns);
  // The action at t and when it began.
  std::pair<Action, double> ActionAt(int index, double t_ns) const;
  // Seconds actor `index` has spent walking before t (the walker stays where it got to).
  double WalkedSeconds(int index, double t_ns) const;

  // Truth about actor `index`'s microphone interface, published by its rig when capture starts:
  // sample counter value c is captured at true time epoch_ns + (c - counter_start) * ns_per_sample.
  struct AudioClock {
    double epoch_ns = 0;
    double ns_per_sample = 0;
    int64_t counter_start = 0;
    // The device sample nearest true time t.
    int64_t SampleAt(double t_ns) const {
      return counter_start + static_cast<int64_t>(std::llround((t_ns - epoch_ns) / ns_per_sample));
    }
  };
  void PublishAudioClock(int index, AudioClock clock) const;
  std::optional<AudioClock> AudioClockOf(int index) const;

 private:
  const Clock* clock_;
  WorldConfig config_;
  MonoNs epoch_ns_;
  int64_t start_frame_;
  double ns_per_house_frame_;
  mutable std::mutex dropout_mu_;
  std::vector<std::tuple<int, double, double>> dropouts_;
  std::vector<std::tuple<int, double, double>> dead_mains_;  // guarded by dropout_mu_
  std::vector<std::tuple<int, Action, double, double>> actions_;
  mutable std::map<int, AudioClock> audio_clocks_;  // guarded by dropout_mu_
};

// Voice of actor `index` at true time t (seconds since the world epoch), in [-1, 1], and the
// speech envelope in [0, 1] that drives it.
double Voice(const SimWorld& world, int index, double pitch_hz, double t_ns, double* envelope);

// The joint angles of simulated actor `index` at true time t, on motion::StudioSkeleton(): what
// the sim's mocap system streams, and what export/<actor>.bvh must give back.
motion::Pose ActorPose(const SimWorld& world, int index, double pitch_hz, double t_ns);
inline constexpr double kActorPitchHz[2] = {130, 200};

// Actor `index`'s face at true time t: 52 ARKit blendshapes (Live Link Face's CSV order, arkit.h) then head
// yaw, pitch, roll and both eyes' yaw, pitch, roll (radians). The jaw opens with the voice's
// loudness, the eyes blink every few seconds, the brows rise on emphasis, the listener smiles a
// little; the head angles are the mocap head's.
std::vector<float> FaceWeights(const SimWorld& world, int index, double pitch_hz, double t_ns);

std::unique_ptr<TimecodeDevice> MakeSimTimecodeGenerator(std::shared_ptr<const SimWorld> world);
// Actor `actor_index`'s face tracker (device "<actor>/face"): the rig's color and depth are a
// SimCamera behind the V4L2 backend (sim_camera.h), its microphones a SimPcm behind the ALSA one
// (sim_pcm.h).
std::unique_ptr<Device> MakeSimFaceTracker(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index);
// The one device of the sim's head rig before it ran through the V4L2 and ALSA backends (color,
// depth, face and microphones on "<actor>/rig"): what its device logs replay as.
DeviceInfo LegacySimRigInfo(const RigConfig& config);
// Sends the Vicon Tracker Object Stream for every configured actor to 127.0.0.1 on the port
// `target_port` returns when the server starts (the receiver's bound port).
std::unique_ptr<Device> MakeSimMocapServer(std::shared_ptr<const SimWorld> world,
                                           MocapConfig config,
                                           std::function<uint16_t()> target_port);

// The segments each simulated actor streams (object names are "<actor>_<segment>").
const std::vector<std::string>& SkeletonSegments();

}  // namespace duet::sim
