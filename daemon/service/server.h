#pragma once
// The gRPC server of duetd: the Studio, Monitor and Generator services, grpc.health.v1 and server
// reflection.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "daemon/core/access.h"
#include "daemon/core/studio.h"
#include "daemon/service/generator_service.h"
#include "daemon/service/monitor_service.h"
#include "daemon/service/studio_service.h"

namespace duet {

// Who may reach the port, and how (docs/security.md).
struct ServerSecurity {
  std::string tls_cert, tls_key;  // PEM files; empty: plain text
  std::string tls_client_ca;      // PEM file: clients must present a certificate it signed
  std::shared_ptr<const AccessPolicy> access;  // tokens and roles; null: no token asked
};

// Whether `address` ("host:port", "[v6]:port", "unix:path") is reachable from this machine only.
bool IsLoopbackAddress(const std::string& address);
// The listen rule: on loopback anything goes; elsewhere a token file is required, and TLS too
// unless `insecure`. FAILED_PRECONDITION saying which (`what`: "gRPC", "Foxglove").
absl::Status CheckListenRule(const std::string& what, const std::string& address, bool tls, bool tokens,
                             bool insecure);
// Whether `address` ("host:port", "[v6]:port"; a unix: address is not checked) can be bound now:
// UNAVAILABLE with the system's reason ("cannot listen on 127.0.0.1:50051: Address already in
// use"), INVALID_ARGUMENT for an address that does not parse or resolve. Checked before the
// studio opens its devices and loads its models, so a busy port costs no start-up.
absl::Status CheckCanListen(const std::string& what, const std::string& address);
// gRPC's own log goes to spdlog (the daemon log) at the daemon's level, one line each, cut at
// 300 characters: INFO and DEBUG as debug, ERROR as warn.
void RouteGrpcLogToSpdlog();
// Reads and checks the PEM files (a certificate and the key that matches it, a CA bundle):
// INVALID_ARGUMENT naming the config key of the file at fault.
absl::Status CheckTlsFiles(const ServerSecurity& security);

class StudioServer {
 public:
  // Listens on `address` ("127.0.0.1:0" picks a port). UNAVAILABLE when it cannot bind,
  // INVALID_ARGUMENT for unreadable or mismatched TLS files. `previews` may be null (no
  // Generator service). The listen rule is the caller's (CheckListenRule).
  static absl::StatusOr<std::unique_ptr<StudioServer>> Start(Studio* studio, const std::string& address,
                                                             PreviewWorker* previews = nullptr,
                                                             const ServerSecurity& security = {});
  bool tls() const { return tls_; }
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
  bool tls_ = false;
};

}  // namespace duet
