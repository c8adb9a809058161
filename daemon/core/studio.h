#pragma once
// The studio core: owns the devices, the capture streams, the house clock and the take state
// machine. Every command returns absl::Status; the service layer only translates.

#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "daemon/core/capture.h"
#include "daemon/core/device_log.h"
#include "daemon/core/device_status.h"
#include "daemon/core/disk_guard.h"
#include "daemon/core/events.h"
#include "daemon/core/house_clock.h"
#include "daemon/core/monitor.h"
#include "daemon/core/offload.h"
#include "daemon/core/readiness.h"
#include "daemon/core/recorder.h"
#include "daemon/core/request_log.h"
#include "daemon/core/take.h"
#include "daemon/core/take_list.h"
#include "daemon/core/take_times.h"
#include "daemon/core/verify.h"
#include "daemon/shoot/catalog.h"
#include "daemon/shoot/coverage.h"
#include "duet/base/clock.h"
#include "duet/drivers/device.h"
#include "duet/motion/bvh.h"

namespace duet {

struct StudioOptions {
  std::string root;                  // bundles go to <root>/<session-date>/<slate>_<take>/
  FrameRate house_rate;
  double preroll_s = 3.0;            // every stream keeps this much history
  double fit_window_s = 30.0;        // clock fits use this much history
  double device_timeout_s = 2.0;     // silent this long: the device is reported lost
  int default_lead_ms = 500;
  double max_take_s = kDefaultMaxTakeS;  // a take stops by itself this long after its start
  int64_t reserve_bytes = 8 << 20;   // per take, released on a full disk
  int64_t write_budget_bytes = -1;   // fault injection: bytes until ENOSPC (-1: off)
  double write_rate_bytes_s = 0;     // fault injection: a disk this slow (0: off)
  int64_t write_latency_ns = 0;      // fault injection: each write takes this long (0: off)
  BundleCompression compression;     // MCAP chunk codecs per stream kind
  DeviceLogOptions device_log;       // what devices read at their seams (`device_log`)
  std::vector<std::string> actors;
  // Per actor, the skeleton export/<actor>.bvh is written on (hierarchy, offsets, channels;
  // joint names are the mocap objects' after "<actor>_"). Absent: the studio skeleton.
  std::map<std::string, motion::Skeleton> skeletons;
  // Fault injection (`fault_kill_before_catalog`): the daemon SIGKILLs itself right after a
  // take.json reaches this state ("armed", "complete", ...), before the catalog hears of it.
  std::string kill_before_catalog;
  // The disk guard (disk_guard.h): the room kept free on the take root's filesystem, and the
  // shortest take a start must have room for when its shot plans no length.
  int64_t disk_reserve_bytes = int64_t{1} << 30;
  double min_take_s = 60;
  bool disk_guard = true;  // `disk.guard`: off only to exercise a disk that fills (tests)
  // How a take's folder is named (`take_name`, take.h).
  TakeNameTemplate take_name = TakeNameTemplate::Default();
  // Copies of finished takes on other disks (`offload`, offload.h); no targets: none. Retention
  // frees local copies verified on every target while the root's free space is under
  // `offload_free_below_bytes` (0: never).
  OffloadOptions offload;
  int64_t offload_free_below_bytes = 0;
};

struct StudioSnapshot {
  std::optional<Timecode> now;
  LockState lock = LockState::kNoSignal;
  double house_drift_ppm = 0;
  std::vector<DeviceStatus> devices;
  std::string disk_path;
  uint64_t disk_free_bytes = 0, disk_total_bytes = 0;
  DiskForecast disk;  // the disk guard's forecast
  std::optional<TakeInfo> current_take;
  std::optional<TakeInfo> last_ended_take;  // the most recent take that completed, failed or aborted
};

struct ArmRequest {
  std::string slate;
  int take_number = 0;  // 0: next free
  bool overwrite = false;
  std::map<std::string, std::string> scenario;
  std::string notes;
  // Log what the devices read (devicelog/) for this take, also when the config's `device_log` is
  // off: logging starts at the arm, so the log's pre-roll reaches back to it only.
  bool device_log = false;
  std::string request_id;  // a repeat with the same id answers what the first did (request_log.h)
  std::string who;         // the caller, for take.json's history ("": "local")
  // A take of a shot of the shot list: the slate (when not given) is the shot's id, and every
  // scenario key of the shot is recorded (a key given in `scenario` wins). `next_shot`: the
  // shot `NextShot` names.
  std::string shot;
  bool next_shot = false;
  double planned_s = 0;  // filled from the shot
};

// A shot of the list with what the catalog holds of it.
struct ShotStatus {
  Shot shot;
  int64_t captured = 0;  // takes complete (or recovered)
  int64_t good = 0;      // takes marked good
  bool open() const { return good == 0; }
};

// A shoot day (the takes under `<root>/<date>/`) as `session wrap` leaves it: `session.json`.
struct SessionTake {
  std::string id, state, select;
  std::string manifest_sha256;  // of its take.json as it was at the wrap
};
struct SessionInfo {
  std::string date;  // "2026-12-24"
  bool wrapped = false;
  std::string path;  // <root>/<date>/session.json
  std::vector<SessionTake> takes;
  std::vector<CommandRecord> history;  // every wrap and reopen
};

// `take mark`: the operator's select of a finished take, and an optional note.
struct MarkRequest {
  std::string id;
  std::string select;  // "good", "ng" or "hold"
  std::optional<std::string> note;  // replaces the take's notes when given
  std::string who;
};

struct StartRequest {
  std::optional<std::string> at_label;  // timecode label at house rate; absent: after the lead
  int lead_ms = 0;                      // 0: the studio's default lead
  // Wait until every device is ready (readiness.h), then start on the next frame after the lead
  // (or at `at_label`); DEADLINE_EXCEEDED naming what is not ready after `ready_timeout_ms`
  // (0: kDefaultReadyTimeoutMs), ABORTED when the take is aborted meanwhile.
  bool when_ready = false;
  int ready_timeout_ms = 0;
  // Answer once each device's first frame in the take is known (TakeInfo::device_starts), or
  // the device timeout plus a second after the start frame has passed. Not for a start more than
  // kMaxFirstFrameWaitS ahead: that reply comes at once, without them.
  bool wait_first_frames = false;
  std::string request_id;
  std::string who;
};

struct StopRequest {
  std::optional<std::string> at_label;  // timecode label at house rate
  std::optional<double> after_seconds;
  std::optional<int64_t> after_frames;  // house frames after the start frame
  // none of them: now (take_times.h has the rule)
  std::string request_id;
  std::string who;
  std::string reason;  // why duetd stops it by itself (take.json's stop_reason: "low_disk")
};

inline constexpr int kDefaultReadyTimeoutMs = 60'000;

// The shoot day (local date, "2026-12-24") a take armed now goes under: its folder's parent.
std::string SessionDate(const Clock* clock, int64_t utc_minus_mono_ns);
inline constexpr int kMaxFirstFrameWaitS = 10;

// Thread-safe.
class Studio {
 public:
  Studio(StudioOptions options, const Clock* clock);
  ~Studio();

  void SetTimecodeDevice(std::unique_ptr<TimecodeDevice> device);
  // Devices start in the order they were added.
  void AddDevice(std::unique_ptr<Device> device);
  // Started after the capture devices, stopped before them.
  void AddHouseFollower(std::unique_ptr<HouseFollower> follower);

  // Recovers unfinished takes under the root, then starts every device.
  absl::Status Start();
  // Finishes the current take (stop now, finalize) or aborts an armed one, then stops devices.
  void Shutdown();

  // The armed take; its `not_ready` lists the devices not ready to record at that moment.
  absl::StatusOr<TakeInfo> Arm(const ArmRequest& request);
  absl::StatusOr<TakeInfo> StartTake(const StartRequest& request);
  absl::StatusOr<TakeInfo> StartTake(const std::optional<std::string>& at_label, int lead_ms);
  absl::StatusOr<TakeInfo> StopTake(const StopRequest& request);
  absl::StatusOr<TakeInfo> AbortTake(const std::string& who = "");

  // Every device's readiness to record now, and that of the registered checks.
  std::vector<DeviceReadiness> Readiness() const;
  // A readiness condition of a control peer (the Vicon trigger); removed by id.
  void AddReadinessCheck(ReadinessCheck check);
  void RemoveReadinessCheck(const std::string& id);

  StudioSnapshot Snapshot() const;
  // Every take under the root, oldest first (by its start, else its arm; then by id). A folder
  // whose take.json names another id than its place under the root (a copy, a second folder with
  // the same id) is not listed: it goes to `problems`, when given.
  std::vector<TakeInfo> ListTakes(std::vector<TakeFolderProblem>* problems = nullptr) const;
  // One page of that list: at most `page_size` takes (0: all) after `after` (a previous page's
  // `*next`, "" for the first); `*next` is "" on the last page. INVALID_ARGUMENT for a token that
  // is not one.
  absl::StatusOr<std::vector<TakeInfo>> ListTakesPage(size_t page_size, const std::string& after, std::string* next,
                                                      std::vector<TakeFolderProblem>* problems = nullptr) const;
  // The same with the catalog's filters (daemon/shoot/catalog.h): FAILED_PRECONDITION for a
  // filter while the catalog is unavailable. Problems are looked for on the first page only.
  absl::StatusOr<std::vector<TakeInfo>> QueryTakes(const TakeQuery& query, std::string* next,
                                                   std::vector<TakeFolderProblem>* problems = nullptr) const;
  absl::StatusOr<std::pair<TakeInfo, std::string>> GetTake(const std::string& id) const;

  // The shoot (studio_shoot.cc). Each needs the catalog: FAILED_PRECONDITION while it is
  // unavailable (why is in the log and in CatalogProblem()).
  // Imports a shot list (CSV or JSON, shot_list.h): all of it or, with one bad row, nothing.
  absl::StatusOr<size_t> ImportShots(const std::string& text, const std::string& name, const std::string& who);
  // Every shot in list order; `open_only`: those with no take marked good yet.
  absl::StatusOr<std::vector<ShotStatus>> Shots(bool open_only) const;
  // A shot and its takes (oldest first); NOT_FOUND for an id not in the list.
  absl::StatusOr<std::pair<ShotStatus, std::vector<TakeInfo>>> GetShot(const std::string& id) const;
  // The first shot in list order with no take captured, else the first with none marked good;
  // NOT_FOUND when every shot has a good take (or there is no list).
  absl::StatusOr<ShotStatus> NextShot() const;
  // Marks a take that has ended (`take mark`): its take.json's select and history, then the
  // catalog.
  absl::StatusOr<TakeInfo> MarkTake(const MarkRequest& request);
  // The relationship x emotion matrix of the shot list with the takes captured and marked good.
  absl::StatusOr<Coverage> ShotCoverage() const;
  // Rebuilds the catalog's takes from the folders (`duetd --reindex` does it without a studio).
  absl::StatusOr<ReindexReport> Reindex(std::vector<TakeFolderProblem>* problems = nullptr);
  // Why the catalog is unavailable, "" when it is open.
  std::string CatalogProblem() const;

  // Wraps the shoot day `date` ("" for today; studio_session.cc): no arm, overwrite or mark in
  // it after, until reopened; `<root>/<date>/session.json` lists every take with its select and
  // its take.json's SHA-256. FAILED_PRECONDITION while a take of that day is armed, recording or
  // finishing, or when it is wrapped already.
  absl::StatusOr<SessionInfo> WrapSession(const std::string& date, const std::string& who);
  // Lifts the wrap (the service asks the admin role for it). FAILED_PRECONDITION when not wrapped.
  absl::StatusOr<SessionInfo> ReopenSession(const std::string& date, const std::string& who);
  // The day's session.json, wrapped or not (a day never wrapped: wrapped false, no takes listed).
  absl::StatusOr<SessionInfo> Session(const std::string& date) const;

  // The disk guard (studio_disk.cc): the take root's filesystem against what the studio writes
  // a second (the last complete take's bytes over its length, else the streams' formats).
  DiskForecast Disk() const;
  // A take whose local copy retention freed (released.json) is checked on its first target that
  // answers.
  absl::StatusOr<VerifyReport> Verify(const std::string& id_or_path) const;

  // Offload (studio_offload.cc): copies the finished take `id` to every target now (a copy
  // already there is checked by sizes and times; `check`: read again whole against its record).
  // FAILED_PRECONDITION without targets or for a take that is not complete or recovered.
  absl::StatusOr<TakeInfo> OffloadTake(const std::string& id, bool check);
  // Queues the take again after a change to its folder (a preview written); no-op without targets.
  void QueueOffload(const std::string& id);
  // Keeps the recording take `take_id`'s device log open until the handle goes (device_log.h);
  // null when that take is not recording or logs nothing.
  std::shared_ptr<void> HoldDeviceLog(const std::string& take_id);
  // Blocks until house timecode is locked; UNAVAILABLE after `timeout_ms`.
  absl::Status WaitForLock(int timeout_ms) const;
  // Blocks until the take `id` reached a terminal state or `timeout_ms` passed.
  absl::StatusOr<TakeInfo> WaitForTake(const std::string& id, int timeout_ms) const;

  EventBus& events() { return events_; }
  // The capture devices, in start order (for services that drive a device's own protocol, such as
  // a phone's recording commands). Borrowed for the studio's lifetime.
  std::vector<Device*> devices() const;
  const HouseClock& house() const { return house_; }
  const Clock* clock() const { return clock_; }
  // Live meters and timecode for watchers (daemon/core/monitor.h); null before Start(). It lives
  // as long as the studio (servers watching it go first).
  LiveMonitor* monitor() { return monitor_.get(); }
  // Where backends log what they read at their seams (give it to BackendContext::log); lives as
  // long as the studio.
  DeviceLogHub* device_log() { return device_log_.get(); }

 private:
  struct DeviceSlot {
    std::unique_ptr<Device> device;
    std::vector<std::unique_ptr<CaptureStream>> streams;
  };
  absl::StatusOr<std::string> ResolveTakeDir(const std::string& id) const;
  // The one judgement of a device's health (lost, degraded, ok) that status, readiness and the
  // health events share.
  DeviceStatus DeviceStatusOf(const DeviceSlot& slot, MonoNs now) const;
  absl::StatusOr<TakeInfo> ArmNow(const ArmRequest& request);
  // The arm with its shot's slate and scenario filled in (studio_shoot.cc).
  absl::StatusOr<ArmRequest> WithShot(const ArmRequest& request) const;
  // Opens (repairing) the catalog at start and registers it for every take.json written under
  // the root; a catalog that cannot open is logged and left off, the takes listed by scan.
  void OpenCatalog();
  // The catalog, or FAILED_PRECONDITION saying why there is none.
  absl::StatusOr<Catalog*> RequireCatalog() const;
  // FAILED_PRECONDITION when the session `date` is wrapped: `what` ("arm", "mark") is refused.
  absl::Status CheckNotWrapped(const std::string& date, const std::string& what) const;
  // The disk guard: OK when the armed take (its planned length, else min_take_s) fits.
  absl::Status CheckDiskFor(const TakeInfo& take) const;
  // A "disk" readiness entry when a take of min_take_s (or the armed one) would not fit.
  std::optional<DeviceReadiness> DiskReadiness() const;
  // While recording (the watchdog): warns at 10 and 2 minutes left, stops the take cleanly
  // kLowDiskStopS before the reserve (stop_reason low_disk).
  void GuardDisk();
  std::string disk_warned_take_;  // the take the warnings below are for (watchdog thread only)
  int disk_warned_ = 0;           // how many of kLowDiskWarnS were sent
  // Live takes (armed, recording, finishing) by folder, as the commands see them now.
  std::map<std::string, TakeInfo> LiveTakes() const;
  absl::StatusOr<TakeInfo> StartNow(const StartRequest& request);
  // Starts the armed take (`expected_id`, when not empty, must be the one armed).
  absl::StatusOr<TakeInfo> StartArmed(const std::optional<std::string>& at_label, int lead_ms,
                                      const std::string& expected_id, const std::string& who);
  // A history entry (take.json) for a command accepted now.
  CommandRecord Accepted(const std::string& who, const std::string& command, const std::string& detail) const;
  // Until every device is ready, the armed take `id` is gone, or the timeout.
  absl::Status WaitUntilReady(const std::string& id, int timeout_ms);
  std::vector<DeviceStartRecord> WaitForDeviceStarts(const TakeInfo& take);
  // Called with `lock` (on mu_) held; gives it up while the recorder sets the stop.
  absl::StatusOr<TakeInfo> StopLocked(const StopRequest& request, std::unique_lock<std::mutex>& lock);
  TakeTimeLimits Limits() const;
  // The recording take without a stop that reaches the longest take within a second: stopped there.
  void StopAtLongestTake();
  // Sleeps on the studio's clock until `deadline` or shutdown; false once shutting down.
  bool Pause(MonoNs deadline);
  std::shared_ptr<TakeRecorder> FindRecorder(const std::string& id) const;
  // The armed take is gone without starting: its device log is not wanted any more.
  void DropArmedLogLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  void Watchdog();
  // Offload (studio_offload.cc).
  // INVALID_ARGUMENT for a target that overlaps the root.
  absl::Status StartOffload();
  void OffloadChanged(const std::string& id, const OffloadStatus& status);
  // The take's offload statuses: the copier's of this run, else the catalog's `rows` (may be null).
  void FillOffload(TakeInfo* info, const std::vector<CatalogOffload>* rows) const;
  // Retention: frees local copies (oldest first, verified everywhere) while space is short.
  void FreeSpace();
  // Checks every target's copy whole, then leaves only take.json and released.json in `dir`.
  absl::Status ReleaseTake(const std::string& id, const std::string& dir);
  void PublishTake(const TakeInfo& info);
  void ReapFinished() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  std::optional<TakeInfo> CurrentLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // FAILED_PRECONDITION for a start with nothing armed: what the current take is doing, if any.
  absl::Status NotArmedLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const StudioOptions options_;
  const Clock* clock_;
  HouseClock house_;
  // Before the devices, whose seams point into it: destroyed after them.
  std::unique_ptr<DeviceLogHub> device_log_;
  EventBus events_;
  std::unique_ptr<TimecodeDevice> timecode_;
  std::vector<std::unique_ptr<HouseFollower>> followers_;
  std::vector<DeviceSlot> devices_;
  std::shared_ptr<DeviceLogHolds> log_holds_;  // the recording take's, when it logs
  absl::Status setup_error_;  // a stream name given twice by AddDevice; Start() returns it
  std::shared_ptr<WriteBudget> budget_;
  std::unique_ptr<LiveMonitor> monitor_;

  // Serializes the commands that change the take (arm, start, stop, abort, shutdown's finish)
  // and is held across their file I/O, which mu_ never is: a slow disk holds up the next
  // command, not status, the watchdog or the monitor. Taken before mu_.
  std::mutex command_mu_;
  mutable std::mutex mu_;
  std::optional<TakeInfo> armed_ ABSL_GUARDED_BY(mu_);
  bool armed_log_ ABSL_GUARDED_BY(mu_) = false;       // the armed take gets a device log
  bool armed_retained_ ABSL_GUARDED_BY(mu_) = false;  // and holds a DeviceLogHub::Retain() for it
  // Shared so that a command can read a take's progress without holding mu_.
  std::shared_ptr<TakeRecorder> recorder_ ABSL_GUARDED_BY(mu_);        // recording/stopping
  std::vector<std::shared_ptr<TakeRecorder>> finishing_ ABSL_GUARDED_BY(mu_);
  RequestLog requests_;

  // The take catalog (daemon/shoot/catalog.h); null when it could not be opened.
  std::unique_ptr<Catalog> catalog_;
  std::string catalog_problem_;
  std::shared_ptr<void> catalog_listener_;  // released before catalog_
  std::unique_ptr<Offloader> offloader_;    // null without targets; stopped before the catalog
  std::shared_ptr<void> offload_listener_;  // released before offloader_

  mutable std::mutex checks_mu_;
  std::vector<ReadinessCheck> checks_ ABSL_GUARDED_BY(checks_mu_);

  // Waits of commands (a start waiting for its devices); woken by aborts and shutdown.
  std::mutex pause_mu_;
  std::condition_variable pause_cv_;
  bool closing_ ABSL_GUARDED_BY(pause_mu_) = false;

  mutable std::mutex last_mu_;
  std::optional<TakeInfo> last_ended_ ABSL_GUARDED_BY(last_mu_);

  std::mutex watchdog_mu_;
  std::condition_variable watchdog_cv_;
  bool stopping_ = false;
  std::thread watchdog_;
  bool started_ = false;
};

}  // namespace duet
