#include "daemon/service/monitor_service.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <mutex>

#include "absl/strings/str_cat.h"

namespace duet {
namespace {

void SetTimecode(int64_t frame, const FrameRate& rate, v1::Timecode* out) {
  const int64_t day = rate.frames_per_day();
  const int64_t f = ((frame % day) + day) % day;
  out->set_frame(f);
  out->set_label(Timecode::OfFrameCount(f, rate).ToString());
  out->mutable_rate()->set_num(rate.num());
  out->mutable_rate()->set_den(rate.den());
  out->mutable_rate()->set_drop_frame(rate.drop_frame());
}

v1::LockState ToProto(LockState s) {
  switch (s) {
    case LockState::kLocked: return v1::LOCK_STATE_LOCKED;
    case LockState::kAcquiring: return v1::LOCK_STATE_ACQUIRING;
    case LockState::kFreeRunning: return v1::LOCK_STATE_FREE_RUNNING;
    case LockState::kNoSignal: return v1::LOCK_STATE_NO_SIGNAL;
  }
  return v1::LOCK_STATE_UNSPECIFIED;
}

// Writes a FanOut subscription's items to one client, one write in flight at a time. The hub
// signals (on its publisher's thread) when something is queued; the reactor pops and writes,
// and pops again when the write is done. A subscription the hub ended (queue full for too long)
// finishes the call with RESOURCE_EXHAUSTED; while a write is stuck in a client that stopped
// reading, the call is cancelled instead (a Finish may not overtake a write).
template <typename Item, typename Msg>
class HubWriter final : public grpc::ServerWriteReactor<Msg> {
 public:
  using Convert = std::function<void(const Item&, uint64_t dropped_before, Msg*)>;
  // Items this watcher does not want (another actor's audio) are skipped; null: all.
  using Filter = std::function<bool(const Item&)>;

  HubWriter(grpc::CallbackServerContext* ctx, FanOut<Item>* hub, size_t queue, Convert convert, Filter filter = nullptr)
      : ctx_(ctx), hub_(hub), convert_(std::move(convert)), filter_(std::move(filter)) {
    sub_ = hub_->Subscribe(queue, [this] { Pump(); });
    Pump();
  }

  void OnWriteDone(bool ok) override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      writing_ = false;
      if (!ok) {
        FinishLocked(grpc::Status(grpc::StatusCode::CANCELLED, "the client went away"));
        return;
      }
    }
    Pump();
  }
  void OnCancel() override {
    std::lock_guard<std::mutex> lock(mu_);
    if (!writing_) FinishLocked(grpc::Status::CANCELLED);
    cancelled_ = true;
  }
  void OnDone() override {
    hub_->Unsubscribe(sub_);  // no signal reaches this reactor after it returns
    delete this;
  }

 private:
  void Pump() {
    std::lock_guard<std::mutex> lock(mu_);
    if (finished_) return;
    if (cancelled_) {
      if (!writing_) FinishLocked(grpc::Status::CANCELLED);
      return;
    }
    if (sub_->ended()) {
      if (writing_) {
        ctx_->TryCancel();
      } else {
        FinishLocked(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                  absl::StrCat("this client fell too far behind (", sub_->dropped(), " messages dropped)")));
      }
      return;
    }
    if (writing_) return;
    uint64_t dropped = 0;
    std::optional<Item> item = sub_->Pop(&dropped);
    while (item && filter_ && !filter_(*item)) {
      uint64_t more = 0;
      item = sub_->Pop(&more);
      dropped += more;
    }
    if (!item) return;
    msg_.Clear();
    convert_(*item, dropped, &msg_);
    writing_ = true;
    this->StartWrite(&msg_);
  }
  void FinishLocked(const grpc::Status& s) {
    if (finished_) return;
    finished_ = true;
    this->Finish(s);
  }

  grpc::CallbackServerContext* const ctx_;
  FanOut<Item>* const hub_;
  const Convert convert_;
  const Filter filter_;
  std::shared_ptr<typename FanOut<Item>::Subscription> sub_;
  std::mutex mu_;
  Msg msg_;
  bool writing_ = false, finished_ = false, cancelled_ = false;
};

// A call refused before it streams anything.
template <typename Msg>
class Refuse final : public grpc::ServerWriteReactor<Msg> {
 public:
  explicit Refuse(grpc::Status s = grpc::Status(grpc::StatusCode::UNAVAILABLE, "the studio has not started")) {
    this->Finish(s);
  }
  void OnDone() override { delete this; }
};

}  // namespace

grpc::ServerWriteReactor<v1::Meters>* MonitorService::WatchMeters(grpc::CallbackServerContext* ctx,
                                                                  const v1::WatchMetersRequest*) {
  if (studio_->monitor() == nullptr) return new Refuse<v1::Meters>();
  const FrameRate rate = studio_->house().rate();
  return new HubWriter<MeterUpdate, v1::Meters>(
      ctx, &studio_->monitor()->meters(), queue_, [rate](const MeterUpdate& u, uint64_t dropped, v1::Meters* out) {
        out->set_actor(u.actor);
        if (u.house_frame) SetTimecode(*u.house_frame, rate, out->mutable_timecode());
        out->set_capture_monotonic_ns(u.capture_ns);
        out->set_window_samples(static_cast<uint32_t>(u.samples));
        for (const MicMeterReading& r : u.mics) {
          v1::MicMeter* m = out->add_mics();
          m->set_mic(r.mic);
          m->set_peak_dbfs(r.peak_dbfs);
          m->set_rms_dbfs(r.rms_dbfs);
          m->set_clips(r.clips);
          m->set_live(r.live);
        }
        out->set_dropped_before(dropped);
      });
}

grpc::ServerWriteReactor<v1::AudioChunk>* MonitorService::WatchAudio(grpc::CallbackServerContext* ctx,
                                                                     const v1::WatchAudioRequest* req) {
  if (studio_->monitor() == nullptr) return new Refuse<v1::AudioChunk>();
  const std::string actor = req->actor(), mic = req->mic();
  bool known = false;
  for (Device* d : studio_->devices()) {
    for (const StreamDescriptor& s : d->info().streams) {
      if (s.kind != StreamKind::kAudio || s.actor != actor) continue;
      known = known || mic.empty() || std::find(s.channel_names.begin(), s.channel_names.end(), mic) != s.channel_names.end();
    }
  }
  if (!known) {
    return new Refuse<v1::AudioChunk>(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                                   absl::StrCat("no microphone \"", mic.empty() ? "live" : mic,
                                                                "\" for actor \"", actor, "\"")));
  }
  const FrameRate rate = studio_->house().rate();
  return new HubWriter<AudioChunk, v1::AudioChunk>(
      ctx, &studio_->monitor()->audio(), queue_,
      [rate](const AudioChunk& a, uint64_t dropped, v1::AudioChunk* out) {
        out->set_actor(a.actor);
        out->set_mic(a.mic);
        out->set_live(a.live);
        if (a.house_position) {
          SetTimecode(static_cast<int64_t>(std::floor(*a.house_position)), rate, out->mutable_timecode());
          out->set_house_frame_position(*a.house_position);
        }
        out->set_capture_monotonic_ns(a.capture_ns);
        out->set_sample_rate(LiveMonitor::kListenRate);
        std::string* pcm = out->mutable_pcm_s16le();
        pcm->resize(a.pcm.size() * 2);
        for (size_t i = 0; i < a.pcm.size(); ++i) {
          const auto v = static_cast<uint16_t>(a.pcm[i]);
          (*pcm)[2 * i] = static_cast<char>(v & 0xff);
          (*pcm)[2 * i + 1] = static_cast<char>(v >> 8);
        }
        out->set_dropped_before(dropped);
      },
      [actor, mic](const AudioChunk& a) { return a.actor == actor && (mic.empty() ? a.live : a.mic == mic); });
}

grpc::ServerWriteReactor<v1::TimecodeStatus>* MonitorService::WatchTimecode(grpc::CallbackServerContext* ctx,
                                                                            const v1::WatchTimecodeRequest*) {
  if (studio_->monitor() == nullptr) return new Refuse<v1::TimecodeStatus>();
  const FrameRate rate = studio_->house().rate();
  return new HubWriter<TimecodeUpdate, v1::TimecodeStatus>(
      ctx, &studio_->monitor()->timecode(), queue_,
      [rate](const TimecodeUpdate& u, uint64_t dropped, v1::TimecodeStatus* out) {
        if (u.house_frame) SetTimecode(*u.house_frame, rate, out->mutable_timecode());
        out->set_lock(ToProto(u.lock));
        out->set_drift_ppm(u.drift_ppm);
        out->set_capture_monotonic_ns(u.capture_ns);
        out->set_dropped_before(dropped);
      });
}

}  // namespace duet
