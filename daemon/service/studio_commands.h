#pragma once
// The take commands of duet.v1.Studio without gRPC: each request translated to the core's once,
// logged to the device log's console seam as it arrived (what replay reads back), applied to the
// studio, and said in the daemon log. StudioService answers gRPC calls with it after checking the
// caller's token; replay (daemon/replay) replays logged commands with it, below the gRPC service.

#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "daemon/core/access.h"
#include "daemon/core/studio.h"
#include "duet/drivers/device_log.h"
#include "duet/v1/studio.pb.h"

namespace duet {

class StudioCommands {
 public:
  // `studio` is borrowed and must outlive this.
  explicit StudioCommands(Studio* studio);

  // `peer` is where the command came from ("" in process).
  absl::StatusOr<TakeInfo> Arm(const v1::ArmTakeRequest& request, const Caller& caller, const std::string& peer);
  absl::StatusOr<TakeInfo> Start(const v1::StartTakeRequest& request, const Caller& caller, const std::string& peer);
  absl::StatusOr<TakeInfo> Stop(const v1::StopTakeRequest& request, const Caller& caller, const std::string& peer);
  absl::StatusOr<TakeInfo> Abort(const v1::AbortTakeRequest& request, const Caller& caller, const std::string& peer);

  // The house frame or label of a request's timecode as a label at the house rate.
  absl::StatusOr<std::string> LabelOf(const v1::Timecode& tc) const;
  // A request's `at` (null: none given) as a label; nullopt without one.
  absl::StatusOr<std::optional<std::string>> AtLabel(const v1::Timecode* tc) const;

 private:
  void Log(MonoNs arrival_ns, const char* method, const std::string& peer, const google::protobuf::MessageLite& request);
  void Audit(const Caller& caller, const std::string& peer, const char* command, const std::string& detail,
             const absl::StatusOr<TakeInfo>& result) const;

  Studio* studio_;
  SeamLog* commands_;
};

}  // namespace duet
