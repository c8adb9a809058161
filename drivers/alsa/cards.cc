#include <algorithm>
#include <filesystem>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/drivers/alsa_cards.h"
#include "duet/drivers/usb_sysfs.h"

namespace duet {

namespace fs = std::filesystem;

std::vector<SoundCard> ListSoundCards(const std::string& sysfs_root) {
  std::vector<SoundCard> out;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fs::path(sysfs_root) / "class" / "sound", ec)) {
    const std::string name = e.path().filename().string();
    SoundCard c;
    if (name.rfind("card", 0) != 0 || !absl::SimpleAtoi(name.substr(4), &c.index)) continue;
    c.id = ReadSysfsLine((e.path() / "id").string());
    if (auto usb = UsbDeviceOfClassEntry(e.path().string())) {
      c.usb_path = usb->usb_path;
      c.sysfs_device = usb->sysfs_device;
      c.serial = usb->serial;
      c.vid = usb->vid;
      c.pid = usb->pid;
    }
    out.push_back(std::move(c));
  }
  std::sort(out.begin(), out.end(), [](const SoundCard& a, const SoundCard& b) { return a.index < b.index; });
  return out;
}

absl::StatusOr<std::string> PcmOfUsbDevice(const std::vector<SoundCard>& cards, const std::string& selector,
                                           int device) {
  std::vector<std::string> seen;
  for (const SoundCard& c : cards) {
    if (c.usb_path.empty()) continue;
    if (!selector.empty() && (c.serial == selector || c.usb_path == selector || c.sysfs_device == selector)) {
      return absl::StrCat("hw:CARD=", c.id, ",DEV=", device);
    }
    seen.push_back(absl::StrCat("card", c.index, " ", c.id, " on ", c.usb_path,
                                c.serial.empty() ? "" : " serial " + c.serial));
  }
  return absl::NotFoundError(absl::StrCat("no sound card on a USB device with serial or path \"", selector,
                                          "\"; USB sound cards seen: ", seen.empty() ? "none" : absl::StrJoin(seen, ", ")));
}

}  // namespace duet
