#pragma once
// The simulated studio as backends of the registry: house "sim" (the in-process timecode
// generator), video "sim" (the head rig: the V4L2 backend's rig on a SimCamera for colour and
// depth, a face tracker unless the actor has a phone, and the ALSA backend's microphones on a
// SimPcm when mics is "sim" too), mics "sim" (that microphones device on its own beside another
// backend's rig), phone "sim" (a simulated Live Link Face app streaming to the real livelink
// receiver) and mocap "sim" (a simulated Tracker sending the Object Stream to the real Vicon
// receiver on loopback); all of the family "sim", whose settings (the world, each actor's lies,
// the Tracker's) are parsed once by sim_config.cc and whose shared state, a SimStudio, each of
// its devices gets as BackendContext::shared. Device logs made before the rig ran through the
// drivers replay as the one device it was then.

#include <memory>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/drivers/registry.h"
#include "nlohmann/json.hpp"
#include "sim/sim.h"

namespace duet::sim {

// The family's settings, wherever they sit in the config file: the top-level `sim` block, the
// house block's drift_ppm and jitter_ms, each actor's flat audio_drift_ppm, audio_jitter_ms,
// frame_jitter_ms, frame_latency_ms and voice_pitch_hz, the mocap block's latency_ms and
// packet_jitter_ms. `sim.calm` changes the defaults the others start from.
struct SimSettings {
  WorldConfig world;            // world.house.rate: the studio's house rate, set when it starts
  std::vector<RigLies> actors;  // per actor, in config order
  MocapConfig mocap;            // its lies; rate and actors are the studio's, set when it is made
};

// Actor `index`'s lies by default. Its audio interface drifts its own way: +85 and -70 ppm for
// the first two actors in the hostile studio, +50 and -30 in the calm one.
RigLies DefaultRigLies(size_t index, bool calm);
// The settings from a config file (an object); INVALID_ARGUMENT naming a bad key or value.
absl::StatusOr<SimSettings> ParseSimSettings(const nlohmann::json& root, const FrameRate& house);
// Every key ParseSimSettings reads: its top-level block's and its actors' flat ones.
const std::vector<std::string>& SimBlockKeys();
const std::vector<std::string>& SimActorKeys();

// The state every sim backend of one studio shares: the ground truth and the settings.
struct SimStudio {
  std::shared_ptr<SimWorld> world;
  SimSettings settings;
};

void RegisterSimBackends(BackendRegistry* registry);

// The sim family's settings in a parsed config (StudioConfig::families), to read or to script
// before the studio is built; ParseStudioConfig always gives them. Aborts if they are missing.
SimSettings& SettingsIn(FamilyConfigs& families);
const SimSettings& SettingsIn(const FamilyConfigs& families);
// The ground truth of a built studio (BuildStudio's FamilyStates); null when the sim did not start.
std::shared_ptr<SimWorld> WorldIn(const FamilyStates& states);

}  // namespace duet::sim
