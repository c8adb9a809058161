#pragma once
// Records one take: it schedules one writer thread per stream (stream_writer.h: frame_writer.h
// for MCAP streams, audio_writer.h for microphones), each cutting its stream out of its pre-roll
// ring at exactly the start frame and ending it at the exclusive stop frame (so a heavy stream,
// or a slow write, never holds up a light one); the take's own thread refreshes the manifest
// every half second, sets the stop between two polls of every writer, and hands the closed files
// to the bundle's last step (finalize.h: exports, checksums).
//
// Exactness: a frame belongs to house position house(fit(sequence)); its slot at the stream's
// rate r is round(position * r / R). Frames are written for slots in [ceil(start*r/R),
// ceil(stop*r/R)), so the count never depends on when a command arrived. Audio is cut at the
// device sample that the stream's fit maps to the start (and stop) frame's monotonic time.

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "daemon/bundle/compression.h"
#include "daemon/core/capture.h"
#include "daemon/core/device_log.h"
#include "daemon/core/house_clock.h"
#include "daemon/core/manifest.h"
#include "daemon/core/take.h"
#include "duet/base/file.h"
#include "duet/motion/bvh.h"

namespace duet {

// MCAP chunk compression per stream kind (`compression` in the config). Compression runs on the
// stream's writer thread, never on a capture thread.
struct BundleCompression {
  mcap::Compression color = mcap::Compression::kNone;  // JPEG: already compressed
  mcap::Compression depth = mcap::Compression::kZstd;
  mcap::Compression face = mcap::Compression::kNone;
  mcap::Compression mocap = mcap::Compression::kZstd;
  int zstd_level = 1;
  mcap::Compression For(StreamKind kind) const;
};

struct RecorderParams {
  TakeInfo info;                 // id, slate, number, path, start_frame set
  TakeManifest manifest;         // take-level fields filled by the studio
  HouseClock* house = nullptr;   // borrowed for the recorder's lifetime
  std::vector<CaptureStream*> streams;  // borrowed
  const Clock* clock = nullptr;
  std::shared_ptr<WriteBudget> budget;  // fault injection; null = unlimited
  int64_t reserve_bytes = 8 << 20;      // released on a full disk to close the bundle
  double device_timeout_s = 2.0;        // a stream silent this long past stop ends with a gap
  int export_sample_rate = 48000;
  int64_t start_utc_ns = 0;             // wall time of the start frame: the BWF origination date and time
  BundleCompression compression;
  std::map<std::string, motion::Skeleton> skeletons;  // per actor for export/; absent: the studio skeleton
  // The take's device logs (devicelog/), begun by the studio; finished with the take's data
  // and listed in take.json. Null: no device log.
  std::unique_ptr<DeviceLogTake> device_log;
  // Holds on it (device_log.h): a normal end waits up to kDeviceLogHoldMaxMs for them.
  std::shared_ptr<DeviceLogHolds> log_holds;
  std::function<void(const TakeInfo&)> on_change;  // called from the writer thread
  std::function<void(const LiveMicRecord&)> on_live_mic;  // likewise, at each live-mic switch
};

// The longest a take's end waits for its device log's holds (a phone's stop and its tries).
inline constexpr int kDeviceLogHoldMaxMs = 10'000;

class StreamWriter;
struct TakeTiming;
struct WriterSlot;

// Thread-safe. The destructor aborts a take still recording and joins the writer thread.
class TakeRecorder {
 public:
  // Creates the bundle folder and files and starts the writer thread. RESOURCE_EXHAUSTED when
  // the space reserve cannot be allocated.
  static absl::StatusOr<std::unique_ptr<TakeRecorder>> Start(RecorderParams params);
  ~TakeRecorder();

  // Sets the exclusive stop frame; returns it. OUT_OF_RANGE, naming the earliest stop still
  // possible, when a writer has already written at or past it (`or_earliest`: stop there
  // instead). FAILED_PRECONDITION when an earlier stop is already set; INVALID_ARGUMENT for
  // stop <= start.
  absl::StatusOr<int64_t> SetStop(int64_t stop_frame, bool or_earliest = false, const std::string& reason = "");
  void Abort();
  // Appends to take.json's history from the next manifest written on.
  void AddHistory(CommandRecord entry);
  TakeInfo info() const;
  // Where each device's data began so far (take.json's device_starts); a stream with no frame
  // in the take yet has first_frame -1.
  std::vector<DeviceStartRecord> DeviceStarts() const;
  // Blocks until the take reached a terminal state.
  void Wait();

 private:
  explicit TakeRecorder(RecorderParams params);
  // Every writer's lock, taken between its polls (waiting on the clock until all are free).
  std::vector<std::unique_lock<std::mutex>> PauseWriters() const;
  void Run();
  // A stream writer's thread: polls its ring every 20 ms, flushes every 0.5 s, until the stream
  // is done, fails, or the take ends.
  void Drive(WriterSlot* slot, const TakeTiming& t);
  void SetState(TakeState s, const std::string& failure = "");
  TakeManifest Snapshot(TakeState state) const;
  // Without `wait`, nullopt when a writer is busy (holds its slot) rather than waiting for it.
  std::optional<TakeManifest> SnapshotIf(TakeState state, bool wait) const;
  std::optional<std::vector<DeviceStartRecord>> DeviceStartsIf(bool wait) const;
  void Fail(const absl::Status& status);
  // Ends the device log (when there is one) and keeps what it wrote for take.json.
  void FinishDeviceLog();
  // Closes every writer's files, then the bundle's last step (finalize.h).
  absl::Status Finalize();
  TakeTiming Timing() const;

  RecorderParams params_;
  const MonoNs started_ns_;          // house-clock events from here on go into take.json
  const int64_t outliers_at_start_;
  // The house fit as the start frame's reading left it, once it came (the take's thread notes it).
  void NoteHouseAtStart();
  mutable std::mutex fit_mu_;
  std::optional<FitSnapshot> house_at_start_ ABSL_GUARDED_BY(fit_mu_);
  std::vector<std::unique_ptr<WriterSlot>> slots_;
  std::string reserve_path_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  TakeInfo info_ ABSL_GUARDED_BY(mu_);
  std::vector<DeviceLogRecord> device_logs_ ABSL_GUARDED_BY(mu_);
  std::vector<CommandRecord> history_ ABSL_GUARDED_BY(mu_);  // after params_.manifest's
  bool abort_ ABSL_GUARDED_BY(mu_) = false;
  bool stop_writers_ ABSL_GUARDED_BY(mu_) = false;  // the take's thread ends the writers' loops
  bool writer_event_ ABSL_GUARDED_BY(mu_) = false;  // a writer finished or failed
  size_t writers_running_ ABSL_GUARDED_BY(mu_) = 0;  // writer threads not yet returned
  std::atomic<int64_t> stop_frame_{-1};  // mirrors info_.stop_frame for the writers, lock-free
  std::thread thread_;
};

// Groups streams' start records (paired with their device id, in order) by device: each
// stream's late_frames and timecode filled, and the device's first frame the latest of its
// streams' (-1 while one of them has none).
std::vector<DeviceStartRecord> GroupDeviceStarts(int64_t start_frame, const FrameRate& house,
                                                 std::vector<std::pair<std::string, StreamStartRecord>> streams);

}  // namespace duet
