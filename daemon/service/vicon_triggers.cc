#include "daemon/service/vicon_triggers.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "spdlog/spdlog.h"

namespace duet {

std::string SlateFromViconName(const std::string& name) {
  std::string s;
  for (const char c : name) {
    const bool ok = (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
                    c == '.' || c == ' ';
    s += ok ? c : '_';
    if (s.size() == 64) break;
  }
  while (!s.empty() && (s.front() == '.' || s.front() == ' ')) s.erase(s.begin());
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s.empty() ? std::string("vicon") : s;
}

absl::StatusOr<std::unique_ptr<ViconTriggers>> ViconTriggers::Start(Studio* studio, ViconTriggerConfig config,
                                                                    const Clock* clock, const DeviceReplay* replay) {
  std::unique_ptr<ViconTriggers> t(new ViconTriggers(studio, std::move(config), clock));
  ViconTriggers* self = t.get();
  auto endpoint = ViconTriggerEndpoint::Start(
      t->config_.send, t->config_.listen, clock,
      [self](const ViconTrigger& trig, const std::string& source, MonoNs arrival) { self->OnTrigger(trig, source, arrival); },
      studio->device_log()->Seam(kDeviceId, "udp", kDatagramSchema), replay);
  if (!endpoint.ok()) return endpoint.status();
  t->endpoint_ = std::move(*endpoint);
  if (!t->config_.send.empty()) {
    t->events_ = studio->events().Subscribe(256);
    t->watcher_ = std::thread([self] { self->WatchTakes(); });
    studio->AddReadinessCheck({std::string(kReadinessId), [self] { return self->ReadinessProblem(); }});
  }
  return t;
}

ViconTriggers::~ViconTriggers() {
  studio_->RemoveReadinessCheck(std::string(kReadinessId));
  if (events_) {
    studio_->events().Unsubscribe(events_);
  }
  if (watcher_.joinable()) watcher_.join();
  endpoint_.reset();  // joins the receive thread before the members it calls go
}

std::string ViconTriggers::ReadinessProblem() const {
  std::lock_guard<std::mutex> lock(error_mu_);
  return last_send_error_;
}

ViconTriggerCounts ViconTriggers::counts() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counts_;
}

absl::StatusOr<std::string> ViconTriggers::LabelAt(MonoNs t, int64_t not_before) const {
  const auto frame = studio_->house().FrameAt(t);
  if (!frame) return absl::UnavailableError("house timecode is not locked");
  const FrameRate rate = studio_->house().rate();
  auto tc = Timecode::FromFrames(std::max(static_cast<int64_t>(std::ceil(*frame - 1e-6)), not_before), rate);
  if (!tc.ok()) return tc.status();
  return tc->ToString();
}

int64_t ViconTriggers::DelayMsUntil(int64_t house_frame) const {
  const auto at = studio_->house().MonoOfFrame(static_cast<double>(house_frame));
  if (!at) return 0;
  return std::max<int64_t>(0, (*at - clock_->Now()) / 1'000'000);
}

void ViconTriggers::OnTrigger(const ViconTrigger& t, const std::string& source, MonoNs arrival) {
  const MonoNs at = arrival + static_cast<MonoNs>(t.delay_ms) * 1'000'000;
  // Held while the studio acts on the trigger, so that the take watcher, which announces takes
  // to the peers, knows which peer started (or ended) a take before it sees the take change.
  std::unique_lock<std::mutex> lock(mu_);
  auto refuse = [&](const absl::Status& s) {
    spdlog::warn("Vicon {} \"{}\" from {} refused: {}", ViconTriggerTypeName(t.type), t.name, source, std::string(s.message()));
    ++counts_.refused;
  };
  if (t.type == ViconTrigger::Type::kStart) {
    const StudioSnapshot snap = studio_->Snapshot();
    if (!snap.current_take || snap.current_take->state != TakeState::kArmed) {
      ArmRequest arm;
      arm.slate = SlateFromViconName(t.name);
      arm.notes = t.notes;
      if (!t.description.empty()) arm.scenario["vicon_description"] = t.description;
      arm.who = absl::StrCat("vicon ", source);
      if (auto armed = studio_->Arm(arm); !armed.ok()) return refuse(armed.status());
    }
    auto label = LabelAt(at);
    if (!label.ok()) return refuse(label.status());
    // Recorded first: the take's change reaches the watcher as soon as it starts.
    pending_source_ = source;
    StartRequest start;
    start.at_label = *label;
    start.who = absl::StrCat("vicon ", source);
    auto started = studio_->StartTake(start);
    pending_source_.clear();
    if (!started.ok()) return refuse(started.status());
    spdlog::info("Vicon CaptureStart \"{}\" from {}: take {} starts at {}", t.name, source, started->id, *label);
    started_by_[started->id] = source;
    ++counts_.takes_started;
    return;
  }
  if (t.type == ViconTrigger::Type::kStop) {
    const StudioSnapshot snap = studio_->Snapshot();
    if (snap.current_take) started_by_.emplace(snap.current_take->id, source);  // nothing goes back to the peer that stopped it
    if (t.result == "CANCEL") {
      auto aborted = studio_->AbortTake(absl::StrCat("vicon ", source));
      if (!aborted.ok()) return refuse(aborted.status());
      ++counts_.takes_aborted;
      return;
    }
    // A stop that arrives before the start frame has come ends the take on its first frame.
    const int64_t after_start =
        snap.current_take && snap.current_take->start_frame ? *snap.current_take->start_frame + 1 : 0;
    auto label = LabelAt(at, after_start);
    if (!label.ok()) return refuse(label.status());
    StopRequest stop;
    stop.at_label = *label;
    stop.who = absl::StrCat("vicon ", source);
    auto stopped = studio_->StopTake(stop);
    if (stopped.status().code() == absl::StatusCode::kOutOfRange) {
      // Its moment passed while it was on its way: Vicon has stopped, so the take stops now.
      stop.at_label.reset();
      stopped = studio_->StopTake(stop);
    }
    if (!stopped.ok()) return refuse(stopped.status());
    ++counts_.takes_stopped;
    return;
  }
  // CaptureComplete: the peer finished writing; nothing for the studio to do.
}

void ViconTriggers::WatchTakes() {
  while (true) {
    auto e = events_->Next(500, nullptr);
    if (!e) {
      if (events_->closed()) return;
      continue;
    }
    if (e->type != StudioEvent::Type::kTakeChanged) continue;
    const TakeInfo& take = e->take;
    ViconTrigger t;
    t.name = take.id;
    t.database_path = config_.database_path;
    std::string except;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (auto it = started_by_.find(take.id); it != started_by_.end()) except = it->second;
      if (except.empty() && !pending_source_.empty() && take.state == TakeState::kRecording) except = pending_source_;
      const bool started = start_sent_.count(take.id) > 0;
      const bool stopped = stop_sent_.count(take.id) > 0;
      if (take.state == TakeState::kRecording && take.start_frame && !started) {
        t.type = ViconTrigger::Type::kStart;
        t.notes = take.notes;
        for (const auto& [k, v] : take.scenario) absl::StrAppend(&t.description, t.description.empty() ? "" : "; ", k, "=", v);
        t.delay_ms = DelayMsUntil(*take.start_frame);
        start_sent_.insert(take.id);
      } else if (started && !stopped &&
                 ((take.state == TakeState::kStopping && take.stop_frame) || take.state == TakeState::kFinalizing ||
                  take.state == TakeState::kComplete)) {
        t.type = ViconTrigger::Type::kStop;
        t.result = "SUCCESS";
        t.delay_ms = take.stop_frame ? DelayMsUntil(*take.stop_frame) : 0;
        stop_sent_.insert(take.id);
      } else if (started && !stopped && (take.state == TakeState::kAborted || take.state == TakeState::kFailed)) {
        t.type = ViconTrigger::Type::kStop;
        t.result = "CANCEL";
        stop_sent_.insert(take.id);
      } else {
        continue;
      }
    }
    auto sent = endpoint_->Send(t, except);
    {
      std::lock_guard<std::mutex> lock(error_mu_);
      last_send_error_ = sent.ok() ? std::string()
                                   : absl::StrCat("the last ", ViconTriggerTypeName(t.type), " reached no Vicon system: ",
                                                  std::string(sent.status().message()));
    }
    if (!sent.ok()) {
      spdlog::warn("Vicon {} for {}: {}", ViconTriggerTypeName(t.type), take.id, std::string(sent.status().message()));
    } else {
      spdlog::info("Vicon {} sent for {} (packet {}, delay {} ms)", ViconTriggerTypeName(t.type), take.id, *sent, t.delay_ms);
    }
  }
}

}  // namespace duet
