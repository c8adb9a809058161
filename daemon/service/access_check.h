#pragma once
// Where a gRPC call meets the access policy (daemon/core/access.h): its "authorization"
// metadata against the role the call needs. An in-process call (a null context: a replay, a
// test) is the local admin.

#include <grpcpp/grpcpp.h>

#include <string>

#include "daemon/core/access.h"

namespace duet {

// OK with `*caller` set, or UNAUTHENTICATED / PERMISSION_DENIED saying why (and logged).
grpc::Status CheckAccess(const AccessPolicy& policy, const grpc::ServerContextBase* ctx, Role needed,
                         const char* what, Caller* caller);

// "who (role) from peer", for the daemon's log.
std::string Describe(const Caller& caller, const grpc::ServerContextBase* ctx);

}  // namespace duet
