#include "daemon/core/live_mic.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace duet {
namespace {

double Dbfs(double sum2, int64_t n) {
  if (n <= 0 || sum2 <= 0) return -200;
  return 10 * std::log10(sum2 / static_cast<double>(n));
}

}  // namespace

LiveMicSelector::LiveMicSelector(int sample_rate, LiveMicOptions options)
    : options_(options),
      window_(std::max<int64_t>(1, std::llround(options.window_s * sample_rate))),
      persist_(std::llround(options.persist_s * sample_rate)),
      recover_(std::llround(options.recover_s * sample_rate)) {}

std::vector<LiveMicSwitch> LiveMicSelector::Feed(const int32_t* frames, int stride, int64_t n, int64_t at) {
  fresh_.clear();
  const double clip = options_.clip_level * 2147483647.0;
  for (int64_t i = 0; i < n; ++i) {
    if (window_fill_ > 0 && at + i != window_at_ + window_fill_) {
      // A gap in what was written: the partial window is not judged.
      window_fill_ = 0;
      sum2_[0] = sum2_[1] = 0;
      clips_[0] = clips_[1] = 0;
    }
    if (window_fill_ == 0) window_at_ = at + i;
    for (int c = 0; c < 2; ++c) {
      const double v = frames[i * stride + c];
      const double x = v / 2147483648.0;
      sum2_[c] += x * x;
      if (std::abs(v) >= clip) ++clips_[c];
    }
    if (++window_fill_ == window_) {
      Judge();
      window_fill_ = 0;
      sum2_[0] = sum2_[1] = 0;
      clips_[0] = clips_[1] = 0;
    }
  }
  return fresh_;
}

void LiveMicSelector::Judge() {
  const double main_db = Dbfs(sum2_[0], window_fill_);
  const double backup_db = Dbfs(sum2_[1], window_fill_);
  const bool main_clips = clips_[0] >= options_.clip_samples;
  const bool backup_clips = clips_[1] >= options_.clip_samples;
  const bool backup_live = backup_db > options_.active_dbfs && !backup_clips;
  // Each window is bad for main (dead while the backup hears speech, or clipping while the
  // backup does not), good (main hears speech cleanly), or neither (a pause: both quiet).
  const bool silent = main_db < options_.silent_dbfs && backup_live;
  const bool clipping = main_clips && !backup_clips && backup_db > options_.silent_dbfs;
  const bool bad = silent || clipping;
  const bool good = !main_clips && main_db > options_.active_dbfs;
  // A run of bad windows goes on through pauses and ends at a good one, and the other way round.
  if (bad) {
    if (bad_len_ == 0) {
      bad_from_ = window_at_;
      bad_reason_ = silent ? "main silent" : "main clipping";
    }
    bad_len_ += window_fill_;
    good_len_ = 0;
  } else if (good) {
    if (good_len_ == 0) good_from_ = window_at_;
    good_len_ += window_fill_;
    bad_len_ = 0;
  }
  const int64_t end = window_at_ + window_fill_;
  judged_end_ = end;
  // Switch once a run spans the persistence time and at least half of it was bad (or good). The
  // switch takes effect where it was decided, never earlier: a sample's microphone is final once
  // it has been judged, so the console shows live, as it happens, what the export will take.
  if (live_ == "main" && bad_len_ > 0 && end - bad_from_ >= persist_ && 2 * bad_len_ >= persist_) {
    live_ = "backup";
    fresh_.push_back({end, live_, bad_reason_});
    switches_.push_back(fresh_.back());
    good_len_ = 0;
  } else if (live_ == "backup" && good_len_ > 0 && end - good_from_ >= recover_ && 2 * good_len_ >= recover_) {
    live_ = "main";
    fresh_.push_back({end, live_, "main live again"});
    switches_.push_back(fresh_.back());
    bad_len_ = 0;
  }
}

std::vector<MicStretch> LiveMicPlan(bool has_main, bool has_backup, const std::vector<LiveMicSwitch>& switches) {
  std::vector<MicStretch> plan;
  if (!has_main && !has_backup) return plan;
  plan.push_back({0, has_main ? "main" : "backup"});
  if (!has_main || !has_backup) return plan;  // one microphone: nothing to switch to
  for (const LiveMicSwitch& sw : switches) {
    if (sw.mic == plan.back().mic) continue;
    const int64_t at = std::max<int64_t>(0, sw.at_sample);
    if (at == plan.back().from_sample) {
      plan.back().mic = sw.mic;
    } else {
      plan.push_back({at, sw.mic});
    }
  }
  return plan;
}

void LiveMicLedger::Open() {
  std::lock_guard<std::mutex> lock(mu_);
  open_ = true;
  started_ = false;
  start_ = through_ = 0;
  switches_.clear();
}

void LiveMicLedger::SetStart(int64_t start_sample) {
  std::lock_guard<std::mutex> lock(mu_);
  started_ = true;
  start_ = through_ = start_sample;
}

void LiveMicLedger::Advance(int64_t through, const std::vector<LiveMicSwitch>& switches) {
  std::lock_guard<std::mutex> lock(mu_);
  through_ = std::max(through_, through);
  switches_.insert(switches_.end(), switches.begin(), switches.end());
}

void LiveMicLedger::Close() {
  std::lock_guard<std::mutex> lock(mu_);
  open_ = false;
}

LiveMicLedger::Verdict LiveMicLedger::At(int64_t sample, std::string* mic) const {
  std::lock_guard<std::mutex> lock(mu_);
  // The take's choice as it stands: main until its first switch (LiveMicPlan's rule).
  const std::vector<MicStretch> plan = LiveMicPlan(true, true, switches_);
  if (!started_) {
    if (!open_) return Verdict::kNoTake;
    *mic = plan.front().mic;
    return Verdict::kNotYet;
  }
  if (sample < start_) return Verdict::kNoTake;
  std::string live = plan.front().mic;
  for (const MicStretch& s : plan) {
    if (s.from_sample <= sample - start_) live = s.mic;
  }
  *mic = live;
  if (sample >= through_) return open_ ? Verdict::kNotYet : Verdict::kNoTake;
  return Verdict::kDecided;
}

}  // namespace duet
