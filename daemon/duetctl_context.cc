#include "duetctl_context.h"

#include <chrono>
#include <cstdio>
#include <iostream>

#include "duetctl_json.h"

namespace duet::ctl {

int Fail(const grpc::Status& s, const Context& c) {
  const bool unreachable = s.error_code() == grpc::StatusCode::UNAVAILABLE &&
                           (c.channel == nullptr || c.channel->GetState(false) != GRPC_CHANNEL_READY);
  if (unreachable) {
    std::fprintf(stderr, "duetctl: cannot reach duetd at %s: %s\n", c.server.c_str(), s.error_message().c_str());
    return 3;
  }
  std::fprintf(stderr, "duetctl: %s\n", s.error_message().c_str());
  return 1;
}

std::unique_ptr<grpc::ClientContext> Call(int timeout_s) {
  auto ctx = std::make_unique<grpc::ClientContext>();
  ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(timeout_s));
  return ctx;
}

void PrintJson(const google::protobuf::Message& m, bool one_line) {
  std::cout << duet::ctl::ToJson(m, one_line) << "\n";
}

}  // namespace duet::ctl
