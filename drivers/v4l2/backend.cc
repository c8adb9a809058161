// The "v4l2" head-rig backend: its config block, and the rig device it makes.
//
//   "video": {"backend": "v4l2", "device": "<USB serial | USB path | sysfs path>",
//             "color_format": "MJPG" | "YUYV" | "NV12" | "none",
//             "depth_format": "Z16" | "Y16" | "none",
//             "buffers": 6, "watchdog_periods": 10, "jpeg_quality": 90}
//
// Sizes and rates are the actor's flat color_* and depth_* keys.

#include "absl/strings/str_cat.h"
#include "duet/drivers/config_block.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/usb.h"
#include "duet/drivers/v4l2.h"

namespace duet {
namespace {

using nlohmann::json;

using config_block::IntIn;
using config_block::KeyError;
using config_block::StringOf;

void SetModes(const ImageMode& color, const ImageMode& depth, v4l2::RigConfig* r) {
  r->color.width = color.width;
  r->color.height = color.height;
  r->color.fps = color.rate;
  r->depth.width = depth.width;
  r->depth.height = depth.height;
  r->depth.fps = depth.rate;
}

// The rig's config from its block; `color` and `depth` carry the flat sizes and rates.
absl::StatusOr<v4l2::RigConfig> RigFrom(const json& b, const std::string& w, const ImageMode& color, const ImageMode& depth) {
  v4l2::RigConfig r;
  auto device = StringOf(b, w, "device", "");
  if (!device.ok()) return device.status();
  if (device->empty()) {
    return KeyError(w, "device", "required (or the actor's rig_usb): the rig camera's USB serial, USB path (1-2) or sysfs path");
  }
  r.device = *device;
  auto cf = StringOf(b, w, "color_format", "MJPG");
  if (!cf.ok()) return cf.status();
  if (*cf == "none") {
    r.color.enabled = false;
  } else {
    auto f = v4l2::ParseColorFormat(*cf);
    if (!f.ok()) return KeyError(w, "color_format", std::string(f.status().message()));
    r.color.fourcc = *f;
  }
  auto df = StringOf(b, w, "depth_format", "Z16");
  if (!df.ok()) return df.status();
  if (*df == "none") {
    r.depth.enabled = false;
  } else {
    auto f = v4l2::ParseDepthFormat(*df);
    if (!f.ok()) return KeyError(w, "depth_format", std::string(f.status().message()));
    r.depth.fourcc = *f;
  }
  if (!r.color.enabled && !r.depth.enabled) return KeyError(w, "color_format", "color and depth cannot both be none");
  auto buffers = IntIn(b, w, "buffers", 6, 2, 32);
  if (!buffers.ok()) return buffers.status();
  r.buffers = *buffers;
  auto watchdog = IntIn(b, w, "watchdog_periods", 10, 2, 600);
  if (!watchdog.ok()) return watchdog.status();
  r.watchdog_periods = *watchdog;
  auto quality = IntIn(b, w, "jpeg_quality", 90, 10, 100);
  if (!quality.ok()) return quality.status();
  r.jpeg_quality = *quality;
  SetModes(color, depth, &r);
  return r;
}

}  // namespace

void RegisterV4l2Backend(BackendRegistry* registry, v4l2::Syscalls* sys, std::string sysfs_root, std::string dev_root,
                         std::function<std::unique_ptr<UsbContext>()> usb) {
  Backend rig;
  rig.name = "v4l2";
  rig.role = BackendRole::kRig;
  rig.keys = {"device", "color_format", "depth_format", "buffers", "watchdog_periods", "jpeg_quality"};
  rig.replays = true;
  // The config has put the actor's rig_usb serial in `device` when the block names none.
  rig.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    const ImageMode fallback{640, 480, {30, 1}};
    auto r = RigFrom(in.block, in.where, in.color != nullptr ? *in.color : fallback,
                     in.depth != nullptr ? *in.depth : fallback);
    if (!r.ok()) return r.status();
    return MakeBackendConfig(*std::move(r));
  };
  rig.make_devices = [sys, sysfs_root, dev_root, usb](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    auto parsed = ConfigOf<v4l2::RigConfig>(c);
    if (!parsed.ok()) return parsed.status();
    std::optional<RigUsb> rig_usb;
    if (!c.rig_usb.empty()) {
      auto u = ParseRigUsb(c.rig_usb);
      if (!u.ok()) return u.status();
      rig_usb = *u;
    }
    v4l2::RigConfig r = **parsed;
    SetModes(c.color, c.depth, &r);  // the actor's, as the studio was given them
    r.rig_usb = rig_usb;
    r.usb_context = usb;
    r.actor = c.actor;
    r.sysfs_root = sysfs_root;
    r.dev_root = dev_root;
    r.log = c.log;
    if (c.replay != nullptr) r.replay = c.replay->For(absl::StrCat(c.actor, "/rig"));
    std::vector<std::unique_ptr<Device>> out;
    out.push_back(v4l2::MakeRigDevice(std::move(r), sys, c.clock));
    return out;
  };
  (void)registry->Register(std::move(rig));
}

}  // namespace duet
