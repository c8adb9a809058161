#include "sim/sim_backends.h"

#include "absl/strings/str_cat.h"
#include "sim/sim.h"

namespace duet::sim {

void RegisterSimBackends(BackendRegistry* registry) {
  Backend house;
  house.name = "sim";
  house.role = BackendRole::kHouse;
  house.keys = {"drift_ppm", "jitter_ms"};
  house.validate = [](const nlohmann::json& b, const std::string& w) -> absl::Status {
    for (const char* k : {"drift_ppm", "jitter_ms"}) {
      if (b.contains(k) && !b.at(k).is_number()) return absl::InvalidArgumentError(absl::StrCat(w, ".", k, ": must be a number"));
    }
    if (b.contains("drift_ppm") && std::abs(b.at("drift_ppm").get<double>()) > 1000) {
      return absl::InvalidArgumentError(absl::StrCat(w, ".drift_ppm: beyond 1000 ppm"));
    }
    return absl::OkStatus();
  };
  house.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    if (c.shared == nullptr) return absl::FailedPreconditionError("sim house timecode without a simulated studio");
    return MakeSimTimecodeGenerator(std::static_pointer_cast<const SimWorld>(c.shared));
  };
  (void)registry->Register(std::move(house));

  // The simulated head rig carries its own two microphones (RigConfig::audio).
  Backend mics;
  mics.name = "sim";
  mics.role = BackendRole::kMics;
  mics.carried_by_rig = true;
  (void)registry->Register(std::move(mics));
}

}  // namespace duet::sim
