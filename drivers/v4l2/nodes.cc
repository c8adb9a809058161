// Finding a rig's nodes through sysfs: /sys/class/video4linux/videoN/device is the USB interface
// the node belongs to; its parent is the USB device with idVendor, idProduct and serial.

#include <algorithm>
#include <filesystem>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/drivers/usb_sysfs.h"
#include "duet/drivers/v4l2.h"

namespace duet::v4l2 {

namespace fs = std::filesystem;

std::vector<NodeInfo> ListNodes(const std::string& sysfs_root, const std::string& dev_root) {
  std::vector<NodeInfo> out;
  std::error_code ec;
  const fs::path cls = fs::path(sysfs_root) / "class" / "video4linux";
  for (const auto& e : fs::directory_iterator(cls, ec)) {
    const std::string node = e.path().filename().string();
    if (node.rfind("video", 0) != 0) continue;
    NodeInfo n;
    n.dev_path = (fs::path(dev_root) / node).string();
    n.name = ReadSysfsLine((e.path() / "name").string());
    if (auto usb = UsbDeviceOfClassEntry(e.path().string())) {
      n.interface = usb->interface;
      n.usb_path = usb->usb_path;
      n.sysfs_device = usb->sysfs_device;
      n.serial = usb->serial;
      n.vid = usb->vid;
      n.pid = usb->pid;
    }
    out.push_back(std::move(n));
  }
  std::sort(out.begin(), out.end(), [](const NodeInfo& a, const NodeInfo& b) { return a.dev_path < b.dev_path; });
  return out;
}

absl::StatusOr<std::vector<NodeInfo>> NodesOf(const std::vector<NodeInfo>& all, const std::string& selector) {
  std::vector<NodeInfo> out;
  std::vector<std::string> seen;
  for (const NodeInfo& n : all) {
    if (n.usb_path.empty()) continue;
    if (n.serial == selector || n.usb_path == selector || n.sysfs_device == selector) out.push_back(n);
    const std::string id = absl::StrCat(n.usb_path, n.serial.empty() ? "" : " serial " + n.serial);
    if (std::find(seen.begin(), seen.end(), id) == seen.end()) seen.push_back(id);
  }
  if (out.empty()) {
    return absl::NotFoundError(absl::StrCat("no V4L2 node on a USB device with serial or path \"", selector,
                                            "\"; USB cameras seen: ", seen.empty() ? "none" : absl::StrJoin(seen, ", ")));
  }
  return out;
}

uint32_t FourCc(std::string_view name) {
  char c[4] = {' ', ' ', ' ', ' '};
  for (size_t i = 0; i < 4 && i < name.size(); ++i) c[i] = name[i];
  return static_cast<uint32_t>(static_cast<uint8_t>(c[0])) | static_cast<uint32_t>(static_cast<uint8_t>(c[1])) << 8 |
         static_cast<uint32_t>(static_cast<uint8_t>(c[2])) << 16 | static_cast<uint32_t>(static_cast<uint8_t>(c[3])) << 24;
}

std::string FourCcName(uint32_t code) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((code >> (8 * i)) & 0xFF);
    s += (c >= 0x20 && c < 0x7F) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

std::string Mode::ToString() const {
  return absl::StrCat(FourCcName(fourcc), " ", width, "x", height, "@", fps.ToString());
}

absl::StatusOr<uint32_t> ParseColorFormat(std::string_view name) {
  const std::string n = absl::AsciiStrToUpper(std::string(name));
  if (n == "MJPG" || n == "MJPEG") return FourCc("MJPG");
  if (n == "YUYV") return FourCc("YUYV");
  if (n == "NV12") return FourCc("NV12");
  return absl::InvalidArgumentError(absl::StrCat("color format \"", std::string(name), "\": must be MJPG, YUYV or NV12"));
}

absl::StatusOr<uint32_t> ParseDepthFormat(std::string_view name) {
  const std::string n = absl::AsciiStrToUpper(std::string(absl::StripAsciiWhitespace(std::string(name))));
  if (n == "Z16") return FourCc("Z16 ");
  if (n == "Y16") return FourCc("Y16 ");
  return absl::InvalidArgumentError(absl::StrCat("depth format \"", std::string(name), "\": must be Z16 or Y16"));
}

}  // namespace duet::v4l2
