#pragma once
// Microphone meters for live monitoring: peak and RMS in dBFS over windows of 50 ms (20 a
// second), clip counts, and which microphone is live (the recorder's own LiveMicSelector, run
// on the monitor's copy of the samples). A pure computation over sample blocks; the monitor
// feeds it what it reads from the capture rings, never the capture path itself.

#include <cstdint>
#include <string>
#include <vector>

#include "daemon/core/live_mic.h"

namespace duet {

inline constexpr double kMeterFloorDbfs = -120.0;  // what silence reads (log of zero)

// dBFS of a full-scale int32 level (1.0 = 0 dBFS); kMeterFloorDbfs for 0.
double LevelDbfs(double fraction_of_full_scale);

struct MicMeterReading {
  std::string mic;           // "main", "backup"
  double peak_dbfs = kMeterFloorDbfs;
  double rms_dbfs = kMeterFloorDbfs;
  uint64_t clips = 0;        // clipped samples since the monitor started (|s| >= 0.999 of full scale)
  bool live = false;         // the live microphone (what export/<actor>.wav would take)
};

struct MeterWindow {
  int64_t first_sample = 0;  // device sample index of the window's first sample
  int64_t samples = 0;
  std::vector<MicMeterReading> mics;
};

// One actor's microphones (interleaved channels named `channel_names`). Thread-compatible.
class MeterAccumulator {
 public:
  MeterAccumulator(int sample_rate, std::vector<std::string> channel_names, double window_s = 0.05);

  // `n` frames of `channels` interleaved full-scale int32 values, the first at device sample
  // `first_sample`. A jump in first_sample (a gap) closes the open window. Returns the windows
  // these samples completed.
  std::vector<MeterWindow> Feed(const int32_t* samples, int channels, int64_t n, int64_t first_sample);
  // The live microphone's name after the samples fed so far.
  std::string live() const { return has_selector_ ? selector_.live() : (names_.empty() ? "" : names_[0]); }

 private:
  MeterWindow Close();

  const int rate_;
  const std::vector<std::string> names_;
  const int64_t window_;
  std::vector<double> sum2_, peak_;
  std::vector<uint64_t> clips_;
  int64_t window_first_ = -1, window_fill_ = 0, next_ = -1;
  bool has_selector_ = false;
  LiveMicSelector selector_;
  int64_t selector_at_ = 0;
};

}  // namespace duet
