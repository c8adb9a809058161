#include "daemon/service/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include "absl/strings/str_cat.h"

namespace duet {

absl::StatusOr<std::unique_ptr<StudioServer>> StudioServer::Start(Studio* studio, const std::string& address,
                                                                  PreviewWorker* previews) {
  std::unique_ptr<StudioServer> s(new StudioServer());
  s->service_ = std::make_unique<StudioService>(studio);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);  // a second duetd must not share the port
  builder.AddListeningPort(address, grpc::InsecureServerCredentials(), &s->port_);
  builder.RegisterService(s->service_.get());
  s->monitor_ = std::make_unique<MonitorService>(studio);
  builder.RegisterService(s->monitor_.get());
  if (previews != nullptr) {
    s->generator_ = std::make_unique<GeneratorService>(studio, previews);
    builder.RegisterService(s->generator_.get());
  }
  s->server_ = builder.BuildAndStart();
  if (s->server_ == nullptr || s->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", address));
  }
  if (auto* health = s->server_->GetHealthCheckService()) {
    health->SetServingStatus(v1::Studio::service_full_name(), true);
    health->SetServingStatus(v1::Monitor::service_full_name(), true);
    if (previews != nullptr) health->SetServingStatus(v1::Generator::service_full_name(), previews->available());
  }
  return s;
}

StudioServer::~StudioServer() { Shutdown(0); }

void StudioServer::Shutdown(int grace_ms) {
  if (server_ == nullptr) return;
  if (auto* health = server_->GetHealthCheckService()) health->Shutdown();
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(grace_ms));
  server_.reset();
}

}  // namespace duet
