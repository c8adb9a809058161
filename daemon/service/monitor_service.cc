#include "daemon/service/monitor_service.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <mutex>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "daemon/service/access_check.h"
#include "daemon/service/proto_convert.h"

namespace duet {
namespace {

// Writes a FanOut subscription's items to one client, one write in flight at a time. The hub
// signals (on its publisher's thread) when something is queued; the reactor pops and writes,
// and pops again when the write is done. A subscription the hub ended (queue full for too long)
// finishes the call with RESOURCE_EXHAUSTED once the write in flight is done (a Finish may not
// overtake a write); a client stuck on that write for as long again is cancelled.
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
      if (!writing_) {
        FinishLocked(grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                                  absl::StrCat("this client fell too far behind (", sub_->dropped(), " messages dropped)")));
        return;
      }
      // The write in flight must complete before the status can follow it: a client that reads
      // again gets RESOURCE_EXHAUSTED after it; one that stays stuck as long again is cancelled.
      const MonoNs now = hub_->clock()->Now();
      if (ended_seen_ns_ == 0) ended_seen_ns_ = now;
      if (now - ended_seen_ns_ > hub_->slow_limit_ns() && !cancel_sent_) {
        cancel_sent_ = true;
        ctx_->TryCancel();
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
  bool writing_ = false, finished_ = false, cancelled_ = false, cancel_sent_ = false;
  MonoNs ended_seen_ns_ = 0;  // when the hub's end was first seen with a write in flight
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

// INVALID_ARGUMENT naming the studio's actors when `actor` is none of them ("" is every actor).
grpc::Status CheckActor(const Studio& studio, const std::string& actor) {
  if (actor.empty()) return grpc::Status::OK;
  std::set<std::string> actors;
  for (Device* d : studio.devices()) {
    for (const StreamDescriptor& s : d->info().streams) {
      if (!s.actor.empty()) actors.insert(s.actor);
    }
  }
  if (actors.count(actor)) return grpc::Status::OK;
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                      absl::StrCat("unknown actor \"", actor, "\" (actors: ", absl::StrJoin(actors, ", "), ")"));
}

}  // namespace

grpc::ServerWriteReactor<v1::Meters>* MonitorService::WatchMeters(grpc::CallbackServerContext* ctx,
                                                                  const v1::WatchMetersRequest* req) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "WatchMeters", &caller); !a.ok()) return new Refuse<v1::Meters>(a);
  if (studio_->monitor() == nullptr) return new Refuse<v1::Meters>();
  if (grpc::Status a = CheckActor(*studio_, req->actor()); !a.ok()) return new Refuse<v1::Meters>(a);
  const std::string actor = req->actor();
  const FrameRate rate = studio_->house().rate();
  return new HubWriter<MeterUpdate, v1::Meters>(
      ctx, &studio_->monitor()->meters(), queue_, [rate](const MeterUpdate& u, uint64_t dropped, v1::Meters* out) {
        out->set_actor(u.actor);
        if (u.house_frame) ToProto(*u.house_frame, rate, out->mutable_timecode());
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
      },
      [actor](const MeterUpdate& u) { return actor.empty() || u.actor == actor; });
}

grpc::ServerWriteReactor<v1::AudioChunk>* MonitorService::WatchAudio(grpc::CallbackServerContext* ctx,
                                                                     const v1::WatchAudioRequest* req) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "WatchAudio", &caller); !a.ok()) return new Refuse<v1::AudioChunk>(a);
  if (studio_->monitor() == nullptr) return new Refuse<v1::AudioChunk>();
  if (grpc::Status a = CheckActor(*studio_, req->actor()); !a.ok() || req->actor().empty()) {
    return new Refuse<v1::AudioChunk>(a.ok() ? grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "which actor?") : a);
  }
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
          ToProto(static_cast<int64_t>(std::floor(*a.house_position)), rate, out->mutable_timecode());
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
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "WatchTimecode", &caller); !a.ok()) return new Refuse<v1::TimecodeStatus>(a);
  if (studio_->monitor() == nullptr) return new Refuse<v1::TimecodeStatus>();
  const FrameRate rate = studio_->house().rate();
  return new HubWriter<TimecodeUpdate, v1::TimecodeStatus>(
      ctx, &studio_->monitor()->timecode(), queue_,
      [rate](const TimecodeUpdate& u, uint64_t dropped, v1::TimecodeStatus* out) {
        if (u.house_frame) ToProto(*u.house_frame, rate, out->mutable_timecode());
        out->set_lock(ToProto(u.lock));
        out->set_drift_ppm(u.drift_ppm);
        out->set_capture_monotonic_ns(u.capture_ns);
        out->set_dropped_before(dropped);
        out->set_source(u.source);
        out->set_has_source_level(u.source_level_dbfs.has_value());
        if (u.source_level_dbfs) out->set_source_level_dbfs(*u.source_level_dbfs);
      });
}

namespace {

void ToProto(const PreviewImage& p, v1::PreviewImage* out) {
  out->set_jpeg(p.jpeg);
  out->set_width(static_cast<uint32_t>(p.width));
  out->set_height(static_cast<uint32_t>(p.height));
  out->set_source_width(static_cast<uint32_t>(p.source_width));
  out->set_source_height(static_cast<uint32_t>(p.source_height));
  out->set_legend_min_mm(p.legend_min_mm);
  out->set_legend_max_mm(p.legend_max_mm);
}

}  // namespace

grpc::ServerWriteReactor<v1::FaceUpdate>* MonitorService::WatchFace(grpc::CallbackServerContext* ctx,
                                                                    const v1::WatchFaceRequest* req) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "WatchFace", &caller); !a.ok()) return new Refuse<v1::FaceUpdate>(a);
  if (studio_->monitor() == nullptr) return new Refuse<v1::FaceUpdate>();
  FanOut<FaceItem>* hub = studio_->monitor()->face(req->actor());
  if (hub == nullptr) {
    return new Refuse<v1::FaceUpdate>(grpc::Status(
        grpc::StatusCode::INVALID_ARGUMENT, absl::StrCat("actor \"", req->actor(), "\" has no head rig or phone")));
  }
  const double max_fps = studio_->monitor()->options().max_preview_fps;
  if (!(req->fps() >= 0) || !std::isfinite(req->fps())) {
    return new Refuse<v1::FaceUpdate>(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                                                   absl::StrCat("fps must be 0 (", max_fps, ") up to ", max_fps)));
  }
  const double fps = req->fps() == 0 ? max_fps : std::min(req->fps(), max_fps);
  const FrameRate rate = studio_->house().rate();
  // This watcher's own rate: a frame of each kind once its period has passed (the hub samples
  // at the fastest rate anyone may ask for). Called only under the writer's lock.
  struct Pacer {
    MonoNs next_due[3] = {0, 0, 0};
  };
  auto pacer = std::make_shared<Pacer>();
  const auto period = static_cast<MonoNs>(1e9 / fps);
  const auto slack = static_cast<MonoNs>(0.5e9 / max_fps);
  return new HubWriter<FaceItem, v1::FaceUpdate>(
      ctx, hub, queue_,
      [rate](const FaceItem& u, uint64_t dropped, v1::FaceUpdate* out) {
        out->set_actor(u->actor);
        if (u->house_frame) ToProto(*u->house_frame, rate, out->mutable_timecode());
        out->set_capture_monotonic_ns(u->capture_ns);
        out->set_stream_frame(u->stream_frame);
        out->set_dropped_before(dropped);
        switch (u->kind) {
          case FaceUpdate::Kind::kColor: ToProto(u->image, out->mutable_color()); break;
          case FaceUpdate::Kind::kDepth: ToProto(u->image, out->mutable_depth()); break;
          case FaceUpdate::Kind::kWeights: {
            v1::FaceValues* w = out->mutable_weights();
            for (size_t i = 0; i < 52; ++i) w->add_blendshapes(u->weights[i]);
            w->set_head_yaw(u->weights[52]);
            w->set_head_pitch(u->weights[53]);
            w->set_head_roll(u->weights[54]);
            for (size_t i = 55; i < 58; ++i) w->add_left_eye(u->weights[i]);
            for (size_t i = 58; i < 61; ++i) w->add_right_eye(u->weights[i]);
            break;
          }
        }
      },
      [pacer, period, slack](const FaceItem& u) {
        MonoNs& due = pacer->next_due[static_cast<int>(u->kind)];
        if (u->capture_ns + slack < due) return false;
        due = std::max(due, u->capture_ns - slack) + period;
        return true;
      });
}

grpc::ServerWriteReactor<v1::MocapStatus>* MonitorService::WatchMocap(grpc::CallbackServerContext* ctx,
                                                                     const v1::WatchMocapRequest*) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "WatchMocap", &caller); !a.ok()) return new Refuse<v1::MocapStatus>(a);
  if (studio_->monitor() == nullptr) return new Refuse<v1::MocapStatus>();
  if (!studio_->monitor()->has_mocap()) {
    return new Refuse<v1::MocapStatus>(
        grpc::Status(grpc::StatusCode::FAILED_PRECONDITION, "this studio has no mocap stream"));
  }
  const FrameRate rate = studio_->house().rate();
  return new HubWriter<MocapUpdate, v1::MocapStatus>(
      ctx, &studio_->monitor()->mocap(), queue_, [rate](const MocapUpdate& u, uint64_t dropped, v1::MocapStatus* out) {
        if (u.house_frame) ToProto(*u.house_frame, rate, out->mutable_timecode());
        out->set_capture_monotonic_ns(u.capture_ns);
        out->set_stream_frame(u.stream_frame);
        out->set_achieved_hz(u.achieved_hz);
        out->set_nominal_hz(u.nominal_hz);
        for (const ActorRoot& r : u.actors) {
          v1::ActorRoot* a = out->add_actors();
          a->set_actor(r.actor);
          a->set_tracked(r.tracked);
          a->set_x_mm(r.position_mm[0]);
          a->set_y_mm(r.position_mm[1]);
          a->set_z_mm(r.position_mm[2]);
          a->set_heading_deg(r.heading_deg);
          a->set_segments_visible(static_cast<uint32_t>(r.segments_visible));
          a->set_segments_expected(static_cast<uint32_t>(r.segments_expected));
        }
        out->set_dropped_before(dropped);
      });
}

}  // namespace duet
