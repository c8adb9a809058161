#pragma once
// `duetctl monitor`: the live terminal view (meters, timecode, take, devices), refreshed in place.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "duet/v1/monitor.grpc.pb.h"
#include "duet/v1/studio.grpc.pb.h"

namespace duet::ctl {

struct MonitorArgs {
  std::string actor;  // "" for every actor
  int refreshes = 0;  // stop after this many screens (0: until interrupted)
  bool json = false;  // one JSON object a refresh (status and the latest meters), no screen
};

// Returns the process exit code: 0 after `refreshes` or on Ctrl-C, 1 when duetd refuses (an
// unknown actor), 3 when duetd cannot be reached or goes away.
int RunMonitor(const std::shared_ptr<grpc::Channel>& channel, const MonitorArgs& args);

}  // namespace duet::ctl
