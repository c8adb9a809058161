#include "daemon/service/studio_commands.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {

StudioCommands::StudioCommands(Studio* studio)
    : studio_(studio), commands_(studio->device_log()->Seam("console", "commands", kCommandSchema)) {}

void StudioCommands::Log(MonoNs arrival_ns, const char* method, const std::string& peer,
                         const google::protobuf::MessageLite& request) {
  if (!commands_->enabled()) return;
  devicelog::v1::Command c;
  c.set_method(method);
  if (!peer.empty()) c.set_peer(peer);
  RecordSeam(commands_, arrival_ns, 0, c, std::make_shared<const std::string>(request.SerializeAsString()));
}

void StudioCommands::Audit(const Caller& caller, const std::string& peer, const char* command, const std::string& detail,
                           const absl::StatusOr<TakeInfo>& result) const {
  const std::string who = absl::StrCat(caller.who, " (", RoleName(caller.role), ")", peer.empty() ? "" : " from " + peer);
  if (result.ok()) {
    spdlog::info("{}: {} {} -> take {} {}", who, command, detail, result->id, TakeStateName(result->state));
  } else {
    spdlog::info("{}: {} {} refused: {}", who, command, detail, std::string(result.status().message()));
  }
}

absl::StatusOr<std::string> StudioCommands::LabelOf(const v1::Timecode& tc) const {
  if (!tc.label().empty()) return tc.label();
  if (tc.frame() < 0) return absl::InvalidArgumentError("a negative frame");
  return Timecode::OfFrameCount(tc.frame(), studio_->house().rate()).ToString();
}

absl::StatusOr<std::optional<std::string>> StudioCommands::AtLabel(const v1::Timecode* tc) const {
  if (tc == nullptr) return std::optional<std::string>();
  auto label = LabelOf(*tc);
  if (!label.ok()) return label.status();
  return std::optional<std::string>(*label);
}

absl::StatusOr<TakeInfo> StudioCommands::Arm(const v1::ArmTakeRequest& req, const Caller& caller, const std::string& peer) {
  // Logged once armed, with its arrival time: an arm that turns logging on is in its own log.
  const MonoNs arrival = studio_->clock()->Now();
  ArmRequest a;
  a.slate = req.slate();
  a.take_number = static_cast<int>(req.take_number());
  a.overwrite = req.overwrite();
  a.scenario = {req.scenario().begin(), req.scenario().end()};
  a.notes = req.notes();
  a.request_id = req.request_id();
  a.device_log = req.device_log();
  a.shot = req.shot();
  a.next_shot = req.next_shot();
  a.who = caller.who;
  auto t = studio_->Arm(a);
  Audit(caller, peer, "arm", absl::StrCat("slate \"", a.slate, "\"", a.overwrite ? " overwrite" : ""), t);
  Log(arrival, "/duet.v1.Studio/ArmTake", peer, req);
  return t;
}

absl::StatusOr<TakeInfo> StudioCommands::Start(const v1::StartTakeRequest& req, const Caller& caller, const std::string& peer) {
  Log(studio_->clock()->Now(), "/duet.v1.Studio/StartTake", peer, req);
  StartRequest r;
  DUET_ASSIGN_OR_RETURN(r.at_label, AtLabel(req.has_at() ? &req.at() : nullptr));
  r.lead_ms = static_cast<int>(req.lead_ms());
  r.when_ready = req.when_ready();
  r.ready_timeout_ms = static_cast<int>(std::min<uint32_t>(req.ready_timeout_ms(), 3'600'000));
  r.wait_first_frames = req.wait_first_frames();
  r.request_id = req.request_id();
  r.who = caller.who;
  auto t = studio_->StartTake(r);
  Audit(caller, peer, "start", r.at_label ? absl::StrCat("at ", *r.at_label) : "after the lead", t);
  return t;
}

absl::StatusOr<TakeInfo> StudioCommands::Stop(const v1::StopTakeRequest& req, const Caller& caller, const std::string& peer) {
  Log(studio_->clock()->Now(), "/duet.v1.Studio/StopTake", peer, req);
  StopRequest s;
  DUET_ASSIGN_OR_RETURN(s.at_label, AtLabel(req.has_at() ? &req.at() : nullptr));
  if (req.has_after_seconds()) s.after_seconds = req.after_seconds();
  if (req.has_after_frames()) s.after_frames = req.after_frames();
  const int given = (s.at_label ? 1 : 0) + (s.after_seconds ? 1 : 0) + (s.after_frames ? 1 : 0) + (req.now() ? 1 : 0);
  if (given > 1) return absl::InvalidArgumentError("a stop is one of: at, after_seconds, after_frames or now");
  s.request_id = req.request_id();
  s.who = caller.who;
  auto t = studio_->StopTake(s);
  Audit(caller, peer, "stop",
        s.at_label        ? absl::StrCat("at ", *s.at_label)
        : s.after_seconds ? absl::StrCat("after ", *s.after_seconds, " s")
        : s.after_frames  ? absl::StrCat("after ", *s.after_frames, " frames")
                          : std::string("now"),
        t);
  return t;
}

absl::StatusOr<TakeInfo> StudioCommands::Abort(const v1::AbortTakeRequest& req, const Caller& caller, const std::string& peer) {
  Log(studio_->clock()->Now(), "/duet.v1.Studio/AbortTake", peer, req);
  auto t = studio_->AbortTake(caller.who);
  Audit(caller, peer, "abort", "", t);
  return t;
}

}  // namespace duet
