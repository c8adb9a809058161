#pragma once
// The backend registry. Each backend registers a name for a role, validates its config block
// (an unknown key or a bad value is INVALID_ARGUMENT naming the key), probes what the machine
// offers, and creates devices. The core asks the registry by the name the config gives; it never
// names a backend itself.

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
  nlohmann::json block;          // the device's config block ("house", "actors[i].mics")
  std::string where;             // its path in the config, for messages
  // Where the device logs what it reads at its seams (device_log.h); null: nowhere. Borrowed
  // for the device's lifetime.
  DeviceLogSink* log = nullptr;
  // Replay (replay.h): the backend reads its device's log from here instead of the hardware, and
  // feeds it to the same parsing code. Null: live. Only backends with `replays` are given one.
  const ReplaySource* replay = nullptr;
  // Opaque state shared by one family of backends across devices (the simulated studio's
  // ground truth); null for hardware.
  std::shared_ptr<void> shared;
};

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
  // Checks values (keys are checked against `keys` by the registry).
  std::function<absl::Status(const nlohmann::json& block, const std::string& where)> validate;
  std::function<absl::StatusOr<std::unique_ptr<TimecodeDevice>>(const BackendContext&)> make_timecode;
  std::function<absl::StatusOr<std::unique_ptr<Device>>(const BackendContext&)> make_device;
  std::function<absl::StatusOr<std::unique_ptr<HouseFollower>>(const BackendContext&)> make_follower;
  // kRig and kMocap: the devices that deliver the role's streams (a receiver and, in the sim,
  // the server it receives from).
  std::function<absl::StatusOr<std::vector<std::unique_ptr<Device>>>(const BackendContext&)> make_devices;
  // kMics: the head rig's own backend delivers these streams (make_device is not called).
  bool carried_by_rig = false;
};

// Thread-compatible: filled at start-up, read afterwards.
class BackendRegistry {
 public:
  absl::Status Register(Backend backend);
  // NOT_FOUND naming the registered backends for the role.
  absl::StatusOr<const Backend*> Find(BackendRole role, const std::string& name) const;
  std::vector<std::string> Names(BackendRole role) const;
  // Validates `block` for the named backend: unknown keys, then the backend's own checks.
  // `generic` are keys the core reads itself ("backend", "rate").
  absl::Status Validate(BackendRole role, const std::string& name, const nlohmann::json& block,
                        const std::string& where, const std::vector<std::string>& generic) const;

 private:
  std::map<std::pair<BackendRole, std::string>, Backend> backends_;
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

// The Vicon receiver's listen address from a mocap block: `host` (default 127.0.0.1) and
// `port` (default 0: any free port); INVALID_ARGUMENT naming a bad key.
absl::StatusOr<std::pair<std::string, uint16_t>> ViconEndpointFrom(const nlohmann::json& block,
                                                                   const std::string& where);

// What this machine offers: ALSA cards, PCMs and rawmidi ports, V4L2 nodes with their formats,
// hidraw devices, USB devices. Needs no config and no hardware.
std::vector<ProbeEntry> ProbeMachine();

}  // namespace duet
