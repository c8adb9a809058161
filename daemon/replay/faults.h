#pragma once
// Faults injected into a replay (`duetd --replay ... --fault SPEC`): the device logs altered the
// way devices and disks fail, so that every failure mode replays deterministically from one
// recording. Times are seconds after the log's first StartTake command; a seam is named after its
// device: "mocap@udp", "A/rig@frames". docs/replay.md#faults.
//
//   drop:DEVICE[@SEAM]:PERCENT        drop that share of the device's records (a lossy link)
//   dup:DEVICE[@SEAM]:PERCENT         deliver that share twice
//   reorder:DEVICE[@SEAM]:PERCENT     swap that share of records with the next one
//   jitter:DEVICE[@SEAM]:MS           move each arrival (and a simulated device's stamp) by up
//                                     to +-MS
//   step:DEVICE:AT_S:MS               from AT_S on, the device's clock is MS later (a step)
//   unplug:DEVICE:AT_S:FOR_S          nothing from the device for FOR_S seconds from AT_S
//   xrun:DEVICE:AT_S                  an ALSA overrun at AT_S: the reads of 100 ms are lost
//   ltc-loss:DEVICE:AT_S:FOR_S        the LTC signal silent (its PCM reads all zeros)
//   disk-full:BYTES                   the disk fills after BYTES of the take
//   slow-disk:MS                      every write to the take's files takes MS

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

struct ReplayFault {
  enum class Kind { kDrop, kDuplicate, kReorder, kJitter, kStep, kUnplug, kXrun, kLtcLoss, kDiskFull, kSlowDisk };
  Kind kind = Kind::kDrop;
  std::string spec;     // as given
  std::string device;   // "A/rig", "mocap", "house-tc"
  std::string seam;     // "" : every seam of the device
  double percent = 0;
  double ms = 0;
  double at_s = 0, for_s = 0;
  int64_t bytes = 0;
};

// INVALID_ARGUMENT naming what is wrong with `spec`.
absl::StatusOr<ReplayFault> ParseReplayFault(const std::string& spec);

}  // namespace duet
