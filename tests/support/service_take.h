#pragma once
// One take driven through the Studio service, as a console drives it over gRPC (so the commands
// are logged at the console seam as the server logs them): armed, started `lead_ms` ahead,
// stopped after `seconds`, waited for. For replay tests and the tool that records their logs.

#include <functional>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "daemon/core/studio.h"
#include "daemon/service/studio_service.h"

namespace duet::testing {

// `on_started` (may be empty) runs between the start and the stop with the started take.
inline absl::StatusOr<TakeInfo> RecordServiceTake(Studio* studio, double seconds, const std::string& slate,
                                                  const std::function<void(const v1::Take&)>& on_started = {},
                                                  int lead_ms = 300) {
  StudioService service(studio);
  v1::Take armed, started, stopped;
  v1::ArmTakeRequest arm;
  arm.set_slate(slate);
  if (auto s = service.ArmTake(nullptr, &arm, &armed); !s.ok()) return absl::InternalError("arm: " + s.error_message());
  v1::StartTakeRequest start;
  start.set_lead_ms(static_cast<uint32_t>(lead_ms));
  if (auto s = service.StartTake(nullptr, &start, &started); !s.ok()) return absl::InternalError("start: " + s.error_message());
  if (on_started) on_started(started);
  v1::StopTakeRequest stop;
  stop.set_after_seconds(seconds);
  if (auto s = service.StopTake(nullptr, &stop, &stopped); !s.ok()) return absl::InternalError("stop: " + s.error_message());
  // The stop is scheduled `seconds` ahead: wait that long, then as long again as finishing may take.
  return studio->WaitForTake(armed.id(), static_cast<int>(seconds * 1000) + lead_ms + 30000);
}

}  // namespace duet::testing
