#pragma once
// A rig's sound card found by its USB device, never by card number: /sys/class/sound/cardN/device
// is the USB interface the card belongs to, and its parent the USB device with idVendor,
// idProduct and serial. Card numbers (and a USB card's id, "Device", "Device_1", ...) follow the
// order the devices were plugged in; the USB device's serial does not.

#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

struct SoundCard {
  int index = -1;            // N of cardN
  std::string id;            // /sys/class/sound/cardN/id: "Device", "UR22"
  std::string usb_path;      // its USB device: "1-2" ("" when not USB)
  std::string sysfs_device;  // the USB device's resolved sysfs path
  std::string serial, vid, pid;
};

// Every card under `sysfs_root`/class/sound, by index.
std::vector<SoundCard> ListSoundCards(const std::string& sysfs_root = "/sys");

// The capture PCM of the card on the USB device that `selector` names (its serial, USB path or
// sysfs path): "hw:CARD=<id>,DEV=<device>". NOT_FOUND listing the USB cards seen.
absl::StatusOr<std::string> PcmOfUsbDevice(const std::vector<SoundCard>& cards, const std::string& selector,
                                           int device = 0);

}  // namespace duet
