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
#include "sim/sim.h"

namespace duet {

struct StudioConfig {
  std::string root = "/var/lib/duet/takes";
  std::string listen = "127.0.0.1:50051";
  StudioOptions options;               // root and house rate copied in by Load
  sim::WorldConfig world;              // house rate, drift, jitter, claps, dialogue
  std::vector<sim::RigConfig> rigs;    // one per actor
  std::string mocap_backend = "sim";   // "sim": sim server + the real Vicon receiver on loopback
                                       // "vicon": the Vicon receiver alone, for a real Tracker
  nlohmann::json mocap_block = nlohmann::json::object();  // host, port, ...
  sim::MocapConfig mocap;              // the sim backend's settings (rate is everyone's)
  // Device backends by role, with their config blocks (the registry validates and builds them).
  std::string house_backend = "sim";
  nlohmann::json house_block = nlohmann::json::object();
  std::vector<std::string> mics_backends;        // per actor; "sim" when absent
  std::vector<nlohmann::json> mics_blocks;
  std::vector<std::string> rig_backends;         // per actor (`actors[].video`); "sim" when absent
  std::vector<nlohmann::json> rig_blocks;
  std::vector<std::string> rig_usbs;             // per actor (`actors[].rig_usb`); "" when none
  std::vector<std::string> phone_backends;       // per actor (`actors[].phone`); "" when none
  std::vector<nlohmann::json> phone_blocks;
  // LTC output following the house clock (`ltc_out`); empty backend: off.
  std::string ltc_out_backend;
  nlohmann::json ltc_out_block = nlohmann::json::object();
  // Capture triggers (`triggers.vicon`): off unless configured.
  ViconTriggerConfig vicon_triggers;
  // Access to the gRPC port (`tls`, `auth`; daemon/core/access.h, docs/security.md).
  struct Access {
    std::string tls_cert, tls_key;  // PEM files: both or neither
    std::string tls_client_ca;      // PEM: clients must present a certificate it signed
    std::string tokens;             // the token file; empty: no token asked (loopback only)
  } access;
};

// Every key the parser's readers know, as a path ("actors[].mics", "compression.zstd_level"),
// added to `keys` by each later parse (null: off). For the test that holds the config schema
// (config_schema.h) to the parser. Not thread-safe.
void RecordConfigKeysRead(std::set<std::string>* keys);

// The built-in studio: 30 fps NDF house clock, actors A and B, mocap at 120 Hz, every simulated
// device as hostile as sim/sim.h describes.
StudioConfig DefaultStudioConfig();
// Actor `index`'s simulated rig ("A", "B", then "P2", ...). Its audio interface drifts its own
// way: +85 and -70 ppm for the first two actors in the hostile studio, +50 and -30 in the calm one.
sim::RigConfig DefaultRigConfig(size_t index, bool calm);
// The same studio with calm simulated devices (`"sim": {"calm": true}`), for comparison.
StudioConfig CalmStudioConfig();
void MakeCalm(StudioConfig* config);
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

// Builds the studio and its devices (not started). `world`, when given, receives the simulated
// studio's ground truth, for tests that script it.
absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    std::shared_ptr<sim::SimWorld>* world = nullptr);
// With `replay`, every device is built on its log (duet/drivers/replay.h) instead of its hardware;
// UNIMPLEMENTED naming a backend that cannot be replayed.
absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    const BackendRegistry& backends,
                                                    std::shared_ptr<sim::SimWorld>* world,
                                                    const ReplaySource* replay = nullptr);

}  // namespace duet
