#include "daemon/service/studio_service.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "daemon/service/access_check.h"
#include "daemon/service/proto_convert.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

v1::TakeState ToProto(TakeState s) {
  switch (s) {
    case TakeState::kIdle: return v1::TAKE_STATE_IDLE;
    case TakeState::kArmed: return v1::TAKE_STATE_ARMED;
    case TakeState::kRecording: return v1::TAKE_STATE_RECORDING;
    case TakeState::kStopping: return v1::TAKE_STATE_STOPPING;
    case TakeState::kFinalizing: return v1::TAKE_STATE_FINALIZING;
    case TakeState::kComplete: return v1::TAKE_STATE_COMPLETE;
    case TakeState::kFailed: return v1::TAKE_STATE_FAILED;
    case TakeState::kAborted: return v1::TAKE_STATE_ABORTED;
    case TakeState::kRecovered: return v1::TAKE_STATE_RECOVERED;
  }
  return v1::TAKE_STATE_UNSPECIFIED;
}

void ToProto(const DeviceReadiness& r, v1::DeviceReadiness* out) {
  out->set_device_id(r.device_id);
  out->set_ready(r.ready);
  out->set_reason(r.reason);
}

void ToProto(const TakeInfo& t, const FrameRate& rate, v1::Take* out) {
  out->set_id(t.id);
  out->set_slate(t.slate);
  out->set_take_number(static_cast<uint32_t>(t.take_number));
  out->set_state(ToProto(t.state));
  if (t.start_frame) ToProto(*t.start_frame, rate, out->mutable_start());
  if (t.stop_frame) ToProto(*t.stop_frame, rate, out->mutable_stop());
  out->set_path(t.path);
  out->set_failure(t.failure);
  for (const auto& [k, v] : t.scenario) (*out->mutable_scenario())[k] = v;
  out->set_notes(t.notes);
  out->set_shot(t.shot);
  out->set_select(t.select);
  out->set_stop_reason(t.stop_reason);
  out->set_bytes(static_cast<uint64_t>(std::max<int64_t>(t.bytes, 0)));
  out->set_length_s(t.length_s);
  out->set_verify(t.verify);
  for (const OffloadStatus& o : t.offload) {
    v1::TakeOffload* po = out->add_offload();
    po->set_target(o.target);
    po->set_state(o.state);
    po->set_detail(o.detail);
    po->set_bytes_done(static_cast<uint64_t>(std::max<int64_t>(o.bytes_done, 0)));
    po->set_bytes_total(static_cast<uint64_t>(std::max<int64_t>(o.bytes_total, 0)));
    po->set_updated_utc(o.updated_utc);
  }
  out->set_released(t.released);
  for (const DeviceReadiness& r : t.not_ready) ToProto(r, out->add_not_ready());
  for (const DeviceStartRecord& d : t.device_starts) {
    v1::DeviceStart* pd = out->add_device_starts();
    pd->set_device_id(d.device_id);
    if (d.first_frame >= 0) ToProto(d.first_frame, rate, pd->mutable_first());
    pd->set_late_frames(d.late_frames);
    for (const StreamStartRecord& st : d.streams) {
      v1::StreamStart* ps = pd->add_streams();
      ps->set_stream(st.stream);
      if (st.first_frame >= 0) ToProto(st.first_frame, rate, ps->mutable_first());
      ps->set_late_frames(st.late_frames);
    }
  }
}

void ToProto(const ShotStatus& st, v1::Shot* out) {
  const Shot& s = st.shot;
  out->set_id(s.id);
  out->set_relationship(s.relationship);
  out->set_emotion(s.emotion);
  out->set_character_setup(s.character_setup);
  out->set_scenario(s.scenario);
  for (const std::string& a : s.actors) out->add_actors(a);
  out->set_planned_s(s.planned_s.value_or(0));
  for (const auto& [k, v] : s.extra) (*out->mutable_extra())[k] = v;
  out->set_captured(st.captured);
  out->set_good(st.good);
  out->set_open(st.open());
}

void ToProto(const DeviceStatus& d, v1::Device* out) {
  out->set_id(d.info.id);
  out->set_kind(d.info.kind);
  out->set_backend(d.info.backend);
  out->set_health(d.lost ? v1::DEVICE_HEALTH_LOST : d.degraded ? v1::DEVICE_HEALTH_DEGRADED : v1::DEVICE_HEALTH_OK);
  out->set_detail(d.detail);
  for (const StreamStatus& s : d.streams) {
    v1::Stream* ps = out->add_streams();
    ps->set_name(s.descriptor.name);
    ps->set_kind(StreamKindName(s.descriptor.kind));
    ps->set_actor(s.descriptor.actor);
    ps->set_rate(s.descriptor.rate.ToString());
    ps->set_fitted_rate_hz(s.fit.fitted_rate_hz);
    ps->set_received(s.stats.received);
    ps->set_jitter_rms_ms(s.fit.residual_rms_ns / 1e6);
  }
}

}  // namespace

grpc::Status ToGrpcStatus(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // absl::StatusCode values are gRPC's codes.
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

grpc::Status StudioService::GetStatus(grpc::ServerContext* ctx, const v1::GetStatusRequest*,
                                      v1::StudioStatus* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "GetStatus", &caller); !a.ok()) return a;
  const StudioSnapshot s = studio_->Snapshot();
  const FrameRate& rate = studio_->house().rate();
  out->set_caller_role(RoleName(caller.role));
  out->set_caller(caller.who);
  if (s.now) ToProto(s.now->frames(), rate, out->mutable_house_timecode());
  out->set_lock(ToProto(s.lock));
  out->set_house_drift_ppm(s.house_drift_ppm);
  for (const DeviceStatus& d : s.devices) ToProto(d, out->add_devices());
  out->mutable_disk()->set_path(s.disk_path);
  out->mutable_disk()->set_free_bytes(s.disk_free_bytes);
  out->mutable_disk()->set_total_bytes(s.disk_total_bytes);
  out->mutable_disk()->set_bytes_per_s(s.disk.bytes_per_s);
  out->mutable_disk()->set_basis(s.disk.basis);
  out->mutable_disk()->set_reserve_bytes(static_cast<uint64_t>(std::max<int64_t>(s.disk.reserve_bytes, 0)));
  out->mutable_disk()->set_seconds_left(s.disk.seconds_left);
  out->mutable_disk()->set_forecast(s.disk.Text());
  if (s.current_take) ToProto(*s.current_take, rate, out->mutable_current_take());
  if (s.last_ended_take) ToProto(*s.last_ended_take, rate, out->mutable_last_take());
  out->set_version("duet 0.1.0");
  return grpc::Status::OK;
}

grpc::Status StudioService::ListDevices(grpc::ServerContext* ctx, const v1::ListDevicesRequest*,
                                        v1::ListDevicesResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "ListDevices", &caller); !a.ok()) return a;
  for (const DeviceStatus& d : studio_->Snapshot().devices) ToProto(d, out->add_devices());
  return grpc::Status::OK;
}

grpc::Status StudioService::GetReadiness(grpc::ServerContext* ctx, const v1::GetReadinessRequest*,
                                         v1::ReadinessResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "GetReadiness", &caller); !a.ok()) return a;
  bool all = true;
  for (const DeviceReadiness& r : studio_->Readiness()) {
    ToProto(r, out->add_devices());
    all = all && r.ready;
  }
  out->set_ready(all);
  return grpc::Status::OK;
}

StudioService::StudioService(Studio* studio, std::shared_ptr<const AccessPolicy> access)
    : studio_(studio),
      access_(access != nullptr ? std::move(access) : std::make_shared<const AccessPolicy>()),
      commands_(studio) {}

grpc::Status StudioService::Allow(const grpc::ServerContext* ctx, Role needed, const char* what, Caller* caller) const {
  return CheckAccess(*access_, ctx, needed, what, caller);
}

grpc::Status StudioService::ArmTake(grpc::ServerContext* ctx, const v1::ArmTakeRequest* req, v1::Take* out) {
  // Arming over an existing take deletes it: an admin's call.
  Caller caller;
  if (grpc::Status a = Allow(ctx, req->overwrite() ? Role::kAdmin : Role::kOperator,
                             req->overwrite() ? "ArmTake with overwrite" : "ArmTake", &caller);
      !a.ok()) {
    return a;
  }
  return Answer(commands_.Arm(*req, caller, ctx != nullptr ? ctx->peer() : ""), out);
}

grpc::Status StudioService::StartTake(grpc::ServerContext* ctx, const v1::StartTakeRequest* req, v1::Take* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "StartTake", &caller); !a.ok()) return a;
  return Answer(commands_.Start(*req, caller, ctx != nullptr ? ctx->peer() : ""), out);
}

grpc::Status StudioService::StopTake(grpc::ServerContext* ctx, const v1::StopTakeRequest* req, v1::Take* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "StopTake", &caller); !a.ok()) return a;
  return Answer(commands_.Stop(*req, caller, ctx != nullptr ? ctx->peer() : ""), out);
}

grpc::Status StudioService::AbortTake(grpc::ServerContext* ctx, const v1::AbortTakeRequest* req, v1::Take* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "AbortTake", &caller); !a.ok()) return a;
  return Answer(commands_.Abort(*req, caller, ctx != nullptr ? ctx->peer() : ""), out);
}

grpc::Status StudioService::Answer(const absl::StatusOr<TakeInfo>& t, v1::Take* out) const {
  if (!t.ok()) return ToGrpcStatus(t.status());
  ToProto(*t, studio_->house().rate(), out);
  return grpc::Status::OK;
}

grpc::Status StudioService::ListTakes(grpc::ServerContext* ctx, const v1::ListTakesRequest* req,
                                      v1::ListTakesResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "ListTakes", &caller); !a.ok()) return a;
  std::vector<TakeFolderProblem> problems;
  std::string next;
  TakeQuery q;
  q.page_size = req->page_size();
  q.after = req->page_token();
  q.state = req->state();
  q.select = req->select();
  q.shot = req->shot();
  for (const std::string& kv : req->where()) {
    const size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) {
      return ToGrpcStatus(absl::InvalidArgumentError(absl::StrCat("where '", kv, "': key=value")));
    }
    q.keys.emplace_back(kv.substr(0, eq), kv.substr(eq + 1));
  }
  q.notes_contains = req->notes_contains();
  q.from_utc = req->from_utc();
  q.to_utc = req->to_utc();
  auto page = studio_->QueryTakes(q, &next, &problems);
  if (!page.ok()) return ToGrpcStatus(page.status());
  for (const TakeInfo& t : *page) ToProto(t, studio_->house().rate(), out->add_takes());
  out->set_next_page_token(next);
  for (const TakeFolderProblem& p : problems) {
    v1::TakeFolderProblem* o = out->add_problems();
    o->set_path(p.path);
    o->set_id(p.id);
    o->set_problem(p.problem);
  }
  return grpc::Status::OK;
}

grpc::Status StudioService::GetTake(grpc::ServerContext* ctx, const v1::GetTakeRequest* req, v1::TakeDetail* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "GetTake", &caller); !a.ok()) return a;
  auto t = studio_->GetTake(req->id());
  if (!t.ok()) return ToGrpcStatus(t.status());
  ToProto(t->first, studio_->house().rate(), out->mutable_take());
  out->set_manifest_json(t->second);
  return grpc::Status::OK;
}

grpc::Status StudioService::VerifyTake(grpc::ServerContext* ctx, const v1::VerifyTakeRequest* req,
                                       v1::VerifyTakeResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "VerifyTake", &caller); !a.ok()) return a;
  auto r = studio_->Verify(req->id());
  if (!r.ok()) return ToGrpcStatus(r.status());
  out->set_ok(r->ok);
  out->set_state(r->state);
  for (const auto& p : r->problems) out->add_problems(p);
  for (const auto& c : r->checked) out->add_checked(c);
  return grpc::Status::OK;
}

void StudioService::SetPhones(std::shared_ptr<PhoneTakes> phones) {
  std::lock_guard<std::mutex> lock(phones_mu_);
  phones_ = std::move(phones);
}

grpc::Status StudioService::FetchPhoneFiles(grpc::ServerContext* ctx, const v1::FetchPhoneFilesRequest* req,
                                            v1::FetchPhoneFilesResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "FetchPhoneFiles", &caller); !a.ok()) return a;
  std::shared_ptr<PhoneTakes> phones;
  {
    std::lock_guard<std::mutex> lock(phones_mu_);
    phones = phones_;
  }
  if (phones == nullptr || phones->phones() == 0) {
    return ToGrpcStatus(absl::FailedPreconditionError("no phone is configured (actors[].phone)"));
  }
  auto records = phones->FetchPhoneFiles(req->id(), caller.who);
  spdlog::info("{}: fetch-phone {}{}", Describe(caller, ctx), req->id(), records.ok() ? "" : absl::StrCat(" refused: ", records.status().message()));
  if (!records.ok()) return ToGrpcStatus(records.status());
  for (const PhoneRecord& r : *records) {
    v1::PhoneTake* p = out->add_phones();
    p->set_actor(r.actor);
    p->set_state(r.state);
    p->set_detail(r.detail);
    for (const PhoneFileRecord& f : r.files) {
      v1::PhoneFile* pf = p->add_files();
      pf->set_kind(f.kind);
      pf->set_file(f.file);
      pf->set_phone_path(f.phone_path);
      pf->set_bytes(static_cast<uint64_t>(f.bytes));
      pf->set_sha256(f.sha256);
    }
    for (const std::string& w : r.warnings) p->add_warnings(w);
  }
  return grpc::Status::OK;
}

grpc::Status StudioService::WatchEvents(grpc::ServerContext* ctx, const v1::WatchEventsRequest*,
                                        grpc::ServerWriter<v1::Event>* writer) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "WatchEvents", &caller); !a.ok()) return a;
  auto sub = studio_->events().Subscribe();
  while (!ctx->IsCancelled()) {
    uint64_t dropped = 0;
    auto e = sub->Next(200, &dropped);
    if (!e) {
      if (sub->closed()) return grpc::Status::OK;
      continue;
    }
    v1::Event pe;
    pe.set_monotonic_ns(e->monotonic_ns);
    pe.set_dropped_before(dropped);
    if (e->type == StudioEvent::Type::kTakeChanged) {
      ToProto(e->take, studio_->house().rate(), pe.mutable_take_changed());
    } else if (e->type == StudioEvent::Type::kLiveMic) {
      pe.mutable_live_mic()->set_actor(e->actor);
      pe.mutable_live_mic()->set_mic(e->mic);
      pe.mutable_live_mic()->set_reason(e->detail);
      const FrameRate& rate = studio_->house().rate();
      const int64_t day = rate.frames_per_day();
      ToProto(((e->house_frame % day) + day) % day, rate, pe.mutable_live_mic()->mutable_at());
    } else if (e->type == StudioEvent::Type::kTimecode) {
      pe.mutable_timecode()->set_type(e->timecode_type);
      pe.mutable_timecode()->set_detail(e->detail);
      const FrameRate& rate = studio_->house().rate();
      const int64_t day = rate.frames_per_day();
      ToProto(((e->house_frame % day) + day) % day, rate, pe.mutable_timecode()->mutable_at());
    } else {
      pe.mutable_device_fault()->set_device_id(e->device_id);
      pe.mutable_device_fault()->set_detail(e->detail);
      pe.mutable_device_fault()->set_health(e->health == StudioEvent::Health::kLost       ? v1::DEVICE_HEALTH_LOST
                                            : e->health == StudioEvent::Health::kDegraded ? v1::DEVICE_HEALTH_DEGRADED
                                                                                          : v1::DEVICE_HEALTH_OK);
    }
    if (!writer->Write(pe)) break;
  }
  return grpc::Status::OK;
}

grpc::Status StudioService::ImportShots(grpc::ServerContext* ctx, const v1::ImportShotsRequest* req,
                                        v1::ImportShotsResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "ImportShots", &caller); !a.ok()) return a;
  auto n = studio_->ImportShots(req->text(), req->name().empty() ? "shot list" : req->name(), caller.who);
  if (!n.ok()) return ToGrpcStatus(n.status());
  out->set_imported(static_cast<uint32_t>(*n));
  if (auto all = studio_->Shots(false); all.ok()) out->set_total(static_cast<uint32_t>(all->size()));
  return grpc::Status::OK;
}

grpc::Status StudioService::ListShots(grpc::ServerContext* ctx, const v1::ListShotsRequest* req, v1::ListShotsResponse* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "ListShots", &caller); !a.ok()) return a;
  auto shots = studio_->Shots(req->open_only());
  if (!shots.ok()) return ToGrpcStatus(shots.status());
  for (const ShotStatus& s : *shots) ToProto(s, out->add_shots());
  return grpc::Status::OK;
}

grpc::Status StudioService::GetShot(grpc::ServerContext* ctx, const v1::GetShotRequest* req, v1::ShotDetail* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "GetShot", &caller); !a.ok()) return a;
  std::string id = req->id();
  if (req->next()) {
    if (!id.empty()) return ToGrpcStatus(absl::InvalidArgumentError("an id or next, not both"));
    auto next = studio_->NextShot();
    if (!next.ok()) return ToGrpcStatus(next.status());
    id = next->shot.id;
  }
  auto shot = studio_->GetShot(id);
  if (!shot.ok()) return ToGrpcStatus(shot.status());
  ToProto(shot->first, out->mutable_shot());
  for (const TakeInfo& t : shot->second) ToProto(t, studio_->house().rate(), out->add_takes());
  return grpc::Status::OK;
}

grpc::Status StudioService::MarkTake(grpc::ServerContext* ctx, const v1::MarkTakeRequest* req, v1::Take* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "MarkTake", &caller); !a.ok()) return a;
  MarkRequest m;
  m.id = req->id();
  m.select = req->select();
  if (req->set_note()) m.note = req->note();
  m.who = caller.who;
  return Answer(studio_->MarkTake(m), out);
}

grpc::Status StudioService::OffloadTake(grpc::ServerContext* ctx, const v1::OffloadTakeRequest* req, v1::Take* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "OffloadTake", &caller); !a.ok()) return a;
  return Answer(studio_->OffloadTake(req->id(), req->check()), out);
}

grpc::Status StudioService::GetCoverage(grpc::ServerContext* ctx, const v1::GetCoverageRequest*, v1::Coverage* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "GetCoverage", &caller); !a.ok()) return a;
  auto c = studio_->ShotCoverage();
  if (!c.ok()) return ToGrpcStatus(c.status());
  for (const std::string& r : c->relationships) out->add_relationships(r);
  for (const std::string& e : c->emotions) out->add_emotions(e);
  for (const CoverageCell& cell : c->cells) {
    v1::CoverageCell* o = out->add_cells();
    o->set_relationship(cell.relationship);
    o->set_emotion(cell.emotion);
    o->set_shots(cell.shots);
    o->set_captured(cell.captured);
    o->set_good(cell.good);
  }
  for (const std::string& id : c->not_captured) out->add_not_captured(id);
  out->set_shots(c->shots);
  out->set_shots_captured(c->shots_captured);
  out->set_shots_good(c->shots_good);
  return grpc::Status::OK;
}

namespace {

grpc::Status AnswerSession(const absl::StatusOr<SessionInfo>& s, v1::Session* out) {
  if (!s.ok()) return ToGrpcStatus(s.status());
  out->set_date(s->date);
  out->set_wrapped(s->wrapped);
  out->set_path(s->path);
  for (const SessionTake& t : s->takes) {
    v1::SessionTake* o = out->add_takes();
    o->set_id(t.id);
    o->set_state(t.state);
    o->set_select(t.select);
    o->set_manifest_sha256(t.manifest_sha256);
  }
  return grpc::Status::OK;
}

}  // namespace

grpc::Status StudioService::WrapSession(grpc::ServerContext* ctx, const v1::WrapSessionRequest* req, v1::Session* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kOperator, "WrapSession", &caller); !a.ok()) return a;
  return AnswerSession(studio_->WrapSession(req->date(), caller.who), out);
}

grpc::Status StudioService::ReopenSession(grpc::ServerContext* ctx, const v1::ReopenSessionRequest* req, v1::Session* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kAdmin, "ReopenSession", &caller); !a.ok()) return a;
  return AnswerSession(studio_->ReopenSession(req->date(), caller.who), out);
}

grpc::Status StudioService::GetSession(grpc::ServerContext* ctx, const v1::GetSessionRequest* req, v1::Session* out) {
  Caller caller;
  if (grpc::Status a = Allow(ctx, Role::kObserver, "GetSession", &caller); !a.ok()) return a;
  return AnswerSession(studio_->Session(req->date()), out);
}

}  // namespace duet
