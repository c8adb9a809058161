#pragma once
// What every duetctl command shares: the connection to duetd, the exit code of a failed call,
// a call's deadline and the --json printer.

#include <google/protobuf/message.h>
#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "duet/v1/generator.grpc.pb.h"
#include "duet/v1/studio.grpc.pb.h"

namespace duet::ctl {

struct Context {
  std::string server = "127.0.0.1:50051";
  bool json = false;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Studio::Stub> stub;
  std::unique_ptr<v1::Generator::Stub> generator;
};

// 3 when duetd could not be reached (the channel never connected), 1 when it answered with a
// refusal (an UNAVAILABLE from duetd itself, such as no house lock, is a refusal).
int Fail(const grpc::Status& s, const Context& c);

// A call's context with its deadline.
std::unique_ptr<grpc::ClientContext> Call(int timeout_s = 10);

// Every --json output is protobuf's JSON mapping of the answer (docs/api.md: field names as in
// the .proto, enums by name, 64-bit integers as strings, defaults printed); a stream prints one
// object a line.
void PrintJson(const google::protobuf::Message& m, bool one_line = false);

}  // namespace duet::ctl
