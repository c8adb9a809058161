#include "daemon/core/studio.h"

#include <sys/statvfs.h>

#include <cmath>
#include <ctime>
#include <filesystem>
#include <regex>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "daemon/core/health.h"
#include "absl/strings/str_format.h"
#include "daemon/core/paths.h"
#include "daemon/core/recovery.h"
#include "duet/base/status_macros.h"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;

namespace {

std::string SessionDate(const Clock* clock, int64_t utc_minus_mono_ns) {
  const std::time_t t = static_cast<std::time_t>((clock->Now() + utc_minus_mono_ns) / kNsPerSecond);
  std::tm tm{};
  localtime_r(&t, &tm);
  return absl::StrFormat("%04d-%02d-%02d", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
}

TakeInfo InfoFromManifest(const TakeManifest& m, const std::string& dir) {
  TakeInfo t;
  t.id = m.id;
  t.slate = m.slate;
  t.take_number = m.take_number;
  t.state = TakeStateFromName(m.state).value_or(TakeState::kFailed);
  if (m.start_frame >= 0) t.start_frame = m.start_frame;
  if (m.stop_frame >= 0) t.stop_frame = m.stop_frame;
  t.path = dir;
  t.failure = m.failure;
  t.scenario = m.scenario;
  t.notes = m.notes;
  t.device_starts = m.device_starts;
  return t;
}

// The house clock keeps twice the streams' fit window (one house point a frame, not a period).
HouseClockOptions HouseOptions(const StudioOptions& o) {
  HouseClockOptions h;
  h.window_s = 2 * o.fit_window_s;
  return h;
}

}  // namespace

Studio::Studio(StudioOptions options, const Clock* clock)
    : options_(std::move(options)), clock_(clock), house_(options_.house_rate, clock, HouseOptions(options_)),
      device_log_(std::make_unique<DeviceLogHub>(clock, options_.device_log)) {
  if (options_.write_budget_bytes >= 0 || options_.write_rate_bytes_s > 0 || options_.write_latency_ns > 0) {
    budget_ = std::make_shared<WriteBudget>(options_.write_budget_bytes, options_.write_rate_bytes_s,
                                            options_.write_latency_ns, clock_);
  }
}

Studio::~Studio() { Shutdown(); }

void Studio::SetTimecodeDevice(std::unique_ptr<TimecodeDevice> device) {
  house_.SetTimestampKind(device->info().timestamps);
  timecode_ = std::move(device);
}

void Studio::AddDevice(std::unique_ptr<Device> device) {
  DeviceSlot slot;
  for (const StreamDescriptor& d : device->info().streams) {
    for (const DeviceSlot& other : devices_) {
      for (const auto& s : other.streams) {
        if (s->descriptor().name == d.name && setup_error_.ok()) {
          setup_error_ = absl::InvalidArgumentError(absl::StrCat("stream ", d.name, " of ", device->info().id,
                                                                 " is also a stream of ", other.device->info().id));
        }
      }
    }
    slot.streams.push_back(std::make_unique<CaptureStream>(
        d, options_.preroll_s, options_.fit_window_s, clock_,
        [this](const std::string& dev, const std::string& stream, const std::string& detail, bool lost) {
          StudioEvent e;
          e.type = StudioEvent::Type::kDeviceFault;
          e.monotonic_ns = clock_->Now();
          e.device_id = dev;
          e.detail = absl::StrCat(stream, ": ", detail);
          e.lost = lost;
          e.health = lost ? StudioEvent::Health::kLost : StudioEvent::Health::kOk;
          events_.Publish(e);
        }));
  }
  slot.device = std::move(device);
  devices_.push_back(std::move(slot));
}

absl::Status Studio::Start() {
  std::error_code ec;
  fs::create_directories(options_.root, ec);
  if (ec) return FileError(ec.value(), "mkdir", options_.root);
  for (const std::string& dir : FindUnfinishedTakes(options_.root)) {
    auto notes = RecoverTake(dir);
    if (!notes.ok()) {
      spdlog::error("recovery of {} failed: {}", dir, std::string(notes.status().message()));
      continue;
    }
    spdlog::warn("recovered unfinished take {}", dir);
    for (const std::string& n : *notes) spdlog::warn("  {}", n);
  }
  DUET_RETURN_IF_ERROR(setup_error_);
  if (timecode_ != nullptr) DUET_RETURN_IF_ERROR(timecode_->Start(&house_));
  for (DeviceSlot& slot : devices_) {
    StreamOutputs outs;
    for (auto& s : slot.streams) outs.Bind(s->descriptor().name, s.get());
    if (absl::Status s = slot.device->Start(outs); !s.ok()) {
      return absl::Status(s.code(), absl::StrCat(slot.device->info().id, ": ", s.message()));
    }
  }
  for (auto& f : followers_) {
    if (absl::Status s = f->Start(&house_); !s.ok()) {
      return absl::Status(s.code(), absl::StrCat(f->id(), ": ", s.message()));
    }
  }
  std::vector<CaptureStream*> streams;
  for (DeviceSlot& slot : devices_) {
    for (auto& s : slot.streams) streams.push_back(s.get());
  }
  monitor_ = std::make_unique<LiveMonitor>(std::move(streams), &house_, timecode_.get(), clock_);
  started_ = true;
  watchdog_ = StartClockThread(clock_, [this] { Watchdog(); });
  return absl::OkStatus();
}

void Studio::AddHouseFollower(std::unique_ptr<HouseFollower> follower) { followers_.push_back(std::move(follower)); }

void Studio::Shutdown() {
  if (!started_) return;
  {
    std::lock_guard<std::mutex> lock(pause_mu_);
    closing_ = true;
  }
  clock_->NotifyAll(pause_cv_);
  // Finish what is recording: stop at the next frame, finalize, wait.
  std::shared_ptr<TakeRecorder> active;
  {
    std::lock_guard<std::mutex> command(command_mu_);
    std::optional<TakeInfo> armed;
    {
      std::lock_guard<std::mutex> lock(mu_);
      armed = armed_;
      armed_.reset();
      if (armed) DropArmedLogLocked();
      active = recorder_;
    }
    if (armed) {
      if (auto m = ReadManifest(armed->path); m.ok()) {
        m->state = "aborted";
        (void)WriteManifest(armed->path, *m);
      }
    }
  }
  if (active != nullptr) {
    // Stop now, also when the scheduled stop lies further ahead; a take whose start has not come
    // yet is aborted.
    const auto now_frame = house_.FrameAt(clock_->Now());
    if (active->info().start_frame && now_frame && static_cast<double>(*active->info().start_frame) > *now_frame) {
      (void)AbortTake();
    } else {
      (void)StopTake(StopRequest{});
    }
    active->Wait();
  }
  std::vector<std::shared_ptr<TakeRecorder>> finishing;
  {
    std::lock_guard<std::mutex> lock(mu_);
    finishing.swap(finishing_);
    if (recorder_ != nullptr) finishing.push_back(std::move(recorder_));
  }
  for (auto& r : finishing) r->Wait();
  {
    std::lock_guard<std::mutex> lock(watchdog_mu_);
    stopping_ = true;
  }
  clock_->NotifyAll(watchdog_cv_);
  if (watchdog_.joinable()) watchdog_.join();
  for (auto& f : followers_) f->Stop();
  for (auto it = devices_.rbegin(); it != devices_.rend(); ++it) it->device->Stop();
  if (timecode_ != nullptr) timecode_->Stop();
  events_.CloseAll();
  started_ = false;
  {
    std::lock_guard<std::mutex> lock(pause_mu_);
    closing_ = false;
  }
}

void Studio::Watchdog() {
  struct HealthSeen {
    std::optional<StudioEvent::Health> reported;  // nothing before the device's first data
    StudioEvent::Health pending = StudioEvent::Health::kOk;
    MonoNs since = 0;
  };
  std::map<std::string, HealthSeen> health;
  uint64_t timecode_cursor = 0;
  std::unique_lock<std::mutex> lock(watchdog_mu_);
  while (!stopping_) {
    clock_->WaitUntil(lock, watchdog_cv_, clock_->Now() + 250 * kNsPerMs);
    const MonoNs now = clock_->Now();
    {
      // A jump of the generator waits until no take records on the current line.
      std::lock_guard<std::mutex> take_lock(mu_);
      const bool recording = recorder_ != nullptr && (recorder_->info().state == TakeState::kRecording ||
                                                      recorder_->info().state == TakeState::kStopping);
      house_.SetHold(recording);
    }
    lock.unlock();  // the stop takes the command lock, which Shutdown may hold while it waits for us
    StopAtLongestTake();
    lock.lock();
    if (stopping_) break;
    for (const HouseClockEvent& he : house_.Poll(&timecode_cursor)) {
      StudioEvent e;
      e.type = StudioEvent::Type::kTimecode;
      e.monotonic_ns = he.monotonic_ns;
      e.device_id = timecode_ != nullptr ? timecode_->info().id : "house-tc";
      e.timecode_type = HouseClockEventName(he.type);
      e.house_frame = he.house_frame;
      e.detail = he.detail;
      e.lost = he.type == HouseClockEvent::Type::kFreeRunning || he.type == HouseClockEvent::Type::kNoSignal;
      if (e.lost) {
        spdlog::warn("house timecode: {}", he.detail);
      } else {
        spdlog::info("house timecode: {}", he.detail);
      }
      events_.Publish(e);
    }
    // Each device's health as status shows it (DeviceStatusOf), published when it changes: lost
    // at once, degraded and back to ok once it has held for a second (jitter near its bound
    // would flap).
    for (const DeviceSlot& slot : devices_) {
      const DeviceStatus ds = DeviceStatusOf(slot, now);
      const StudioEvent::Health h = ds.lost       ? StudioEvent::Health::kLost
                                    : ds.degraded ? StudioEvent::Health::kDegraded
                                                  : StudioEvent::Health::kOk;
      HealthSeen& seen = health[ds.info.id];
      if (!seen.reported) {
        const bool any = std::any_of(ds.streams.begin(), ds.streams.end(), [](const StreamStatus& st) { return st.stats.received > 0; });
        if (!any) continue;  // still starting: not a change of health
        seen.reported = seen.pending = StudioEvent::Health::kOk;
        seen.since = now;
      }
      if (h != seen.pending) {
        seen.pending = h;
        seen.since = now;
      }
      const bool held = h == StudioEvent::Health::kLost || now - seen.since >= kNsPerSecond;
      if (h == seen.reported || !held) continue;
      seen.reported = h;
      StudioEvent e;
      e.type = StudioEvent::Type::kDeviceFault;
      e.monotonic_ns = now;
      e.device_id = ds.info.id;
      e.detail = ds.detail;
      e.health = h;
      e.lost = h == StudioEvent::Health::kLost;
      events_.Publish(e);
    }
  }
}

void Studio::PublishTake(const TakeInfo& info) {
  if (IsTerminal(info.state)) {
    std::lock_guard<std::mutex> lock(last_mu_);
    last_ended_ = info;
  }
  StudioEvent e;
  e.type = StudioEvent::Type::kTakeChanged;
  e.monotonic_ns = clock_->Now();
  e.take = info;
  events_.Publish(e);
}

void Studio::ReapFinished() {
  if (recorder_ != nullptr) {
    const TakeState s = recorder_->info().state;
    if (s == TakeState::kFinalizing || IsTerminal(s)) finishing_.push_back(std::move(recorder_));
  }
  for (auto it = finishing_.begin(); it != finishing_.end();) {
    if (IsTerminal((*it)->info().state)) {
      it = finishing_.erase(it);
    } else {
      ++it;
    }
  }
}

std::optional<TakeInfo> Studio::CurrentLocked() const {
  if (armed_) return armed_;
  if (recorder_ != nullptr) {
    TakeInfo t = recorder_->info();
    if (t.state != TakeState::kFinalizing && !IsTerminal(t.state)) return t;
  }
  return std::nullopt;
}

absl::StatusOr<TakeInfo> Studio::Arm(const ArmRequest& request) {
  return requests_.Run(request.request_id, "arm", [&]() -> absl::StatusOr<TakeInfo> {
    DUET_ASSIGN_OR_RETURN(TakeInfo t, ArmNow(request));
    for (DeviceReadiness& r : Readiness()) {
      if (!r.ready) t.not_ready.push_back(std::move(r));
    }
    if (!t.not_ready.empty()) spdlog::warn("armed {}; not ready: {}", t.id, NotReadySummary(t.not_ready));
    return t;
  });
}

absl::StatusOr<TakeInfo> Studio::ArmNow(const ArmRequest& request) {
  DUET_RETURN_IF_ERROR(ValidateSlate(request.slate));
  if (request.take_number < 0 || request.take_number > kMaxTakeNumber) {
    return absl::InvalidArgumentError(absl::StrCat("take number must be 1-", kMaxTakeNumber));
  }
  // The folder and manifest are written under command_mu_ alone: a slow disk holds up the next
  // command, never status or the watchdog.
  std::lock_guard<std::mutex> command(command_mu_);
  std::vector<std::string> finishing_paths;
  {
    std::lock_guard<std::mutex> lock(mu_);
    ReapFinished();
    if (auto cur = CurrentLocked()) {
      return absl::FailedPreconditionError(absl::StrCat("take ", cur->id, " is ", TakeStateName(cur->state)));
    }
    for (const auto& r : finishing_) finishing_paths.push_back(r->info().path);
  }
  const std::string date = SessionDate(clock_, device_log_->utc_minus_mono_ns());
  const fs::path day = fs::path(options_.root) / date;
  int number = request.take_number;
  if (number == 0) {
    number = 1;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(day, ec)) {
      if (auto n = TakeNumberOfFolder(e.path().filename().string(), request.slate)) number = std::max(number, *n + 1);
    }
    if (number > kMaxTakeNumber) {
      return absl::ResourceExhaustedError(absl::StrCat("slate '", request.slate, "' has used every take number of ", date,
                                                       " (1-", kMaxTakeNumber, "): arm with another slate"));
    }
  }
  const std::string name = TakeFolderName(request.slate, number);
  const fs::path dir = day / name;
  std::error_code ec;
  if (fs::exists(dir)) {
    if (!request.overwrite) {
      return absl::AlreadyExistsError(absl::StrCat("take ", date, "/", name, " exists (arm with --overwrite to replace it)"));
    }
    if (std::find(finishing_paths.begin(), finishing_paths.end(), dir.string()) != finishing_paths.end()) {
      return absl::FailedPreconditionError("that take is still finalizing");
    }
    fs::remove_all(dir, ec);
  }
  fs::create_directories(dir, ec);
  if (ec) return FileError(ec.value(), "mkdir", dir.string());
  TakeInfo t;
  t.id = absl::StrCat(date, "/", name);
  t.slate = request.slate;
  t.take_number = number;
  t.state = TakeState::kArmed;
  t.path = dir.string();
  t.scenario = request.scenario;
  t.notes = request.notes;
  TakeManifest m;
  m.id = t.id;
  m.slate = t.slate;
  m.take_number = number;
  m.state = "armed";
  m.scenario = t.scenario;
  m.notes = t.notes;
  m.actors = options_.actors;
  m.house_rate = options_.house_rate.ToString();
  m.house_rate_num = options_.house_rate.num();
  m.house_rate_den = options_.house_rate.den();
  m.drop_frame = options_.house_rate.drop_frame();
  m.house_source = timecode_ != nullptr ? timecode_->info().backend : "";
  m.created_utc = m.updated_utc = UtcNow();
  m.history.push_back(Accepted(request.who, "arm", absl::StrCat("slate \"", request.slate, "\" take ", number,
                                                                 request.overwrite ? ", overwrite" : "",
                                                                 request.device_log ? ", device log" : "")));
  DUET_RETURN_IF_ERROR(WriteManifest(t.path, m));
  {
    std::lock_guard<std::mutex> lock(mu_);
    armed_ = t;
    armed_log_ = options_.device_log.always || request.device_log;
    armed_retained_ = !options_.device_log.always && request.device_log;
    if (armed_retained_) device_log_->Retain();
  }
  PublishTake(t);
  return t;
}

absl::StatusOr<TakeInfo> Studio::StartTake(const std::optional<std::string>& at_label, int lead_ms) {
  StartRequest r;
  r.at_label = at_label;
  r.lead_ms = lead_ms;
  return StartTake(r);
}

absl::StatusOr<TakeInfo> Studio::StartTake(const StartRequest& request) {
  return requests_.Run(request.request_id, "start", [&] { return StartNow(request); });
}

absl::Status Studio::NotArmedLocked() const {
  auto cur = CurrentLocked();
  return absl::FailedPreconditionError(cur ? absl::StrCat("take ", cur->id, " is ", TakeStateName(cur->state))
                                           : std::string("no take is armed"));
}

absl::StatusOr<TakeInfo> Studio::StartNow(const StartRequest& request) {
  std::string id;
  if (request.when_ready) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!armed_) return NotArmedLocked();
      id = armed_->id;
    }
    DUET_RETURN_IF_ERROR(WaitUntilReady(id, request.ready_timeout_ms > 0 ? request.ready_timeout_ms
                                                                          : kDefaultReadyTimeoutMs));
  }
  DUET_ASSIGN_OR_RETURN(TakeInfo t, StartArmed(request.at_label, request.lead_ms, id, request.who));
  if (request.wait_first_frames) t.device_starts = WaitForDeviceStarts(t);
  return t;
}

bool Studio::Pause(MonoNs deadline) {
  std::unique_lock<std::mutex> lock(pause_mu_);
  while (!closing_ && clock_->Now() < deadline) clock_->WaitUntil(lock, pause_cv_, deadline);
  return !closing_;
}

absl::Status Studio::WaitUntilReady(const std::string& id, int timeout_ms) {
  const MonoNs deadline = clock_->Now() + int64_t{timeout_ms} * kNsPerMs;
  for (;;) {
    const std::vector<DeviceReadiness> readiness = Readiness();
    const std::string problems = NotReadySummary(readiness);
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!armed_ || armed_->id != id) {
        return absl::AbortedError(absl::StrCat("take ", id, " is no longer armed (aborted while waiting for devices)"));
      }
    }
    if (problems.empty()) return absl::OkStatus();
    const MonoNs now = clock_->Now();
    if (now >= deadline) {
      return absl::DeadlineExceededError(absl::StrCat("not ready after ", timeout_ms / 1000.0, " s: ", problems));
    }
    if (!Pause(std::min(deadline, now + 100 * kNsPerMs))) return absl::AbortedError("the studio is shutting down");
  }
}

std::shared_ptr<TakeRecorder> Studio::FindRecorder(const std::string& id) const {
  std::lock_guard<std::mutex> lock(mu_);
  if (recorder_ != nullptr && recorder_->info().id == id) return recorder_;
  for (const auto& r : finishing_) {
    if (r->info().id == id) return r;
  }
  return nullptr;
}

std::vector<DeviceStartRecord> Studio::WaitForDeviceStarts(const TakeInfo& take) {
  const std::shared_ptr<TakeRecorder> rec = FindRecorder(take.id);
  if (rec == nullptr || !take.start_frame) return {};
  const auto start_ns = house_.MonoOfFrame(static_cast<double>(*take.start_frame));
  if (!start_ns || *start_ns - clock_->Now() > int64_t{kMaxFirstFrameWaitS} * kNsPerSecond) return {};
  // An audio stream's cut settles only once half a second past the start has arrived; a second
  // beyond the device timeout covers that.
  const MonoNs deadline = *start_ns + static_cast<int64_t>((options_.device_timeout_s + 1.0) * 1e9);
  for (;;) {
    std::vector<DeviceStartRecord> starts = rec->DeviceStarts();
    const bool all = std::all_of(starts.begin(), starts.end(), [](const DeviceStartRecord& d) { return d.first_frame >= 0; });
    const MonoNs now = clock_->Now();
    if (all || now >= deadline || IsTerminal(rec->info().state) || !Pause(std::min(deadline, now + 20 * kNsPerMs))) {
      return starts;
    }
  }
}

std::vector<DeviceReadiness> Studio::Readiness() const {
  const StudioSnapshot snap = Snapshot();
  std::vector<ReadinessCheck> checks;
  {
    std::lock_guard<std::mutex> lock(checks_mu_);
    checks = checks_;
  }
  return JudgeReadiness(snap.lock, snap.devices, checks);
}

void Studio::AddReadinessCheck(ReadinessCheck check) {
  std::lock_guard<std::mutex> lock(checks_mu_);
  checks_.push_back(std::move(check));
}

void Studio::RemoveReadinessCheck(const std::string& id) {
  std::lock_guard<std::mutex> lock(checks_mu_);
  checks_.erase(std::remove_if(checks_.begin(), checks_.end(), [&](const ReadinessCheck& c) { return c.id == id; }),
                checks_.end());
}

CommandRecord Studio::Accepted(const std::string& who, const std::string& command, const std::string& detail) const {
  return CommandRecord{UtcAt(clock_->UtcNs()), who.empty() ? "local" : who, command, detail};
}

absl::StatusOr<TakeInfo> Studio::StartArmed(const std::optional<std::string>& at_label, int lead_ms,
                                            const std::string& expected_id, const std::string& who) {
  // Decided under mu_; the files opened under command_mu_ alone (a slow disk delays the start's
  // answer, not status, the watchdog or the devices); the recorder installed under mu_ again.
  // While the files open the take still reads as armed, and no other command can run.
  std::lock_guard<std::mutex> command(command_mu_);
  RecorderParams p;
  bool log_wanted = false, log_retained = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (!armed_) return NotArmedLocked();
    if (!expected_id.empty() && armed_->id != expected_id) {
      return absl::AbortedError(absl::StrCat("take ", expected_id, " is no longer armed (", armed_->id, " is)"));
    }
    if (house_.lock() != LockState::kLocked) return absl::UnavailableError("house timecode is not locked");
    const double now_frame = house_.FrameAt(clock_->Now()).value();
    DUET_ASSIGN_OR_RETURN(const int64_t start, ResolveStartFrame(at_label, lead_ms, now_frame, Limits()));
    p.info = *armed_;
    p.info.start_frame = start;
    p.info.state = TakeState::kRecording;
    if (auto start_ns = house_.MonoOfFrame(static_cast<double>(start))) {
      p.start_utc_ns = static_cast<int64_t>(*start_ns) + device_log_->utc_minus_mono_ns();
    }
    log_wanted = armed_log_;
    log_retained = armed_retained_;
  }
  const TakeInfo info = p.info;
  // Failing before the recorder exists leaves the take armed: a retry may start it.
  auto m = ReadManifest(info.path);
  if (!m.ok()) return m.status();
  p.manifest = *m;
  p.manifest.history.push_back(
      Accepted(who, "start", absl::StrCat("at ", Timecode::OfFrameCount(*info.start_frame, options_.house_rate).ToString())));
  p.house = &house_;
  for (DeviceSlot& slot : devices_) {
    for (auto& s : slot.streams) p.streams.push_back(s.get());
  }
  p.clock = clock_;
  p.budget = budget_;
  p.reserve_bytes = options_.reserve_bytes;
  p.compression = options_.compression;
  p.skeletons = options_.skeletons;
  p.device_timeout_s = options_.device_timeout_s;
  if (log_wanted) {
    // Everything the rolling window still holds: the log's pre-roll.
    auto log = device_log_->BeginTake(info.path, INT64_MIN, log_retained);
    if (!log.ok()) return log.status();  // still armed, still logging: a retry may start it
    {
      std::lock_guard<std::mutex> lock(mu_);
      armed_log_ = armed_retained_ = false;  // the take's log owns the Retain() now
    }
    p.device_log = std::move(*log);
    p.log_holds = std::make_shared<DeviceLogHolds>(clock_);
  }
  std::shared_ptr<DeviceLogHolds> holds = p.log_holds;
  p.on_change = [this](const TakeInfo& t) { PublishTake(t); };
  p.on_live_mic = [this](const LiveMicRecord& r) {
    spdlog::warn("{}: live mic is now {} from {} ({})", r.actor, r.mic, r.timecode, r.reason);
    StudioEvent e;
    e.type = StudioEvent::Type::kLiveMic;
    e.monotonic_ns = clock_->Now();
    e.device_id = r.actor + "/mics";
    e.actor = r.actor;
    e.mic = r.mic;
    e.house_frame = r.house_frame;
    e.detail = r.reason;
    events_.Publish(e);
  };
  auto rec = TakeRecorder::Start(std::move(p));
  if (!rec.ok()) {
    TakeInfo failed;
    {
      std::lock_guard<std::mutex> lock(mu_);
      armed_->state = TakeState::kFailed;
      armed_->failure = std::string(rec.status().message());
      failed = *armed_;
      armed_.reset();
    }
    if (auto mm = ReadManifest(info.path); mm.ok()) {
      mm->state = "failed";
      mm->failure = failed.failure;
      (void)WriteManifest(info.path, *mm);
    }
    PublishTake(failed);
    return rec.status();
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    recorder_ = std::move(*rec);
    log_holds_ = std::move(holds);
    house_.SetHold(true);
    armed_.reset();
  }
  PublishTake(info);
  return info;
}

absl::StatusOr<TakeInfo> Studio::StopTake(const StopRequest& request) {
  return requests_.Run(request.request_id, "stop", [&]() -> absl::StatusOr<TakeInfo> {
    std::lock_guard<std::mutex> command(command_mu_);  // after a start still opening its files
    std::unique_lock<std::mutex> lock(mu_);
    return StopLocked(request, lock);
  });
}

absl::StatusOr<TakeInfo> Studio::StopLocked(const StopRequest& request, std::unique_lock<std::mutex>& lock) {
  ReapFinished();
  if (recorder_ == nullptr) {
    auto cur = CurrentLocked();
    return absl::FailedPreconditionError(cur ? absl::StrCat("take ", cur->id, " is ", TakeStateName(cur->state))
                                             : std::string("no take is recording"));
  }
  const TakeInfo info = recorder_->info();
  // A stopping take may have its stop brought forward (to now at the earliest).
  if (info.state != TakeState::kRecording && info.state != TakeState::kStopping) {
    return absl::FailedPreconditionError(absl::StrCat("take ", info.id, " is ", TakeStateName(info.state)));
  }
  StopSpec spec;
  spec.at_label = request.at_label;
  spec.after.seconds = request.after_seconds;
  spec.after.frames = request.after_frames;
  spec.now = !request.at_label && !request.after_seconds && !request.after_frames;
  DUET_ASSIGN_OR_RETURN(const ResolvedStop resolved,
                        ResolveStopFrame(spec, *info.start_frame, info.stop_frame, house_.FrameAt(clock_->Now()), Limits()));
  if (resolved.unchanged) return recorder_->info();  // its stop is already upon us
  const int64_t stop = resolved.frame;
  // A stop whose frame a writer has already passed would cut what was recorded: refused with
  // the earliest stop still possible (a stop "now" takes that one). The recorder waits for its
  // writers on the clock: not under mu_ (command_mu_ keeps the recorder this take's).
  const bool now_request = resolved.now;
  std::shared_ptr<TakeRecorder> rec = recorder_;
  lock.unlock();
  absl::StatusOr<int64_t> set = rec->SetStop(stop, now_request);
  if (!set.ok() && now_request && info.stop_frame && set.status().code() == absl::StatusCode::kFailedPrecondition) {
    return rec->info();  // its stop is already upon us
  }
  DUET_RETURN_IF_ERROR(set.status());
  rec->AddHistory(Accepted(request.who, "stop", absl::StrCat("at ", Timecode::OfFrameCount(*set, options_.house_rate).ToString())));
  return rec->info();
}

TakeTimeLimits Studio::Limits() const {
  TakeTimeLimits l;
  l.rate = options_.house_rate;
  l.preroll_s = options_.preroll_s;
  l.default_lead_ms = options_.default_lead_ms;
  l.max_take_s = options_.max_take_s;
  return l;
}

void Studio::StopAtLongestTake() {
  const int64_t max_frames = static_cast<int64_t>(std::floor(options_.max_take_s * options_.house_rate.fps()));
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (recorder_ == nullptr) return;
    const TakeInfo info = recorder_->info();
    if (info.state != TakeState::kRecording || info.stop_frame || !info.start_frame) return;
    const auto now = house_.FrameAt(clock_->Now());
    // A second ahead, so that every writer is still before the stop when it is set.
    if (!now || *now + options_.house_rate.fps() < static_cast<double>(*info.start_frame + max_frames)) return;
  }
  StopRequest r;
  r.after_frames = max_frames;
  r.who = "duetd";
  auto t = StopTake(r);
  if (!t.ok() && t.status().code() == absl::StatusCode::kOutOfRange) {
    // Its writers are already past it (a watchdog held up): as soon as still possible.
    StopRequest now;
    now.who = "duetd";
    t = StopTake(now);
  }
  if (t.ok()) {
    spdlog::warn("take {} reached the longest take (max_take_s {}): it stops at {}", t->id,
                 DurationText(options_.max_take_s),
                 t->stop_frame ? Timecode::OfFrameCount(*t->stop_frame, options_.house_rate).ToString() : "?");
  } else if (t.status().code() != absl::StatusCode::kFailedPrecondition) {
    spdlog::error("stopping the take at the longest take: {}", std::string(t.status().message()));
  }
}

void Studio::DropArmedLogLocked() {
  if (armed_retained_) device_log_->Release();
  armed_log_ = armed_retained_ = false;
}

absl::StatusOr<TakeInfo> Studio::AbortTake(const std::string& who) {
  std::lock_guard<std::mutex> command(command_mu_);
  std::unique_lock<std::mutex> lock(mu_);
  if (armed_) {
    TakeInfo t = *armed_;
    t.state = TakeState::kAborted;
    lock.unlock();
    if (auto m = ReadManifest(t.path); m.ok()) {
      m->state = "aborted";
      m->updated_utc = UtcNow();
      m->history.push_back(Accepted(who, "abort", "while armed"));
      DUET_RETURN_IF_ERROR(WriteManifest(t.path, *m));  // still armed when it cannot be written
    }
    lock.lock();
    armed_.reset();
    DropArmedLogLocked();
    lock.unlock();
    PublishTake(t);
    clock_->NotifyAll(pause_cv_);  // a start waiting for this take's devices sees it gone
    return t;
  }
  if (recorder_ == nullptr) return absl::FailedPreconditionError("no take to abort");
  std::shared_ptr<TakeRecorder> rec = recorder_;
  lock.unlock();
  rec->AddHistory(Accepted(who, "abort", "while recording"));
  rec->Abort();
  rec->Wait();  // its files closed: not under mu_
  lock.lock();
  TakeInfo t = rec->info();
  if (recorder_ == rec) finishing_.push_back(std::move(recorder_));  // not moved on meanwhile: command_mu_
  ReapFinished();
  return t;
}

std::vector<Device*> Studio::devices() const {
  std::vector<Device*> out;
  for (const DeviceSlot& slot : devices_) out.push_back(slot.device.get());
  return out;
}

DeviceStatus Studio::DeviceStatusOf(const DeviceSlot& slot, MonoNs now) const {
  DeviceStatus ds;
  ds.info = slot.device->info();
  for (const auto& s : slot.streams) {
    StreamStatus ss{s->descriptor(), s->stats(), s->fit_record()};
    const bool silent = ss.stats.received == 0 ||
                        now - ss.stats.last_arrival_ns > static_cast<int64_t>(options_.device_timeout_s * 1e9);
    if (silent) {
      ds.lost = true;
      ds.detail = absl::StrCat(s->descriptor().name, ": no data");
    } else if (!ss.stats.fault.empty()) {
      ds.detail = ss.stats.fault;
    } else if (const HealthVerdict v = JudgeStreamTiming(ss.descriptor, ss.fit); v.degraded && !ds.degraded) {
      ds.degraded = true;
      ds.detail = v.reason;
    }
    ds.streams.push_back(std::move(ss));
  }
  if (const std::string problem = slot.device->HealthProblem(); !problem.empty() && !ds.lost) {
    ds.detail = ds.degraded ? absl::StrCat(problem, "; ", ds.detail) : problem;
    ds.degraded = true;
  }
  if (ds.detail.empty()) ds.detail = "streaming";
  return ds;
}

StudioSnapshot Studio::Snapshot() const {
  StudioSnapshot snap;
  const MonoNs now = clock_->Now();
  snap.lock = house_.lock();
  if (auto f = house_.FrameAt(now)) {
    snap.now = Timecode::OfFrameCount(static_cast<int64_t>(std::floor(*f)), options_.house_rate);
  }
  snap.house_drift_ppm = house_.drift_ppm();
  if (timecode_ != nullptr) {
    DeviceStatus ds;
    ds.info = timecode_->info();
    ds.lost = snap.lock == LockState::kNoSignal || snap.lock == LockState::kFreeRunning;
    const HouseClockStats hs = house_.stats();
    ds.detail = absl::StrCat(LockStateName(snap.lock), "; ", hs.readings, " readings, ",
                             hs.timeline.outliers, " outliers, ", hs.timeline.discontinuities,
                             " jumps");
    snap.devices.push_back(ds);
  }
  for (const DeviceSlot& slot : devices_) snap.devices.push_back(DeviceStatusOf(slot, now));
  snap.disk_path = options_.root;
  struct statvfs vfs {};
  if (::statvfs(options_.root.c_str(), &vfs) == 0) {
    snap.disk_free_bytes = static_cast<uint64_t>(vfs.f_bavail) * vfs.f_frsize;
    snap.disk_total_bytes = static_cast<uint64_t>(vfs.f_blocks) * vfs.f_frsize;
  }
  {
    std::lock_guard<std::mutex> lock(last_mu_);
    snap.last_ended_take = last_ended_;
  }
  std::lock_guard<std::mutex> lock(mu_);
  snap.current_take = CurrentLocked();
  return snap;
}

std::vector<TakeInfo> Studio::ListTakes(std::vector<TakeFolderProblem>* problems) const {
  std::map<std::string, TakeInfo> live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (armed_) live[armed_->path] = *armed_;
    if (recorder_) live[recorder_->info().path] = recorder_->info();
    for (const auto& r : finishing_) live[r->info().path] = r->info();
  }
  std::vector<TakeInfo> out;
  for (const TakeFolder& f : ScanTakeFolders(options_.root, problems)) {
    auto it = live.find(f.dir);
    out.push_back(it != live.end() ? it->second : InfoFromManifest(f.manifest, f.dir));
    out.back().list_order = f.order;
  }
  return out;
}

absl::StatusOr<std::vector<TakeInfo>> Studio::ListTakesPage(size_t page_size, const std::string& after, std::string* next,
                                                            std::vector<TakeFolderProblem>* problems) const {
  return TakeListPage(ListTakes(problems), page_size, after, next);
}

absl::StatusOr<std::string> Studio::ResolveTakeDir(const std::string& id) const {
  // A take id, or a folder inside the root (absolute, as `take verify DIR` gives it); never a
  // folder outside the root or one reached through a symlink (paths.h).
  if (id.empty() || id[0] != '/') {
    DUET_RETURN_IF_ERROR(ValidateTakeId(id));
  }
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveInsideRoot(options_.root, id));
  if (!fs::is_regular_file(fs::symlink_status(fs::path(dir) / "take.json"))) {
    return absl::NotFoundError(id[0] == '/' ? absl::StrCat("no take.json in ", id) : absl::StrCat("no take ", id));
  }
  return dir;
}

absl::StatusOr<std::pair<TakeInfo, std::string>> Studio::GetTake(const std::string& id) const {
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveTakeDir(id));
  DUET_ASSIGN_OR_RETURN(std::string json, ReadFileToString(dir + "/take.json"));
  DUET_ASSIGN_OR_RETURN(TakeManifest m, ManifestFromJson(json));
  TakeInfo info = InfoFromManifest(m, dir);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (recorder_ && recorder_->info().path == dir) info = recorder_->info();
    for (const auto& r : finishing_) {
      if (r->info().path == dir) info = r->info();
    }
  }
  info.device_starts = m.device_starts;
  return std::make_pair(info, json);
}

std::shared_ptr<void> Studio::HoldDeviceLog(const std::string& take_id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (recorder_ == nullptr || recorder_->info().id != take_id || log_holds_ == nullptr) return nullptr;
  return log_holds_->Acquire();
}

absl::StatusOr<VerifyReport> Studio::Verify(const std::string& id_or_path) const {
  DUET_ASSIGN_OR_RETURN(std::string dir, ResolveTakeDir(id_or_path));
  return VerifyBundle(dir);
}

absl::Status Studio::WaitForLock(int timeout_ms) const {
  const MonoNs deadline = clock_->Now() + int64_t{timeout_ms} * kNsPerMs;
  while (house_.lock() != LockState::kLocked) {
    if (clock_->Now() >= deadline) return absl::UnavailableError("house timecode did not lock");
    SleepUntil(*clock_, std::min(deadline, clock_->Now() + 20 * kNsPerMs));
  }
  return absl::OkStatus();
}

absl::StatusOr<TakeInfo> Studio::WaitForTake(const std::string& id, int timeout_ms) const {
  const MonoNs deadline = clock_->Now() + int64_t{timeout_ms} * kNsPerMs;
  for (;;) {
    DUET_ASSIGN_OR_RETURN(auto t, GetTake(id));
    if (IsTerminal(t.first.state) || clock_->Now() >= deadline) return t.first;
    SleepUntil(*clock_, std::min(deadline, clock_->Now() + 50 * kNsPerMs));
  }
}

}  // namespace duet
