// A rig's sound card found by the rig's USB device in a sysfs tree written by the test: the card
// number and id follow plug order, the serial does not.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "daemon/config.h"
#include "duet/drivers/alsa_cards.h"
#include "duet/drivers/alsa_mics.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

void Write(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text << "\n";
}

// sysfs as the kernel lays out a USB audio card: devices/.../<usb path>/<usb path>:1.0/sound/cardN,
// with class/sound/cardN a link to it and cardN/device a link to the interface.
void AddUsbCard(const fs::path& sys, int index, const std::string& id, const std::string& usb_path,
                const std::string& serial) {
  const fs::path dev = sys / "devices/pci0000:00/0000:00:14.0/usb1" / usb_path;
  Write(dev / "idVendor", "0d8c");
  Write(dev / "idProduct", "0014");
  if (!serial.empty()) Write(dev / "serial", serial);
  const fs::path iface = dev / (usb_path + ":1.0");
  const fs::path card = iface / "sound" / ("card" + std::to_string(index));
  Write(card / "id", id);
  fs::create_directory_symlink(iface, card / "device");
  fs::create_directories(sys / "class/sound");
  fs::create_directory_symlink(card, sys / "class/sound" / ("card" + std::to_string(index)));
}

void AddPciCard(const fs::path& sys, int index) {
  const fs::path pci = sys / "devices/pci0000:00/0000:00:1f.3";
  const fs::path card = pci / "sound" / ("card" + std::to_string(index));
  Write(card / "id", "PCH");
  fs::create_directory_symlink(pci, card / "device");
  fs::create_directories(sys / "class/sound");
  fs::create_directory_symlink(card, sys / "class/sound" / ("card" + std::to_string(index)));
}

TEST(UsbSoundCardTest, ARigsCardIsFoundByItsUsbDeviceWhateverItsNumber) {
  testing::TempDir dir;
  const fs::path sys = fs::path(dir.path()) / "sys";
  AddPciCard(sys, 0);
  AddUsbCard(sys, 1, "Device", "1-2", "RIG-B-0002");
  AddUsbCard(sys, 2, "Device_1", "1-3.1", "RIG-A-0001");
  const auto cards = ListSoundCards(sys.string());
  ASSERT_EQ(cards.size(), 3u);
  EXPECT_EQ(cards[0].id, "PCH");
  EXPECT_TRUE(cards[0].usb_path.empty());
  EXPECT_EQ(cards[2].usb_path, "1-3.1");
  EXPECT_EQ(cards[2].serial, "RIG-A-0001");
  EXPECT_EQ(cards[2].vid, "0d8c");
  EXPECT_EQ(PcmOfUsbDevice(cards, "RIG-A-0001").value(), "hw:CARD=Device_1,DEV=0");
  EXPECT_EQ(PcmOfUsbDevice(cards, "1-2").value(), "hw:CARD=Device,DEV=0");
  auto missing = PcmOfUsbDevice(cards, "RIG-C-0003");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(missing.status().message().find("card1 Device on 1-2 serial RIG-B-0002"), std::string::npos)
      << missing.status();
  EXPECT_EQ(PcmOfUsbDevice(cards, "").status().code(), absl::StatusCode::kNotFound);
}

TEST(UsbSoundCardTest, MicrophonesOnTheRigFollowItsCardAcrossAReplug) {
  testing::TempDir dir;
  const fs::path sys = fs::path(dir.path()) / "sys";
  AddUsbCard(sys, 1, "Device", "1-2", "RIG-A-0001");
  AlsaMicsConfig m;
  m.actor = "A";
  m.pcm.pcm = "rig";
  m.rig_device = "RIG-A-0001";
  m.sysfs_root = sys.string();
  EXPECT_EQ(ResolveMicsPcm(m).value().pcm, "hw:CARD=Device,DEV=0");
  // Unplugged, then back on another port as card 3 with another id.
  fs::remove_all(sys);
  auto gone = ResolveMicsPcm(m);
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(gone.status().message().find("A/mics"), std::string::npos) << gone.status();
  AddUsbCard(sys, 3, "Device_2", "2-1", "RIG-A-0001");
  EXPECT_EQ(ResolveMicsPcm(m).value().pcm, "hw:CARD=Device_2,DEV=0");
  // A named PCM is left alone.
  AlsaMicsConfig named = m;
  named.rig_device.clear();
  named.pcm.pcm = "hw:CARD=UR22,DEV=0";
  EXPECT_EQ(ResolveMicsPcm(named).value().pcm, "hw:CARD=UR22,DEV=0");
}

TEST(UsbSoundCardTest, TheRigPcmNeedsTheRigNamed) {
  testing::TempDir dir;
  auto without = ParseStudioConfig(R"({"actors": [{"name": "A", "mics": {"backend": "alsa", "pcm": "rig"}},
                                                   {"name": "B"}]})");
  ASSERT_TRUE(without.ok()) << without.status();
  without->root = dir.path();
  auto built = BuildStudio(*without, SystemClock::Get());
  ASSERT_FALSE(built.ok());
  EXPECT_NE(built.status().message().find("actors[0].mics.pcm"), std::string::npos) << built.status();
  EXPECT_NE(built.status().message().find("rig_usb"), std::string::npos) << built.status();
  auto with = ParseStudioConfig(R"({"actors": [{"name": "A", "rig_usb": "8086:0b07:RIG-A-0001",
                                                "mics": {"backend": "alsa", "pcm": "rig"}},
                                               {"name": "B"}]})");
  ASSERT_TRUE(with.ok()) << with.status();
  with->root = dir.path();
  EXPECT_TRUE(BuildStudio(*with, SystemClock::Get()).ok());
}

}  // namespace
}  // namespace duet
