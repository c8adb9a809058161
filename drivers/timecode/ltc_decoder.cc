#include <ltc.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <deque>
#include <optional>

#include "duet/drivers/timecode_parsers.h"

namespace duet {

struct LtcDecoder::Impl {
  struct Free {
    void operator()(LTCDecoder* d) const { ltc_decoder_free(d); }
  };
  std::unique_ptr<LTCDecoder, Free> decoder;
  std::vector<float> scratch;  // libltc takes a non-const buffer
  std::deque<float> history;   // the last samples written, ending at history_end
  int64_t history_end = 0;
};

LtcDecoder::LtcDecoder(int sample_rate, double fps)
    : impl_(std::make_unique<Impl>()), sample_rate_(sample_rate), fps_(fps) {
  const int apv = static_cast<int>(std::lround(sample_rate / fps));
  impl_->decoder.reset(ltc_decoder_create(apv, kQueue));
}

LtcDecoder::~LtcDecoder() = default;

std::vector<LtcReading> LtcDecoder::Write(const float* samples, size_t n, int64_t position) {
  std::vector<LtcReading> out;
  if (impl_->decoder == nullptr || n == 0) return out;
  // libltc queues decoded frames (kQueue of them) and drops the oldest beyond that, so a long
  // buffer goes in chunks that cannot complete more frames than the queue holds.
  for (size_t done = 0; done < n; done += kChunk) {
    const size_t k = std::min(kChunk, n - done);
    impl_->scratch.assign(samples + done, samples + done + k);
    const int64_t at = position + static_cast<int64_t>(done);
    if (at != impl_->history_end) impl_->history.clear();  // not the stream it followed
    impl_->history.insert(impl_->history.end(), samples + done, samples + done + k);
    while (impl_->history.size() > kHistory) impl_->history.pop_front();
    impl_->history_end = at + static_cast<int64_t>(k);
    ltc_decoder_write_float(impl_->decoder.get(), impl_->scratch.data(), k, at);
    Drain(&out);
  }
  return out;
}

void LtcDecoder::Drain(std::vector<LtcReading>* out) {
  LTCFrameExt f;
  while (ltc_decoder_read(impl_->decoder.get(), &f) > 0) {
    // The binary group flags sit on other bits at 25 fps (SMPTE 12M; libltc names the fields
    // by their 30 fps positions). BGF2 set with BGF0 clear: the user bits carry a date.
    const bool pal = std::lround(fps_) == 25;
    const bool bgf0 = pal ? f.ltc.biphase_mark_phase_correction : f.ltc.binary_group_flag_bit0;
    const bool bgf2 = pal ? f.ltc.binary_group_flag_bit0 : f.ltc.binary_group_flag_bit2;
    const bool has_date = bgf2 && !bgf0;
    SMPTETimecode st{};
    ltc_frame_to_time(&st, &f.ltc, has_date ? LTC_USE_DATE : 0);
    LtcReading r;
    r.fields.hours = st.hours;
    r.fields.minutes = st.mins;
    r.fields.seconds = st.secs;
    r.fields.frames = st.frame;
    r.fields.drop_frame = f.ltc.dfbit != 0;
    r.first_sample = f.off_start;
    r.first_edge = FirstEdge(f.off_start);
    r.last_sample = f.off_end;
    r.reverse = f.reverse != 0;
    r.user_bits = static_cast<uint32_t>(ltc_frame_get_user_bits(&f.ltc));
    r.volume_dbfs = f.volume;
    if (has_date) r.date = LtcDate{2000 + st.years, st.months, st.days, std::string(st.timezone, strnlen(st.timezone, sizeof st.timezone))};
    out->push_back(std::move(r));
  }
}

std::optional<double> LtcDecoder::FirstEdge(int64_t off_start) const {
  const std::deque<float>& h = impl_->history;
  const int64_t begin = impl_->history_end - static_cast<int64_t>(h.size());
  // A bit lasts sample_rate / fps / 80 samples; a one has a second edge half a bit in, so the
  // frame's edge is the crossing within a quarter bit of off_start, the swing read over a bit.
  const double bit = static_cast<double>(sample_rate_) / fps_ / 80;
  const int64_t reach = std::max<int64_t>(2, static_cast<int64_t>(bit / 4));
  const int64_t span = std::max<int64_t>(reach + 1, static_cast<int64_t>(bit));
  const int64_t c = off_start - begin;
  if (c - span < 1 || c + span >= static_cast<int64_t>(h.size())) return std::nullopt;
  float lo = h[static_cast<size_t>(c)], hi = lo;
  for (int64_t i = c - span; i <= c + span; ++i) {
    lo = std::min(lo, h[static_cast<size_t>(i)]);
    hi = std::max(hi, h[static_cast<size_t>(i)]);
  }
  if (hi - lo < 1e-3f) return std::nullopt;  // no swing: silence or a flat line
  const double mid = 0.5 * (static_cast<double>(hi) + static_cast<double>(lo));
  std::optional<double> best;
  for (int64_t i = c - reach + 1; i <= c + reach; ++i) {
    const double a = static_cast<double>(h[static_cast<size_t>(i - 1)]) - mid;
    const double b = static_cast<double>(h[static_cast<size_t>(i)]) - mid;
    if ((a < 0) == (b < 0)) continue;
    const double edge = static_cast<double>(i - 1) + a / (a - b);
    if (!best || std::fabs(edge - static_cast<double>(c)) < std::fabs(*best - static_cast<double>(c))) best = edge;
  }
  if (!best) return std::nullopt;
  return static_cast<double>(begin) + *best;
}

LtcChannelDecoder::LtcChannelDecoder(int sample_rate, double fps, int channel)
    : sample_rate_(sample_rate), fps_(fps), channel_(channel) {}

void LtcChannelDecoder::Reset() {
  decoder_.reset();
  heard_ = false;
}

LtcChannelDecoder::Period LtcChannelDecoder::Feed(const int32_t* interleaved, int64_t frames, int channels,
                                                  int64_t first) {
  Period out;
  if (channel_ < 0 || channel_ >= channels || frames <= 0) return out;
  if (decoder_ == nullptr) decoder_ = std::make_unique<LtcDecoder>(sample_rate_, fps_);
  mono_.resize(static_cast<size_t>(frames));
  for (int64_t i = 0; i < frames; ++i) {
    mono_[static_cast<size_t>(i)] =
        static_cast<float>(interleaved[static_cast<size_t>(i * channels + channel_)] / 2147483648.0);
  }
  out.readings = decoder_->Write(mono_.data(), mono_.size(), first);
  if (!out.readings.empty()) {
    last_heard_ = out.readings.back().last_sample;
    heard_ = true;
  }
  const auto ten_frames = static_cast<int64_t>(10.0 * sample_rate_ / fps_);
  if (heard_ && first + frames - last_heard_ > ten_frames) {
    out.lost = true;
    heard_ = false;
  }
  return out;
}

}  // namespace duet
