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
#include "duet/motion/studio_skeleton.h"

namespace duet {

using nlohmann::json;

std::vector<ProbeEntry> ConfiguredRigs(const StudioConfig& config, const std::vector<ProbeEntry>& found) {
  std::vector<ProbeEntry> out;
  for (const ActorConfig& a : config.actors) {
    const std::string& actor = a.name;
    const std::string& rig_usb = a.rig_usb;
    std::string serial = a.video_device;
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
                                                    FamilyStates* families) {
  return BuildStudio(config, clock, StudioBackends(), families, nullptr);
}

absl::StatusOr<std::unique_ptr<Studio>> BuildStudio(const StudioConfig& config, const Clock* clock,
                                                    const BackendRegistry& backends, FamilyStates* families_out,
                                                    const ReplaySource* replay) {
  DUET_RETURN_IF_ERROR(ValidateStudioConfig(config));
  StudioOptions opts = config.options;
  opts.root = config.root;
  opts.house_rate = config.house_rate;
  opts.actors.clear();
  for (const ActorConfig& a : config.actors) opts.actors.push_back(a.name);
  auto studio = std::make_unique<Studio>(opts, clock);
  const FrameRate& rate = config.house_rate;
  // Each family's shared state (the simulated studio's ground truth), for whichever of its
  // backends the config names.
  FamilyStates families;
  for (const BackendFamily& f : backends.families()) {
    const BackendConfig* settings = config.families.Find(f.name);
    if (settings == nullptr || !f.start) continue;
    DUET_ASSIGN_OR_RETURN(families[f.name], f.start(*settings, FamilyStartInput{clock, rate, opts.actors}));
  }
  if (families_out != nullptr) *families_out = families;
  auto context = [&](const Backend* b, const std::string& id, const BackendChoice& choice, const std::string& where) {
    BackendContext c;
    c.clock = clock;
    c.house_rate = rate;
    c.device_id = id;
    c.config = choice.config;
    c.where = where;
    c.log = studio->device_log();
    if (auto it = families.find(b->family); !b->family.empty() && it != families.end()) c.shared = it->second;
    c.replay = replay;
    return c;
  };
  // A replay builds only backends that can read their device's log instead of the hardware.
  auto replayable = [&](const Backend* b, const std::string& where) -> absl::Status {
    if (replay == nullptr || b->replays) return absl::OkStatus();
    return absl::UnimplementedError(absl::StrCat(where, ".backend ", b->name, " cannot be replayed yet"));
  };
  DUET_ASSIGN_OR_RETURN(const Backend* hb, backends.Find(BackendRole::kHouse, config.house.backend));
  DUET_RETURN_IF_ERROR(replayable(hb, "house"));
  if (!hb->make_timecode) return absl::InvalidArgumentError(absl::StrCat("house.backend ", hb->name, " makes no timecode"));
  DUET_ASSIGN_OR_RETURN(std::unique_ptr<TimecodeDevice> tc, hb->make_timecode(context(hb, "house-tc", config.house, "house")));
  studio->SetTimecodeDevice(std::move(tc));
  for (size_t i = 0; i < config.actors.size(); ++i) {
    const ActorConfig& actor = config.actors[i];
    const std::string where = absl::StrCat("actors[", i, "]");
    DUET_ASSIGN_OR_RETURN(const Backend* mb, backends.Find(BackendRole::kMics, actor.mics.backend));
    DUET_ASSIGN_OR_RETURN(const Backend* rb, backends.Find(BackendRole::kRig, actor.video.backend));
    DUET_RETURN_IF_ERROR(replayable(rb, where + ".video"));
    // Microphones a rig of their own backend carries come with it; beside another backend's rig
    // they are a device of their own, where the backend can make one.
    const bool carried = mb->carried_by_rig && actor.mics.backend == actor.video.backend;
    if (mb->carried_by_rig && !carried && !mb->make_device) {
      return absl::InvalidArgumentError(absl::StrCat(where, ".mics.backend ", actor.mics.backend, " is carried by a ",
                                                     actor.mics.backend, " head rig, not ", actor.video.backend));
    }
    // What every device of the actor is told about it.
    auto actor_context = [&](const Backend* b, const std::string& id, const BackendChoice& choice, const std::string& at) {
      BackendContext c = context(b, id, choice, at);
      c.actor = actor.name;
      c.actor_index = static_cast<int>(i);
      c.color = actor.color;
      c.depth = actor.depth;
      c.audio_rate = actor.audio_rate;
      c.rig_usb = actor.rig_usb;
      c.rig_device = actor.video_device;
      return c;
    };
    const bool has_phone = !actor.phone.backend.empty();
    BackendContext rc = actor_context(rb, actor.name + "/rig", actor.video, where + ".video");
    rc.rig_carries_mics = carried;
    rc.rig_has_phone = has_phone;
    if (!rb->make_devices) return absl::InvalidArgumentError(absl::StrCat(rc.where, ".backend ", rb->name, " makes no rig"));
    DUET_ASSIGN_OR_RETURN(auto rig_devices, rb->make_devices(rc));
    for (auto& d : rig_devices) studio->AddDevice(std::move(d));
    if (has_phone) {
      DUET_ASSIGN_OR_RETURN(const Backend* pb, backends.Find(BackendRole::kPhone, actor.phone.backend));
      DUET_RETURN_IF_ERROR(replayable(pb, where + ".phone"));
      BackendContext pc = actor_context(pb, actor.name + "/phone", actor.phone, where + ".phone");
      if (pb->make_devices) {  // a phone with what it needs beside it (the sim's app)
        DUET_ASSIGN_OR_RETURN(auto phone_devices, pb->make_devices(pc));
        for (auto& d : phone_devices) studio->AddDevice(std::move(d));
      } else {
        if (!pb->make_device) return absl::InvalidArgumentError(absl::StrCat(pc.where, ".backend ", pb->name, " makes no phone"));
        DUET_ASSIGN_OR_RETURN(std::unique_ptr<Device> phone, pb->make_device(pc));
        studio->AddDevice(std::move(phone));
      }
    }
    if (!carried) {
      DUET_RETURN_IF_ERROR(replayable(mb, where + ".mics"));
      BackendContext mc = actor_context(mb, actor.name + "/mics", actor.mics, where + ".mics");
      if (!mb->make_device) return absl::InvalidArgumentError(absl::StrCat(mc.where, ".backend ", mb->name, " makes no microphones"));
      DUET_ASSIGN_OR_RETURN(std::unique_ptr<Device> dev, mb->make_device(mc));
      studio->AddDevice(std::move(dev));
    }
  }
  if (!config.ltc_out.backend.empty()) {
    DUET_ASSIGN_OR_RETURN(const Backend* ob, backends.Find(BackendRole::kLtcOut, config.ltc_out.backend));
    DUET_RETURN_IF_ERROR(replayable(ob, "ltc_out"));
    if (!ob->make_follower) return absl::InvalidArgumentError(absl::StrCat("ltc_out.backend ", ob->name, " makes no output"));
    DUET_ASSIGN_OR_RETURN(std::unique_ptr<HouseFollower> follower,
                          ob->make_follower(context(ob, "ltc-out", config.ltc_out, "ltc_out")));
    studio->AddHouseFollower(std::move(follower));
  }
  DUET_ASSIGN_OR_RETURN(const Backend* mob, backends.Find(BackendRole::kMocap, config.mocap.backend));
  DUET_RETURN_IF_ERROR(replayable(mob, "mocap"));
  if (!mob->make_devices) return absl::InvalidArgumentError(absl::StrCat("mocap.backend ", mob->name, " makes no mocap"));
  BackendContext moc = context(mob, "mocap", config.mocap, "mocap");
  moc.actors = opts.actors;
  moc.rate = config.mocap_rate;
  // The studio skeleton's segments, one object each per actor (a Tracker's subjects).
  moc.mocap_objects = motion::StudioSkeleton().joints.size() * opts.actors.size();
  DUET_ASSIGN_OR_RETURN(auto mocap_devices, mob->make_devices(moc));
  for (auto& d : mocap_devices) studio->AddDevice(std::move(d));
  return studio;
}

}  // namespace duet
