#include <filesystem>
#include <fstream>

#include "absl/strings/ascii.h"
#include "duet/drivers/usb_sysfs.h"

namespace duet {

namespace fs = std::filesystem;

std::string ReadSysfsLine(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return std::string(absl::StripAsciiWhitespace(line));
}

std::optional<UsbSysfsDevice> UsbDeviceOfClassEntry(const std::string& entry) {
  std::error_code ec;
  const fs::path iface = fs::canonical(fs::path(entry) / "device", ec);
  if (ec) return std::nullopt;
  const std::string name = iface.filename().string();
  const fs::path dev = iface.parent_path();
  if (name.find(':') == std::string::npos || !fs::exists(dev / "idVendor", ec)) return std::nullopt;
  UsbSysfsDevice d;
  d.interface = name;
  d.usb_path = dev.filename().string();
  d.sysfs_device = dev.string();
  d.serial = ReadSysfsLine((dev / "serial").string());
  d.vid = ReadSysfsLine((dev / "idVendor").string());
  d.pid = ReadSysfsLine((dev / "idProduct").string());
  return d;
}

}  // namespace duet
