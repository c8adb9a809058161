#include "daemon/core/manifest.h"

#include "daemon/bundle/bwf.h"
#include "duet/base/checksum.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <ctime>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "nlohmann/json.hpp"

namespace duet {

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(GapRecord, at, count, cause)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ClockFitRecord, method, x0, y0_ns, slope_ns,
                                                fitted_rate_hz, residual_rms_ns, residual_max_ns,
                                                points, outliers, refits)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(TimecodeEventRecord, type, house_frame, timecode,
                                                detail)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(LiveMicRecord, actor, mic, at_sample, house_frame,
                                                timecode, reason)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(StreamRecord, name, kind, actor, device_id, file,
                                                rate, first_frame_timecode, first_frame, count,
                                                expected_count, first_device_index, start_cut, stop_cut, time_reference, data_offset,
                                                sample_format, compression, stored_bytes, gaps, drops, clock_fit, sha256, free_running,
                                                counter_jumps, counter_wraps, timecode_placed, timecode_refused)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(StreamStartRecord, stream, first_frame, first_timecode, late_frames)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(DeviceStartRecord, device_id, first_frame, first_timecode, late_frames,
                                                streams)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(ExportRecord, kind, file, actor, source, count,
                                                sample_rate, note, sha256, data_offset)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PhoneFileRecord, kind, file, phone_path, bytes, sha256, via)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(PhoneRecord, actor, state, detail, start_timecode, stop_timecode,
                                                files, warnings, csv_phone_path, mov_phone_path)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(DeviceLogRecord, device_id, file, messages, seams, dropped, first_ns,
                                                last_ns, compression, sha256)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(CommandRecord, utc, who, command, detail)
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(TakeManifest, schema_version, id, slate,
                                                take_number, state, scenario, notes, actors,
                                                house_rate, house_rate_num, house_rate_den,
                                                drop_frame, house_clock_fit, house_source,
                                                timecode_events, timecode_outliers, live_mic, start_frame,
                                                stop_frame, start_timecode, stop_timecode, streams,
                                                device_starts, exports, phones, device_logs, failure, recovered, recovery_notes,
                                                history, created_utc, updated_utc, software, shot, select,
                                                stop_reason)

std::string ManifestToJson(const TakeManifest& m) {
  nlohmann::json j(m);
  // The shoot's fields only when set: a take armed without a shot, never marked and stopped as
  // asked has the take.json it had before they existed.
  for (const char* key : {"shot", "select", "stop_reason"}) {
    if (j[key].get<std::string>().empty()) j.erase(key);
  }
  return nlohmann::ordered_json(j).dump(2) + "\n";
}

namespace {

// A float beyond int64's range converts to an integer field with undefined behaviour (found by
// the manifest fuzzer): no number Duet writes comes near 2^62, so such a file is damaged.
bool HasHugeFloat(const nlohmann::json& j) {
  if (j.is_number_float()) return !(std::fabs(j.get<double>()) < 4.6e18);
  if (j.is_structured()) {
    for (const auto& v : j) {
      if (HasHugeFloat(v)) return true;
    }
  }
  return false;
}

}  // namespace

absl::StatusOr<TakeManifest> ManifestFromJson(const std::string& json) {
  try {
    const nlohmann::json j = nlohmann::json::parse(json);
    if (HasHugeFloat(j)) return absl::DataLossError("take.json: a number out of range");
    TakeManifest m = j.get<TakeManifest>();
    if (m.schema_version > kManifestSchemaVersion) {
      return absl::FailedPreconditionError(
          absl::StrCat("take.json schema ", m.schema_version, " is newer than this duet"));
    }
    return m;
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(absl::StrCat("take.json: ", e.what()));
  }
}

absl::StatusOr<TakeManifest> ReadManifest(const std::string& bundle_dir) {
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(bundle_dir + "/take.json"));
  return ManifestFromJson(text);
}

namespace {

struct Listeners {
  std::mutex mu;
  std::vector<std::pair<std::string, std::shared_ptr<ManifestListener>>> by_root;  // root with a trailing '/'
};

Listeners& ManifestListeners() {
  static Listeners* l = new Listeners;
  return *l;
}

}  // namespace

absl::Status WriteManifest(const std::string& bundle_dir, const TakeManifest& m) {
  DUET_RETURN_IF_ERROR(WriteFileAtomically(bundle_dir + "/take.json", ManifestToJson(m)));
  std::vector<std::shared_ptr<ManifestListener>> call;
  {
    Listeners& l = ManifestListeners();
    std::lock_guard<std::mutex> lock(l.mu);
    for (const auto& [root, fn] : l.by_root) {
      if (bundle_dir.compare(0, root.size(), root) == 0) call.push_back(fn);
    }
  }
  for (const auto& fn : call) (*fn)(bundle_dir, m);
  return absl::OkStatus();
}

std::shared_ptr<void> ListenToManifests(const std::string& root, ManifestListener listener) {
  std::string key = root;
  while (key.size() > 1 && key.back() == '/') key.pop_back();
  key += '/';
  auto fn = std::make_shared<ManifestListener>(std::move(listener));
  {
    Listeners& l = ManifestListeners();
    std::lock_guard<std::mutex> lock(l.mu);
    l.by_root.emplace_back(key, fn);
  }
  // The handle's deleter unregisters this one listener.
  return std::shared_ptr<void>(fn.get(), [fn](void*) {
    Listeners& l = ManifestListeners();
    std::lock_guard<std::mutex> lock(l.mu);
    l.by_root.erase(std::remove_if(l.by_root.begin(), l.by_root.end(), [&](const auto& e) { return e.second == fn; }),
                    l.by_root.end());
  });
}

std::string UtcNow() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  return absl::StrFormat("%04d-%02d-%02dT%02d:%02d:%02dZ", tm.tm_year + 1900, tm.tm_mon + 1,
                         tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec);
}

std::mutex& ManifestEditMutex() {
  static std::mutex mu;
  return mu;
}

absl::Status AppendTakeHistory(const std::string& bundle_dir, const CommandRecord& entry) {
  std::lock_guard<std::mutex> lock(ManifestEditMutex());
  DUET_ASSIGN_OR_RETURN(TakeManifest m, ReadManifest(bundle_dir));
  m.history.push_back(entry);
  m.updated_utc = UtcNow();
  return WriteManifest(bundle_dir, m);
}

std::string UtcAt(int64_t utc_ns) {
  const std::time_t t = static_cast<std::time_t>(utc_ns / 1'000'000'000);
  std::tm tm{};
  gmtime_r(&t, &tm);
  return absl::StrFormat("%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour,
                         tm.tm_min, tm.tm_sec, static_cast<int>(utc_ns / 1'000'000 % 1000));
}

absl::StatusOr<std::string> BundleFileSha256(const std::string& path, int schema_version) {
  if (schema_version >= 2 && path.ends_with(".wav")) return WavDataSha256(path);
  return Sha256File(path);
}

int64_t WavDataOffset(const std::string& path) {
  if (!path.ends_with(".wav")) return 0;
  auto d = FindWavData(path);
  return d.ok() ? d->offset : 0;
}

}  // namespace duet
