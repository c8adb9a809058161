#pragma once
// Which of an actor's two microphones is live: main, unless it goes silent or clips while the
// backup is live; back to main once main has been live and clean for a while. A pure decision
// on the samples as they are written (no I/O, no clock); the recorder feeds it and records the
// switches, export/<actor>.wav follows them, and the monitor shows them (LiveMicLedger): while a
// take records, the take's selector is the one judge of which microphone is live.

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "absl/base/thread_annotations.h"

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
  int64_t at_sample = 0;  // file offset (samples at the microphones' rate) where the new mic starts:
                          // where the selector decided, never before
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
  // The file offset before which the choice is final (every sample judged so far: a switch
  // takes effect where it is decided, never earlier).
  int64_t settled_before() const { return judged_end_; }
  const std::vector<LiveMicSwitch>& switches() const { return switches_; }

 private:
  void Judge();

  const LiveMicOptions options_;
  const int64_t window_;
  const int64_t persist_, recover_;
  std::string live_ = "main";
  int64_t judged_end_ = 0;  // the end of the last window judged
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

// A stream's live-mic choice as a recording take made it, for the monitor to show. The take's
// audio writer is the only writer: it opens the ledger when it opens its files, gives it the
// device sample its cut starts at once that is settled, and advances it as its selector judges
// the samples it writes. Kept after the take for the samples it judged, until the next take
// opens it. Thread-safe.
class LiveMicLedger {
 public:
  // The recorder's side.
  void Open();                                      // a take will judge; its start is not settled
  void SetStart(int64_t start_sample);              // the take's first device sample
  // The take's choice is final for every sample before device sample `through`
  // (LiveMicSelector::settled_before); `switches` are the ones it just decided (file offsets,
  // as LiveMicSwitch::at_sample).
  void Advance(int64_t through, const std::vector<LiveMicSwitch>& switches);
  void Close();                                     // the take judges no further sample

  // The monitor's side: which microphone the recording holds live at device sample `sample`.
  enum class Verdict {
    kNoTake,   // no take judges this sample (none recording, before its start, after its end)
    kNotYet,   // a recording take will judge it, and has not yet; `mic` is its choice so far
    kDecided,  // `mic` is what the take recorded as live there
  };
  Verdict At(int64_t sample, std::string* mic) const;

 private:
  mutable std::mutex mu_;
  bool open_ ABSL_GUARDED_BY(mu_) = false;
  bool started_ ABSL_GUARDED_BY(mu_) = false;
  int64_t start_ ABSL_GUARDED_BY(mu_) = 0;
  int64_t through_ ABSL_GUARDED_BY(mu_) = 0;
  std::vector<LiveMicSwitch> switches_ ABSL_GUARDED_BY(mu_);
};

}  // namespace duet
