#include <ltc.h>

#include <cmath>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "duet/drivers/timecode_parsers.h"

namespace duet {

struct LtcEncoder::Impl {
  struct Free {
    void operator()(LTCEncoder* e) const { ltc_encoder_free(e); }
  };
  std::unique_ptr<LTCEncoder, Free> encoder;
  LTC_TV_STANDARD tv = LTC_TV_525_60;
};

LtcEncoder::LtcEncoder(double sample_rate, FrameRate rate, double volume_dbfs)
    : impl_(std::make_unique<Impl>()), rate_(rate) {
  const int nominal = rate.nominal();
  const LTC_TV_STANDARD tv = nominal == 25 ? LTC_TV_625_50 : nominal == 24 ? LTC_TV_FILM_24 : LTC_TV_525_60;
  // libltc sets the DF bit itself when fps is 29.97; it only needs the exact rate.
  impl_->tv = tv;
  impl_->encoder.reset(ltc_encoder_create(sample_rate, rate.fps(), tv, LTC_BGF_DONT_TOUCH));
  ltc_encoder_set_volume(impl_->encoder.get(), volume_dbfs);
  (void)SetFrame(0);
}

LtcEncoder::~LtcEncoder() = default;

absl::Status LtcEncoder::SetFrame(int64_t frame) {
  absl::StatusOr<Timecode> tc = Timecode::FromFrames(frame, rate_);
  if (!tc.ok()) return tc.status();
  const TimecodeFields f = FieldsOf(*tc);
  SMPTETimecode st{};
  std::snprintf(st.timezone, sizeof st.timezone, "+0000");
  st.hours = static_cast<unsigned char>(f.hours);
  st.mins = static_cast<unsigned char>(f.minutes);
  st.secs = static_cast<unsigned char>(f.seconds);
  st.frame = static_cast<unsigned char>(f.frames);
  ltc_encoder_set_timecode(impl_->encoder.get(), &st);
  LTCFrame lf;
  ltc_encoder_get_frame(impl_->encoder.get(), &lf);
  lf.dfbit = rate_.drop_frame() ? 1 : 0;
  ltc_frame_set_parity(&lf, impl_->tv);
  ltc_encoder_set_frame(impl_->encoder.get(), &lf);
  frame_ = frame;
  return absl::OkStatus();
}

void LtcEncoder::SetUserBits(uint32_t bits) { ltc_encoder_set_user_bits(impl_->encoder.get(), bits); }

void LtcEncoder::EncodeFrame(std::vector<float>* out) {
  LTCEncoder* e = impl_->encoder.get();
  ltc_encoder_encode_frame(e);
  ltcsnd_sample_t* buf = nullptr;
  const int n = ltc_encoder_get_bufferptr(e, &buf, 1);
  for (int i = 0; i < n; ++i) out->push_back((static_cast<float>(buf[i]) - 128.0f) / 127.0f);
  const int64_t next = (frame_ + 1) % rate_.frames_per_day();
  (void)SetFrame(next);
}

}  // namespace duet
