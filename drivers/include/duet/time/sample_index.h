#pragma once
// Turns an audio device's sample count into the stream's continuous sample index across the
// breaks in it. A PCM's count breaks two ways: an overrun (the hardware wrote over samples
// nobody read; the count, as read, runs on without them) and a re-open (a new PCM counts from 0
// again). The driver marks the first period after each (`CapturedAudio::overrun`,
// `CapturedAudio::counter_restarted`, duet/drivers/device.h) and hands over its raw count; how
// many samples the break lost is decided here, once, for every audio stream, the same way for
// both: from the earliest timestamps on either side, the (up to) 64 periods before it and the
// first 32 after it, which are held back until then. A read only ever delays a period's
// timestamp, so the earliest on each side is the best reading of where its run lies; the lost
// samples are the distance between the two runs on the nominal rate, less what was counted
// before (never less than none). The count after the break then runs on the stream's index with
// the lost samples a gap, and an LTC line a period carries moves with it.
//
// Pure: no clock reads, no I/O. Thread-compatible.

#include <cstdint>
#include <deque>
#include <memory>
#include <utility>
#include <vector>

#include "duet/drivers/device.h"

namespace duet {

struct SampleIndexStats {
  int64_t overruns = 0;      // breaks marked as overruns, decided
  int64_t restarts = 0;      // breaks marked as re-opens, decided
  int64_t samples_lost = 0;  // by both, as decided
};

class SampleIndexer {
 public:
  static constexpr size_t kBeforePeriods = 64;  // a break's gap is timed on these before it
  static constexpr size_t kAfterPeriods = 32;   // and on these after it

  explicit SampleIndexer(double ns_per_sample);

  // Indexes `period`. Returns the periods now placed on the stream's index, oldest first:
  // usually just this one; none while a break's first periods are held; then all of them.
  // A returned period whose index differs from its raw count is a copy with `first_sample`
  // (and its LTC line) moved.
  std::vector<std::shared_ptr<const CapturedAudio>> Add(std::shared_ptr<const CapturedAudio> period);
  // Places what a break holds on what it has (the device went away before the 32 came).
  std::vector<std::shared_ptr<const CapturedAudio>> Flush();
  // The last break decided: samples it lost (0 before any).
  int64_t last_lost() const { return last_lost_; }
  const SampleIndexStats& stats() const { return stats_; }

 private:
  // The stream's index for a period of the current run, the period copied if it moved.
  std::shared_ptr<const CapturedAudio> Place(std::shared_ptr<const CapturedAudio> period);
  // Decides the held break's gap and places the held periods.
  std::vector<std::shared_ptr<const CapturedAudio>> Release();

  const double ns_per_sample_;
  int64_t base_ = 0;  // stream index minus raw count, for the current run
  int64_t next_ = 0;  // the stream's next index
  bool started_ = false;
  std::deque<std::pair<int64_t, MonoNs>> recent_;            // (index, stamp) of the last periods
  std::vector<std::shared_ptr<const CapturedAudio>> held_;   // a break's first periods
  bool held_restart_ = false;                                // that break is a re-open
  int64_t last_lost_ = 0;
  SampleIndexStats stats_;
};

}  // namespace duet
