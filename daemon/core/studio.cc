// The studio's take state machine (studio.h): arm, start, stop, abort, the longest-take stop,
// and the studio's start and shutdown. Its devices and their health are in studio_devices.cc,
// the takes on disk in studio_takes.cc.

#include "daemon/core/studio.h"

#include <cmath>
#include <ctime>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "daemon/core/paths.h"
#include "daemon/core/recovery.h"
#include "duet/base/status_macros.h"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;

std::string SessionDate(const Clock* clock, int64_t utc_minus_mono_ns) {
  const std::time_t t = static_cast<std::time_t>((clock->Now() + utc_minus_mono_ns) / kNsPerSecond);
  std::tm tm{};
  localtime_r(&t, &tm);
  return absl::StrFormat("%04d-%02d-%02d", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday);
}

namespace {

// The house clock fits over the streams' window: a cut compares its line with theirs at one instant,
// and lines fitted over different spans disagree by the common clock's wander between them.
HouseClockOptions HouseOptions(const StudioOptions& o) {
  HouseClockOptions h;
  h.window_s = o.fit_window_s;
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
  OpenCatalog();
  DUET_RETURN_IF_ERROR(StartOffload());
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

absl::StatusOr<TakeInfo> Studio::ArmNow(const ArmRequest& asked) {
  DUET_ASSIGN_OR_RETURN(const ArmRequest request, WithShot(asked));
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
  DUET_RETURN_IF_ERROR(CheckNotWrapped(date, request.overwrite ? "an overwrite" : "an arm"));
  const fs::path day = fs::path(options_.root) / date;
  // The folder's name from the config's template: the slate, the shot and the scenario keys.
  std::map<std::string, std::string> fields = request.scenario;
  fields["slate"] = request.slate;
  if (!request.shot.empty()) fields["shot"] = request.shot;
  DUET_RETURN_IF_ERROR(options_.take_name.Render(fields, 1).status());
  int number = request.take_number;
  if (number == 0) {
    number = 1;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(day, ec)) {
      if (auto n = options_.take_name.NumberOf(e.path().filename().string(), fields)) number = std::max(number, *n + 1);
    }
    if (number > kMaxTakeNumber) {
      return absl::ResourceExhaustedError(absl::StrCat("take name ", options_.take_name.Render(fields, 1).value(),
                                                       " has used every take number of ", date, " (1-", kMaxTakeNumber,
                                                       "): arm with another slate"));
    }
  }
  DUET_ASSIGN_OR_RETURN(const std::string name, options_.take_name.Render(fields, number));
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
  t.shot = request.shot;
  t.planned_s = request.planned_s;
  TakeManifest m;
  m.id = t.id;
  m.slate = t.slate;
  m.take_number = number;
  m.state = "armed";
  m.scenario = t.scenario;
  m.notes = t.notes;
  m.shot = t.shot;
  m.actors = options_.actors;
  m.house_rate = options_.house_rate.ToString();
  m.house_rate_num = options_.house_rate.num();
  m.house_rate_den = options_.house_rate.den();
  m.drop_frame = options_.house_rate.drop_frame();
  m.house_source = timecode_ != nullptr ? timecode_->info().backend : "";
  m.created_utc = m.updated_utc = UtcNow();
  m.history.push_back(Accepted(request.who, "arm", absl::StrCat("slate \"", request.slate, "\" take ", number,
                                                                 request.overwrite ? ", overwrite" : "",
                                                                 request.device_log ? ", device log" : "",
                                                                 request.shot.empty() ? "" : ", shot ", request.shot)));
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
  DUET_RETURN_IF_ERROR(CheckDiskFor(info));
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
  absl::StatusOr<int64_t> set = rec->SetStop(stop, now_request, request.reason);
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

std::shared_ptr<void> Studio::HoldDeviceLog(const std::string& take_id) {
  std::lock_guard<std::mutex> lock(mu_);
  if (recorder_ == nullptr || recorder_->info().id != take_id || log_holds_ == nullptr) return nullptr;
  return log_holds_->Acquire();
}

}  // namespace duet
