#include "duet/time/sample_index.h"

#include <algorithm>
#include <cmath>

namespace duet {

SampleIndexer::SampleIndexer(double ns_per_sample)
    : ns_per_sample_(std::max(ns_per_sample, 1e-3)) {}

std::shared_ptr<const CapturedAudio> SampleIndexer::Place(std::shared_ptr<const CapturedAudio> period) {
  const int64_t index = base_ + period->first_sample;
  next_ = index + period->frames();
  started_ = true;
  recent_.emplace_back(index, period->timestamp_ns);
  if (recent_.size() > kBeforePeriods) recent_.pop_front();
  if (index == period->first_sample) return period;
  auto moved = std::make_shared<CapturedAudio>(*period);
  if (moved->timecode_line) moved->timecode_line->sample += static_cast<double>(index - period->first_sample);
  moved->first_sample = index;
  return moved;
}

std::vector<std::shared_ptr<const CapturedAudio>> SampleIndexer::Release() {
  std::vector<std::shared_ptr<const CapturedAudio>> out;
  if (held_.empty()) return out;
  // Each side's run placed by its earliest stamp: where its sample 0 would lie on the stream.
  const double ns = ns_per_sample_;
  double before = 1e300, after = 1e300;
  for (const auto& [index, t] : recent_) before = std::min(before, static_cast<double>(t) - static_cast<double>(index) * ns);
  int64_t offset = 0;
  for (const auto& p : held_) {
    after = std::min(after, static_cast<double>(p->timestamp_ns) - static_cast<double>(offset) * ns);
    offset += p->frames();
  }
  const int64_t lost = std::max<int64_t>(0, std::llround((after - before) / ns) - next_);
  // The new run's first period goes to next_ + lost, whatever its count (as read on, or from 0).
  base_ = next_ + lost - held_.front()->first_sample;
  last_lost_ = lost;
  ++(held_restart_ ? stats_.restarts : stats_.overruns);
  stats_.samples_lost += lost;
  for (auto& p : held_) out.push_back(Place(std::move(p)));
  held_.clear();
  return out;
}

std::vector<std::shared_ptr<const CapturedAudio>> SampleIndexer::Flush() { return Release(); }

std::vector<std::shared_ptr<const CapturedAudio>> SampleIndexer::Add(std::shared_ptr<const CapturedAudio> period) {
  const bool restart = period->counter_restarted;
  if (!started_) {
    // Nothing before it to be timed against: the count as it comes (from 0 for a new PCM).
    base_ = 0;
    return {Place(std::move(period))};
  }
  if (restart || period->overrun) {
    // A break while another is held: that one is decided on what it has.
    std::vector<std::shared_ptr<const CapturedAudio>> out = Release();
    held_restart_ = restart;
    held_.push_back(std::move(period));
    return out;
  }
  if (!held_.empty()) {
    held_.push_back(std::move(period));
    if (held_.size() < kAfterPeriods) return {};
    return Release();
  }
  return {Place(std::move(period))};
}

}  // namespace duet
