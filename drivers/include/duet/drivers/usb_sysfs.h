#pragma once
// What sysfs says about the USB device behind a class device (a video4linux node, a sound card):
// `<class entry>/device` is the USB interface, "<usb path>:<config>.<interface>", whose parent
// is the USB device with idVendor, idProduct and serial.

#include <optional>
#include <string>

namespace duet {

struct UsbSysfsDevice {
  std::string interface;     // "1-2:1.0"
  std::string usb_path;      // "1-2"
  std::string sysfs_device;  // the USB device's resolved sysfs path
  std::string serial;        // "" when it has none
  std::string vid, pid;      // "8086", "0b07"
};

// The first line of a sysfs attribute, whitespace trimmed; "" when it cannot be read.
std::string ReadSysfsLine(const std::string& path);

// The USB device of the class entry `entry` (e.g. "/sys/class/sound/card1"); nullopt when its
// device is not a USB interface (a PCI card's device has colons in its name too, but no
// idVendor above it).
std::optional<UsbSysfsDevice> UsbDeviceOfClassEntry(const std::string& entry);

}  // namespace duet
