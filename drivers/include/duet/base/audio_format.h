#pragma once
// An audio sample's format as a device delivers it and a BWF keeps it (little-endian, packed),
// and the conversions to and from full-scale int32 for what reads the values (meters, the
// live-mic selector, the LTC decoders, the export's resampler). The bytes a device read are what
// the take's file holds: nothing on the way to the file goes through int32.

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "absl/status/statusor.h"

namespace duet {

enum class SampleFormat { kS16Le = 1, kS24_3Le = 2, kS32Le = 3, kFloatLe = 4 };
absl::StatusOr<SampleFormat> ParseSampleFormat(std::string_view name);  // ALSA's: "S24_3LE", ...
const char* SampleFormatName(SampleFormat f);                          // ALSA's
// The bundle's name ("s16", "s24", "s32", "f32": take.json's sample_format).
const char* SampleFormatStreamName(SampleFormat f);
absl::StatusOr<SampleFormat> ParseStreamSampleFormat(std::string_view name);  // "s24" -> kS24_3Le
size_t BytesPerSample(SampleFormat f);

// `count` samples of `format` as full-scale int32 (float: clamped to +-1 and scaled by 2^31 - 1).
void ConvertToInt32(SampleFormat format, const uint8_t* raw, size_t count, int32_t* out);
// Full-scale int32 into `format` (PCM: the top bits; float: v / 2^31), for sources that compute
// int32 values (the simulated rig, tests).
void ConvertFromInt32(SampleFormat format, const int32_t* in, size_t count, uint8_t* out);

}  // namespace duet
