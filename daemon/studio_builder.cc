// The composition of a studio from its parsed config (config.h): each role's backend asked of
// the registry for its devices (or their logs, on replay), handed to the core; and the
// configured rigs matched against what `duetd --probe` found. Parsing and validating the file
// is config.cc's.

#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "daemon/backends.h"
#include "daemon/config.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/usb.h"
#include "nlohmann/json.hpp"
#include "sim/sim_backends.h"

namespace duet {

using nlohmann::json;

std::vector<ProbeEntry> ConfiguredRigs(const StudioConfig& config, const std::vector<ProbeEntry>& found) {
  std::vector<ProbeEntry> out;
  for (size_t i = 0; i < config.rigs.size(); ++i) {
    const std::string& actor = config.rigs[i].actor;
    const std::string rig_usb = i < config.rig_usbs.size() ? config.rig_usbs[i] : "";
    const json block = i < config.rig_blocks.size() ? config.rig_blocks[i] : json::object();
    std::string serial = block.is_object() ? block.value("device", "") : "";
    std::string usb_id;
    if (auto u = ParseRigUsb(rig_usb); u.ok()) {
      serial = u->serial;
      usb_id = absl::StrFormat("%04x:%04x", u->vid, u->pid);
    }
    if (serial.empty()) continue;  // a simulated rig
    std::vector<std::string> where;
    for (const ProbeEntry& e : found) {
      const bool named = e.description.find("serial " + serial) != std::string::npos || e.name == serial;
      if (!named || (!usb_id.empty() && e.kind == "usb" && e.name != usb_id)) continue;
      where.push_back(absl::StrCat(e.kind, " ", e.name));
    }
    const std::string what = rig_usb.empty() ? absl::StrCat("video device ", serial) : absl::StrCat("rig_usb ", rig_usb);
    out.push_back({"rig", actor,
                   where.empty() ? absl::StrCat(actor, "'s ", what, ": not found") : absl::StrCat(actor, "'s ", what, ": ", absl::StrJoin(where, ", ")),
                   ""});
  }
  return out;
}

absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    std::shared_ptr<sim::SimWorld>* world_out) {
  return BuildStudio(config, clock, StudioBackends(), world_out, nullptr);
}

absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    const BackendRegistry& backends,
                                                    std::shared_ptr<sim::SimWorld>* world_out,
                                                    const ReplaySource* replay) {
  DUET_RETURN_IF_ERROR(ValidateStudioConfig(config));
  StudioOptions opts = config.options;
  opts.root = config.root;
  opts.house_rate = config.world.house.rate;
  opts.actors.clear();
  for (const auto& r : config.rigs) opts.actors.push_back(r.actor);
  auto studio = std::make_unique<Studio>(opts, clock);
  // The house clock starts at the time of day, as a jam-synced generator would.
  const std::time_t now = std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  const FrameRate& rate = config.world.house.rate;
  const int64_t seconds = tm.tm_hour * 3600 + tm.tm_min * 60 + tm.tm_sec;
  int64_t start_frame = static_cast<int64_t>(static_cast<__int128>(seconds) * rate.num() / rate.den());
  if (!config.world.start_timecode.empty()) {
    DUET_ASSIGN_OR_RETURN(const Timecode tc, Timecode::Parse(config.world.start_timecode, rate));
    start_frame = tc.frames();
  }
  // The simulated studio's shared state, for whichever roles the config gives to "sim".
  auto sim_studio = std::make_shared<sim::SimStudio>();
  sim_studio->world = std::make_shared<sim::SimWorld>(clock, config.world, start_frame);
  sim_studio->rigs = config.rigs;
  sim_studio->mocap = config.mocap;
  if (world_out != nullptr) *world_out = sim_studio->world;
  auto context = [&](const std::string& id, const json& block, const std::string& where) {
    BackendContext c;
    c.clock = clock;
    c.house_rate = rate;
    c.device_id = id;
    c.block = block;
    c.where = where;
    c.log = studio->device_log();
    c.shared = sim_studio;
    c.replay = replay;
    return c;
  };
  // A replay builds only backends that can read their device's log instead of the hardware.
  auto replayable = [&](const Backend* b, const std::string& where) -> absl::Status {
    if (replay == nullptr || b->replays) return absl::OkStatus();
    return absl::UnimplementedError(absl::StrCat(where, ".backend ", b->name, " cannot be replayed yet"));
  };
  DUET_ASSIGN_OR_RETURN(const Backend* hb, backends.Find(BackendRole::kHouse, config.house_backend));
  DUET_RETURN_IF_ERROR(replayable(hb, "house"));
  if (!hb->make_timecode) return absl::InvalidArgumentError(absl::StrCat("house.backend ", hb->name, " makes no timecode"));
  DUET_ASSIGN_OR_RETURN(std::unique_ptr<TimecodeDevice> tc, hb->make_timecode(context("house-tc", config.house_block, "house")));
  studio->SetTimecodeDevice(std::move(tc));
  for (size_t i = 0; i < config.rigs.size(); ++i) {
    const sim::RigConfig& rig = config.rigs[i];
    const std::string mics_name = i < config.mics_backends.size() ? config.mics_backends[i] : "sim";
    const std::string rig_name = i < config.rig_backends.size() ? config.rig_backends[i] : "sim";
    DUET_ASSIGN_OR_RETURN(const Backend* mb, backends.Find(BackendRole::kMics, mics_name));
    DUET_ASSIGN_OR_RETURN(const Backend* rb, backends.Find(BackendRole::kRig, rig_name));
    DUET_RETURN_IF_ERROR(replayable(rb, absl::StrCat("actors[", i, "].video")));
    // Microphones a rig of their own backend carries come with it; beside another rig they
    // are a device of their own, where the backend can make one.
    const bool carried = mb->carried_by_rig && mics_name == rig_name;
    if (mb->carried_by_rig && !carried && !mb->make_device) {
      return absl::InvalidArgumentError(absl::StrCat("actors[", i, "].mics.backend ", mics_name,
                                                     " is carried by a ", mics_name, " head rig, not ", rig_name));
    }
    BackendContext rc = context(rig.actor + "/rig", i < config.rig_blocks.size() ? config.rig_blocks[i] : json::object(),
                                absl::StrCat("actors[", i, "].video"));
    rc.actor = rig.actor;
    rc.actor_index = static_cast<int>(i);
    rc.rig_carries_mics = carried;
    const bool has_phone = i < config.phone_backends.size() && !config.phone_backends[i].empty();
    rc.rig_has_phone = has_phone;
    rc.rig_usb = i < config.rig_usbs.size() ? config.rig_usbs[i] : "";
    rc.color = ImageMode{rig.color_width, rig.color_height, rig.color_rate};
    rc.depth = ImageMode{rig.depth_width, rig.depth_height, rig.depth_rate};
    if (!rb->make_devices) return absl::InvalidArgumentError(absl::StrCat(rc.where, ".backend ", rb->name, " makes no rig"));
    DUET_ASSIGN_OR_RETURN(auto rig_devices, rb->make_devices(rc));
    for (auto& d : rig_devices) studio->AddDevice(std::move(d));
    if (has_phone) {
      DUET_ASSIGN_OR_RETURN(const Backend* pb, backends.Find(BackendRole::kPhone, config.phone_backends[i]));
      DUET_RETURN_IF_ERROR(replayable(pb, absl::StrCat("actors[", i, "].phone")));
      BackendContext pc = context(rig.actor + "/phone", config.phone_blocks[i], absl::StrCat("actors[", i, "].phone"));
      pc.actor = rig.actor;
      pc.actor_index = static_cast<int>(i);
      if (!pb->make_device) return absl::InvalidArgumentError(absl::StrCat(pc.where, ".backend ", pb->name, " makes no phone"));
      DUET_ASSIGN_OR_RETURN(std::unique_ptr<Device> phone, pb->make_device(pc));
      studio->AddDevice(std::move(phone));
    }
    if (!carried) {
      DUET_RETURN_IF_ERROR(replayable(mb, absl::StrCat("actors[", i, "].mics")));
      BackendContext mc = context(rig.actor + "/mics", i < config.mics_blocks.size() ? config.mics_blocks[i] : json::object(),
                                  absl::StrCat("actors[", i, "].mics"));
      mc.actor = rig.actor;
      mc.actor_index = static_cast<int>(i);
      mc.audio_rate = rig.audio_rate;
      mc.rig_usb = i < config.rig_usbs.size() ? config.rig_usbs[i] : "";
      if (i < config.rig_blocks.size() && config.rig_blocks[i].is_object()) {
        mc.rig_device = config.rig_blocks[i].value("device", "");
      }
      if (!mb->make_device) return absl::InvalidArgumentError(absl::StrCat(mc.where, ".backend ", mb->name, " makes no microphones"));
      DUET_ASSIGN_OR_RETURN(std::unique_ptr<Device> dev, mb->make_device(mc));
      studio->AddDevice(std::move(dev));
    }
  }
  if (!config.ltc_out_backend.empty()) {
    DUET_ASSIGN_OR_RETURN(const Backend* ob, backends.Find(BackendRole::kLtcOut, config.ltc_out_backend));
    DUET_RETURN_IF_ERROR(replayable(ob, "ltc_out"));
    if (!ob->make_follower) return absl::InvalidArgumentError(absl::StrCat("ltc_out.backend ", ob->name, " makes no output"));
    DUET_ASSIGN_OR_RETURN(std::unique_ptr<HouseFollower> follower,
                          ob->make_follower(context("ltc-out", config.ltc_out_block, "ltc_out")));
    studio->AddHouseFollower(std::move(follower));
  }
  DUET_ASSIGN_OR_RETURN(const Backend* mob, backends.Find(BackendRole::kMocap, config.mocap_backend));
  DUET_RETURN_IF_ERROR(replayable(mob, "mocap"));
  if (!mob->make_devices) return absl::InvalidArgumentError(absl::StrCat("mocap.backend ", mob->name, " makes no mocap"));
  BackendContext moc = context("mocap", config.mocap_block, "mocap");
  moc.actors = opts.actors;
  moc.rate = config.mocap.rate;
  // The studio skeleton's segments, one object each per actor (a Tracker's subjects).
  moc.mocap_objects = sim::SkeletonSegments().size() * opts.actors.size();
  DUET_ASSIGN_OR_RETURN(auto mocap_devices, mob->make_devices(moc));
  for (auto& d : mocap_devices) studio->AddDevice(std::move(d));
  return studio;
}

}  // namespace duet
