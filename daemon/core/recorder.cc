#include "daemon/core/recorder.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <limits>

#include "absl/strings/str_cat.h"
#include "daemon/core/audio_writer.h"
#include "daemon/core/finalize.h"
#include "daemon/core/frame_writer.h"
#include "daemon/core/stream_writer.h"
#include "duet/base/status_macros.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

}  // namespace

mcap::Compression BundleCompression::For(StreamKind kind) const {
  switch (kind) {
    case StreamKind::kColor: return color;
    case StreamKind::kDepth: return depth;
    case StreamKind::kFace: return face;
    case StreamKind::kMocap: return mocap;
    case StreamKind::kAudio: return mcap::Compression::kNone;
  }
  return mcap::Compression::kNone;
}

// One stream's writer and its thread. `mu` guards the writer: its thread polls under it, the
// take's thread fills the manifest under it.
struct WriterSlot {
  std::unique_ptr<StreamWriter> writer;
  std::thread thread;
  std::mutex mu;
  absl::Status status;    // guarded by mu: the first error
  bool finished = false;  // guarded by mu: done or failed
  std::atomic<bool> done{false};  // `finished` once set, readable without mu
};

// The slot's lock: waited for, or only if free at once (`wait` false: the lock owns nothing
// when a writer is mid-write, and the manifest refresh skips this round).
std::unique_lock<std::mutex> LockSlot(WriterSlot& slot, bool wait) {
  std::unique_lock<std::mutex> lock(slot.mu, std::defer_lock);
  if (wait) {
    lock.lock();
  } else {
    (void)lock.try_lock();
  }
  return lock;
}

TakeRecorder::TakeRecorder(RecorderParams params)
    : params_(std::move(params)),
      started_ns_(params_.clock->Now()),
      outliers_at_start_(params_.house->stats().timeline.outliers) {
  info_ = params_.info;
}

absl::StatusOr<std::unique_ptr<TakeRecorder>> TakeRecorder::Start(RecorderParams params) {
  std::unique_ptr<TakeRecorder> r(new TakeRecorder(std::move(params)));
  const std::string& dir = r->params_.info.path;
  std::error_code ec;
  fs::create_directories(dir + "/export", ec);
  if (ec) return FileError(ec.value(), "mkdir", dir);
  // A space reserve: released when the disk fills, so the bundle can still be closed.
  r->reserve_path_ = dir + "/.reserve";
  {
    UniqueFd fd(::open(r->reserve_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600));
    if (!fd.valid()) return FileError(errno, "open", r->reserve_path_);
    if (r->params_.reserve_bytes > 0) {
      const int err = ::posix_fallocate(fd.get(), 0, r->params_.reserve_bytes);
      if (err != 0) {
        ::unlink(r->reserve_path_.c_str());
        return FileError(err, "fallocate", r->reserve_path_);
      }
    }
  }
  TakeTiming t = r->Timing();
  for (CaptureStream* s : r->params_.streams) {
    const StreamDescriptor& d = s->descriptor();
    const std::string actor_dir = d.actor.empty() ? "" : d.actor + "/";
    if (!actor_dir.empty()) fs::create_directories(dir + "/" + d.actor, ec);
    if (d.kind == StreamKind::kAudio) {
      std::vector<std::string> files, names;
      for (const std::string& ch : d.channel_names) {
        files.push_back(actor_dir + ch + ".wav");
        names.push_back(ch);
      }
      DUET_ASSIGN_OR_RETURN(auto w, OpenAudioWriter(s, dir, std::move(files), std::move(names), r->params_.info, t,
                                                    r->params_.budget, r->params_.on_live_mic));
      r->slots_.push_back(std::make_unique<WriterSlot>());
      r->slots_.back()->writer = std::move(w);
    } else {
      const std::string leaf = d.name.substr(d.name.rfind('/') + 1);
      DUET_ASSIGN_OR_RETURN(auto w, OpenFrameWriter(s, dir, actor_dir + leaf + ".mcap", r->params_.compression.For(d.kind),
                                                    r->params_.compression.zstd_level, t, r->params_.budget));
      r->slots_.push_back(std::make_unique<WriterSlot>());
      r->slots_.back()->writer = std::move(w);
    }
  }
  DUET_RETURN_IF_ERROR(WriteManifest(dir, r->Snapshot(TakeState::kRecording)));
  for (CaptureStream* s : r->params_.streams) {
    if (s->descriptor().kind == StreamKind::kAudio) s->HoldLine(true);  // released when the writers end
  }
  r->thread_ = StartClockThread(r->params_.clock, [raw = r.get()] { raw->Run(); });
  return r;
}

TakeRecorder::~TakeRecorder() {
  Abort();
  if (thread_.joinable()) thread_.join();
  for (auto& slot : slots_) {
    if (slot->thread.joinable()) slot->thread.join();
  }
}

std::vector<std::unique_lock<std::mutex>> TakeRecorder::PauseWriters() const {
  for (;;) {
    std::vector<std::unique_lock<std::mutex>> held;
    for (const auto& slot : slots_) {
      std::unique_lock<std::mutex> lock(slot->mu, std::try_to_lock);
      if (!lock.owns_lock()) break;
      held.push_back(std::move(lock));
    }
    if (held.size() == slots_.size()) return held;
    held.clear();
    // On the clock: the writer holding its lock may be in a (virtual-time) slow write.
    SleepUntil(*params_.clock, params_.clock->Now() + kNsPerMs);
  }
}

absl::StatusOr<int64_t> TakeRecorder::SetStop(int64_t stop_frame, bool or_earliest, const std::string& reason) {
  // Between two polls of every writer: what they wrote so far decides whether the stop can
  // still be exact, and each one's next poll sees it.
  std::vector<std::unique_lock<std::mutex>> paused = PauseWriters();
  const TakeTiming t = Timing();
  int64_t earliest = t.start_frame + 1;
  for (const auto& slot : slots_) {
    if (!slot->finished) earliest = std::max(earliest, slot->writer->EarliestStop(t));
  }
  if (stop_frame < earliest) {
    if (!or_earliest) {
      return absl::OutOfRangeError(absl::StrCat("stop ", Timecode::OfFrameCount(stop_frame, t.house).ToString(),
                                                " has passed; the earliest stop still possible is ",
                                                Timecode::OfFrameCount(earliest, t.house).ToString()));
    }
    stop_frame = earliest;
  }
  TakeInfo changed;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (IsTerminal(info_.state)) return absl::FailedPreconditionError("take already ended");
    // A stop may be brought forward (never pushed back).
    if (info_.stop_frame && stop_frame >= *info_.stop_frame) {
      return absl::FailedPreconditionError("take already has a stop frame at or before that one");
    }
    if (stop_frame <= *info_.start_frame) {
      return absl::InvalidArgumentError("stop frame must be after the start frame");
    }
    info_.stop_frame = stop_frame;
    if (!reason.empty()) info_.stop_reason = reason;
    info_.state = TakeState::kStopping;
    stop_frame_.store(stop_frame, std::memory_order_release);
    changed = info_;
  }
  paused.clear();
  params_.clock->NotifyAll(cv_);
  if (params_.on_change) params_.on_change(changed);
  return stop_frame;
}

void TakeRecorder::Abort() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (IsTerminal(info_.state) || info_.state == TakeState::kFinalizing) return;
    abort_ = true;
  }
  params_.clock->NotifyAll(cv_);
}

TakeInfo TakeRecorder::info() const {
  std::lock_guard<std::mutex> lock(mu_);
  return info_;
}

std::vector<DeviceStartRecord> TakeRecorder::DeviceStarts() const { return *DeviceStartsIf(true); }

std::optional<std::vector<DeviceStartRecord>> TakeRecorder::DeviceStartsIf(bool wait) const {
  const TakeTiming t = Timing();
  std::vector<std::pair<std::string, StreamStartRecord>> streams;
  for (const auto& slot : slots_) {
    std::unique_lock<std::mutex> lock = LockSlot(*slot, wait);
    if (!lock.owns_lock()) return std::nullopt;
    streams.emplace_back(slot->writer->stream_descriptor().device_id, slot->writer->StartRecord(t));
  }
  return GroupDeviceStarts(t.start_frame, t.house, std::move(streams));
}

std::vector<DeviceStartRecord> GroupDeviceStarts(int64_t start_frame, const FrameRate& house,
                                                 std::vector<std::pair<std::string, StreamStartRecord>> streams) {
  std::vector<DeviceStartRecord> out;
  for (auto& [device_id, s] : streams) {
    if (s.first_frame >= 0) {
      s.late_frames = s.first_frame - start_frame;
      s.first_timecode = Timecode::OfFrameCount(s.first_frame, house).ToString();
    }
    const std::string& id = device_id;  // clang before 16 cannot capture a structured binding
    auto it = std::find_if(out.begin(), out.end(), [&id](const DeviceStartRecord& d) { return d.device_id == id; });
    if (it == out.end()) {
      out.push_back(DeviceStartRecord{device_id});
      it = out.end() - 1;
    }
    it->streams.push_back(std::move(s));
  }
  for (DeviceStartRecord& d : out) {
    bool all = true;
    int64_t latest = start_frame;
    for (const StreamStartRecord& s : d.streams) {
      all = all && s.first_frame >= 0;
      latest = std::max(latest, s.first_frame);
    }
    if (!all) continue;
    d.first_frame = latest;
    d.late_frames = latest - start_frame;
    d.first_timecode = Timecode::OfFrameCount(latest, house).ToString();
  }
  return out;
}

void TakeRecorder::Wait() {
  std::unique_lock<std::mutex> lock(mu_);
  // On the clock: a replay's virtual time goes on while a command waits for the take to end.
  WaitUntilOr(*params_.clock, lock, cv_, std::numeric_limits<MonoNs>::max(), [&] { return IsTerminal(info_.state); });
}

void TakeRecorder::SetState(TakeState s, const std::string& failure) {
  TakeInfo changed;
  {
    std::lock_guard<std::mutex> lock(mu_);
    info_.state = s;
    if (!failure.empty()) info_.failure = failure;
    changed = info_;
  }
  params_.clock->NotifyAll(cv_);
  if (params_.on_change) params_.on_change(changed);
}

void TakeRecorder::AddHistory(CommandRecord entry) {
  std::lock_guard<std::mutex> lock(mu_);
  history_.push_back(std::move(entry));
}

TakeManifest TakeRecorder::Snapshot(TakeState state) const { return *SnapshotIf(state, true); }

std::optional<TakeManifest> TakeRecorder::SnapshotIf(TakeState state, bool wait) const {
  TakeManifest m = params_.manifest;
  const TakeTiming t = Timing();
  TakeInfo info;
  {
    std::lock_guard<std::mutex> lock(mu_);
    info = info_;
    m.device_logs = device_logs_;
    m.history.insert(m.history.end(), history_.begin(), history_.end());
  }
  m.state = TakeStateName(state);
  m.start_frame = t.start_frame;
  m.start_timecode = Timecode::OfFrameCount(t.start_frame, t.house).ToString();
  if (info.stop_frame) {
    m.stop_frame = *info.stop_frame;
    m.stop_timecode = Timecode::OfFrameCount(*info.stop_frame, t.house).ToString();
  }
  m.failure = info.failure;
  m.stop_reason = info.stop_reason;
  // The house fit as the take's own readings left it (its stop frame's), once that has come.
  std::optional<FitSnapshot> at_start, at_stop;
  {
    std::lock_guard<std::mutex> lock(fit_mu_);
    at_start = house_at_start_;
  }
  if (info.stop_frame) at_stop = params_.house->FitAt(*info.stop_frame);
  if (at_start && at_stop) {
    m.house_clock_fit = at_stop->fit;
    m.timecode_outliers = at_stop->timeline.outliers - at_start->timeline.outliers;
  } else {
    m.house_clock_fit = params_.house->fit_record();
    m.timecode_outliers = params_.house->stats().timeline.outliers - outliers_at_start_;
  }
  m.house_clock_fit.outliers = m.timecode_outliers;
  m.timecode_events.clear();
  bool free_ran = params_.house->lock() == LockState::kFreeRunning;
  for (const HouseClockEvent& e : params_.house->EventsBetween(started_ns_, params_.clock->Now())) {
    TimecodeEventRecord r;
    r.type = HouseClockEventName(e.type);
    r.house_frame = e.house_frame;
    r.timecode = Timecode::OfFrameCount(e.house_frame, t.house).ToString();
    r.detail = e.detail;
    m.timecode_events.push_back(std::move(r));
    free_ran = free_ran || e.type == HouseClockEvent::Type::kFreeRunning ||
               e.type == HouseClockEvent::Type::kJumpHeld || e.type == HouseClockEvent::Type::kNoSignal;
  }
  m.streams.clear();
  m.live_mic.clear();
  for (const auto& slot : slots_) {
    std::unique_lock<std::mutex> lock = LockSlot(*slot, wait);
    if (!lock.owns_lock()) return std::nullopt;
    slot->writer->Fill(t, &m.streams);
    slot->writer->FillLiveMic(&m.live_mic);
  }
  auto starts = DeviceStartsIf(wait);
  if (!starts) return std::nullopt;
  m.device_starts = std::move(*starts);
  if (free_ran) {
    for (StreamRecord& s : m.streams) s.free_running = true;
  }
  m.updated_utc = UtcNow();
  return m;
}

void TakeRecorder::NoteHouseAtStart() {
  std::lock_guard<std::mutex> lock(fit_mu_);
  if (!house_at_start_) house_at_start_ = params_.house->FitAt(*params_.info.start_frame);
}

TakeTiming TakeRecorder::Timing() const {
  TakeTiming t;
  t.house = params_.house->rate();
  t.clock_map = params_.house;
  t.start_frame = *params_.info.start_frame;
  t.start_utc_ns = params_.start_utc_ns;
  t.stop = &stop_frame_;
  t.timeout_ns = params_.device_timeout_s * 1e9;
  return t;
}

void TakeRecorder::Drive(WriterSlot* slot, const TakeTiming& t) {
  MonoNs last_flush = params_.clock->Now();
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      WaitUntilOr(*params_.clock, lock, cv_, params_.clock->Now() + 20 * kNsPerMs, [&] { return abort_ || stop_writers_; });
      if (abort_ || stop_writers_) return;
    }
    const MonoNs now = params_.clock->Now();
    bool finished = false;
    {
      std::lock_guard<std::mutex> lock(slot->mu);
      absl::Status status = slot->writer->Poll(t, now);
      if (status.ok() && now - last_flush >= kFlushPeriodNs) {
        last_flush = now;
        status = slot->writer->Flush();
      }
      if (!status.ok()) slot->status = status;
      finished = slot->finished = !status.ok() || slot->writer->done(t);
    }
    if (finished) slot->done.store(true, std::memory_order_release);
    if (finished) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        writer_event_ = true;
      }
      params_.clock->NotifyAll(cv_);
      return;
    }
  }
}

void TakeRecorder::Run() {
  const TakeTiming t = Timing();
  {
    std::lock_guard<std::mutex> lock(mu_);
    writers_running_ = slots_.size();
  }
  for (auto& slot : slots_) {
    WriterSlot* raw = slot.get();
    raw->thread = StartClockThread(params_.clock, [this, raw, t] {
      Drive(raw, t);
      std::lock_guard<std::mutex> lock(mu_);
      --writers_running_;
      params_.clock->NotifyAll(cv_);
    });
  }
  MonoNs last_manifest = params_.clock->Now();
  absl::Status failure = absl::OkStatus();
  bool aborted = false;
  for (;;) {
    TakeState state;
    {
      std::unique_lock<std::mutex> lock(mu_);
      WaitUntilOr(*params_.clock, lock, cv_, params_.clock->Now() + 100 * kNsPerMs, [&] { return abort_ || writer_event_; });
      writer_event_ = false;
      aborted = abort_;
      state = info_.state;
    }
    if (aborted) break;
    bool all_done = t.stop_frame().has_value();
    // Only a writer that is done is asked for its status: one busy writing (on a slow disk) is
    // not waited for here, so the take's thread never blocks behind a write.
    for (auto& slot : slots_) {
      if (!slot->done.load(std::memory_order_acquire)) {
        all_done = false;
        continue;
      }
      std::lock_guard<std::mutex> lock(slot->mu);
      if (!slot->status.ok() && failure.ok()) failure = slot->status;
    }
    if (!failure.ok() || all_done) break;
    NoteHouseAtStart();
    const MonoNs now = params_.clock->Now();
    if (now - last_manifest >= kFlushPeriodNs) {
      last_manifest = now;
      // The periodic manifest is best effort: a failure here is reported by the files. A writer
      // in the middle of a write is not waited for: the manifest is refreshed next time.
      if (auto m = SnapshotIf(state, false)) (void)WriteManifest(params_.info.path, *m);
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_writers_ = true;
  }
  params_.clock->NotifyAll(cv_);
  {
    // Waited for on the clock, not in join(): a writer in the middle of a (slow, virtual-time)
    // write needs the clock to move on.
    std::unique_lock<std::mutex> lock(mu_);
    WaitUntilOr(*params_.clock, lock, cv_, std::numeric_limits<MonoNs>::max(), [&] { return writers_running_ == 0; });
  }
  for (auto& slot : slots_) slot->thread.join();
  for (CaptureStream* s : params_.streams) {
    if (s->descriptor().kind == StreamKind::kAudio) s->HoldLine(false);
  }
  if (failure.ok() && !aborted && params_.device_log != nullptr && params_.log_holds != nullptr &&
      !params_.log_holds->WaitReleased(params_.clock->Now() + int64_t{kDeviceLogHoldMaxMs} * kNsPerMs)) {
    spdlog::warn("take {}: the device log closes with a device exchange still open after {} ms", params_.info.id,
                 kDeviceLogHoldMaxMs);
  }
  FinishDeviceLog();
  if (!failure.ok()) {
    Fail(failure);
    return;
  }
  if (aborted) {
    for (auto& slot : slots_) (void)slot->writer->Close();
    ::unlink(reserve_path_.c_str());
    TakeManifest m = Snapshot(TakeState::kAborted);
    ListWhatIsOnDisk(params_.info.path, &m);  // what an aborted take kept can be verified
    (void)WriteManifest(params_.info.path, m);
    SetState(TakeState::kAborted);
    return;
  }
  SetState(TakeState::kFinalizing);
  if (absl::Status s = Finalize(); !s.ok()) {
    Fail(s);
    return;
  }
  SetState(TakeState::kComplete);
}

void TakeRecorder::FinishDeviceLog() {
  if (params_.device_log == nullptr) return;
  std::vector<DeviceLogRecord> logs;
  if (absl::Status s = params_.device_log->Finish(params_.clock->Now(), &logs); !s.ok()) {
    // The log is a diagnostic beside the take: its failure (a full disk fails the take's own
    // files too) is said, and what it holds stays listed.
    spdlog::error("take {}: device log: {}", params_.info.id, std::string(s.message()));
  }
  params_.device_log.reset();
  std::lock_guard<std::mutex> lock(mu_);
  device_logs_ = std::move(logs);
}

void TakeRecorder::Fail(const absl::Status& status) {
  spdlog::error("take {} failed: {}", params_.info.id, std::string(status.message()));
  ::unlink(reserve_path_.c_str());  // room to close the files and write the manifest
  if (params_.budget != nullptr) params_.budget->Grant(params_.reserve_bytes);
  for (auto& slot : slots_) slot->writer->Salvage();
  {
    std::lock_guard<std::mutex> lock(mu_);
    info_.failure = std::string(status.message());
  }
  TakeManifest m = Snapshot(TakeState::kFailed);
  ListWhatIsOnDisk(params_.info.path, &m);
  if (absl::Status s = WriteManifest(params_.info.path, m); !s.ok()) {
    spdlog::error("take {}: manifest not written: {}", params_.info.id, std::string(s.message()));
  }
  SetState(TakeState::kFailed, std::string(status.message()));
}

absl::Status TakeRecorder::Finalize() {
  // Each writer closes its files (the last chunk, the summary, fdatasync) on its own thread.
  std::vector<absl::Status> closed(slots_.size());
  {
    std::mutex mu;
    std::condition_variable cv;
    size_t left = slots_.size();
    std::vector<std::thread> closers;
    for (size_t i = 0; i < slots_.size(); ++i) {
      closers.push_back(StartClockThread(params_.clock, [&, i] {
        closed[i] = slots_[i]->writer->Close();
        std::lock_guard<std::mutex> lock(mu);
        --left;
        params_.clock->NotifyAll(cv);
      }));
    }
    {
      // On the clock, as for the writers above.
      std::unique_lock<std::mutex> lock(mu);
      WaitUntilOr(*params_.clock, lock, cv, std::numeric_limits<MonoNs>::max(), [&] { return left == 0; });
    }
    for (auto& c : closers) c.join();
  }
  for (const absl::Status& s : closed) DUET_RETURN_IF_ERROR(s);
  TakeManifest m = Snapshot(TakeState::kFinalizing);
  FinalizeParams fp;
  fp.dir = params_.info.path;
  fp.house = params_.house->rate();
  fp.export_sample_rate = params_.export_sample_rate;
  fp.budget = params_.budget;
  fp.skeletons = params_.skeletons;
  fp.written_digest = [this](const std::string& rel_file) {
    std::optional<std::string> sha;
    for (const auto& slot : slots_) {
      if (!sha) sha = slot->writer->WrittenSha256(rel_file);
    }
    return sha;
  };
  DUET_RETURN_IF_ERROR(FinalizeBundle(fp, &m));
  ::unlink(reserve_path_.c_str());
  return WriteManifest(params_.info.path, m);
}

}  // namespace duet
