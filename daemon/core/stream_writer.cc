#include "daemon/core/stream_writer.h"

#include "duet/time/cut.h"

namespace duet {

bool StreamWriter::LostAfterStop(const TakeTiming& t, std::optional<int64_t> stop_frame, MonoNs now,
                                 size_t new_items) {
  if (new_items > 0 || last_data_ns_ == 0) last_data_ns_ = now;
  if (!stop_frame) return false;
  return StreamLost(t.clock_map->MonoOfFrame(static_cast<double>(*stop_frame)), now, last_data_ns_, t.timeout_ns);
}

void StreamWriter::NoteFit(int64_t index) {
  std::optional<FitSnapshot> s = stream_->FitAt(index);
  if (!s) return;
  if (!first_fit_) first_fit_ = s;
  last_fit_ = std::move(s);
}

void StreamWriter::FillFit(StreamRecord* r) const {
  if (first_fit_ && last_fit_) {
    r->clock_fit = last_fit_->fit;
    r->clock_fit.outliers = last_fit_->timeline.outliers - first_fit_->timeline.outliers;
    r->clock_fit.refits = last_fit_->timeline.discontinuities - first_fit_->timeline.discontinuities;
    r->counter_jumps = last_fit_->counter.jumps - first_fit_->counter.jumps;
    r->counter_wraps = last_fit_->counter.wraps - first_fit_->counter.wraps;
    return;
  }
  r->clock_fit = stream_->fit_record();
  const StreamStats now = stream_->stats();
  r->clock_fit.outliers = now.timeline.outliers - stats_at_open_.timeline.outliers;
  r->clock_fit.refits = now.timeline.discontinuities - stats_at_open_.timeline.discontinuities;
  r->counter_jumps = now.counter.jumps - stats_at_open_.counter.jumps;
  r->counter_wraps = now.counter.wraps - stats_at_open_.counter.wraps;
}

StreamRecord StreamWriter::NewRecord(std::string name, std::string kind, std::string file) const {
  const StreamDescriptor& d = stream_->descriptor();
  StreamRecord r;
  r.name = std::move(name);
  r.kind = std::move(kind);
  r.actor = d.actor;
  r.device_id = d.device_id;
  r.file = std::move(file);
  r.rate = d.rate.ToString();
  return r;
}

void StreamWriter::FinishRecord(StreamRecord* r) const {
  r->gaps = gaps_;
  r->drops = drops_;
  FillFit(r);
}

}  // namespace duet
