#pragma once
// Device logs, the core's side: every seam's records (duet/drivers/device_log.h) kept in a rolling
// pre-roll like the streams' rings, and written while a take records into
// <take>/devicelog/<device>.mcap, one channel per seam (docs/bundle-format.md). Capture threads
// only queue; one writer thread per take log does the MCAP work, off the capture path.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "daemon/bundle/compression.h"
#include "daemon/core/manifest.h"
#include "duet/base/clock.h"
#include "duet/drivers/device_log.h"

namespace duet {

struct DeviceLogOptions {
  bool always = false;               // `device_log: true`: log from start-up, every take gets one
  double preroll_s = 3.0;            // records kept from before a take's pre-roll
  int64_t max_preroll_bytes = 512 << 20;  // the rolling window's cap; older records go first
  int64_t max_queue_bytes = 256 << 20;    // per take log: records waiting for its writer
  mcap::Compression compression = mcap::Compression::kZstd;
  int zstd_level = 1;
  // The config the studio was built from (JSON), written beside each take's logs as
  // devicelog/config.json, so that a replay builds the same studio. Empty: none written.
  std::string config_json;
};

struct DeviceLogStats {
  uint64_t records = 0;        // every record seams handed in while logging
  uint64_t preroll_evicted = 0;  // pushed out of the rolling window by its byte cap (not age)
  int64_t preroll_bytes = 0;
  int takes_open = 0;
};

class DeviceLogHub;

// What talks to a take's devices outside its recorder (the phones' record and stop commands)
// holds the take's device log open until its exchange is in the log: the recorder waits for the
// holds (bounded) before it finishes the log. Thread-safe.
class DeviceLogHolds : public std::enable_shared_from_this<DeviceLogHolds> {
 public:
  explicit DeviceLogHolds(const Clock* clock) : clock_(clock) {}
  // Held until the handle (and every copy of it) is gone.
  std::shared_ptr<void> Acquire();
  // Waits on the clock until no hold is left (true) or `deadline` (false).
  bool WaitReleased(MonoNs deadline);

 private:
  const Clock* const clock_;
  std::mutex mu_;
  std::condition_variable cv_;
  int held_ ABSL_GUARDED_BY(mu_) = 0;
};

// One take's device logs, from BeginTake() until Finish() or destruction (which closes what was
// written, as a take that is aborted keeps its logs). Thread-safe.
class DeviceLogTake {
 public:
  ~DeviceLogTake();
  DeviceLogTake(const DeviceLogTake&) = delete;
  DeviceLogTake& operator=(const DeviceLogTake&) = delete;

  // Writes every record up to `until_ns` (monotonic), closes the files and says in `out` what
  // they hold. A write error ends that device's file where it failed (what it held before stays
  // readable); the first error is returned once every file was closed, `out` filled all the same.
  absl::Status Finish(MonoNs until_ns, std::vector<DeviceLogRecord>* out);
  const std::string& dir() const { return dir_; }

 private:
  friend class DeviceLogHub;
  struct Item;
  struct File;
  DeviceLogTake(DeviceLogHub* hub, std::string dir, MonoNs from_ns, int64_t utc_offset_ns, bool release);
  void Push(std::shared_ptr<const Item> item);
  void Run();
  absl::Status WriteItem(const Item& item);
  absl::Status CloseAll();

  DeviceLogHub* const hub_;
  const std::string dir_;          // <take>/devicelog
  const MonoNs from_ns_;
  const int64_t utc_offset_ns_;    // UTC ns = monotonic ns + this, when the log began
  const bool release_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<const Item>> queue_ ABSL_GUARDED_BY(mu_);
  int64_t queued_bytes_ ABSL_GUARDED_BY(mu_) = 0;
  std::map<uint32_t, uint64_t> dropped_ ABSL_GUARDED_BY(mu_);  // by seam index: no room in the queue
  MonoNs until_ns_ ABSL_GUARDED_BY(mu_) = INT64_MAX;
  bool finishing_ ABSL_GUARDED_BY(mu_) = false;
  bool done_ ABSL_GUARDED_BY(mu_) = false;
  // The writer thread's own.
  std::map<std::string, std::unique_ptr<File>> files_;
  absl::Status error_;
  std::thread thread_;
  bool finished_ = false;
};

// Thread-safe. Seams are created while backends are built and live as long as the hub.
class DeviceLogHub final : public DeviceLogSink {
 public:
  DeviceLogHub(const Clock* clock, DeviceLogOptions options);
  ~DeviceLogHub() override;

  SeamLog* Seam(const std::string& device_id, const std::string& seam, const std::string& schema) override;

  // Logging on (`take arm --device-log` with the config's `device_log` off): from now until the
  // matching Release(). While off, seams record nothing.
  void Retain();
  void Release();
  bool logging() const { return logging_.load(std::memory_order_relaxed); }

  // Starts a take's logs in `<take_dir>/devicelog/`: the records still held from `from_ns` on,
  // then every new one until Finish(). `release`: the take hands back one Retain() when it
  // finishes (on an error here the caller still holds it).
  absl::StatusOr<std::unique_ptr<DeviceLogTake>> BeginTake(const std::string& take_dir, MonoNs from_ns,
                                                           bool release = false);

  DeviceLogStats stats() const;
  // Wall time minus the clock's monotonic time, read once when the hub was made: the offset the
  // logs record and every wall-clock field of the studio's takes uses, so a replay on a virtual
  // clock carrying it dates its takes as the original did.
  int64_t utc_minus_mono_ns() const { return utc_minus_mono_ns_; }
  const DeviceLogOptions& options() const { return options_; }

 private:
  friend class DeviceLogTake;
  class HubSeam;
  struct SeamInfo {
    std::string device, seam, schema;
    uint64_t count = 0;  // records so far: each record's MCAP sequence
  };
  void Push(uint32_t seam, SeamRecord record);
  void Detach(DeviceLogTake* take);
  SeamInfo seam_info(uint32_t index) const;
  void UpdateLogging() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const Clock* clock_;
  const int64_t utc_minus_mono_ns_;
  const DeviceLogOptions options_;
  std::atomic<bool> logging_{false};
  mutable std::mutex mu_;
  std::vector<std::unique_ptr<HubSeam>> seam_logs_ ABSL_GUARDED_BY(mu_);
  std::vector<SeamInfo> seams_ ABSL_GUARDED_BY(mu_);
  std::map<std::tuple<std::string, std::string>, uint32_t> by_name_ ABSL_GUARDED_BY(mu_);
  std::deque<std::shared_ptr<const DeviceLogTake::Item>> preroll_ ABSL_GUARDED_BY(mu_);
  int retained_ ABSL_GUARDED_BY(mu_) = 0;
  std::vector<DeviceLogTake*> takes_ ABSL_GUARDED_BY(mu_);
  DeviceLogStats stats_ ABSL_GUARDED_BY(mu_);
};

}  // namespace duet
