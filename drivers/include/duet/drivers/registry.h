#pragma once
// The backend registry. Each backend registers a name for a role from its own folder, parses its
// config block once into a config type of its own (an unknown key or a bad value is
// INVALID_ARGUMENT naming the key), and creates devices from that parsed config. A family of
// backends (the simulated studio) may also register settings its devices share, parsed once from
// the config file. The core asks the registry by the name the config gives; it never names a
// backend itself.

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/base/timecode.h"
#include "duet/drivers/device.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/replay.h"
#include "nlohmann/json.hpp"

namespace duet {

// What a backend provides: house timecode, an actor's microphones, the LTC output, an actor's
// head rig (video, depth, face), the mocap system.
enum class BackendRole { kHouse = 1, kMics = 2, kLtcOut = 3, kRig = 4, kMocap = 5, kPhone = 6 };
const char* BackendRoleName(BackendRole role);  // "house", "mics", "ltc_out", "video", "mocap", "phone"

// A camera stream's size and rate, from the actor's flat keys (color_width, depth_rate...).
struct ImageMode {
  int width = 0;
  int height = 0;
  Rational rate;
};

// A backend's config block as the backend parsed and checked it, once, when the config was read.
// Each backend keeps its own type in a TypedConfig (AlsaMicsConfig, v4l2::RigConfig, ...) and
// reads it back with ConfigOf when it makes its devices.
class BackendConfig {
 public:
  virtual ~BackendConfig() = default;
  virtual std::unique_ptr<BackendConfig> Clone() const = 0;
};

template <typename T>
class TypedConfig final : public BackendConfig {
 public:
  explicit TypedConfig(T value) : value(std::move(value)) {}
  std::unique_ptr<BackendConfig> Clone() const override { return std::make_unique<TypedConfig<T>>(value); }
  T value;
};

template <typename T>
std::shared_ptr<const BackendConfig> MakeBackendConfig(T value) {
  return std::make_shared<const TypedConfig<T>>(std::move(value));
}

// What a backend's parse reads: its block and where it sits, and for an actor's devices the
// actor's flat stream modes.
struct BackendParseInput {
  const nlohmann::json& block;
  const std::string& where;
  const ImageMode* color = nullptr;  // kRig, kMics, kPhone: the actor's color and depth modes
  const ImageMode* depth = nullptr;
};

struct BackendContext {
  const Clock* clock = nullptr;  // borrowed for the device's lifetime
  FrameRate house_rate;
  std::string device_id;         // "house-tc", "A/mics"
  std::string actor;             // kMics
  int actor_index = 0;
  int audio_rate = 48000;        // kMics: the actor's flat audio_rate, the default of mics.rate
  bool rig_carries_mics = false; // kRig: the mics backend is carried by this rig
  ImageMode color, depth;        // kRig: the actor's color and depth modes
  bool rig_has_phone = false;    // kRig: the actor's phone gives the face stream
  std::string rig_usb;           // kRig, kMics: the actor's `rig_usb` ("vid:pid:serial"), "" when none
  std::string rig_device;        // kMics: the actor's `video.device` (USB serial or path), "" when none
  std::vector<std::string> actors;  // kMocap: every actor, in config order
  Rational rate;                 // kMocap: its frame rate
  size_t mocap_objects = 0;      // kMocap: objects in a complete frame
  // The device's config as its backend parsed it (Backend::parse); null for a backend that
  // reads no block.
  std::shared_ptr<const BackendConfig> config;
  std::string where;             // its block's path in the config, for messages
  // Where the device logs what it reads at its seams (device_log.h); null: nowhere. Borrowed
  // for the device's lifetime.
  DeviceLogSink* log = nullptr;
  // Replay (replay.h): the backend reads its device's log from here instead of the hardware, and
  // feeds it to the same parsing code. Null: live. Only backends with `replays` are given one.
  const ReplaySource* replay = nullptr;
  // The state the backend's family shares across devices (BackendFamily::start: the simulated
  // studio's ground truth); null for a backend of no family.
  std::shared_ptr<void> shared;
};

// The typed config a backend parsed for the device (`c.config`), or FAILED_PRECONDITION when the
// context holds none or another backend's.
template <typename T>
absl::StatusOr<const T*> ConfigOf(const BackendContext& c) {
  const auto* typed = dynamic_cast<const TypedConfig<T>*>(c.config.get());
  if (typed == nullptr) return absl::FailedPreconditionError(c.where + ": the device was given no parsed config of its backend");
  return &typed->value;
}

// One thing a probe found, with the config that would use it.
struct ProbeEntry {
  std::string kind;         // "alsa-pcm", "alsa-card", "rawmidi", "hidraw", "usb", "v4l2"
  std::string name;         // "hw:1,0", "/dev/hidraw0", "046d:0825"
  std::string description;
  std::string config;       // a JSON fragment, e.g. "house": {"backend": "ltc", "pcm": "hw:1,0"}
};

struct Backend {
  std::string name;
  BackendRole role = BackendRole::kHouse;
  // The keys of the block this backend reads, besides "backend" (and "rate" for house).
  std::vector<std::string> keys;
  // It can be built on a device log instead of its hardware (BackendContext::replay).
  bool replays = false;
  // Parses and checks the block once (keys are checked against `keys` by the registry first);
  // what it returns is the device's BackendContext::config. Null: the backend reads no values.
  std::function<absl::StatusOr<std::shared_ptr<const BackendConfig>>(const BackendParseInput&)> parse;
  // The family whose shared state the backend's devices get as BackendContext::shared ("sim");
  // empty: none.
  std::string family;
  std::function<absl::StatusOr<std::unique_ptr<TimecodeDevice>>(const BackendContext&)> make_timecode;
  std::function<absl::StatusOr<std::unique_ptr<Device>>(const BackendContext&)> make_device;
  std::function<absl::StatusOr<std::unique_ptr<HouseFollower>>(const BackendContext&)> make_follower;
  // kRig and kMocap: the devices that deliver the role's streams (a receiver and, in the sim,
  // the server it receives from).
  std::function<absl::StatusOr<std::vector<std::unique_ptr<Device>>>(const BackendContext&)> make_devices;
  // kMics: the head rig's own backend delivers these streams (make_device is not called).
  bool carried_by_rig = false;
};

// A family's settings, parsed once for the whole studio (BackendFamily::parse), each family's by
// its name. Copies are deep: a copied StudioConfig can be changed without touching the original.
class FamilyConfigs {
 public:
  FamilyConfigs() = default;
  FamilyConfigs(const FamilyConfigs& other);
  FamilyConfigs& operator=(const FamilyConfigs& other);
  FamilyConfigs(FamilyConfigs&&) = default;
  FamilyConfigs& operator=(FamilyConfigs&&) = default;

  void Set(const std::string& family, std::unique_ptr<BackendConfig> config);
  // Null when the family has none, or one of another type.
  template <typename T>
  T* Get(const std::string& family) {
    auto it = by_family_.find(family);
    auto* typed = it == by_family_.end() ? nullptr : dynamic_cast<TypedConfig<T>*>(it->second.get());
    return typed == nullptr ? nullptr : &typed->value;
  }
  template <typename T>
  const T* Get(const std::string& family) const {
    return const_cast<FamilyConfigs*>(this)->Get<T>(family);
  }
  const BackendConfig* Find(const std::string& family) const;

 private:
  std::map<std::string, std::unique_ptr<BackendConfig>> by_family_;
};

// Each started family's shared state (BackendFamily::start), by family name.
using FamilyStates = std::map<std::string, std::shared_ptr<void>>;

// What a family's start is given when a studio is built.
struct FamilyStartInput {
  const Clock* clock = nullptr;
  FrameRate house_rate;
  std::vector<std::string> actors;  // in config order
};

// Settings that several backends of one family share across a studio's devices (the simulated
// studio's world, seed and lies), and the state built from them. Its settings sit in a top-level
// block named like the family, as flat keys on each actor (`actor_keys`), and as keys its own
// backends declare in their blocks; `parse` reads them all, once.
struct BackendFamily {
  std::string name;                     // "sim": also its top-level block
  std::vector<std::string> keys;        // its top-level block's keys
  std::vector<std::string> actor_keys;  // flat keys it reads on each actor
  // `root` is the whole config file (an object); defaults for a file that says nothing.
  std::function<absl::StatusOr<std::unique_ptr<BackendConfig>>(const nlohmann::json& root, const FrameRate& house)> parse;
  // The state its backends' devices share (BackendContext::shared), built from its settings.
  std::function<absl::StatusOr<std::shared_ptr<void>>(const BackendConfig& settings, const FamilyStartInput& in)> start;
};

// Thread-compatible: filled at start-up, read afterwards.
class BackendRegistry {
 public:
  absl::Status Register(Backend backend);
  absl::Status RegisterFamily(BackendFamily family);
  const std::vector<BackendFamily>& families() const { return families_; }
  // NOT_FOUND naming the registered backends for the role.
  absl::StatusOr<const Backend*> Find(BackendRole role, const std::string& name) const;
  std::vector<std::string> Names(BackendRole role) const;
  // Parses `block` for the named backend: unknown keys, then the backend's own parse and checks.
  // `generic` are keys the core reads itself ("backend", "rate"). Null for a backend that reads
  // no values.
  absl::StatusOr<std::shared_ptr<const BackendConfig>> Parse(BackendRole role, const std::string& name,
                                                             const BackendParseInput& in,
                                                             const std::vector<std::string>& generic) const;
  // Parse's verdict alone.
  absl::Status Validate(BackendRole role, const std::string& name, const nlohmann::json& block,
                        const std::string& where, const std::vector<std::string>& generic) const;

 private:
  std::map<std::pair<BackendRole, std::string>, Backend> backends_;
  std::vector<BackendFamily> families_;
};

// The hardware backends of drivers/, each registered from its own folder's backend.cc:
// house "ltc", "mtc", "hid" (drivers/timecode); mics "alsa" and ltc_out "alsa" (drivers/alsa);
// mocap "vicon", the Tracker's UDP Object Stream (drivers/vicon); video "v4l2" on the kernel
// (drivers/v4l2); phone "livelink" (drivers/livelink).
void RegisterHardwareBackends(BackendRegistry* registry);
void RegisterTimecodeBackends(BackendRegistry* registry);
void RegisterAlsaBackends(BackendRegistry* registry);
void RegisterViconBackend(BackendRegistry* registry);
void RegisterLiveLinkBackend(BackendRegistry* registry);

namespace v4l2 {
class Syscalls;
}  // namespace v4l2
class UsbContext;

// Head rig "v4l2": color and depth through `sys` (the kernel's, or a test's fake device), the
// rig's nodes found under `sysfs_root` and `dev_root`. RegisterHardwareBackends registers it on
// the kernel.
void RegisterV4l2Backend(BackendRegistry* registry, v4l2::Syscalls* sys, std::string sysfs_root = "/sys",
                         std::string dev_root = "/dev", std::function<std::unique_ptr<UsbContext>()> usb = nullptr);

struct PhoneConfig;
// An actor's phone block (`actors[].phone`, backend "livelink"); INVALID_ARGUMENT naming a bad key.
absl::StatusOr<PhoneConfig> PhoneConfigFrom(const nlohmann::json& block, const std::string& where);

// Where the Vicon receiver listens, and whom it hears.
struct ViconEndpoint {
  std::string host;    // `host`, default 127.0.0.1
  uint16_t port = 0;   // `port`, default 0: any free port
  std::string source;  // `source` (backend "vicon"): the Tracker's address; empty: any
};
// `host` and `port` from a mocap block (`source` is the vicon backend's own); INVALID_ARGUMENT
// naming a bad key.
absl::StatusOr<ViconEndpoint> ViconEndpointFrom(const nlohmann::json& block, const std::string& where);

// What this machine offers: ALSA cards, PCMs and rawmidi ports, V4L2 nodes with their formats,
// hidraw devices, USB devices. Needs no config and no hardware.
std::vector<ProbeEntry> ProbeMachine();

}  // namespace duet
