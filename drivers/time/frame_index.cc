#include "duet/time/frame_index.h"

#include <algorithm>
#include <cmath>

namespace duet {
namespace {

// A counter may run a few frames ahead of what jittered timestamps say has elapsed.
constexpr double kSlackFrames = 8;

}  // namespace

FrameIndexer::FrameIndexer(int counter_bits, double ns_per_frame, TimestampKind timestamps)
    : bits_(std::clamp(counter_bits, 1, 64)),
      ns_per_frame_(std::max(ns_per_frame, 1.0)),
      timestamps_(timestamps),
      votes_(timestamps == TimestampKind::kArrival ? kArrivalVotes : kStampedVotes),
      anchor_(ns_per_frame_) {}

uint64_t FrameIndexer::Step(uint64_t from, uint64_t to) const {
  uint64_t d = to - from;
  if (bits_ < 64) d &= (uint64_t{1} << bits_) - 1;
  return d;
}

bool FrameIndexer::Plausible(uint64_t step, MonoNs from_ns, MonoNs to_ns) const {
  if (step == 0) return false;
  const double elapsed = std::max(0.0, static_cast<double>(to_ns - from_ns) / ns_per_frame_);
  return static_cast<double>(step) <= elapsed + kSlackFrames;
}

int64_t FrameIndexer::Renumber(const std::optional<LinearMap>& fit) const {
  if (!fit || fit->slope <= 0) {
    // No fit yet: the time since the last frame before the jump says how many frames passed.
    const double elapsed = static_cast<double>(held_.front()->timestamp_ns - jump_from_ns_) / ns_per_frame_;
    return last_index_ + std::max<int64_t>(1, std::llround(elapsed));
  }
  std::vector<int64_t> votes;
  for (size_t i = 0; i < held_.size(); ++i) {
    votes.push_back(std::llround(fit->Inverse(static_cast<double>(held_[i]->timestamp_ns))) - held_steps_[i]);
  }
  if (timestamps_ == TimestampKind::kArrival) return *std::min_element(votes.begin(), votes.end());
  std::nth_element(votes.begin(), votes.begin() + static_cast<std::ptrdiff_t>(votes.size() / 2), votes.end());
  return votes[votes.size() / 2];
}

std::vector<IndexedFrame> FrameIndexer::Release(const std::optional<LinearMap>& fit) {
  std::vector<IndexedFrame> out;
  if (held_.empty()) return out;
  const int64_t first = std::max(Renumber(fit), last_index_ + 1);
  if (hold_marked_) {
    // The anchor carried the counter on by one stamp; the votes decided the index: the counter
    // follows the index, as it did before the restart.
    const int64_t delta = first - offset_before_ - static_cast<int64_t>(held_counters_.front());
    for (uint64_t& c : held_counters_) c = static_cast<uint64_t>(static_cast<int64_t>(c) + delta);
    anchor_.Shift(delta);
    last_raw_ = static_cast<uint64_t>(static_cast<int64_t>(last_raw_) + delta);
    hold_marked_ = false;
  }
  for (size_t i = 0; i < held_.size(); ++i) out.push_back({first + held_steps_[i], std::move(held_[i]), held_counters_[i]});
  last_index_ = out.back().index;
  held_.clear();
  held_steps_.clear();
  held_counters_.clear();
  return out;
}

void FrameIndexer::Hold(std::shared_ptr<const CapturedFrame> frame, uint64_t counter, bool marked) {
  ++(marked ? stats_.restarts : stats_.jumps);
  hold_marked_ = marked;
  offset_before_ = last_index_ - static_cast<int64_t>(last_raw_);
  jump_from_ns_ = last_ns_;
  last_raw_ = counter;
  last_ns_ = frame->timestamp_ns;
  held_.push_back(std::move(frame));
  held_steps_.push_back(0);
  held_counters_.push_back(counter);
}

std::vector<IndexedFrame> FrameIndexer::Add(std::shared_ptr<const CapturedFrame> frame,
                                            const std::optional<LinearMap>& fit) {
  std::vector<IndexedFrame> out;
  // A restart the device marked is placed by time before anything else looks at the counter:
  // the anchor carries the counter on (what the bundle records), and the index is decided like a
  // jump's, by the votes of several stamps (the first stamp after a restart may be an outlier).
  const bool restarted = frame->counter_restarted;
  if (restarted) anchor_.Restart();
  const auto counter =
      static_cast<uint64_t>(anchor_.Place(static_cast<int64_t>(frame->sequence), frame->timestamp_ns, 1));
  if (!started_) {
    started_ = true;
    last_raw_ = counter;
    last_ns_ = frame->timestamp_ns;
    last_index_ = 0;
    out.push_back({0, std::move(frame), counter});
    return out;
  }
  const uint64_t step = Step(last_raw_, counter);
  if (restarted || !Plausible(step, last_ns_, frame->timestamp_ns)) {
    // A counter jump or a marked restart (or another one while the last collects its votes).
    out = Release(fit);
    Hold(std::move(frame), counter, restarted);
    if (!fit) {
      auto now = Release(fit);
      for (auto& f : now) out.push_back(std::move(f));
    }
    return out;
  }
  if (counter < last_raw_) ++stats_.wraps;
  last_raw_ = counter;
  last_ns_ = frame->timestamp_ns;
  if (held_.empty()) {
    last_index_ += static_cast<int64_t>(step);
    out.push_back({last_index_, std::move(frame), counter});
    return out;
  }
  held_steps_.push_back(held_steps_.back() + static_cast<int64_t>(step));
  held_counters_.push_back(counter);
  held_.push_back(std::move(frame));
  if (held_.size() >= votes_) out = Release(fit);
  return out;
}

}  // namespace duet
