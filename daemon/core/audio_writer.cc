#include "daemon/core/audio_writer.h"

#include <cmath>
#include <cstring>
#include <deque>
#include <map>
#include <optional>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/stream_sink.h"
#include "duet/time/cut.h"
#include "daemon/core/live_mic.h"
#include "duet/base/status_macros.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// A two-channel head-rig capture: one BWF per microphone.
class AudioWriter final : public StreamWriter {
 public:
  AudioWriter(CaptureStream* stream, std::string dir, std::vector<std::string> rel_files,
              std::vector<std::string> names, std::function<void(const LiveMicRecord&)> on_live_mic)
      : StreamWriter(stream), dir_(std::move(dir)), rel_files_(std::move(rel_files)),
        names_(std::move(names)), on_live_mic_(std::move(on_live_mic)) {}
  ~AudioWriter() override { CloseLedger(); }

  absl::Status Open(const TakeTiming& t, const TakeInfo& info, std::shared_ptr<WriteBudget> budget) {
    const StreamDescriptor& d = stream_->descriptor();
    rate_ = static_cast<int>(d.rate.num / d.rate.den);
    cursor_ = stream_->audio().oldest_seq();
    house_ = t.house;
    start_frame_ = t.start_frame;
    if (names_.size() >= 2 && names_[0] == "main" && names_[1] == "backup") {
      selector_.emplace(rate_);
      stream_->live_mic().Open();  // the monitor shows this take's choice from its start on
      ledger_open_ = true;
    }
    const Timecode start = Timecode::OfFrameCount(t.start_frame, t.house);
    time_reference_ = start.SamplesSinceMidnight(rate_);
    // The microphone's native format is kept: its bytes go to the file as they came.
    format_ = d.sample_format;
    for (size_t c = 0; c < rel_files_.size(); ++c) {
      BwfInfo bi;
      bi.sample_rate = rate_;
      bi.format = format_;
      bi.channels = 1;
      bi.time_reference = time_reference_;
      bi.timecode_rate = t.house;
      bi.description = absl::StrCat("duet take ", info.id, " ", names_[c]);
      bi.originator_reference = absl::StrCat(info.slate, "_", info.take_number, "_", names_[c]);
      bi.scene = info.slate;
      bi.take = absl::StrCat(info.take_number);
      bi.track_name = names_[c];
      bi.note = info.notes;
      bi.origination_utc_ns = t.start_utc_ns;
      DUET_ASSIGN_OR_RETURN(auto w, BwfSink::Open(dir_ + "/" + rel_files_[c], bi, budget));
      bwf_.push_back(std::move(w));
    }
    out_.resize(bwf_.size());
    return absl::OkStatus();
  }

  struct Cut {
    int64_t sample = 0;
    const char* by = "";  // "ltc" or "clock_fit" (StreamRecord::start_cut)
  };
  // What places a cut at one house frame: the house clock's time for it, the stream's clock fit
  // and the stream's own LTC line (when its device decodes one).
  struct CutFits {
    double mono_ns = 0;
    LinearMap fit;
    std::optional<AudioTimecodeLine> line;
  };

  // The device sample under house frame `frame` by `f`: on the stream's own LTC line when it
  // agrees with the house clock (the interface's sample clock then places the cut, no timestamp
  // does), else where the stream's clock fit maps the house clock's time for it.
  Cut CutBy(const TakeTiming& t, int64_t frame, const CutFits& f) const {
    if (f.line) {
      const std::optional<double> off = LineDisagreementNs(*f.line, f.fit, frame, f.mono_ns);
      if (off && std::fabs(*off) < TimecodeLineToleranceNs(t.house)) {
        if (const auto s = CutSampleOnLine(*f.line, frame)) return Cut{*s, "ltc"};
      } else if (off && !line_refused_) {
        line_refused_ = true;
        spdlog::warn("{}: its LTC puts frame {} {:.1f} ms from the house clock: not the house generator, cut by the clock fit",
                     stream_->descriptor().name, frame, *off / 1e6);
      }
    }
    return Cut{CutSample(f.fit, f.mono_ns).value_or(0), "clock_fit"};
  }

  // The fits as the data that settles a cut at `frame` left them: the house clock's after its
  // reading of the frame half the settle (`settle` samples, half a second) later, the stream's
  // after the period that holds the sample the settle past the frame's time, with that period's
  // LTC line. The cut then follows from the inputs alone, not from when the writer
  // polled, so a replay cuts where the take did (the fits as they stood at a poll put a JACK
  // take's cut 3 samples from its replay's), and it sits inside the fit window instead of at its
  // newest end, where a lower-envelope fit is least certain. nullopt until that data is here.
  std::optional<CutFits> SettledFits(const TakeTiming& t, int64_t frame, int64_t settle) const {
    const double settle_ns = static_cast<double>(settle) * 1e9 / rate_;
    const int64_t settle_frames = CeilDiv(static_cast<__int128>(settle) * t.house.num(),
                                          static_cast<__int128>(2 * rate_) * t.house.den());
    CutFits f;
    if (const auto h = t.clock_map->FitAt(frame + settle_frames); h && h->fit.slope_ns > 0) {
      f.mono_ns = LinearMap{h->fit.x0, h->fit.y0_ns, h->fit.slope_ns}.Map(static_cast<double>(frame));
    } else {
      // No reading of a frame that late: not yet, or the house clock free-runs on a line that no
      // longer moves; after a second of audio past the frame, its line as it stands.
      const auto mono = t.clock_map->MonoOfFrame(static_cast<double>(frame));
      if (!mono || arrivals_.empty() || static_cast<double>(arrivals_.back().timestamp_ns) < *mono + 2 * settle_ns) {
        return std::nullopt;
      }
      f.mono_ns = *mono;
    }
    const double ns_per_sample = 1e9 / rate_;
    for (const Arrival& a : arrivals_) {
      if (static_cast<double>(a.timestamp_ns) + static_cast<double>(a.frames) * ns_per_sample < f.mono_ns + settle_ns) continue;
      if (const auto s = stream_->FitAt(a.first_sample); s && s->fit.slope_ns > 0) {
        f.fit = LinearMap{s->fit.x0, s->fit.y0_ns, s->fit.slope_ns};
      } else if (const auto now = stream_->fit()) {
        f.fit = *now;  // older than the fit history holds: the fit as it stands
      } else {
        return std::nullopt;
      }
      f.line = a.line;
      return f;
    }
    return std::nullopt;
  }

  std::optional<int64_t> SettledSample(const TakeTiming& t, int64_t frame, int64_t settle, std::string* by) const {
    const std::optional<CutFits> f = SettledFits(t, frame, settle);
    if (!f) return std::nullopt;
    const Cut c = CutBy(t, frame, *f);
    *by = c.by;
    return c.sample;
  }

  // The device's own LTC line as its newest period with one carried it (a fit over the last
  // minute); nullopt when none of the periods kept has one.
  std::optional<AudioTimecodeLine> NewestLine() const {
    for (auto a = arrivals_.rbegin(); a != arrivals_.rend(); ++a) {
      if (a->line) return a->line;
    }
    return std::nullopt;
  }

  // Where a cut at `frame` would fall by the fits as they stand now (how far to write before the
  // stop is settled, the earliest stop).
  std::optional<int64_t> EstimatedSample(const TakeTiming& t, int64_t frame) const {
    const auto fit = stream_->fit();
    const auto mono = t.clock_map->MonoOfFrame(static_cast<double>(frame));
    if (!fit || !mono) return std::nullopt;
    return CutBy(t, frame, CutFits{*mono, *fit, NewestLine()}).sample;
  }

  // What one poll brings goes to each file in one write (a disk whose every write is slow then
  // costs latency, not samples).
  absl::Status Poll(const TakeTiming& t, MonoNs now) override {
    absl::Status s = Place(t, now);
    absl::Status w = WriteOut();
    return s.ok() ? w : s;
  }

  int64_t EarliestStop(const TakeTiming& t) const override {
    if (!start_sample_) return t.start_frame + 1;  // nothing written yet
    return FirstFrameWhere(t.start_frame + 1, [&](int64_t h) {
      const std::optional<int64_t> s = EstimatedSample(t, h);
      return !s || *s >= next_sample_;
    });
  }

  absl::Status Place(const TakeTiming& t, MonoNs now) {
    uint64_t missed = 0;
    auto fresh = stream_->audio().ReadFrom(&cursor_, &missed);
    for (auto& b : fresh) {
      arrivals_.push_back({b->first_sample, b->frames(), b->timestamp_ns, b->timecode_line});
      while (arrivals_.size() > kArrivals) arrivals_.pop_front();
      pending_.push_back(std::move(b));
    }
    if (missed > 0 && primed_) {
      drops_["ring_overrun"] += static_cast<int64_t>(missed);
      overrun_ = true;
    }
    primed_ = true;
    const std::optional<int64_t> stop_frame = t.stop_frame();
    const bool lost = LostAfterStop(t, stop_frame, now, fresh.size());
    const int64_t settle = rate_ / 2;
    if (!start_sample_) {
      start_sample_ = SettledSample(t, t.start_frame, settle, &start_cut_);
      if (start_sample_) next_sample_ = *start_sample_;
      if (start_sample_ && ledger_open_) stream_->live_mic().SetStart(*start_sample_);
    }
    if (stop_frame && !stop_sample_) stop_sample_ = SettledSample(t, *stop_frame, settle, &stop_cut_);
    if (!start_sample_) {
      if (lost) {  // nothing around the start ever arrived
        gaps_.push_back({0, ExpectedSamples(t), "device_lost"});
        finished_ = true;
      }
      return absl::OkStatus();
    }
    // Until the stop sample is settled, write only up to 100 ms before its current estimate.
    int64_t limit = INT64_MAX;
    if (stop_sample_) {
      limit = *stop_sample_;
    } else if (stop_frame) {
      const auto estimate = EstimatedSample(t, *stop_frame);
      limit = estimate ? *estimate - rate_ / 10 : next_sample_;
    }
    while (!pending_.empty() && !finished_) {
      const CapturedAudio& b = *pending_.front();
      const int64_t end = b.first_sample + b.frames();
      if (end > next_sample_ && b.first_sample > next_sample_) {
        const int64_t gap = std::min(b.first_sample, limit) - next_sample_;
        if (gap > 0) {
          gaps_.push_back({next_sample_ - *start_sample_, gap, overrun_ ? "ring_overrun" : "missing"});
          overrun_ = false;
          DUET_RETURN_IF_ERROR(WriteSilence(gap));
          next_sample_ += gap;
        }
      }
      const int64_t from = std::max(b.first_sample, next_sample_);
      const int64_t to = std::min(end, limit);
      if (to > from) {
        if (!first_data_offset_) first_data_offset_ = from - *start_sample_;
        DUET_RETURN_IF_ERROR(WriteRange(b, from, to));
        NoteFit(b.first_sample);
        next_sample_ = to;
      }
      if (stop_sample_ && next_sample_ >= *stop_sample_) {
        finished_ = true;
        break;
      }
      if (!stop_sample_ && end > next_sample_) break;  // keep the rest until the stop is settled
      pending_.pop_front();
    }
    if (lost && !finished_) {
      const int64_t expected = ExpectedSamples(t);
      const int64_t have = next_sample_ - *start_sample_;
      if (have < expected) gaps_.push_back({have, expected - have, "device_lost"});
      finished_ = true;
    }
    if (ledger_open_ && start_sample_) {
      // Once the take is written to its end, no switch can come: all of it is final.
      stream_->live_mic().Advance(finished_ ? next_sample_ : *start_sample_ + selector_->settled_before(),
                                  fresh_switches_);
      fresh_switches_.clear();
      if (finished_) CloseLedger();
    }
    return absl::OkStatus();
  }

  void CloseLedger() {
    if (!ledger_open_) return;
    stream_->live_mic().Close();
    ledger_open_ = false;
  }

  int64_t ExpectedSamples(const TakeTiming& t) const {
    const auto stop_frame = t.stop_frame();
    return stop_frame ? duet::ExpectedSamples(t.start_frame, *stop_frame, rate_, t.house) : 0;
  }

  absl::Status WriteRange(const CapturedAudio& b, int64_t from, int64_t to) {
    if (b.format != format_) {
      return absl::DataLossError(absl::StrCat(stream_->descriptor().name, ": a period in ", SampleFormatStreamName(b.format),
                                              ", the stream's file holds ", SampleFormatStreamName(format_)));
    }
    const int64_t n = to - from;
    const size_t off = static_cast<size_t>(from - b.first_sample);
    const size_t bps = BytesPerSample(format_);
    const size_t frame_bytes = bps * static_cast<size_t>(b.channels);
    for (size_t c = 0; c < bwf_.size(); ++c) {
      std::vector<uint8_t>& ch = out_[c];
      const uint8_t* at = b.data.data() + off * frame_bytes + c * bps;
      const size_t was = ch.size();
      ch.resize(was + static_cast<size_t>(n) * bps);
      uint8_t* dst = ch.data() + was;
      for (int64_t i = 0; i < n; ++i, at += frame_bytes, dst += bps) std::memcpy(dst, at, bps);
    }
    if (selector_) {
      values_.resize(static_cast<size_t>(n) * static_cast<size_t>(b.channels));
      ConvertToInt32(format_, b.data.data() + off * frame_bytes, values_.size(), values_.data());
      for (const LiveMicSwitch& sw : selector_->Feed(values_.data(), b.channels, n, from - *start_sample_)) {
        LiveMicRecord r;
        r.actor = stream_->descriptor().actor;
        r.mic = sw.mic;
        r.at_sample = sw.at_sample;
        r.reason = sw.reason;
        r.house_frame = HouseFrameOfSample(start_frame_, sw.at_sample, rate_, house_);
        r.timecode = Timecode::OfFrameCount(r.house_frame, house_).ToString();
        live_mic_.push_back(r);
        fresh_switches_.push_back(sw);
        if (on_live_mic_) on_live_mic_(r);
      }
    }
    return absl::OkStatus();
  }

  absl::Status WriteSilence(int64_t n) {
    // Zero bytes are silence in every format (0.0 in float).
    for (std::vector<uint8_t>& ch : out_) ch.insert(ch.end(), static_cast<size_t>(n) * BytesPerSample(format_), 0);
    return absl::OkStatus();
  }

  // The samples placed since the last call, into the files.
  absl::Status WriteOut() {
    for (size_t c = 0; c < bwf_.size(); ++c) {
      if (out_[c].empty()) continue;
      absl::Status s = bwf_[c]->Write(out_[c].data(), static_cast<int64_t>(out_[c].size() / BytesPerSample(format_)));
      out_[c].clear();
      DUET_RETURN_IF_ERROR(s);
    }
    return absl::OkStatus();
  }

  bool done(const TakeTiming& t) const override { return finished_; }
  std::optional<std::string> WrittenSha256(const std::string& rel_file) const override {
    for (size_t c = 0; c < rel_files_.size(); ++c) {
      if (rel_files_[c] == rel_file) return bwf_[c]->digest();
    }
    return std::nullopt;
  }
  absl::Status Flush() override {
    DUET_RETURN_IF_ERROR(WriteOut());
    for (auto& w : bwf_) DUET_RETURN_IF_ERROR(w->Flush());
    return absl::OkStatus();
  }
  absl::Status Close() override {
    absl::Status first = WriteOut();
    for (auto& w : bwf_) {
      absl::Status s = w->Close();
      if (first.ok() && !s.ok()) first = s;
    }
    return first;
  }
  void Salvage() override {
    for (auto& w : bwf_) w->Salvage();
  }

  void Fill(const TakeTiming& t, std::vector<StreamRecord>* out) const override {
    const StreamDescriptor& d = stream_->descriptor();
    for (size_t c = 0; c < bwf_.size(); ++c) {
      StreamRecord r = NewRecord(d.actor + "/mic/" + names_[c], "audio", rel_files_[c]);
      r.first_frame = t.start_frame;
      r.first_frame_timecode = Timecode::OfFrameCount(t.start_frame, t.house).ToString();
      r.count = bwf_[c]->durable_count();
      r.expected_count = ExpectedSamples(t);
      r.first_device_index = start_sample_.value_or(0);
      r.start_cut = start_cut_;
      r.stop_cut = stop_cut_;
      r.time_reference = time_reference_;
      r.sample_format = SampleFormatStreamName(format_);
      FinishRecord(&r);
      out->push_back(std::move(r));
    }
  }
  StreamStartRecord StartRecord(const TakeTiming& t) const override {
    StreamStartRecord r;
    r.stream = stream_->descriptor().name;
    if (first_data_offset_) {
      r.first_frame = HouseFrameOfSample(start_frame_, *first_data_offset_, rate_, house_);
    }
    return r;
  }
  void FillLiveMic(std::vector<LiveMicRecord>* out) const override {
    out->insert(out->end(), live_mic_.begin(), live_mic_.end());
  }

 private:
  std::string dir_;
  std::vector<std::string> rel_files_, names_;
  std::function<void(const LiveMicRecord&)> on_live_mic_;
  std::optional<LiveMicSelector> selector_;  // when the stream has a main and a backup
  std::vector<LiveMicRecord> live_mic_;
  std::vector<LiveMicSwitch> fresh_switches_;  // decided since the ledger last heard
  bool ledger_open_ = false;                   // this take judges the stream's live mic
  FrameRate house_;
  int64_t start_frame_ = 0;
  std::vector<std::unique_ptr<BwfSink>> bwf_;
  SampleFormat format_ = SampleFormat::kS24_3Le;  // the stream's, and its files'
  std::vector<std::vector<uint8_t>> out_;  // per file: samples placed (their bytes), not yet written
  std::vector<int32_t> values_;            // the range the live-mic selector reads, as values
  int rate_ = 48000;
  int64_t time_reference_ = 0;
  uint64_t cursor_ = 0;
  std::deque<std::shared_ptr<const CapturedAudio>> pending_;
  std::optional<int64_t> start_sample_, stop_sample_;
  std::string start_cut_, stop_cut_;          // what placed them: "ltc" or "clock_fit"
  struct Arrival {                            // a period as it came, for settling cuts
    int64_t first_sample = 0;
    int64_t frames = 0;
    MonoNs timestamp_ns = 0;
    std::optional<AudioTimecodeLine> line;
  };
  static constexpr size_t kArrivals = 1000;   // periods: 10 s of 10 ms periods
  std::deque<Arrival> arrivals_;
  mutable bool line_refused_ = false;         // its disagreement with the house clock was logged
  std::optional<int64_t> first_data_offset_;  // samples from the start to the device's first
  int64_t next_sample_ = 0;
  bool finished_ = false;
  bool primed_ = false;
  bool overrun_ = false;
};

}  // namespace

absl::StatusOr<std::unique_ptr<StreamWriter>> OpenAudioWriter(
    CaptureStream* stream, const std::string& dir, std::vector<std::string> rel_files, std::vector<std::string> names,
    const TakeInfo& info, const TakeTiming& t, std::shared_ptr<WriteBudget> budget,
    std::function<void(const LiveMicRecord&)> on_live_mic) {
  auto w = std::make_unique<AudioWriter>(stream, dir, std::move(rel_files), std::move(names), std::move(on_live_mic));
  DUET_RETURN_IF_ERROR(w->Open(t, info, std::move(budget)));
  return w;
}

}  // namespace duet
