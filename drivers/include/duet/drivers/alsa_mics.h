#pragma once
// The ALSA microphones backend's device, for its backend (drivers/alsa/backend.cc) and for tests
// that drive it directly. It owns one capture thread, joined in Stop() and in its destructor, and
// re-opens its PCM with bounded backoff after it goes away.

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "duet/base/timecode.h"
#include "duet/drivers/alsa_pcm.h"
#include "duet/drivers/device.h"

namespace duet {

struct AlsaMicsConfig {
  std::string actor;
  PcmConfig pcm;
  int main_channel = 0;
  int backup_channel = 1;
  // `mics.channels.ltc`: a spare input carrying the house LTC (-1: none). Decoded beside the
  // microphones, it gives each period the stream's own timecode line (AudioTimecodeLine), so the
  // take is cut on the interface's sample clock; `house` is the rate it is read at.
  int ltc_channel = -1;
  FrameRate house;  // 30 fps by default
  // `mics.pcm: "rig"`: the card on the rig's USB device (its serial or USB path), looked up in
  // sysfs (alsa_cards.h) at every open, so a re-plugged rig is found wherever it lands.
  std::string rig_device;
  std::string sysfs_root = "/sys";
};

// The PCM the microphones open now: `config.pcm`, or for a rig's card the one sysfs names.
absl::StatusOr<PcmConfig> ResolveMicsPcm(const AlsaMicsConfig& config);

// An actor's main and backup microphones from one ALSA capture PCM: stream "<actor>/audio" with
// channels main, backup (and, with `ltc_channel`, the stream's own timecode line). Overruns
// become gaps in the sample counter (the recorder writes them as silence and records them); a
// PCM that goes away is re-opened, and its first period after marked for the core to place by
// time.
class AlsaMicsDevice : public Device {
 public:
  // Test hook: the capture thread sleeps this long before its next read (forces an overrun).
  virtual void StallOnceForTest(int ms) = 0;
  virtual PcmStats pcm_stats() const = 0;
};
std::unique_ptr<AlsaMicsDevice> MakeAlsaMicsDevice(AlsaMicsConfig config);

}  // namespace duet
