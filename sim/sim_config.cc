// The sim family's settings (sim_backends.h: SimSettings), read once from the config file: the
// `sim` block, the simulated house's and mocap's lies in their blocks, each actor's flat keys.

#include <cstdio>
#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/config_block.h"
#include "sim/sim_backends.h"

namespace duet::sim {
namespace {

using config_block::CheckRange;
using config_block::Get;
using nlohmann::json;

// `key` of `block` into `*out` when present; an error names it as `where.key`.
template <typename T>
absl::Status Read(const json& block, const std::string& where, const char* key, T* out) {
  auto v = Get<T>(block, where, key, *out);
  if (!v.ok()) return v.status();
  *out = *v;
  return absl::OkStatus();
}

absl::Status OnlyKnownKeys(const json& block, const std::string& where, const std::vector<std::string>& keys) {
  if (!block.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, " must be an object"));
  for (auto it = block.begin(); it != block.end(); ++it) {
    if (std::find(keys.begin(), keys.end(), it.key()) == keys.end()) {
      return absl::InvalidArgumentError(absl::StrCat("unknown config key ", where, ".", it.key()));
    }
  }
  return absl::OkStatus();
}

const json& Block(const json& root, const char* key) {
  static const json empty = json::object();
  return root.contains(key) && root.at(key).is_object() ? root.at(key) : empty;
}

}  // namespace

const std::vector<std::string>& SimBlockKeys() {
  static const std::vector<std::string> keys = {"seed", "clap_period_frames", "clap_phase_frames", "turn_seconds",
                                                "start_timecode", "calm", "two_sided_jitter", "outlier_rate",
                                                "early_rate", "counter_jump_s", "random_counters"};
  return keys;
}

const std::vector<std::string>& SimActorKeys() {
  static const std::vector<std::string> keys = {"audio_drift_ppm", "audio_jitter_ms", "frame_jitter_ms",
                                                "frame_latency_ms", "voice_pitch_hz"};
  return keys;
}

RigLies DefaultRigLies(size_t index, bool calm) {
  RigLies r;
  r.voice_pitch_hz = index % 2 ? 200 : 130;
  r.audio_drift_ppm = (index % 2 ? -1.0 : 1.0) * (calm ? (index % 2 ? 30 : 50) : (index % 2 ? 70 : 85));
  if (calm) Calm(&r);
  return r;
}

absl::StatusOr<SimSettings> ParseSimSettings(const json& root, const FrameRate& house) {
  const json& sim = Block(root, "sim");
  DUET_RETURN_IF_ERROR(OnlyKnownKeys(sim, "sim", SimBlockKeys()));
  bool calm = false;
  if (sim.contains("calm") && !sim.at("calm").is_boolean()) return absl::InvalidArgumentError("sim.calm must be true or false");
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "calm", &calm));
  SimSettings s;
  if (calm) {
    Calm(&s.world);
    Calm(&s.mocap);
  }
  WorldConfig& w = s.world;
  w.house.rate = house;
  int64_t seed = w.seed;
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "seed", &seed));
  w.seed = static_cast<uint32_t>(seed);
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "clap_period_frames", &w.clap_period_frames));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "clap_phase_frames", &w.clap_phase_frames));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "turn_seconds", &w.turn_seconds));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "start_timecode", &w.start_timecode));
  if (!w.start_timecode.empty()) {
    if (auto tc = Timecode::Parse(w.start_timecode, house); !tc.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("sim.start_timecode: ", tc.status().message()));
    }
  }
  Hostility& h = w.hostility;
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "two_sided_jitter", &h.two_sided));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "outlier_rate", &h.outlier_rate));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "early_rate", &h.early_rate));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "counter_jump_s", &h.counter_jump_s));
  DUET_RETURN_IF_ERROR(Read(sim, "sim", "random_counters", &h.random_counters));
  // The simulated generator's lies (keys the registry takes for house backend "sim" alone).
  const json& house_block = Block(root, "house");
  DUET_RETURN_IF_ERROR(Read(house_block, "house", "drift_ppm", &w.house.drift_ppm));
  DUET_RETURN_IF_ERROR(Read(house_block, "house", "jitter_ms", &w.house.jitter_ms));
  // The simulated Tracker's (mocap backend "sim").
  const json& mocap = Block(root, "mocap");
  DUET_RETURN_IF_ERROR(Read(mocap, "mocap", "latency_ms", &s.mocap.latency_ms));
  DUET_RETURN_IF_ERROR(Read(mocap, "mocap", "packet_jitter_ms", &s.mocap.packet_jitter_ms));
  // Each actor's rig (two actors when the file names none).
  const size_t actors = root.contains("actors") && root.at("actors").is_array() ? root.at("actors").size() : 2;
  for (size_t i = 0; i < actors; ++i) {
    RigLies r = DefaultRigLies(i, calm);
    const std::string where = absl::StrCat("actors[", i, "]");
    const json& a = root.contains("actors") ? root.at("actors")[i] : json::object();
    if (a.is_object()) {
      DUET_RETURN_IF_ERROR(Read(a, where, "audio_drift_ppm", &r.audio_drift_ppm));
      DUET_RETURN_IF_ERROR(Read(a, where, "audio_jitter_ms", &r.audio_jitter_ms));
      DUET_RETURN_IF_ERROR(Read(a, where, "frame_jitter_ms", &r.frame_jitter_ms));
      DUET_RETURN_IF_ERROR(Read(a, where, "frame_latency_ms", &r.frame_latency_ms));
      DUET_RETURN_IF_ERROR(Read(a, where, "voice_pitch_hz", &r.voice_pitch_hz));
    }
    if (std::abs(r.audio_drift_ppm) > 1000) return absl::InvalidArgumentError(absl::StrCat(where, ".audio_drift_ppm: beyond 1000 ppm"));
    DUET_RETURN_IF_ERROR(CheckRange(where + ".audio_jitter_ms", r.audio_jitter_ms, 0, 50));
    DUET_RETURN_IF_ERROR(CheckRange(where + ".frame_jitter_ms", r.frame_jitter_ms, 0, 50));
    DUET_RETURN_IF_ERROR(CheckRange(where + ".frame_latency_ms", r.frame_latency_ms, 0, 50));
    DUET_RETURN_IF_ERROR(CheckRange(where + ".voice_pitch_hz", r.voice_pitch_hz, 40, 2000));
    s.actors.push_back(r);
  }
  DUET_RETURN_IF_ERROR(CheckRange("house.drift_ppm", w.house.drift_ppm, -1000, 1000));
  DUET_RETURN_IF_ERROR(CheckRange("house.jitter_ms", w.house.jitter_ms, 0, 50));
  DUET_RETURN_IF_ERROR(CheckRange("sim.outlier_rate", h.outlier_rate, 0, 0.5));
  DUET_RETURN_IF_ERROR(CheckRange("sim.early_rate", h.early_rate, 0, 0.5));
  DUET_RETURN_IF_ERROR(CheckRange("sim.counter_jump_s", h.counter_jump_s, 0, 1e6));
  if (h.counter_jump_s > 0 && h.counter_jump_s < 1) {
    return absl::InvalidArgumentError("sim.counter_jump_s must be 0 (never) or at least 1");
  }
  DUET_RETURN_IF_ERROR(CheckRange("mocap.latency_ms", s.mocap.latency_ms, 0, 50));
  DUET_RETURN_IF_ERROR(CheckRange("mocap.packet_jitter_ms", s.mocap.packet_jitter_ms, 0, 50));
  DUET_RETURN_IF_ERROR(CheckRange("sim.clap_period_frames", static_cast<double>(w.clap_period_frames), 1, 1e6));
  DUET_RETURN_IF_ERROR(CheckRange("sim.clap_phase_frames", static_cast<double>(w.clap_phase_frames), 0,
                                  static_cast<double>(w.clap_period_frames - 1)));
  DUET_RETURN_IF_ERROR(CheckRange("sim.turn_seconds", w.turn_seconds, 0.1, 3600));
  return s;
}

namespace {

template <typename T>
T& Present(T* settings) {
  if (settings == nullptr) {
    std::fprintf(stderr, "the config has no sim settings (it was not made by ParseStudioConfig)\n");
    std::abort();
  }
  return *settings;
}

}  // namespace

SimSettings& SettingsIn(FamilyConfigs& families) { return Present(families.Get<SimSettings>("sim")); }

const SimSettings& SettingsIn(const FamilyConfigs& families) { return Present(families.Get<SimSettings>("sim")); }

std::shared_ptr<SimWorld> WorldIn(const FamilyStates& states) {
  auto it = states.find("sim");
  if (it == states.end() || it->second == nullptr) return nullptr;
  return static_cast<SimStudio*>(it->second.get())->world;
}

}  // namespace duet::sim
