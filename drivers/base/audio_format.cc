#include "duet/base/audio_format.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace duet {

size_t BytesPerSample(SampleFormat f) {
  switch (f) {
    case SampleFormat::kS16Le: return 2;
    case SampleFormat::kS24_3Le: return 3;
    case SampleFormat::kS32Le:
    case SampleFormat::kFloatLe: return 4;
  }
  return 4;
}

absl::StatusOr<SampleFormat> ParseSampleFormat(std::string_view name) {
  for (SampleFormat f : {SampleFormat::kS16Le, SampleFormat::kS24_3Le, SampleFormat::kS32Le, SampleFormat::kFloatLe}) {
    if (name == SampleFormatName(f)) return f;
  }
  return absl::InvalidArgumentError(
      absl::StrCat("sample format '", std::string(name), "' (use S24_3LE, S32_LE, S16_LE or FLOAT_LE)"));
}

const char* SampleFormatName(SampleFormat f) {
  switch (f) {
    case SampleFormat::kS16Le: return "S16_LE";
    case SampleFormat::kS24_3Le: return "S24_3LE";
    case SampleFormat::kS32Le: return "S32_LE";
    case SampleFormat::kFloatLe: return "FLOAT_LE";
  }
  return "?";
}

const char* SampleFormatStreamName(SampleFormat f) {
  switch (f) {
    case SampleFormat::kS16Le: return "s16";
    case SampleFormat::kS24_3Le: return "s24";
    case SampleFormat::kS32Le: return "s32";
    case SampleFormat::kFloatLe: return "f32";
  }
  return "?";
}

absl::StatusOr<SampleFormat> ParseStreamSampleFormat(std::string_view name) {
  for (SampleFormat f : {SampleFormat::kS16Le, SampleFormat::kS24_3Le, SampleFormat::kS32Le, SampleFormat::kFloatLe}) {
    if (name == SampleFormatStreamName(f)) return f;
  }
  return absl::InvalidArgumentError(absl::StrCat("no sample format '", std::string(name), "' (s16, s24, s32, f32)"));
}

void ConvertToInt32(SampleFormat format, const uint8_t* raw, size_t count, int32_t* out) {
  switch (format) {
    case SampleFormat::kS16Le:
      for (size_t i = 0; i < count; ++i) {
        const auto v = static_cast<int16_t>(raw[2 * i] | (raw[2 * i + 1] << 8));
        out[i] = static_cast<int32_t>(static_cast<uint32_t>(static_cast<int32_t>(v)) << 16);
      }
      return;
    case SampleFormat::kS24_3Le:
      for (size_t i = 0; i < count; ++i) {
        const uint32_t v = (uint32_t{raw[3 * i]} << 8) | (uint32_t{raw[3 * i + 1]} << 16) | (uint32_t{raw[3 * i + 2]} << 24);
        out[i] = static_cast<int32_t>(v);
      }
      return;
    case SampleFormat::kS32Le:
      std::memcpy(out, raw, count * 4);
      return;
    case SampleFormat::kFloatLe:
      for (size_t i = 0; i < count; ++i) {
        float f = 0;
        std::memcpy(&f, raw + 4 * i, 4);
        const double scaled = std::clamp(static_cast<double>(f), -1.0, 1.0) * 2147483647.0;
        out[i] = static_cast<int32_t>(std::lrint(scaled));
      }
      return;
  }
}

void ConvertFromInt32(SampleFormat format, const int32_t* in, size_t count, uint8_t* out) {
  switch (format) {
    case SampleFormat::kS16Le:
      for (size_t i = 0; i < count; ++i) {
        const auto v = static_cast<uint32_t>(in[i]);
        out[2 * i] = static_cast<uint8_t>(v >> 16);
        out[2 * i + 1] = static_cast<uint8_t>(v >> 24);
      }
      return;
    case SampleFormat::kS24_3Le:
      for (size_t i = 0; i < count; ++i) {
        const auto v = static_cast<uint32_t>(in[i]);
        out[3 * i] = static_cast<uint8_t>(v >> 8);
        out[3 * i + 1] = static_cast<uint8_t>(v >> 16);
        out[3 * i + 2] = static_cast<uint8_t>(v >> 24);
      }
      return;
    case SampleFormat::kS32Le:
      std::memcpy(out, in, count * 4);
      return;
    case SampleFormat::kFloatLe:
      for (size_t i = 0; i < count; ++i) {
        const float f = static_cast<float>(static_cast<double>(in[i]) / 2147483648.0);
        std::memcpy(out + 4 * i, &f, 4);
      }
      return;
  }
}

}  // namespace duet
