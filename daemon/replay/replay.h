#pragma once
// Replay of a take's device logs (`duetd --replay`, `./duet replay`): the studio the log's config
// describes, every device built on its log instead of its hardware (duet/drivers/replay.h), the
// logged console commands replayed through the Studio service at their arrival times, all of it
// on a VirtualClock carrying the logged run's wall time, so the replay runs as fast as the CPU
// allows and writes the take the original wrote. docs/replay.md.

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

struct ReplayOptions {
  std::string log_dir;      // a take folder, or its devicelog/
  std::string root;         // the replayed bundles go here
  std::string config_json;  // instead of the log's devicelog/config.json; empty: the log's
  // Log the replay's own seams (devicelog/ in the replayed takes, as a `device_log: true` studio
  // or an arm with --device-log logged them). Off: replayed takes have no devicelog/.
  bool device_log = false;
  // Faults to inject (faults.h: "drop:mocap@udp:5", "unplug:A/rig:0.5:0.5", "disk-full:200000"),
  // the same for the same `fault_seed`.
  std::vector<std::string> faults;
  uint64_t fault_seed = 1;
};

struct ReplayedTake {
  std::string id;
  std::string path;
  std::string state;  // "complete", "failed", "aborted"
};

struct ReplayResult {
  std::vector<ReplayedTake> takes;
  size_t records = 0;    // device log records fed
  size_t commands = 0;   // console commands replayed
  int64_t virtual_ns = 0;  // virtual time the replay spanned
  double wall_s = 0;     // real time it took
};

// INVALID_ARGUMENT for a log without a config (and none given), UNIMPLEMENTED for a backend
// that cannot be replayed yet; the replayed takes' own failures are their states, not errors.
absl::StatusOr<ReplayResult> RunReplay(const ReplayOptions& options);

}  // namespace duet
