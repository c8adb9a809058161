#pragma once
// The gRPC server of duetd: the Studio, Monitor and Generator services, grpc.health.v1 and server
// reflection.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "daemon/core/studio.h"
#include "daemon/service/generator_service.h"
#include "daemon/service/monitor_service.h"
#include "daemon/service/studio_service.h"

namespace duet {

class StudioServer {
 public:
  // Listens on `address` ("127.0.0.1:0" picks a port). UNAVAILABLE when it cannot bind.
  // `previews` may be null (no Generator service).
  static absl::StatusOr<std::unique_ptr<StudioServer>> Start(Studio* studio, const std::string& address,
                                                             PreviewWorker* previews = nullptr);
  ~StudioServer();

  int port() const { return port_; }
  StudioService* studio_service() { return service_.get(); }
  grpc::Server* server() { return server_.get(); }
  // Marks the services not serving and stops accepting calls, waiting up to `grace_ms`.
  void Shutdown(int grace_ms);

 private:
  StudioServer() = default;
  std::unique_ptr<StudioService> service_;
  std::unique_ptr<GeneratorService> generator_;
  std::unique_ptr<MonitorService> monitor_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
};

}  // namespace duet
