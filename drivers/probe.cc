// duetd --probe: what this machine offers, each with the config that would use it.

#include <alsa/asoundlib.h>
#include <fcntl.h>
#include <hidapi/hidapi.h>
#include <libusb-1.0/libusb.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "duet/base/unique_fd.h"
#include "duet/drivers/alsa_cards.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/v4l2.h"

namespace duet {
namespace {

void ProbeAlsa(std::vector<ProbeEntry>* out) {
  const std::vector<SoundCard> sysfs_cards = ListSoundCards();
  int card = -1;
  while (snd_card_next(&card) == 0 && card >= 0) {
    char* name = nullptr;
    snd_card_get_longname(card, &name);
    const std::string hw = absl::StrCat("hw:", card);
    std::string description = name ? name : "";
    for (const SoundCard& c : sysfs_cards) {
      // A rig's card: named by its USB device, which `mics.pcm: "rig"` finds again after a re-plug.
      if (c.index == card && !c.usb_path.empty()) {
        absl::StrAppend(&description, "; usb ", c.vid, ":", c.pid, " on ", c.usb_path,
                        c.serial.empty() ? "" : " serial " + c.serial);
      }
    }
    out->push_back({"alsa-card", hw, description, ""});
    free(name);
    snd_ctl_t* ctl = nullptr;
    if (snd_ctl_open(&ctl, hw.c_str(), 0) < 0) continue;
    int dev = -1;
    while (snd_ctl_pcm_next_device(ctl, &dev) == 0 && dev >= 0) {
      snd_pcm_info_t* info = nullptr;
      snd_pcm_info_alloca(&info);
      snd_pcm_info_set_device(info, static_cast<unsigned>(dev));
      snd_pcm_info_set_stream(info, SND_PCM_STREAM_CAPTURE);
      if (snd_ctl_pcm_info(ctl, info) < 0) continue;
      const std::string pcm = absl::StrCat("hw:", card, ",", dev);
      out->push_back({"alsa-pcm", pcm, absl::StrCat("capture: ", snd_pcm_info_get_name(info)),
                      absl::StrFormat(R"("house": {"backend": "ltc", "pcm": "%s", "channel": 0}  or  "mics": {"backend": "alsa", "pcm": "%s", "channels": {"main": 0, "backup": 1}})", pcm, pcm)});
    }
    dev = -1;
    while (snd_ctl_rawmidi_next_device(ctl, &dev) == 0 && dev >= 0) {
      const std::string port = absl::StrCat("hw:", card, ",", dev, ",0");
      out->push_back({"rawmidi", port, "MIDI port", absl::StrFormat(R"("house": {"backend": "mtc", "rawmidi": "%s"})", port)});
    }
    snd_ctl_close(ctl);
  }
}

void ProbeV4l2(std::vector<ProbeEntry>* out) {
  for (const v4l2::NodeInfo& n : v4l2::ListNodes()) {
    auto node = v4l2::Node::Open(v4l2::SystemSyscalls(), n.dev_path);
    if (!node.ok()) continue;
    std::string what;
    if ((*node)->meta_capture()) {
      auto f = (*node)->MetaFormat();
      what = absl::StrCat("metadata ", f.ok() ? v4l2::FourCcName(*f) : "?");
    } else if ((*node)->video_capture()) {
      std::vector<std::string> fourccs;
      if (auto modes = (*node)->Modes(); modes.ok()) {
        for (const v4l2::Mode& m : *modes) {
          const std::string f = v4l2::FourCcName(m.fourcc);
          if (std::find(fourccs.begin(), fourccs.end(), f) == fourccs.end()) fourccs.push_back(f);
        }
      }
      what = absl::StrCat("video ", absl::StrJoin(fourccs, ","));
    } else {
      continue;
    }
    const std::string usb = n.usb_path.empty() ? "not USB"
                                               : absl::StrCat("USB ", n.usb_path, " ", n.vid, ":", n.pid,
                                                              n.serial.empty() ? "" : " serial " + n.serial);
    const std::string device = n.serial.empty() ? n.usb_path : n.serial;
    out->push_back({"v4l2", n.dev_path, absl::StrCat((*node)->card(), " (", usb, ") ", what),
                    device.empty() ? "" : absl::StrFormat(R"("video": {"backend": "v4l2", "device": "%s"})", device)});
  }
}

void ProbeHid(std::vector<ProbeEntry>* out) {
  if (hid_init() != 0) return;
  hid_device_info* list = hid_enumerate(0, 0);
  for (hid_device_info* d = list; d != nullptr; d = d->next) {
    std::string serial;
    for (const wchar_t* s = d->serial_number; s != nullptr && *s; ++s) serial += static_cast<char>(*s);
    const std::string id = absl::StrFormat("%04x:%04x%s", d->vendor_id, d->product_id, serial.empty() ? "" : ":" + serial);
    std::string product;
    for (const wchar_t* s = d->product_string; s != nullptr && *s; ++s) product += static_cast<char>(*s);
    out->push_back({"hidraw", d->path ? d->path : "", absl::StrCat(id, " ", product),
                    absl::StrFormat(R"("house": {"backend": "hid", "hid": "%s", "hid_report": {"id": 1, "hours": 1, "minutes": 2, "seconds": 3, "frames": 4, "flags": 5}})", id)});
  }
  hid_free_enumeration(list);
}

void ProbeUsb(std::vector<ProbeEntry>* out) {
  libusb_context* ctx = nullptr;
  if (libusb_init(&ctx) != 0) return;
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(ctx, &list);
  for (ssize_t i = 0; i < n; ++i) {
    libusb_device_descriptor d{};
    if (libusb_get_device_descriptor(list[i], &d) != 0) continue;
    uint8_t ports[8];
    const int depth = libusb_get_port_numbers(list[i], ports, 8);
    std::string path = absl::StrCat(libusb_get_bus_number(list[i]), "-");
    for (int p = 0; p < depth; ++p) absl::StrAppend(&path, p ? "." : "", ports[p]);
    std::string serial;
    libusb_device_handle* h = nullptr;
    if (d.iSerialNumber != 0 && libusb_open(list[i], &h) == 0) {
      unsigned char buf[128] = {};
      if (libusb_get_string_descriptor_ascii(h, d.iSerialNumber, buf, sizeof buf) > 0) serial = reinterpret_cast<char*>(buf);
      libusb_close(h);
    }
    out->push_back({"usb", absl::StrFormat("%04x:%04x", d.idVendor, d.idProduct), absl::StrCat("path ", path, serial.empty() ? "" : " serial " + serial),
                    absl::StrFormat(R"("rig_usb": "%04x:%04x:%s" (head-rig work))", d.idVendor, d.idProduct, serial)});
  }
  if (n >= 0) libusb_free_device_list(list, 1);
  libusb_exit(ctx);
}

}  // namespace

std::vector<ProbeEntry> ProbeMachine() {
  std::vector<ProbeEntry> out;
  ProbeAlsa(&out);
  ProbeV4l2(&out);
  ProbeHid(&out);
  ProbeUsb(&out);
  return out;
}

}  // namespace duet
