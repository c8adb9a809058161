#include "sim/sim_backends.h"

#include <ctime>

#include "absl/strings/str_cat.h"
#include "duet/drivers/vicon.h"
#include "duet/drivers/alsa_mics.h"
#include "duet/drivers/livelink.h"
#include "duet/drivers/v4l2.h"
#include "sim/sim.h"
#include "sim/sim_camera.h"
#include "sim/sim_pcm.h"
#include "sim/sim_phone.h"
#include "sim/sim_seams.h"

namespace duet::sim {
namespace {

const SimStudio* StudioOf(const BackendContext& c) { return static_cast<const SimStudio*>(c.shared.get()); }

// A simulated device of `info`'s streams replayed from its log, its seams logged again.
std::unique_ptr<Device> Replayed(const BackendContext& c, DeviceInfo info) {
  const DeviceReplay* log = c.replay->For(info.id);
  return WithSeamLog(ReplayedSimDevice(std::move(info), log, c.clock), c.log, c.clock);
}

// The device `live` would be, live or (with c.replay) replayed from its log; its seams logged
// either way. `live` is only built for its streams when replaying, never started.
std::unique_ptr<Device> LiveOrReplayed(const BackendContext& c, std::unique_ptr<Device> live) {
  if (c.replay != nullptr) return Replayed(c, live->info());
  return WithSeamLog(std::move(live), c.log, c.clock);
}

// A device log made before the sim ran through the real backends: its rig handed the core
// frames and periods (seams "frames", "audio") instead of V4L2 buffers and PCM reads.
bool IsSimSeamLog(const DeviceReplay* log) {
  if (log == nullptr) return false;
  auto cursor = log->Read();
  for (int i = 0; i < 256; ++i, cursor->Next()) {
    const ReplayRecord* r = cursor->Peek();
    if (r == nullptr) return false;
    if (r->seam == "frames" || r->seam == "audio") return true;
    if (r->seam == "color" || r->seam == "depth" || r->seam == "pcm") return false;
  }
  return false;
}

// Actor `config`'s colour and depth: the V4L2 backend's rig on the simulated camera.
std::unique_ptr<Device> SimV4l2Rig(const BackendContext& c, const RigConfig& config) {
  auto camera = std::make_shared<SimCamera>(StudioOf(c)->world, config, c.actor_index);
  v4l2::RigConfig r;
  r.actor = c.actor;
  r.device = camera->serial();
  r.color = {.enabled = true, .fourcc = v4l2::FourCc("MJPG"), .width = config.color_width, .height = config.color_height,
             .fps = config.color_rate};
  r.depth = {.enabled = true, .fourcc = v4l2::FourCc("Z16"), .width = config.depth_width, .height = config.depth_height,
             .fps = config.depth_rate};
  r.list_nodes = [camera] { return camera->Nodes(); };  // the rig keeps the camera with its config
  r.log = c.log;
  if (c.replay != nullptr) r.replay = c.replay->For(absl::StrCat(c.actor, "/rig"));
  return v4l2::MakeRigDevice(std::move(r), camera.get(), c.clock);
}

// Actor `config`'s microphones: the ALSA backend's device on the simulated interface.
std::unique_ptr<Device> SimAlsaMics(const BackendContext& c, const RigConfig& config) {
  AlsaMicsConfig m;
  m.actor = c.actor;
  m.house = c.house_rate;
  m.pcm.pcm = absl::StrCat("sim:", c.actor_index);
  m.pcm.channels = 2;
  m.pcm.rate = config.audio_rate;
  m.pcm.format = kSimAudioFormat;
  m.pcm.period_frames = config.audio_period_frames;
  const std::string id = absl::StrCat(c.actor, "/mics");
  m.pcm.log = SeamOf(c.log, id, "pcm", kPcmReadSchema);
  if (c.replay != nullptr) {
    m.pcm.replay = c.replay->For(id);
    m.pcm.clock = c.clock;
  } else {
    m.pcm.open_source = SimPcmOpener(StudioOf(c)->world, config, c.actor_index);
  }
  return MakeAlsaMicsDevice(std::move(m));
}

// Actor `c.actor_index`'s rig: its streams as the config gives them, its lies as the family's.
absl::StatusOr<RigConfig> RigOf(const BackendContext& c, const char* what) {
  const SimStudio* studio = StudioOf(c);
  if (studio == nullptr || c.actor_index < 0 || static_cast<size_t>(c.actor_index) >= studio->settings.actors.size()) {
    return absl::FailedPreconditionError(absl::StrCat(c.where, ": sim ", what, " without a simulated studio"));
  }
  RigConfig r;
  static_cast<RigLies&>(r) = studio->settings.actors[static_cast<size_t>(c.actor_index)];
  r.actor = c.actor;
  r.color_width = c.color.width;
  r.color_height = c.color.height;
  r.color_rate = c.color.rate;
  r.depth_width = c.depth.width;
  r.depth_height = c.depth.height;
  r.depth_rate = c.depth.rate;
  r.audio_rate = c.audio_rate;
  return r;
}

}  // namespace

void RegisterSimBackends(BackendRegistry* registry) {
  BackendFamily family;
  family.name = "sim";
  family.keys = SimBlockKeys();
  family.actor_keys = SimActorKeys();
  family.parse = [](const nlohmann::json& root, const FrameRate& house) -> absl::StatusOr<std::unique_ptr<BackendConfig>> {
    auto s = ParseSimSettings(root, house);
    if (!s.ok()) return s.status();
    return std::unique_ptr<BackendConfig>(std::make_unique<TypedConfig<SimSettings>>(*std::move(s)));
  };
  family.start = [](const BackendConfig& settings, const FamilyStartInput& in) -> absl::StatusOr<std::shared_ptr<void>> {
    const auto* typed = dynamic_cast<const TypedConfig<SimSettings>*>(&settings);
    if (typed == nullptr) return absl::InternalError("the sim family was given settings of another type");
    auto studio = std::make_shared<SimStudio>();
    studio->settings = typed->value;
    WorldConfig& world = studio->settings.world;
    world.house.rate = in.house_rate;
    // The generator starts at the time of day, as a jam-synced one would, unless told otherwise.
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    localtime_r(&now, &tm);
    const int64_t seconds = tm.tm_hour * 3600 + tm.tm_min * 60 + tm.tm_sec;
    int64_t start_frame = static_cast<int64_t>(static_cast<__int128>(seconds) * in.house_rate.num() / in.house_rate.den());
    if (!world.start_timecode.empty()) {
      auto tc = Timecode::Parse(world.start_timecode, in.house_rate);
      if (!tc.ok()) return tc.status();
      start_frame = tc->frames();
    }
    studio->world = std::make_shared<SimWorld>(in.clock, world, start_frame);
    return std::shared_ptr<void>(studio);
  };
  (void)registry->RegisterFamily(std::move(family));

  // Its lies (drift_ppm, jitter_ms) are the family's settings: the simulated world's clock.
  Backend house;
  house.name = "sim";
  house.role = BackendRole::kHouse;
  house.family = "sim";
  house.keys = {"drift_ppm", "jitter_ms"};
  house.replays = true;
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
  Backend mics{.name = "sim", .role = BackendRole::kMics, .replays = true, .family = "sim", .carried_by_rig = true};
  mics.make_device = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<Device>> {
    auto config = RigOf(c, "microphones");
    if (!config.ok()) return config.status();
    config->video = false;
    config->audio = true;
    if (c.replay != nullptr && IsSimSeamLog(c.replay->For(c.actor + "/mics"))) {
      return Replayed(c, LegacySimRigInfo(*config));
    }
    return SimAlsaMics(c, *config);
  };
  (void)registry->Register(std::move(mics));

  // The head rig: its streams are the actor's flat keys (color_width, ...), its lies the family's
  // (frame_jitter_ms, ...); the video block itself has no keys of its own yet. It burns numbers
  // into its pictures, which need room. Colour and depth run through the V4L2 backend, the
  // microphones it carries through the ALSA one, the face tracker (when no phone gives the face)
  // is a device of its own.
  Backend rig{.name = "sim", .role = BackendRole::kRig, .replays = true, .family = "sim"};
  rig.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    if (in.color != nullptr && in.depth != nullptr &&
        (in.color->width < 512 || in.color->height < 32 || in.depth->width < 2 || in.depth->height < 1)) {
      std::string actor = in.where.substr(0, in.where.rfind('.'));
      return absl::InvalidArgumentError(absl::StrCat(actor, ": color must be >= 512x32 (burnt-in numbers), depth >= 2x1"));
    }
    return std::shared_ptr<const BackendConfig>();
  };
  rig.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    auto config = RigOf(c, "head rig");
    if (!config.ok()) return config.status();
    config->audio = c.rig_carries_mics;
    config->face = !c.rig_has_phone;
    std::vector<std::unique_ptr<Device>> out;
    if (c.replay != nullptr && IsSimSeamLog(c.replay->For(c.actor + "/rig"))) {
      // An older log: the one device it was.
      out.push_back(Replayed(c, LegacySimRigInfo(*config)));
      return out;
    }
    out.push_back(SimV4l2Rig(c, *config));
    if (config->face) out.push_back(LiveOrReplayed(c, MakeSimFaceTracker(StudioOf(c)->world, *config, c.actor_index)));
    if (config->audio) out.push_back(SimAlsaMics(c, *config));
    return out;
  };
  (void)registry->Register(std::move(rig));

  // A simulated iPhone running Live Link Face, and the real `livelink` receiver it streams to over
  // loopback UDP (its OSC commands and file transfers too).
  Backend phone{.name = "sim", .role = BackendRole::kPhone, .replays = true, .family = "sim"};
  phone.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    auto config = RigOf(c, "phone");
    if (!config.ok()) return config.status();
    PhoneConfig p;
    p.actor = c.actor;
    p.osc_host = "127.0.0.1";
    p.reply_port = 0;
    p.livelink_port = 0;
    p.face_rate = c.color.rate;  // the app streams at the colour camera's rate
    p.livelink_log = SeamOf(c.log, c.device_id, "livelink", kDatagramSchema);
    p.osc_log = SeamOf(c.log, c.device_id, "osc", kDatagramSchema);
    std::vector<std::unique_ptr<Device>> out;
    if (c.replay != nullptr) {  // the logged packets and replies stand in for the app
      p.replay = c.replay->For(c.device_id);
      out.push_back(MakeLiveLinkPhone(std::move(p), c.clock));
      return out;
    }
    // The app needs the receiver's port when it starts, the receiver the app's OSC port now.
    auto rx = std::make_shared<PhoneDevice*>(nullptr);
    auto app = MakeSimPhoneApp(StudioOf(c)->world, *std::move(config), c.actor_index, [rx] { return (*rx)->livelink_port(); });
    p.osc_port = static_cast<uint16_t>(app->osc_port());
    std::unique_ptr<PhoneDevice> receiver = MakeLiveLinkPhone(std::move(p), c.clock);
    *rx = receiver.get();
    // Started after the receiver (devices start in order), so its port is bound by then.
    out.push_back(std::move(receiver));
    out.push_back(std::move(app));
    return out;
  };
  (void)registry->Register(std::move(phone));

  // A simulated Tracker and the real receiver it sends to over loopback UDP.
  Backend mocap;
  mocap.name = "sim";
  mocap.role = BackendRole::kMocap;
  mocap.family = "sim";
  // latency_ms and packet_jitter_ms are the family's settings (the simulated Tracker's lies).
  mocap.keys = {"host", "port", "latency_ms", "packet_jitter_ms"};
  mocap.replays = true;
  mocap.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto at = ViconEndpointFrom(in.block, in.where);
    if (!at.ok()) return at.status();
    return MakeBackendConfig(*std::move(at));
  };
  mocap.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    const SimStudio* studio = StudioOf(c);
    if (studio == nullptr) return absl::FailedPreconditionError("sim mocap without a simulated studio");
    auto at = ConfigOf<ViconEndpoint>(c);
    if (!at.ok()) return at.status();
    auto rx = MakeViconDevice("mocap", (*at)->host, (*at)->port, c.rate, c.mocap_objects, c.clock, "",
                              SeamOf(c.log, "mocap", "udp", kDatagramSchema),
                              c.replay != nullptr ? c.replay->For("mocap") : nullptr);
    if (!rx.ok()) return rx.status();
    if (c.replay != nullptr) {  // the logged datagrams stand in for the simulated Tracker
      std::vector<std::unique_ptr<Device>> out;
      out.push_back(std::move(*rx));
      return out;
    }
    ViconDevice* receiver = rx->get();
    MocapConfig config = studio->settings.mocap;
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
