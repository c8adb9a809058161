#pragma once
// duetd's configuration (JSON; docs/operator-guide.md documents every key, deploy/ has an
// example; parsed and validated in config.cc) and the composition of a studio from it
// (studio_builder.cc): the composition root, the one place that knows the simulated studio's
// settings beside the registry's backends. daemon/core sees only the devices the registry built.

#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/studio.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/vicon_trigger.h"
#include "nlohmann/json.hpp"

namespace duet {

// One device's backend as the config gives it: the registry's name, its block as written, and
// what the backend parsed from that block (once, when the config was read).
struct BackendChoice {
  std::string backend;  // empty: no such device (an actor's phone, the LTC output)
  nlohmann::json block = nlohmann::json::object();
  std::shared_ptr<const BackendConfig> config;  // null for a backend that reads no values
};

// One actor: its name, its streams (the flat keys), and the backend of each of its devices.
struct ActorConfig {
  std::string name;                // "A"
  ImageMode color{640, 480, {60, 1}};
  ImageMode depth{640, 480, {30, 1}};
  int audio_rate = 48000;          // `mics.rate` when the mics block gives one
  std::string rig_usb;             // "vid:pid:serial", "" when none
  std::string video_device;        // the video block's `device` (the rig_usb serial by default)
  BackendChoice mics;              // "sim" when absent
  BackendChoice video;             // `video`: "sim" when absent
  BackendChoice phone;             // empty backend: no phone
};

struct StudioConfig {
  std::string root = "/var/lib/duet/takes";
  std::string listen = "127.0.0.1:50051";
  StudioOptions options;           // root and house rate copied in by BuildStudio
  FrameRate house_rate;            // `house.rate`
  BackendChoice house;
  std::vector<ActorConfig> actors;
  BackendChoice mocap;             // "sim": sim server + the real Vicon receiver on loopback
  Rational mocap_rate{120, 1};     // `mocap.rate`
  BackendChoice ltc_out;           // LTC output following the house clock; empty backend: off
  // Settings a family of backends shares across devices (the simulated studio's: world, seed,
  // lies), by family name, parsed once by the family (BackendFamily::parse).
  FamilyConfigs families;
  // Capture triggers (`triggers.vicon`): off unless configured.
  ViconTriggerConfig vicon_triggers;
  // Access to the gRPC port (`tls`, `auth`; daemon/core/access.h, docs/security.md).
  struct Access {
    std::string tls_cert, tls_key;  // PEM files: both or neither
    std::string tls_client_ca;      // PEM: clients must present a certificate it signed
    std::string tokens;             // the token file; empty: no token asked (loopback only)
  } access;

  // The actor named `name`, null when none.
  const ActorConfig* Actor(const std::string& name) const;
};

// Every key the parser's readers know, as a path ("actors[].mics", "compression.zstd_level"),
// added to `keys` by each later parse (null: off). For the test that holds the config schema
// (config_schema.h) to the parser. Not thread-safe.
void RecordConfigKeysRead(std::set<std::string>* keys);

// The built-in studio: 30 fps NDF house clock, actors A and B, mocap at 120 Hz, every simulated
// device as hostile as sim/sim.h describes (the parse of an empty file).
StudioConfig DefaultStudioConfig();
// The same studio with calm simulated devices (`"sim": {"calm": true}`), for comparison.
StudioConfig CalmStudioConfig();
// Parses JSON over the defaults. INVALID_ARGUMENT for unknown keys, bad values and device rates
// that are not integer multiples or divisors of the house rate.
absl::StatusOr<StudioConfig> ParseStudioConfig(const std::string& json,
                                               const BackendRegistry& backends);
absl::StatusOr<StudioConfig> ParseStudioConfig(const std::string& json);  // StudioBackends()
absl::Status ValidateStudioConfig(const StudioConfig& config);

// duetd --probe with a config: each actor's configured rig (its rig_usb, or its video.device)
// against what the probe found, as entries of kind "rig" named by actor: where it is, or that
// it is missing.
std::vector<ProbeEntry> ConfiguredRigs(const StudioConfig& config, const std::vector<ProbeEntry>& found);

// Builds the studio and its devices (not started), each family's shared state started first;
// `families`, when given, receives those states (the simulated studio's ground truth, for tests
// that script it: sim::WorldIn). With `replay`, every device is built on its log
// (duet/drivers/replay.h) instead of its hardware; UNIMPLEMENTED naming a backend that cannot be
// replayed.
absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    FamilyStates* families = nullptr);
absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    const BackendRegistry& backends, FamilyStates* families,
                                                    const ReplaySource* replay = nullptr);

}  // namespace duet
