// duetd --probe: what this machine offers, each with the config that would use it.

#include <alsa/asoundlib.h>
#include <fcntl.h>
#include <hidapi/hidapi.h>
#include <libusb-1.0/libusb.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <unistd.h>

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/unique_fd.h"
#include "duet/drivers/registry.h"

namespace duet {
namespace {

void ProbeAlsa(std::vector<ProbeEntry>* out) {
  int card = -1;
  while (snd_card_next(&card) == 0 && card >= 0) {
    char* name = nullptr;
    snd_card_get_longname(card, &name);
    const std::string hw = absl::StrCat("hw:", card);
    out->push_back({"alsa-card", hw, name ? name : "", ""});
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
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator("/dev", ec)) {
    const std::string path = e.path().string();
    if (e.path().filename().string().rfind("video", 0) != 0) continue;
    UniqueFd fd(::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC));
    if (!fd.valid()) continue;
    v4l2_capability cap{};
    if (ioctl(fd.get(), VIDIOC_QUERYCAP, &cap) < 0) continue;
    std::string formats;
    v4l2_fmtdesc fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    for (fmt.index = 0; ioctl(fd.get(), VIDIOC_ENUM_FMT, &fmt) == 0; ++fmt.index) {
      const uint32_t f = fmt.pixelformat;
      absl::StrAppend(&formats, formats.empty() ? "" : ",", std::string{static_cast<char>(f & 0xFF), static_cast<char>((f >> 8) & 0xFF),
                                                                        static_cast<char>((f >> 16) & 0xFF), static_cast<char>((f >> 24) & 0xFF)});
    }
    out->push_back({"v4l2", path, absl::StrCat(reinterpret_cast<const char*>(cap.card), " (", reinterpret_cast<const char*>(cap.bus_info), ") ", formats),
                    "video backends come with the head-rig work"});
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
