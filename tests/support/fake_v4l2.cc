#include "tests/support/fake_v4l2.h"

#include <linux/videodev2.h>
#include <turbojpeg.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <thread>

#include "duet/base/clock.h"
#include "sim/v4l2_buffers.h"

namespace duet::testing {
namespace {

namespace fs = std::filesystem;
constexpr size_t kMetaBytes = 1024;

MonoNs Now() { return SystemClock::Get()->Now(); }

void WriteFile(const fs::path& p, const std::string& text) {
  std::ofstream out(p);
  out << text << "\n";
}

void Copy(char* dst, size_t n, const std::string& s) { std::snprintf(dst, n, "%s", s.c_str()); }

// A real JPEG of a grey picture with a comment segment (FF FE) right after the SOI, holding a
// 4-byte marker: readers decode it, tests find the frame's sequence in it.
std::string MakeJpeg(int w, int h) {
  tjhandle tj = tjInitCompress();
  std::vector<uint8_t> grey(static_cast<size_t>(w) * static_cast<size_t>(h), 128);
  unsigned char* out = nullptr;
  unsigned long size = 0;
  tjCompress2(tj, grey.data(), w, 0, h, TJPF_GRAY, &out, &size, TJSAMP_GRAY, 80, 0);
  std::string jpeg(reinterpret_cast<const char*>(out), size);
  tjFree(out);
  tjDestroy(tj);
  const char com[] = {'\xFF', '\xFE', 0, 6, 0, 0, 0, 0};
  jpeg.insert(2, com, sizeof com);
  return jpeg;
}

size_t ImageBytes(uint32_t fourcc, int w, int h) {
  const size_t px = static_cast<size_t>(w) * static_cast<size_t>(h);
  if (fourcc == v4l2::FourCc("NV12")) return px * 3 / 2;
  return px * 2;  // YUYV, Z16, Y16; MJPEG buffers are sized like YUYV
}

}  // namespace

struct FakeV4l2::Usb {
  std::string path, vid, pid, serial;
  std::vector<NodeSpec> nodes;
  bool present = true;
};

struct FakeV4l2::Node {
  NodeSpec spec;
  std::string usb;
  std::string dev_path;
  v4l2::Mode mode;        // video: as set by S_FMT / S_PARM
  std::string jpeg;       // MJPEG: the picture sent for this mode
  // The video node's streaming session, which the metadata node on its interface follows.
  bool on = false;
  MonoNs t0 = 0;
  uint32_t next = 0;
};

struct FakeV4l2::Fd {
  std::shared_ptr<Node> node;
  bool dead = false;                       // the device was unplugged under it
  sim::MmapBuffers bufs;                   // the "driver's" buffers, mapped by the caller
  bool streaming = false;
  uint32_t next = 0;                       // metadata: the next video frame it reports
  std::shared_ptr<Node> video;             // metadata: the video node it follows
};

FakeV4l2::FakeV4l2(std::string root) : root_(std::move(root)) {
  fs::create_directories(sysfs_root() + "/class/video4linux");
  fs::create_directories(dev_root());
}

FakeV4l2::~FakeV4l2() = default;

void FakeV4l2::WriteSysfs(const Usb& usb, bool present) {
  const fs::path dev = fs::path(sysfs_root()) / "devices" / "pci0000:00" / "usb1" / usb.path;
  for (const NodeSpec& n : usb.nodes) {
    const fs::path cls = fs::path(sysfs_root()) / "class" / "video4linux" / n.name;
    std::error_code ec;
    fs::remove_all(cls, ec);
    if (!present) continue;
    fs::create_directories(dev / n.interface);
    fs::create_directories(cls);
    WriteFile(cls / "name", "Fake RGBD " + n.name);
    fs::create_directory_symlink(dev / n.interface, cls / "device");
  }
  if (present) {
    WriteFile(dev / "idVendor", usb.vid);
    WriteFile(dev / "idProduct", usb.pid);
    if (!usb.serial.empty()) WriteFile(dev / "serial", usb.serial);
  } else {
    std::error_code ec;
    fs::remove_all(dev, ec);
  }
}

void FakeV4l2::AddUsbDevice(const std::string& usb_path, const std::string& vid, const std::string& pid,
                            const std::string& serial, const std::vector<NodeSpec>& nodes) {
  std::lock_guard<std::mutex> lock(mu_);
  auto usb = std::make_shared<Usb>(Usb{usb_path, vid, pid, serial, nodes, true});
  for (const NodeSpec& spec : nodes) {
    auto n = std::make_shared<Node>();
    n->spec = spec;
    n->usb = usb_path;
    n->dev_path = dev_root() + "/" + spec.name;
    if (!spec.modes.empty()) n->mode = spec.modes.front();
    nodes_[n->dev_path] = n;
  }
  usbs_[usb_path] = usb;
  WriteSysfs(*usb, true);
}

void FakeV4l2::set_faults(const Faults& f) {
  std::lock_guard<std::mutex> lock(mu_);
  faults_ = f;
}

void FakeV4l2::Unplug(const std::string& usb_path) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = usbs_.find(usb_path);
  if (it == usbs_.end()) return;
  it->second->present = false;
  WriteSysfs(*it->second, false);
  for (auto& [fd, o] : fds_) {
    if (o->node->usb == usb_path) o->dead = true;
  }
  for (auto& [path, n] : nodes_) {
    if (n->usb == usb_path) n->on = false;
  }
}

void FakeV4l2::Replug(const std::string& usb_path) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = usbs_.find(usb_path);
  if (it == usbs_.end()) return;
  it->second->present = true;
  WriteSysfs(*it->second, true);
}

std::vector<FakeV4l2::Delivered> FakeV4l2::delivered() const {
  std::lock_guard<std::mutex> lock(mu_);
  return delivered_;
}

int FakeV4l2::open_fds() const {
  std::lock_guard<std::mutex> lock(mu_);
  return static_cast<int>(fds_.size());
}

uint32_t FakeV4l2::MarkerOf(std::span<const uint8_t> d) {
  const size_t at = d.size() >= 8 && d[0] == 0xFF && d[1] == 0xD8 ? 6 : 0;  // JPEG: in the COM segment
  if (d.size() < at + 4) return 0;
  return static_cast<uint32_t>(d[at]) | static_cast<uint32_t>(d[at + 1]) << 8 | static_cast<uint32_t>(d[at + 2]) << 16 |
         static_cast<uint32_t>(d[at + 3]) << 24;
}

int FakeV4l2::Open(const std::string& path, int) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = nodes_.find(path);
  if (it == nodes_.end() || !usbs_.at(it->second->usb)->present) return -ENOENT;
  auto o = std::make_shared<Fd>();
  o->node = it->second;
  const int fd = next_fd_++;
  fds_[fd] = o;
  return fd;
}

void FakeV4l2::Close(int fd) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = fds_.find(fd);
  if (it == fds_.end()) return;
  if (it->second->streaming && !it->second->node->spec.meta) it->second->node->on = false;
  fds_.erase(it);
}

MonoNs FakeV4l2::ExposureOf(const Fd& o, uint32_t k) const {
  const Node& n = o.video ? *o.video : *o.node;
  const double period = 1e9 * static_cast<double>(n.mode.fps.den) / static_cast<double>(n.mode.fps.num);
  return n.t0 + static_cast<MonoNs>(std::llround(static_cast<double>(k) * period * (1 + drift_ppm_ * 1e-6)));
}

MonoNs FakeV4l2::ReadyAt(const Fd& o, uint32_t k) const {
  const Node& n = o.video ? *o.video : *o.node;
  const double period = 1e9 * static_cast<double>(n.mode.fps.den) / static_cast<double>(n.mode.fps.num);
  MonoNs at = ExposureOf(o, k) + static_cast<MonoNs>(period + latency_ms_ * 1e6);
  if (auto s = faults_.slow_ms.find(k); s != faults_.slow_ms.end() && !o.video) at += static_cast<MonoNs>(s->second) * 1'000'000;
  return at;
}

int FakeV4l2::Poll(int fd, int timeout_ms) {
  const MonoNs deadline = Now() + static_cast<MonoNs>(timeout_ms) * 1'000'000;
  while (true) {
    MonoNs ready = 0;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = fds_.find(fd);
      if (it == fds_.end()) return -EBADF;
      Fd& o = *it->second;
      if (o.dead || !o.streaming) return 1;  // POLLERR: the DQBUF that follows says why
      const Node& n = o.video ? *o.video : *o.node;
      if (o.video && !n.on) return 0;
      uint32_t k = o.video ? o.next : n.next;
      if (!o.video) {
        while (faults_.skip.count(k)) ++k;
      } else if (k >= n.next) {
        ready = -1;  // the video frame has not been delivered yet
      }
      if (ready == 0) ready = ReadyAt(o, k);
    }
    const MonoNs now = Now();
    if (ready >= 0 && now >= ready) return 1;
    if (now >= deadline) return 0;
    const MonoNs until = ready > 0 ? std::min(ready, deadline) : std::min(now + 2'000'000, deadline);
    std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<MonoNs>(until - now, 10'000'000)));
  }
}

int FakeV4l2::Dequeue(Fd& o, void* arg) {
  auto* b = static_cast<v4l2_buffer*>(arg);
  if (o.dead) return -ENODEV;
  if (!o.streaming) return -EINVAL;
  if (!o.bufs.has_queued()) return -EAGAIN;
  const MonoNs now = Now();
  if (o.video) {
    // Metadata: one UVCH block for each video frame delivered.
    if (!o.video->on || o.next >= o.video->next) return -EAGAIN;
    const uint32_t k = o.next++;
    const uint32_t index = *o.bufs.Take();
    std::vector<uint8_t>& buf = o.bufs[index];
    const MonoNs host = ReadyAt(o, k) - static_cast<MonoNs>(latency_ms_ * 1e6);
    const uint64_t ts = static_cast<uint64_t>(host);
    std::memcpy(buf.data(), &ts, 8);
    const uint16_t sof = static_cast<uint16_t>(k * 33 & 0x7FF);
    std::memcpy(buf.data() + 8, &sof, 2);
    buf[10] = 12;                 // a full payload header: length, flags, PTS, SCR
    buf[11] = (1 << 2) | (1 << 3);
    const uint32_t pts = static_cast<uint32_t>(static_cast<uint64_t>(ExposureOf(o, k)) / 1000 * 48);  // a 48 MHz clock
    const uint32_t stc = pts + 12345;
    for (int i = 0; i < 4; ++i) buf[12 + i] = static_cast<uint8_t>(pts >> (8 * i));
    for (int i = 0; i < 4; ++i) buf[16 + i] = static_cast<uint8_t>(stc >> (8 * i));
    buf[20] = static_cast<uint8_t>(sof & 0xFF);
    buf[21] = static_cast<uint8_t>(sof >> 8);
    b->index = index;
    b->bytesused = 22;
    b->sequence = k;
    b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
    b->timestamp.tv_sec = static_cast<time_t>(host / 1'000'000'000);
    b->timestamp.tv_usec = static_cast<suseconds_t>(host % 1'000'000'000 / 1000);
    return 0;
  }
  Node& n = *o.node;
  uint32_t k = n.next;
  while (faults_.skip.count(k)) ++k;
  if (now < ReadyAt(o, k)) return -EAGAIN;
  n.next = k + 1;
  const uint32_t index = *o.bufs.Take();
  std::vector<uint8_t>& buf = o.bufs[index];
  const MonoNs exposure = ExposureOf(o, k);
  noise_ = noise_ * 1664525u + 1013904223u;
  const double u = static_cast<double>(noise_ >> 8) / static_cast<double>(1u << 24) * 2 - 1;
  const MonoNs stamp = exposure + static_cast<MonoNs>(u * jitter_us_ * 1000);
  size_t used;
  if (n.mode.fourcc == v4l2::FourCc("MJPG")) {
    std::memcpy(buf.data(), n.jpeg.data(), n.jpeg.size());
    for (int i = 0; i < 4; ++i) buf[6 + static_cast<size_t>(i)] = static_cast<uint8_t>(k >> (8 * i));
    used = n.jpeg.size();
  } else {
    used = ImageBytes(n.mode.fourcc, n.mode.width, n.mode.height);
    std::memset(buf.data() + 4, static_cast<int>(k & 0xFF), used - 4);
    for (int i = 0; i < 4; ++i) buf[static_cast<size_t>(i)] = static_cast<uint8_t>(k >> (8 * i));
  }
  if (faults_.short_buffer.count(k)) used /= 2;
  const bool error = faults_.error.count(k) > 0;
  b->index = index;
  b->bytesused = static_cast<uint32_t>(used);
  b->sequence = k;
  b->flags = (monotonic_ ? V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC : 0u) | V4L2_BUF_FLAG_TSTAMP_SRC_SOE | (error ? V4L2_BUF_FLAG_ERROR : 0u);
  b->timestamp.tv_sec = static_cast<time_t>(stamp / 1'000'000'000);
  b->timestamp.tv_usec = static_cast<suseconds_t>(stamp % 1'000'000'000 / 1000);
  delivered_.push_back({n.dev_path, k, exposure, static_cast<MonoNs>(b->timestamp.tv_sec) * 1'000'000'000 + b->timestamp.tv_usec * 1000, error});
  return 0;
}

int FakeV4l2::Ioctl(int fd, unsigned long request, void* arg) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = fds_.find(fd);
  if (it == fds_.end()) return -EBADF;
  Fd& o = *it->second;
  Node& n = *o.node;
  if (o.dead && request != VIDIOC_STREAMOFF && request != VIDIOC_REQBUFS) return -ENODEV;
  const bool meta = n.spec.meta;
  const uint32_t my_type = meta ? V4L2_BUF_TYPE_META_CAPTURE : V4L2_BUF_TYPE_VIDEO_CAPTURE;
  std::vector<uint32_t> fourccs;
  for (const v4l2::Mode& m : n.spec.modes) {
    if (std::find(fourccs.begin(), fourccs.end(), m.fourcc) == fourccs.end()) fourccs.push_back(m.fourcc);
  }
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      *c = {};
      Copy(reinterpret_cast<char*>(c->driver), sizeof c->driver, "uvcvideo");
      Copy(reinterpret_cast<char*>(c->card), sizeof c->card, "Fake RGBD " + n.spec.name);
      Copy(reinterpret_cast<char*>(c->bus_info), sizeof c->bus_info, "usb-0000:00:14.0-" + n.usb);
      c->device_caps = (meta ? V4L2_CAP_META_CAPTURE : V4L2_CAP_VIDEO_CAPTURE) | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != my_type || meta || f->index >= fourccs.size()) return -EINVAL;
      f->pixelformat = fourccs[f->index];
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* f = static_cast<v4l2_frmsizeenum*>(arg);
      std::vector<std::pair<int, int>> sizes;
      for (const v4l2::Mode& m : n.spec.modes) {
        if (m.fourcc != f->pixel_format) continue;
        if (std::find(sizes.begin(), sizes.end(), std::make_pair(m.width, m.height)) == sizes.end()) sizes.emplace_back(m.width, m.height);
      }
      if (f->index >= sizes.size()) return -EINVAL;
      f->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      f->discrete.width = static_cast<uint32_t>(sizes[f->index].first);
      f->discrete.height = static_cast<uint32_t>(sizes[f->index].second);
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* f = static_cast<v4l2_frmivalenum*>(arg);
      std::vector<Rational> rates;
      for (const v4l2::Mode& m : n.spec.modes) {
        if (m.fourcc == f->pixel_format && m.width == static_cast<int>(f->width) && m.height == static_cast<int>(f->height)) rates.push_back(m.fps);
      }
      if (f->index >= rates.size()) return -EINVAL;
      f->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      f->discrete.numerator = static_cast<uint32_t>(rates[f->index].den);
      f->discrete.denominator = static_cast<uint32_t>(rates[f->index].num);
      return 0;
    }
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || meta) return -EINVAL;
      if (o.streaming) return -EBUSY;
      // Like a driver: the nearest it can do, here the first mode of the format (or any).
      const v4l2::Mode* pick = nullptr;
      for (const v4l2::Mode& m : n.spec.modes) {
        if (m.fourcc == f->fmt.pix.pixelformat && m.width == static_cast<int>(f->fmt.pix.width) &&
            m.height == static_cast<int>(f->fmt.pix.height)) {
          pick = &m;
          break;
        }
      }
      if (pick == nullptr) pick = &n.spec.modes.front();
      n.mode = *pick;
      f->fmt.pix.pixelformat = pick->fourcc;
      f->fmt.pix.width = static_cast<uint32_t>(pick->width);
      f->fmt.pix.height = static_cast<uint32_t>(pick->height);
      f->fmt.pix.sizeimage = static_cast<uint32_t>(ImageBytes(pick->fourcc, pick->width, pick->height));
      if (pick->fourcc == v4l2::FourCc("MJPG")) n.jpeg = MakeJpeg(pick->width, pick->height);
      return 0;
    }
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (meta) return -EINVAL;
      const Rational want{p->parm.capture.timeperframe.denominator, p->parm.capture.timeperframe.numerator};
      Rational got = n.mode.fps;
      for (const v4l2::Mode& m : n.spec.modes) {
        if (m.fourcc == n.mode.fourcc && m.width == n.mode.width && m.height == n.mode.height &&
            m.fps.num * want.den == want.num * m.fps.den) got = m.fps;
      }
      n.mode.fps = got;
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      p->parm.capture.timeperframe.numerator = static_cast<uint32_t>(got.den);
      p->parm.capture.timeperframe.denominator = static_cast<uint32_t>(got.num);
      return 0;
    }
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != my_type) return -EINVAL;
      if (meta) {
        f->fmt.meta.dataformat = v4l2::FourCc("UVCH");
        f->fmt.meta.buffersize = kMetaBytes;
      }
      return 0;
    }
    case VIDIOC_REQBUFS:
      return o.bufs.Request(static_cast<v4l2_requestbuffers*>(arg), my_type,
                            meta ? kMetaBytes : ImageBytes(n.mode.fourcc, n.mode.width, n.mode.height));
    case VIDIOC_QUERYBUF:
      return o.bufs.Query(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_QBUF:
      return o.bufs.Queue(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_DQBUF:
      return Dequeue(o, arg);
    case VIDIOC_STREAMON: {
      if (o.bufs.empty()) return -EINVAL;
      o.streaming = true;
      if (meta) {
        for (auto& [path, v] : nodes_) {
          if (!v->spec.meta && v->usb == n.usb && v->spec.interface == n.spec.interface) o.video = v;
        }
        if (o.video == nullptr) return -EINVAL;
        o.next = o.video->next;
      } else {
        n.on = true;
        n.t0 = Now();
        n.next = 0;
      }
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      o.streaming = false;
      o.bufs.ClearQueue();
      if (!meta) n.on = false;
      return 0;
    }
    default:
      return -ENOTTY;
  }
}

void* FakeV4l2::Mmap(size_t length, int fd, int64_t offset) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = fds_.find(fd);
  return it == fds_.end() ? nullptr : it->second->bufs.Map(length, offset);
}

void FakeV4l2::Munmap(void*, size_t) {}

}  // namespace duet::testing
