#pragma once
// duet.v1.Studio over the core. A thin translator: the caller's token checked, the take commands
// handed to StudioCommands (which replay uses too), proto out, and the one place where
// absl::Status becomes grpc::Status.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <mutex>

#include "daemon/core/access.h"
#include "daemon/core/studio.h"
#include "daemon/service/phones.h"
#include "daemon/service/studio_commands.h"
#include "duet/v1/studio.grpc.pb.h"

namespace duet {

grpc::Status ToGrpcStatus(const absl::Status& status);

class StudioService final : public duet::v1::Studio::Service {
 public:
  // `studio` is borrowed and must outlive the service. `access` decides who may call what (null:
  // anyone, as without auth.tokens).
  explicit StudioService(Studio* studio, std::shared_ptr<const AccessPolicy> access = nullptr);
  // The phones' take driver (null: none). A call in flight keeps the one it started with.
  void SetPhones(std::shared_ptr<PhoneTakes> phones);

  grpc::Status GetStatus(grpc::ServerContext*, const v1::GetStatusRequest*, v1::StudioStatus*) override;
  grpc::Status ListDevices(grpc::ServerContext*, const v1::ListDevicesRequest*, v1::ListDevicesResponse*) override;
  grpc::Status GetReadiness(grpc::ServerContext*, const v1::GetReadinessRequest*, v1::ReadinessResponse*) override;
  grpc::Status ArmTake(grpc::ServerContext*, const v1::ArmTakeRequest*, v1::Take*) override;
  grpc::Status StartTake(grpc::ServerContext*, const v1::StartTakeRequest*, v1::Take*) override;
  grpc::Status StopTake(grpc::ServerContext*, const v1::StopTakeRequest*, v1::Take*) override;
  grpc::Status AbortTake(grpc::ServerContext*, const v1::AbortTakeRequest*, v1::Take*) override;
  grpc::Status ListTakes(grpc::ServerContext*, const v1::ListTakesRequest*, v1::ListTakesResponse*) override;
  grpc::Status GetTake(grpc::ServerContext*, const v1::GetTakeRequest*, v1::TakeDetail*) override;
  grpc::Status VerifyTake(grpc::ServerContext*, const v1::VerifyTakeRequest*, v1::VerifyTakeResponse*) override;
  grpc::Status FetchPhoneFiles(grpc::ServerContext*, const v1::FetchPhoneFilesRequest*,
                               v1::FetchPhoneFilesResponse*) override;
  grpc::Status WatchEvents(grpc::ServerContext*, const v1::WatchEventsRequest*,
                           grpc::ServerWriter<v1::Event>*) override;
  grpc::Status ImportShots(grpc::ServerContext*, const v1::ImportShotsRequest*, v1::ImportShotsResponse*) override;
  grpc::Status ListShots(grpc::ServerContext*, const v1::ListShotsRequest*, v1::ListShotsResponse*) override;
  grpc::Status GetShot(grpc::ServerContext*, const v1::GetShotRequest*, v1::ShotDetail*) override;
  grpc::Status MarkTake(grpc::ServerContext*, const v1::MarkTakeRequest*, v1::Take*) override;
  grpc::Status OffloadTake(grpc::ServerContext*, const v1::OffloadTakeRequest*, v1::Take*) override;
  grpc::Status GetCoverage(grpc::ServerContext*, const v1::GetCoverageRequest*, v1::Coverage*) override;
  grpc::Status WrapSession(grpc::ServerContext*, const v1::WrapSessionRequest*, v1::Session*) override;
  grpc::Status ReopenSession(grpc::ServerContext*, const v1::ReopenSessionRequest*, v1::Session*) override;
  grpc::Status GetSession(grpc::ServerContext*, const v1::GetSessionRequest*, v1::Session*) override;

 private:
  // The take command's answer: its take, or its refusal as a grpc::Status.
  grpc::Status Answer(const absl::StatusOr<TakeInfo>& take, v1::Take* out) const;
  // OK when the call's token has `needed`; `*caller` says who it is.
  grpc::Status Allow(const grpc::ServerContext* ctx, Role needed, const char* what, Caller* caller) const;

  Studio* studio_;
  const std::shared_ptr<const AccessPolicy> access_;
  StudioCommands commands_;
  std::mutex phones_mu_;
  std::shared_ptr<PhoneTakes> phones_;
};

}  // namespace duet
