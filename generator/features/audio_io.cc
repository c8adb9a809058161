#include "generator/features/audio_io.h"

#include <sndfile.h>
#include <soxr.h>

#include <cmath>

#include "absl/strings/str_cat.h"

namespace duet::features {

absl::StatusOr<Audio> ReadAudio(const std::string& path) {
  SF_INFO info{};
  SNDFILE* sf = sf_open(path.c_str(), SFM_READ, &info);
  if (sf == nullptr) return absl::NotFoundError(absl::StrCat("cannot read ", path, ": ", sf_strerror(nullptr)));
  if (info.channels < 1 || info.samplerate < 1) {
    sf_close(sf);
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", info.channels, " channels at ", info.samplerate, " Hz"));
  }
  std::vector<float> inter(static_cast<size_t>(info.frames) * static_cast<size_t>(info.channels));
  const sf_count_t got = sf_readf_float(sf, inter.data(), info.frames);
  sf_close(sf);
  if (got != info.frames) return absl::DataLossError(absl::StrCat(path, ": short read"));
  Audio a;
  a.sample_rate = info.samplerate;
  a.channels.assign(static_cast<size_t>(info.channels), std::vector<float>(static_cast<size_t>(info.frames)));
  for (sf_count_t i = 0; i < info.frames; ++i) {
    for (int ch = 0; ch < info.channels; ++ch) {
      a.channels[static_cast<size_t>(ch)][static_cast<size_t>(i)] = inter[static_cast<size_t>(i * info.channels + ch)];
    }
  }
  return a;
}

absl::StatusOr<std::vector<float>> Mixdown(const Audio& audio) {
  if (audio.channels.empty()) return absl::InvalidArgumentError("no audio channel");
  std::vector<float> mono(audio.channels[0].size(), 0.0f);
  for (const std::vector<float>& ch : audio.channels) {
    for (size_t i = 0; i < mono.size() && i < ch.size(); ++i) mono[i] += ch[i];
  }
  const float k = 1.0f / static_cast<float>(audio.channels.size());
  for (float& v : mono) v *= k;
  return mono;
}

absl::StatusOr<std::vector<float>> Resample(const std::vector<float>& x, int from_hz, int to_hz) {
  constexpr int kMaxRate = 768000;
  if (from_hz < 1 || to_hz < 1 || from_hz > kMaxRate || to_hz > kMaxRate) {
    return absl::InvalidArgumentError(absl::StrCat("resampling ", from_hz, " Hz to ", to_hz, " Hz: rates must be 1-", kMaxRate));
  }
  if (from_hz == to_hz || x.empty()) return x;
  const size_t out_len = static_cast<size_t>(std::llround(static_cast<double>(x.size()) * to_hz / from_hz));
  std::vector<float> out(out_len);
  const soxr_io_spec_t io = soxr_io_spec(SOXR_FLOAT32_I, SOXR_FLOAT32_I);
  const soxr_quality_spec_t quality = soxr_quality_spec(SOXR_HQ, 0);
  size_t done = 0;
  // soxr_oneshot runs the whole signal through and flushes, so the output is aligned with the
  // input (the filter's delay is not in it).
  const soxr_error_t err = soxr_oneshot(from_hz, to_hz, 1, x.data(), x.size(), nullptr, out.data(), out.size(), &done,
                                        &io, &quality, nullptr);
  if (err != nullptr) return absl::InternalError(absl::StrCat("soxr: ", err));
  out.resize(done);
  out.resize(out_len, 0.0f);  // a sample short at the very end is silence
  return out;
}

absl::Status WriteMonoWav(const std::string& path, int sample_rate, const std::vector<float>& samples) {
  SF_INFO info{};
  info.samplerate = sample_rate;
  info.channels = 1;
  info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (f == nullptr) return absl::InternalError(absl::StrCat(path, ": ", sf_strerror(nullptr)));
  const sf_count_t n = sf_writef_float(f, samples.data(), static_cast<sf_count_t>(samples.size()));
  const int closed = sf_close(f);
  if (n != static_cast<sf_count_t>(samples.size()) || closed != 0) return absl::InternalError(absl::StrCat(path, ": short write"));
  return absl::OkStatus();
}

}  // namespace duet::features
