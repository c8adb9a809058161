#pragma once
// Which of an actor's two microphones is live: main, unless it goes silent or clips while the
// backup is live; back to main once main has been live and clean for a while. A pure decision
// on the samples as they are written (no I/O, no clock); the recorder feeds it and records the
// switches, export/<actor>.wav follows them.

#include <cstdint>
#include <string>
#include <vector>

namespace duet {

struct LiveMicOptions {
  double window_s = 0.01;       // samples are judged in windows of this length
  double silent_dbfs = -60;     // main below this (RMS) ...
  double active_dbfs = -45;     // ... while the backup is above this: main is dead
  double clip_level = 0.999;    // |sample| at or above this fraction of full scale clips
  int clip_samples = 3;         // clipped samples in a window that make it a clipping window
  double persist_s = 0.5;       // main bad this long: switch to backup
  double recover_s = 2.0;       // main live and clean this long: back to main
};

struct LiveMicSwitch {
  int64_t at_sample = 0;  // file offset (samples at the microphones' rate) where the new mic starts
  std::string mic;        // "main" or "backup"
  std::string reason;     // "main silent", "main clipping", "main live again"
};

// Which microphone each stretch of an actor's take comes from: main from the first sample (the
// selector's first choice; the backup when the actor has no main), then each recorded switch in
// order. export/<actor>.wav is built on it, so it always holds what the console showed as LIVE
// and take.json's `live_mic` lists; gaps in a file do not change the choice (the selector has
// already judged their silence).
struct MicStretch {
  int64_t from_sample = 0;
  std::string mic;  // "main" or "backup"
};
std::vector<MicStretch> LiveMicPlan(bool has_main, bool has_backup, const std::vector<LiveMicSwitch>& switches);

// Thread-compatible.
class LiveMicSelector {
 public:
  explicit LiveMicSelector(int sample_rate, LiveMicOptions options = {});
  // `n` frames of interleaved full-scale int32 (`stride` values a frame; main at +0, backup at
  // +1) that sit at file offset `at`. Returns the switches these samples decided.
  std::vector<LiveMicSwitch> Feed(const int32_t* frames, int stride, int64_t n, int64_t at);
  const std::string& live() const { return live_; }
  const std::vector<LiveMicSwitch>& switches() const { return switches_; }

 private:
  void Judge();

  const LiveMicOptions options_;
  const int64_t window_;
  const int64_t persist_, recover_;
  std::string live_ = "main";
  std::vector<LiveMicSwitch> switches_;
  std::vector<LiveMicSwitch> fresh_;
  // The window being filled.
  int64_t window_at_ = -1, window_fill_ = 0;
  double sum2_[2] = {0, 0};
  int clips_[2] = {0, 0};
  // Runs of bad (or good) main windows, where they began and how much of them was bad (good).
  int64_t bad_from_ = -1, bad_len_ = 0, good_from_ = -1, good_len_ = 0;
  std::string bad_reason_;
};

}  // namespace duet
