#pragma once
// A reference LTC signal for tests: biphase-mark audio built from the SMPTE 12M bit layout with
// its transitions at exact real-valued sample positions.

#include <cmath>
#include <cstdint>
#include <vector>

#include "duet/drivers/timecode_parsers.h"

namespace duet::testing {

// SMPTE 12M LTC words for frames [first, first + n) at `rate`, as biphase-mark audio whose
// transitions sit at exact real-valued sample positions: frame k's first bit starts at
// t0 + k * spf. (libltc's own encoder rounds its bit timing to samples differently per rate, so
// it cannot serve as sub-sample truth.)
inline std::vector<float> SynthesizeLtc(const FrameRate& rate, int64_t first, int n, double t0, double spf) {
  std::vector<double> edges;          // every transition time, in samples
  for (int k = 0; k < n; ++k) {
    const TimecodeFields f = FieldsOf(Timecode::FromFrames((first + k) % rate.frames_per_day(), rate).value());
    int bits[80] = {};
    auto put = [&](int at, int width, int value) {
      for (int b = 0; b < width; ++b) bits[at + b] = (value >> b) & 1;
    };
    put(0, 4, f.frames % 10);
    put(8, 2, f.frames / 10);
    bits[10] = f.drop_frame ? 1 : 0;
    put(16, 4, f.seconds % 10);
    put(24, 3, f.seconds / 10);
    put(32, 4, f.minutes % 10);
    put(40, 3, f.minutes / 10);
    put(48, 4, f.hours % 10);
    put(56, 2, f.hours / 10);
    const int sync[16] = {0, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 1};
    for (int b = 0; b < 16; ++b) bits[64 + b] = sync[b];
    int ones = 0;
    for (int b : bits) ones += b;
    bits[rate.nominal() == 25 ? 59 : 27] = ones % 2;  // polarity correction: an even count
    const double bit = spf / 80;
    for (int b = 0; b < 80; ++b) {
      const double start = t0 + k * spf + b * bit;
      edges.push_back(start);
      if (bits[b]) edges.push_back(start + bit / 2);
    }
  }
  std::vector<float> out(static_cast<size_t>(std::ceil(t0 + n * spf)) + 1);
  size_t e = 0;
  float level = -0.5f;
  for (size_t i = 0; i < out.size(); ++i) {
    while (e < edges.size() && edges[e] <= static_cast<double>(i)) {
      level = -level;
      ++e;
    }
    out[i] = static_cast<double>(i) < t0 ? 0.0f : level;
  }
  return out;
}

}  // namespace duet::testing
