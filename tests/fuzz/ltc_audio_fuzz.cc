// LTC audio through the decoder path (libltc, then the reading of its frames): the input is
// 16-bit samples at a rate and frame rate chosen by its first bytes.
#include <vector>

#include "duet/drivers/timecode_parsers.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  duet::fuzz::Reader r(data, size);
  static const int kRates[] = {44100, 48000, 96000, 16000};
  static const double kFps[] = {24, 25, 29.97, 30};
  const int rate = kRates[r.Byte() % 4];
  const double fps = kFps[r.Byte() % 4];
  duet::LtcDecoder decoder(rate, fps);
  int64_t position = 0;
  while (r.left() >= 2) {
    const size_t n = std::min<size_t>(r.left() / 2, 1 + r.U16() % 2048);
    std::vector<float> samples(n);
    for (float& s : samples) s = static_cast<float>(static_cast<int16_t>(r.U16())) / 32768.0f;
    (void)decoder.Write(samples.data(), samples.size(), position);
    position += static_cast<int64_t>(n);
  }
  return 0;
}
