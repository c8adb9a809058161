#pragma once
// The operator's console over HTTP (`duetd --http HOST:PORT`): the page's files (static, from
// one folder, with a CSP that allows no inline script and no framing) and the duet.v1 API as JSON,
// `POST /api/<package>.<Service>/<Method>` with the request in protobuf's JSON mapping, answered
// with the response in it or, on an error, `{"code", "status", "message"}` of the gRPC status
// under the HTTP status gRPC's own mapping gives. Each call goes to duetd's gRPC server in process
// with the page's `Authorization` header as its metadata, so the handlers, the role checks and the
// audit trail are the gRPC API's, not a second API. Streaming RPCs are refused here (400): they
// are for the WebSocket the console will use for them.

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

namespace duet {

class WebSocketServer;

struct ConsoleOptions {
  std::string host = "127.0.0.1";
  uint16_t port = 0;           // 0: a free port
  std::string web_root;        // the page's files (index.html, app.js, style.css)
  size_t max_body = 1 << 20;   // a larger request is refused (413)
};

// What the bridge answers one API call with (also for tests of the mapping).
struct ConsoleAnswer {
  int http_status = 200;
  std::string json;
};
// The HTTP status for a gRPC status code (google.rpc's mapping: INVALID_ARGUMENT 400,
// UNAUTHENTICATED 401, PERMISSION_DENIED 403, NOT_FOUND 404, ...).
int HttpStatusOf(grpc::StatusCode code);

class ConsoleServer {
 public:
  // Serves on host:port; `grpc_server` answers the API calls (it must outlive this).
  static absl::StatusOr<std::unique_ptr<ConsoleServer>> Start(grpc::Server* grpc_server, ConsoleOptions options);
  ~ConsoleServer();
  uint16_t port() const;

 private:
  ConsoleServer() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::unique_ptr<WebSocketServer> http_;
};

}  // namespace duet
