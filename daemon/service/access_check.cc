#include "daemon/service/access_check.h"

#include "absl/strings/str_cat.h"
#include "spdlog/spdlog.h"

namespace duet {

grpc::Status CheckAccess(const AccessPolicy& policy, const grpc::ServerContextBase* ctx, Role needed,
                         const char* what, Caller* caller) {
  if (ctx == nullptr) {
    *caller = Caller{"local", Role::kAdmin};
    return grpc::Status::OK;
  }
  std::string authorization;
  const auto& md = ctx->client_metadata();
  if (auto it = md.find("authorization"); it != md.end()) authorization.assign(it->second.data(), it->second.size());
  auto got = policy.Authorize(authorization, needed, what);
  if (!got.ok()) {
    spdlog::warn("refused {} from {}: {}", what, ctx->peer(), std::string(got.status().message()));
    const grpc::StatusCode code = got.status().code() == absl::StatusCode::kPermissionDenied ? grpc::StatusCode::PERMISSION_DENIED
                                                                                             : grpc::StatusCode::UNAUTHENTICATED;
    return grpc::Status(code, std::string(got.status().message()));
  }
  *caller = *got;
  return grpc::Status::OK;
}

std::string Describe(const Caller& caller, const grpc::ServerContextBase* ctx) {
  return absl::StrCat(caller.who, " (", RoleName(caller.role), ")", ctx != nullptr ? absl::StrCat(" from ", ctx->peer()) : "");
}

}  // namespace duet
