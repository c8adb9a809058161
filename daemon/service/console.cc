#include "daemon/service/console.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/impl/codegen/proto_utils.h>

#include <cctype>
#include <chrono>
#include <optional>
#include <filesystem>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "daemon/service/websocket_server.h"
#include "duet/base/file.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;
namespace pb = google::protobuf;

namespace {

// The page's sources come from duetd alone; no inline script, no framing.
constexpr const char* kCsp =
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; "
    "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'";

void SecurityHeaders(HttpReply* r) {
  r->headers.push_back({"Content-Security-Policy", kCsp});
  r->headers.push_back({"X-Frame-Options", "DENY"});
  r->headers.push_back({"X-Content-Type-Options", "nosniff"});
  r->headers.push_back({"Referrer-Policy", "no-referrer"});
  r->headers.push_back({"Cache-Control", "no-store"});
}

const char* StatusName(grpc::StatusCode code) {
  switch (code) {
    case grpc::OK: return "OK";
    case grpc::CANCELLED: return "CANCELLED";
    case grpc::UNKNOWN: return "UNKNOWN";
    case grpc::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::NOT_FOUND: return "NOT_FOUND";
    case grpc::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::ABORTED: return "ABORTED";
    case grpc::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::INTERNAL: return "INTERNAL";
    case grpc::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::DATA_LOSS: return "DATA_LOSS";
    case grpc::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

// 405 for a method the resource does not take; the body as an API error's.
HttpReply WrongMethod(const std::string& allowed) {
  HttpReply r;
  r.status = 405;
  r.content_type = "application/json";
  r.body = nlohmann::json{{"status", "METHOD_NOT_ALLOWED"}, {"message", "use " + allowed}}.dump() + "\n";
  r.headers.push_back({"Allow", allowed});
  SecurityHeaders(&r);
  return r;
}

HttpReply Error(grpc::StatusCode code, const std::string& message) {
  HttpReply r;
  r.status = HttpStatusOf(code);
  r.content_type = "application/json";
  r.body = nlohmann::json{{"code", static_cast<int>(code)}, {"status", StatusName(code)}, {"message", message}}.dump() + "\n";
  SecurityHeaders(&r);
  return r;
}

std::string ContentType(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".json") return "application/json";
  return "application/octet-stream";
}

// A page file's path under the root: letters, digits, '-', '_', '.' per part, no part starting
// with '.', no more than four parts; nullopt for anything else.
std::optional<std::string> PageFile(const std::string& root, std::string resource) {
  if (resource == "/") resource = "/index.html";
  std::string rel = resource.substr(1);
  int parts = 0;
  for (const absl::string_view part : absl::StrSplit(rel, '/')) {
    if (part.empty() || part[0] == '.' || ++parts > 4) return std::nullopt;
    for (char c : part) {
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) return std::nullopt;
    }
  }
  return (fs::path(root) / rel).string();
}

}  // namespace

int HttpStatusOf(grpc::StatusCode code) {
  switch (code) {
    case grpc::OK: return 200;
    case grpc::INVALID_ARGUMENT:
    case grpc::FAILED_PRECONDITION:
    case grpc::OUT_OF_RANGE: return 400;
    case grpc::UNAUTHENTICATED: return 401;
    case grpc::PERMISSION_DENIED: return 403;
    case grpc::NOT_FOUND: return 404;
    case grpc::ALREADY_EXISTS:
    case grpc::ABORTED: return 409;
    case grpc::RESOURCE_EXHAUSTED: return 429;
    case grpc::CANCELLED: return 499;
    case grpc::UNIMPLEMENTED: return 501;
    case grpc::UNAVAILABLE: return 503;
    case grpc::DEADLINE_EXCEEDED: return 504;
    default: return 500;
  }
}

struct ConsoleServer::Impl {
  ConsoleOptions options;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<grpc::TemplatedGenericStub<pb::Message, pb::Message>> stub;

  void Handle(const HttpRequest& req, std::function<void(HttpReply)> respond) {
    std::string path = req.resource.substr(0, req.resource.find('?'));
    if (absl::StartsWith(path, "/api/")) return Api(req, path.substr(5), std::move(respond));
    if (req.method != "GET") return respond(WrongMethod("GET"));
    const auto file = PageFile(options.web_root, path);
    if (!file) return respond(Error(grpc::NOT_FOUND, "no such page"));
    auto body = ReadFileToString(*file);
    if (!body.ok()) return respond(Error(grpc::NOT_FOUND, absl::StrCat(path, ": not found")));
    HttpReply r;
    r.content_type = ContentType(*file);
    r.body = std::move(*body);
    SecurityHeaders(&r);
    respond(std::move(r));
  }

  // `name`: "duet.v1.Studio/ArmTake".
  void Api(const HttpRequest& req, const std::string& name, std::function<void(HttpReply)> respond) {
    if (req.method != "POST") return respond(WrongMethod("POST"));
    if (!absl::StartsWith(req.headers.count("content-type") ? req.headers.at("content-type") : "", "application/json")) {
      return respond(Error(grpc::INVALID_ARGUMENT, "the body must be application/json"));
    }
    const size_t slash = name.find('/');
    const std::string service = name.substr(0, slash), method_name = slash == std::string::npos ? "" : name.substr(slash + 1);
    const pb::ServiceDescriptor* svc =
        absl::StartsWith(service, "duet.v1.") ? pb::DescriptorPool::generated_pool()->FindServiceByName(service) : nullptr;
    const pb::MethodDescriptor* method = svc != nullptr ? svc->FindMethodByName(method_name) : nullptr;
    if (method == nullptr) return respond(Error(grpc::UNIMPLEMENTED, absl::StrCat("no RPC ", name, " in duet.v1")));
    if (method->client_streaming() || method->server_streaming()) {
      return respond(Error(grpc::INVALID_ARGUMENT, absl::StrCat(name, " streams: it is not a POST")));
    }
    struct Call {
      grpc::ClientContext ctx;
      std::unique_ptr<pb::Message> request, response;
    };
    auto call = std::make_shared<Call>();
    call->request.reset(pb::MessageFactory::generated_factory()->GetPrototype(method->input_type())->New());
    call->response.reset(pb::MessageFactory::generated_factory()->GetPrototype(method->output_type())->New());
    pb::util::JsonParseOptions parse;
    if (auto s = pb::util::JsonStringToMessage(req.body.empty() ? "{}" : req.body, call->request.get(), parse); !s.ok()) {
      return respond(Error(grpc::INVALID_ARGUMENT, absl::StrCat("the body is not a ", method->input_type()->full_name(), ": ",
                                                                std::string(s.message()))));
    }
    if (auto it = req.headers.find("authorization"); it != req.headers.end()) call->ctx.AddMetadata("authorization", it->second);
    call->ctx.AddMetadata("x-duet-console-peer", req.remote);
    call->ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(5));
    const pb::Descriptor* out = method->output_type();
    stub->UnaryCall(&call->ctx, absl::StrCat("/", service, "/", method_name), grpc::StubOptions(), call->request.get(),
                    call->response.get(), [call, out, respond = std::move(respond)](grpc::Status s) {
                      if (!s.ok()) return respond(Error(s.error_code(), s.error_message()));
                      HttpReply r;
                      r.content_type = "application/json";
                      pb::util::JsonPrintOptions print;
                      print.always_print_primitive_fields = true;
                      if (auto j = pb::util::MessageToJsonString(*call->response, &r.body, print); !j.ok()) {
                        return respond(Error(grpc::INTERNAL, absl::StrCat(out->full_name(), " to JSON: ", std::string(j.message()))));
                      }
                      SecurityHeaders(&r);
                      respond(std::move(r));
                    });
  }
};

absl::StatusOr<std::unique_ptr<ConsoleServer>> ConsoleServer::Start(grpc::Server* grpc_server, ConsoleOptions options) {
  std::unique_ptr<ConsoleServer> c(new ConsoleServer());
  c->impl_ = std::make_unique<Impl>();
  c->impl_->options = options;
  c->impl_->channel = grpc_server->InProcessChannel(grpc::ChannelArguments());
  c->impl_->stub = std::make_unique<grpc::TemplatedGenericStub<pb::Message, pb::Message>>(c->impl_->channel);
  WebSocketServer::Handlers h;
  Impl* impl = c->impl_.get();
  h.on_http = [impl](const HttpRequest& req, std::function<void(HttpReply)> respond) { impl->Handle(req, std::move(respond)); };
  h.http_headers = {"authorization", "content-type"};
  h.max_http_body = options.max_body;
  std::string error;
  c->http_ = WebSocketServer::Start(options.host, options.port, "", std::move(h), &error);
  if (c->http_ == nullptr) return absl::UnavailableError(absl::StrCat("console: ", error));
  spdlog::info("console on http://{}:{}/ (page from {})", options.host, c->http_->port(), options.web_root);
  return c;
}

ConsoleServer::~ConsoleServer() {
  http_.reset();  // no request in flight reaches impl_ after this
}

uint16_t ConsoleServer::port() const { return http_->port(); }

}  // namespace duet
