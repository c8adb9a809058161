#pragma once
// take.json: the manifest of a take bundle (docs/bundle-format.md describes every field).

#include <cstdint>
#include <functional>
#include <memory>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

// 2: a WAV's sha256 covers its data chunk's payload (BundleFileSha256); 1: every file whole.
inline constexpr int kManifestSchemaVersion = 2;

struct GapRecord {
  int64_t at = 0;      // stream frame index (frames) or sample offset in the file (audio)
  int64_t count = 0;   // frames or samples missing
  std::string cause;   // "missing", "device_lost", "late_start"
};

struct ClockFitRecord {
  std::string method;            // "lower_envelope"
  double x0 = 0;                 // native unit (device frame sequence or sample index)
  double y0_ns = 0;              // monotonic ns at x0
  double slope_ns = 0;           // ns per native unit
  double fitted_rate_hz = 0;     // 1e9 / slope_ns
  double residual_rms_ns = 0;    // spread of the delivery latency above the line
  double residual_max_ns = 0;
  int64_t points = 0;
  int64_t outliers = 0;          // timestamps rejected by the gate during the take
  int64_t refits = 0;            // confirmed discontinuities that rebuilt the fit during the take
};

// A house-clock event that happened while the take was open: "free_running" (timecode lost; the
// house clock ran on its last fit), "locked" (timecode back), "discontinuity" (the generator
// jumped; applied after the take when it happened during one).
struct TimecodeEventRecord {
  std::string type;
  int64_t house_frame = 0;   // where it happened, on the house timeline the take uses
  std::string timecode;
  std::string detail;
};

// The live microphone changed: export/<actor>.wav takes `mic` from `at_sample` on.
struct LiveMicRecord {
  std::string actor;
  std::string mic;            // "main" or "backup"
  int64_t at_sample = 0;      // offset in the actor's BWF files (samples at their rate)
  int64_t house_frame = 0;    // the house frame that sample falls in
  std::string timecode;
  std::string reason;         // "main silent", "main clipping", "main live again"
};

struct StreamRecord {
  std::string name;              // "A/color", "A/mic/main", "mocap"
  std::string kind;              // audio, color, depth, mocap
  std::string actor;             // "" for streams carrying every actor
  std::string device_id;
  std::string file;              // relative to the bundle folder
  std::string rate;              // exact: "60", "48000", "30000/1001"
  std::string first_frame_timecode;  // house timecode of the first frame or sample
  int64_t first_frame = 0;       // first frame index at the stream's own rate (frames since midnight)
  int64_t count = 0;             // frames, or samples per channel
  int64_t expected_count = 0;    // what an exact take holds at the nominal rate
  int64_t first_device_index = 0;  // device sequence / sample index of the first frame or sample
  // Audio: what placed the first and the end sample: "ltc" (the interface's own LTC input, on its
  // sample clock) or "clock_fit" (the house clock's time through the stream's timestamp fit).
  std::string start_cut;
  std::string stop_cut;
  int64_t time_reference = 0;    // audio: BWF TimeReference (samples since midnight)
  int64_t data_offset = 0;       // audio: where the BWF's samples (its data chunk's payload) begin, in bytes
  std::string sample_format;     // audio: what the BWF keeps, the device's own: s16, s24, s32, f32
  std::string compression;       // MCAP streams: the chunks' codec, "none", "zstd" or "lz4"
  int64_t stored_bytes = 0;      // MCAP streams: message bytes as stored (compressed), 0 before close
  std::vector<GapRecord> gaps;
  std::map<std::string, int64_t> drops;  // by cause: "duplicate", "ring_overrun", "late"
  ClockFitRecord clock_fit;
  std::string sha256;
  bool free_running = false;     // some of it was written while house timecode free-ran
  int64_t counter_jumps = 0;     // frame streams: device counter restarts renumbered during the take
  int64_t counter_wraps = 0;     // frame streams: device counter wraps during the take
  // Streams whose frames carry the device's timecode (a phone's face): frames placed by it, and
  // frames whose timecode lay more than half a second from the clock fit (placed by the fit).
  int64_t timecode_placed = 0;
  int64_t timecode_refused = 0;
};

// Where one stream's own data began in the take: its first frame or sample from the device (a
// device that started late leaves a late_start gap before it).
struct StreamStartRecord {
  std::string stream;          // "A/color"; audio: "A/mics"
  int64_t first_frame = -1;    // house frames since midnight; -1: no data (yet)
  std::string first_timecode;  // "" while first_frame is -1
  int64_t late_frames = 0;     // first_frame - the take's start frame
};

// Where a device's data began: the house frame from which every one of its streams had data.
struct DeviceStartRecord {
  std::string device_id;
  int64_t first_frame = -1;    // the latest of its streams' first frames; -1 while one has none
  std::string first_timecode;
  int64_t late_frames = 0;
  std::vector<StreamStartRecord> streams;
};

// One device's log of what it read at its seams (devicelog/<device>.mcap), for replay.
struct DeviceLogRecord {
  std::string device_id;                   // "A/mics", "mocap", "console"
  std::string file;                        // "devicelog/A/mics.mcap"
  int64_t messages = 0;
  std::map<std::string, int64_t> seams;    // messages per seam ("pcm", "udp")
  std::map<std::string, int64_t> dropped;  // per seam: records the log had no room for
  int64_t first_ns = 0;                    // the first and last record's arrival (monotonic ns)
  int64_t last_ns = 0;
  std::string compression;                 // the chunks' codec
  std::string sha256;
};

struct ExportRecord {
  std::string kind = "audio";    // audio, bvh, actions, scenario
  std::string file;              // "export/A.wav"
  std::string actor;             // "" for files covering every actor
  std::string source;            // the stream it was made from, e.g. "A/mic/main", "mocap"
  int64_t count = 0;             // audio: samples, exactly (stop - start) * 48000 / house rate;
                                 // bvh and actions: house frames
  int sample_rate = 48000;       // audio only; 0 otherwise
  std::string note;              // e.g. frames a BVH held because mocap had a gap
  std::string sha256;
  int64_t data_offset = 0;       // audio: where the WAV's samples begin, in bytes
};

// A file the actor's phone recorded, fetched into `<actor>/phone/` after the take.
struct PhoneFileRecord {
  std::string kind;        // "blendshapes_csv", "reference_mov"
  std::string file;        // "A/phone/slate_3_iPhone.csv", relative to the bundle
  std::string phone_path;  // where it was on the phone
  int64_t bytes = 0;
  std::string sha256;
  std::string via;         // "usb" (AFC, the phone configured by udid) or "network" (/Transport)
};

// What the actor's phone did in the take (Live Link Face).
struct PhoneRecord {
  std::string actor;
  std::string state;            // "fetched", "not_fetched" (try `duetctl take fetch-phone`), "failed"
  std::string detail;           // why, when not fetched
  std::string start_timecode;   // from the phone's confirms
  std::string stop_timecode;
  std::vector<PhoneFileRecord> files;
  std::vector<std::string> warnings;  // e.g. the CSV's timecodes not covering the take
  std::string csv_phone_path;   // from /RecordStopConfirm, for a later fetch
  std::string mov_phone_path;
};

// A command that changed the take, as accepted: who gave it and when (the audit trail).
struct CommandRecord {
  std::string utc;      // when it was accepted (wall clock, ISO 8601)
  std::string who;      // the caller's token name; "local" without tokens or in-process
  std::string command;  // "arm", "start", "stop", "abort", "fetch-phone", "preview"
  std::string detail;   // what it asked: "overwrite", "at 10:00:05:00", ...
};

struct TakeManifest {
  int schema_version = kManifestSchemaVersion;
  std::string id;                // "<session-date>/<slate>_<take>"
  std::string slate;
  int take_number = 0;
  std::string state;             // armed, recording, stopping, finalizing, complete, failed,
                                 // aborted, recovered
  std::map<std::string, std::string> scenario;
  std::string notes;
  std::vector<std::string> actors;
  std::string house_rate;        // "30", "29.97df"
  int64_t house_rate_num = 30;
  int64_t house_rate_den = 1;
  bool drop_frame = false;
  ClockFitRecord house_clock_fit;  // house frame -> monotonic ns
  std::string house_source;      // the timecode backend: "sim", "ltc", "mtc", "hid"
  std::vector<TimecodeEventRecord> timecode_events;
  int64_t timecode_outliers = 0;  // readings the house clock rejected during the take
  std::vector<LiveMicRecord> live_mic;  // live-microphone switches, in order
  int64_t start_frame = -1;      // house frames since midnight, inclusive
  int64_t stop_frame = -1;       // exclusive
  std::string start_timecode;
  std::string stop_timecode;
  std::vector<StreamRecord> streams;
  std::vector<DeviceStartRecord> device_starts;  // each device's actual first frame
  std::vector<ExportRecord> exports;
  std::vector<PhoneRecord> phones;  // one per actor with a phone, once the take has ended
  std::vector<DeviceLogRecord> device_logs;  // with `device_log` on: one per device that said anything
  std::string failure;           // why the take failed
  bool recovered = false;
  std::vector<std::string> recovery_notes;  // what a restart found and what was lost
  std::vector<CommandRecord> history;  // every command that changed the take, in order
  std::string created_utc;       // wall clock, metadata only
  std::string updated_utc;
  std::string software = "duet 0.1.0";
  // The shoot (written only when set): the shot list's id the take was armed on, the operator's
  // select ("good", "ng", "hold"; `take mark`, each mark also in history[]), and why the take
  // stopped when it was not asked to ("low_disk").
  std::string shot;
  std::string select;
  std::string stop_reason;
};

std::string ManifestToJson(const TakeManifest& m);

// A bundle file's digest as take.json keeps it (lowercase hex SHA-256): from schema 2 on, a WAV's
// (a BWF's, an export's) covers its data chunk's payload, the samples as stored (WavDataSha256:
// the sizes in its header are rewritten at close, so the writer hashes the samples as it writes
// them; the header is checked by its fields); every other file, and every file of a schema 1
// take, whole.
absl::StatusOr<std::string> BundleFileSha256(const std::string& path, int schema_version = kManifestSchemaVersion);
// Where a WAV's samples begin (its data chunk's payload), for take.json's data_offset; 0 when
// `path` is no WAV or cannot be read.
int64_t WavDataOffset(const std::string& path);
absl::StatusOr<TakeManifest> ManifestFromJson(const std::string& json);
absl::StatusOr<TakeManifest> ReadManifest(const std::string& bundle_dir);
// Writes take.json atomically, then tells the listeners of the root it lies under (the take
// catalog): every writer of a take.json goes through here, so nothing changes a take without
// the catalog hearing of it after the file.
absl::Status WriteManifest(const std::string& bundle_dir, const TakeManifest& m);
// Called in the writer's thread after each WriteManifest of a bundle under `root`
// (`<root>/<day>/<take>`); a listener must not write take.json itself. Registered until the
// returned handle goes.
using ManifestListener = std::function<void(const std::string& bundle_dir, const TakeManifest& m)>;
std::shared_ptr<void> ListenToManifests(const std::string& root, ManifestListener listener);
std::string UtcNow();
// Held around a read-modify-write of a finished take's take.json by anything but its recorder
// (the phones' records, history entries), so that two such edits do not lose one another.
std::mutex& ManifestEditMutex();
// Appends `entry` to the take.json at `bundle_dir` (under ManifestEditMutex).
absl::Status AppendTakeHistory(const std::string& bundle_dir, const CommandRecord& entry);
// `utc_ns` (ns since the Unix epoch) as ISO 8601 with milliseconds: "2026-12-17T05:31:02.123Z".
std::string UtcAt(int64_t utc_ns);

}  // namespace duet
