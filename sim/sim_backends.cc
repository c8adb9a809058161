#include "sim/sim_backends.h"

#include "absl/strings/str_cat.h"
#include "duet/drivers/vicon.h"
#include "sim/sim.h"
#include "sim/sim_seams.h"

namespace duet::sim {
namespace {

const SimStudio* StudioOf(const BackendContext& c) { return static_cast<const SimStudio*>(c.shared.get()); }

// The device `live` would be, live or (with c.replay) replayed from its log; its seams logged
// either way. `live` is only built for its streams when replaying, never started.
std::unique_ptr<Device> LiveOrReplayed(const BackendContext& c, std::unique_ptr<Device> live) {
  if (c.replay != nullptr) live = ReplayedSimDevice(live->info(), c.replay->For(live->info().id), c.clock);
  return WithSeamLog(std::move(live), c.log, c.clock);
}

absl::Status CheckNumber(const nlohmann::json& b, const std::string& w, const char* key, double lo, double hi) {
  if (!b.contains(key)) return absl::OkStatus();
  if (!b.at(key).is_number()) return absl::InvalidArgumentError(absl::StrCat(w, ".", key, ": must be a number"));
  const double v = b.at(key).get<double>();
  if (!(v >= lo && v <= hi)) return absl::InvalidArgumentError(absl::StrCat(w, ".", key, ": must be ", lo, "-", hi));
  return absl::OkStatus();
}

}  // namespace

void RegisterSimBackends(BackendRegistry* registry) {
  Backend house;
  house.name = "sim";
  house.role = BackendRole::kHouse;
  house.keys = {"drift_ppm", "jitter_ms"};
  house.replays = true;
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
    const SimStudio* studio = StudioOf(c);
    if (studio == nullptr) return absl::FailedPreconditionError("sim house timecode without a simulated studio");
    std::unique_ptr<TimecodeDevice> tc = MakeSimTimecodeGenerator(studio->world);
    if (c.replay != nullptr) tc = ReplayedSimTimecode(tc->info(), c.replay->For(tc->info().id), c.clock);
    return WithSeamLog(std::move(tc), c.log, c.clock);
  };
  (void)registry->Register(std::move(house));

  // The simulated head rig carries its own two microphones (RigConfig::audio); beside another
  // backend's rig they are a device of their own.
  Backend mics;
  mics.name = "sim";
  mics.role = BackendRole::kMics;
  mics.carried_by_rig = true;
  mics.replays = true;
  mics.make_device = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<Device>> {
    const SimStudio* studio = StudioOf(c);
    if (studio == nullptr || c.actor_index < 0 || static_cast<size_t>(c.actor_index) >= studio->rigs.size()) {
      return absl::FailedPreconditionError(absl::StrCat(c.where, ": sim microphones without a simulated studio"));
    }
    RigConfig config = studio->rigs[static_cast<size_t>(c.actor_index)];
    config.video = false;
    config.audio = true;
    return LiveOrReplayed(c, MakeSimHeadRig(studio->world, std::move(config), c.actor_index));
  };
  (void)registry->Register(std::move(mics));

  // The head rig: its flat keys (actors[].color_width, frame_jitter_ms, ...) are parsed into the
  // SimStudio's RigConfig by the config; the video block itself has no keys of its own yet.
  Backend rig;
  rig.name = "sim";
  rig.role = BackendRole::kRig;
  rig.replays = true;
  rig.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    const SimStudio* studio = StudioOf(c);
    if (studio == nullptr || c.actor_index < 0 || static_cast<size_t>(c.actor_index) >= studio->rigs.size()) {
      return absl::FailedPreconditionError(absl::StrCat(c.where, ": sim head rig without a simulated studio"));
    }
    RigConfig config = studio->rigs[static_cast<size_t>(c.actor_index)];
    config.audio = c.rig_carries_mics;
    config.face = !c.rig_has_phone;
    std::vector<std::unique_ptr<Device>> out;
    out.push_back(LiveOrReplayed(c, MakeSimHeadRig(studio->world, std::move(config), c.actor_index)));
    return out;
  };
  (void)registry->Register(std::move(rig));

  // A simulated Tracker and the real receiver it sends to over loopback UDP.
  Backend mocap;
  mocap.name = "sim";
  mocap.role = BackendRole::kMocap;
  mocap.keys = {"host", "port", "latency_ms", "packet_jitter_ms"};
  mocap.replays = true;
  mocap.validate = [](const nlohmann::json& b, const std::string& w) -> absl::Status {
    if (auto at = ViconEndpointFrom(b, w); !at.ok()) return at.status();
    if (absl::Status s = CheckNumber(b, w, "latency_ms", 0, 50); !s.ok()) return s;
    return CheckNumber(b, w, "packet_jitter_ms", 0, 50);
  };
  mocap.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    const SimStudio* studio = StudioOf(c);
    if (studio == nullptr) return absl::FailedPreconditionError("sim mocap without a simulated studio");
    auto at = ViconEndpointFrom(c.block, c.where);
    if (!at.ok()) return at.status();
    auto rx = MakeViconDevice("mocap", at->first, at->second, c.rate, c.mocap_objects, c.clock, "",
                              SeamOf(c.log, "mocap", "udp", kDatagramSchema),
                              c.replay != nullptr ? c.replay->For("mocap") : nullptr);
    if (!rx.ok()) return rx.status();
    if (c.replay != nullptr) {  // the logged datagrams stand in for the simulated Tracker
      std::vector<std::unique_ptr<Device>> out;
      out.push_back(std::move(*rx));
      return out;
    }
    ViconDevice* receiver = rx->get();
    MocapConfig config = studio->mocap;
    config.rate = c.rate;
    config.actors = c.actors;
    std::vector<std::unique_ptr<Device>> out;
    out.push_back(std::move(*rx));
    // Started after the receiver (devices start in order), so its port is bound by then.
    out.push_back(MakeSimMocapServer(studio->world, std::move(config), [receiver] { return receiver->port(); }));
    return out;
  };
  (void)registry->Register(std::move(mocap));
}

}  // namespace duet::sim
