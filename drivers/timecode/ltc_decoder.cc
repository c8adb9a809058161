#include <ltc.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "duet/drivers/timecode_parsers.h"

namespace duet {

struct LtcDecoder::Impl {
  struct Free {
    void operator()(LTCDecoder* d) const { ltc_decoder_free(d); }
  };
  std::unique_ptr<LTCDecoder, Free> decoder;
  std::vector<float> scratch;  // libltc takes a non-const buffer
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
    ltc_decoder_write_float(impl_->decoder.get(), impl_->scratch.data(), k, position + static_cast<int64_t>(done));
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
    r.last_sample = f.off_end;
    r.reverse = f.reverse != 0;
    r.user_bits = static_cast<uint32_t>(ltc_frame_get_user_bits(&f.ltc));
    r.volume_dbfs = f.volume;
    if (has_date) r.date = LtcDate{2000 + st.years, st.months, st.days, std::string(st.timezone, strnlen(st.timezone, sizeof st.timezone))};
    out->push_back(std::move(r));
  }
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
