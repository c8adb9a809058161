#pragma once
// The hardware timecode backends' devices, for their backend (drivers/timecode/backend.cc) and
// for tests that drive them directly: LTC read from an ALSA input, MTC from a rawmidi port,
// timecode HID reports, and LTC written to an output for cameras and recorders to follow. Each
// owns one thread, joined in Stop() and in its destructor, and re-opens its device with bounded
// backoff after it goes away.

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "duet/drivers/alsa_pcm.h"
#include "duet/drivers/device.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/timecode_parsers.h"

namespace duet {


struct LtcInputStats {
  LtcLineStats line;
  int64_t periods = 0;
  int64_t xruns = 0;
  double volume_dbfs = -200;  // of the last decoded frame
  bool signal = false;
  uint32_t user_bits = 0;
  std::string date;           // "YYYY-MM-DD+HHMM" when the user bits carry one
};

// House timecode from LTC on one channel of an ALSA capture PCM, decoded by libltc. Each decoded
// frame goes to the house clock as (house frame, monotonic time of its first bit), the time read
// through two fitted lines: LTC frame -> sample position, and sample position -> monotonic ns
// (the PCM's htimestamps), so the house clock is as exact as the interface's sample clock.
class LtcTimecodeDevice : public TimecodeDevice {
 public:
  virtual LtcInputStats stats() const = 0;
};
std::unique_ptr<LtcTimecodeDevice> MakeLtcTimecodeDevice(std::string id, PcmConfig pcm, int channel,
                                                         FrameRate house);

// A timecode device replaying its log (replay.h) instead of reading its port: `log` null is live.
// Both borrowed for the device's life.
struct TimecodeReplay {
  const DeviceReplay* log = nullptr;
  const Clock* clock = nullptr;
};

// House timecode from MIDI timecode on an ALSA rawmidi port ("hw:2,0,0").
// Every rawmidi read goes to `log` (a devicelog MidiRead) before it is parsed; null: not logged.
// With `replay`, the logged reads are parsed instead, at their arrival times.
std::unique_ptr<TimecodeDevice> MakeMtcTimecodeDevice(std::string id, std::string rawmidi,
                                                      FrameRate house, SeamLog* log = nullptr,
                                                      TimecodeReplay replay = {});

struct HidDeviceId {
  uint16_t vendor = 0, product = 0;
  std::string serial;  // empty: the first match
};
absl::StatusOr<HidDeviceId> ParseHidDeviceId(const std::string& text);  // "vid:pid[:serial]", hex
// House timecode from a HID device's input reports (hidapi, hid_read_timeout).
// Every report read goes to `log` (a devicelog HidReport) before it is parsed; null: not logged.
// With `replay`, the logged reports are parsed instead, at their arrival times.
std::unique_ptr<TimecodeDevice> MakeHidTimecodeDevice(std::string id, HidDeviceId device,
                                                      HidReportLayout layout, FrameRate house,
                                                      SeamLog* log = nullptr, TimecodeReplay replay = {});

struct LtcOutputConfig {
  std::string id = "ltc-out";
  std::string pcm;          // ALSA playback PCM
  int channel = 0;          // 0-based; the other channels carry silence
  int channels = 0;         // channels opened; 0: channel + 1
  int rate = 48000;
  FrameRate house;
  double volume_dbfs = -18; // line level
};

// LTC out of an ALSA playback PCM, following the house clock: each frame's label is the house
// frame it is heard on, its boundary placed from the PCM's delay readings (LtcOutputPlanner), so
// a camera or recorder jammed from it reads the studio's timecode. Writes silence until the
// house clock has a fit; re-opens the PCM with backoff when it goes away.
class LtcOutputDevice : public HouseFollower {
 public:
  virtual LtcOutputStats stats() const = 0;
};
std::unique_ptr<LtcOutputDevice> MakeLtcOutputDevice(LtcOutputConfig config);

}  // namespace duet
