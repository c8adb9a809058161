#include "daemon/core/disk_guard.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/audio_format.h"

namespace duet {
namespace {

constexpr double kMcapMessageOverhead = 31;  // opcode, length, channel, sequence, two times

std::string Bytes(double b) {
  if (b >= 1e9) return absl::StrFormat("%.1f GB", b / 1e9);
  return absl::StrFormat("%.0f MB", b / 1e6);
}

}  // namespace

std::string DurationWords(double s) {
  if (!(s > 0)) return "0 s";
  if (s >= 3600) return absl::StrFormat("%d h %d min", static_cast<int>(s / 3600), static_cast<int>(std::fmod(s, 3600) / 60));
  if (s >= 60) return absl::StrFormat("%d min %d s", static_cast<int>(s / 60), static_cast<int>(std::fmod(s, 60)));
  return absl::StrFormat("%d s", static_cast<int>(s));
}

std::string DiskForecast::Text() const {
  return absl::StrFormat("%s at %.1f MB/s", DurationWords(seconds_left), bytes_per_s / 1e6);
}

double FormatBytesPerSecond(const StreamDescriptor& d) {
  const double rate = d.rate.value();
  switch (d.kind) {
    case StreamKind::kAudio:
      return rate * static_cast<double>(std::max<size_t>(d.channel_names.size(), 1)) *
             static_cast<double>(BytesPerSample(d.sample_format));
    case StreamKind::kDepth: return rate * (static_cast<double>(d.width) * d.height * 2 + kMcapMessageOverhead);
    case StreamKind::kColor: return rate * (static_cast<double>(d.width) * d.height * 3 / 10 + kMcapMessageOverhead);
    case StreamKind::kFace: return rate * (61 * 4 + kMcapMessageOverhead);
    case StreamKind::kMocap: return rate * (4096 + kMcapMessageOverhead);
  }
  return 0;
}

DiskForecast ForecastDisk(int64_t free_bytes, int64_t reserve_bytes, double bytes_per_s, std::string basis) {
  DiskForecast f;
  f.bytes_per_s = bytes_per_s;
  f.basis = std::move(basis);
  f.free_bytes = free_bytes;
  f.reserve_bytes = reserve_bytes;
  const double above = static_cast<double>(free_bytes - reserve_bytes);
  f.seconds_left = bytes_per_s > 0 && above > 0 ? above / bytes_per_s : 0;
  return f;
}

absl::Status CheckRoomFor(const DiskForecast& f, double take_s, const std::string& what) {
  if (f.seconds_left >= take_s + kLowDiskStopS) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat("disk: ", DurationWords(f.seconds_left), " left at ",
                                                    absl::StrFormat("%.1f MB/s", f.bytes_per_s / 1e6), " above the ",
                                                    Bytes(static_cast<double>(f.reserve_bytes)), " reserve (",
                                                    Bytes(static_cast<double>(f.free_bytes)), " free, rate from ", f.basis,
                                                    "); ", what, " needs ", DurationWords(take_s)));
}

}  // namespace duet
