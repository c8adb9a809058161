#pragma once
// The disk guard's arithmetic: how many bytes a second the studio writes while recording, how
// long the take root's filesystem lasts above its reserve at that rate, and whether a take of a
// given length fits. Pure: the studio reads the filesystem and the catalog and applies these
// (studio_disk.cc).

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "duet/drivers/device.h"

namespace duet {

// While recording, the take is stopped once fewer seconds than this are left above the reserve,
// so that its writers drain and close its files before the reserve is touched.
inline constexpr double kLowDiskStopS = 5.0;
// The warnings while recording (events), in seconds left.
inline constexpr double kLowDiskWarnS[] = {600.0, 120.0};

struct DiskForecast {
  double bytes_per_s = 0;  // what the studio writes while recording
  std::string basis;       // "the last take (2026-12-24/s1_003)", "the streams' formats"
  int64_t free_bytes = 0;  // available on the take root's filesystem
  int64_t reserve_bytes = 0;
  double seconds_left = 0;  // above the reserve at bytes_per_s (0 when below it)
  // "2 h 10 min at 118.0 MB/s"
  std::string Text() const;
};

// Bytes a second a stream writes by its format alone, before a take has shown what it stores:
// audio its samples (rate x channels x sample bytes), depth Z16 uncompressed (w x h x 2),
// color JPEG at a tenth of 24-bit pixels, a face's 61 floats, 4 KiB a mocap frame; each with
// MCAP's per-message overhead.
double FormatBytesPerSecond(const StreamDescriptor& d);

DiskForecast ForecastDisk(int64_t free_bytes, int64_t reserve_bytes, double bytes_per_s, std::string basis);

// OK when `take_s` seconds fit above the reserve; FAILED_PRECONDITION naming the numbers
// ("disk: 40 s left at 118.0 MB/s above the 1.0 GB reserve; <what> needs 60 s").
absl::Status CheckRoomFor(const DiskForecast& f, double take_s, const std::string& what);

// "2 h 10 min", "9 min 58 s", "40 s".
std::string DurationWords(double seconds);

}  // namespace duet
