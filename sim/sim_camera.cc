#include "sim/sim_camera.h"

#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <map>
#include <mutex>
#include <optional>

#include "absl/strings/str_cat.h"
#include "sim/burnin.h"
#include "sim/lies.h"
#include "sim/v4l2_buffers.h"

namespace duet::sim {
namespace {

void Copy(uint8_t* dst, size_t n, const std::string& s) { std::snprintf(reinterpret_cast<char*>(dst), n, "%s", s.c_str()); }

// One frame decided but not yet dequeued: its place on the stream's house-aligned grid, its
// stamp and its sequence.
struct Pending {
  int64_t k = 0;
  MonoNs stamp = 0;
  uint32_t sequence = 0;
};

}  // namespace

struct SimCamera::Impl {
  // What a node renders, reused frame after frame by the one thread streaming it.
  struct Node {
    NodeKind kind;
    std::string path;
    v4l2::Mode mode;
    std::vector<uint8_t> base, luma;  // color: the picture under the burnt-in numbers
    GreyJpegEncoder jpeg;
    std::vector<uint16_t> ramp, noise;  // depth: FillDepth's tables
    int sessions = 0;                   // STREAMONs so far
  };
  struct Fd {
    NodeKind node;
    MmapBuffers bufs;  // the "driver's" buffers, mapped by the caller
    bool streaming = false;
    // The streaming session: the next frame on the grid, its lies.
    int64_t k = 0;
    std::optional<Noise> noise;
    std::optional<Counter> counter;
    std::optional<Pending> pending;
  };

  Impl(std::shared_ptr<const SimWorld> w, RigConfig c, int index) : world(std::move(w)), config(std::move(c)), actor_index(index) {
    nodes[kColorNode].kind = kColorNode;
    nodes[kColorNode].path = absl::StrCat("/dev/sim-", config.actor, "-color");
    nodes[kColorNode].mode = {v4l2::FourCc("MJPG"), config.color_width, config.color_height, config.color_rate};
    nodes[kDepthNode].kind = kDepthNode;
    nodes[kDepthNode].path = absl::StrCat("/dev/sim-", config.actor, "-depth");
    nodes[kDepthNode].mode = {v4l2::FourCc("Z16"), config.depth_width, config.depth_height, config.depth_rate};
    // The base picture: a grey ramp with the actor's index as a tint band.
    Node& color = nodes[kColorNode];
    color.base.resize(static_cast<size_t>(config.color_width) * static_cast<size_t>(config.color_height));
    for (int y = 0; y < config.color_height; ++y) {
      for (int x = 0; x < config.color_width; ++x) {
        color.base[static_cast<size_t>(y) * static_cast<size_t>(config.color_width) + static_cast<size_t>(x)] = static_cast<uint8_t>(
            40 + (x * 160) / std::max(1, config.color_width) + (y > config.color_height / 2 ? 20 * actor_index : 0));
      }
    }
  }

  double Ratio(NodeKind n) const { return RatioToHouse(nodes[n].mode.fps, world->house_rate()); }
  size_t BufferBytes(NodeKind n) const {
    return static_cast<size_t>(nodes[n].mode.width) * static_cast<size_t>(nodes[n].mode.height) * 2;  // MJPEG sized like YUYV
  }

  void StartSession(Fd& o) {
    Node& n = nodes[o.node];
    const double now = static_cast<double>(world->clock()->Now());
    o.k = static_cast<int64_t>(std::ceil(world->HouseFrameAtTrueTime(now) * Ratio(o.node)));
    const Hostility& h = world->config().hostility;
    const uint32_t seed = world->config().seed * 101 + static_cast<uint32_t>(actor_index) * 7 +
                          static_cast<uint32_t>(n.sessions) * 1009;
    // Each camera has its own latency.
    const double latency = o.node == kColorNode ? config.frame_latency_ms : config.frame_latency_ms * 0.8;
    o.noise.emplace(seed + 1 + static_cast<uint32_t>(o.node), latency, config.frame_jitter_ms, h);
    // The first session's sequence starts anywhere (colour just before the 32-bit wrap); a
    // re-opened node's at 0, as uvcvideo's does at every STREAMON.
    Hostility start = h;
    if (n.sessions > 0) start.random_counters = false;
    if (o.node == kColorNode) {
      o.counter.emplace(seed + 4, 32, n.sessions > 0 ? 0 : 5000 + 1000 * static_cast<uint64_t>(actor_index),
                        (uint64_t{1} << 32) - 400, 340, start, now);
    } else {
      o.counter.emplace(seed + 5, 32, n.sessions > 0 ? 0 : 9000, 0, uint64_t{1} << 16, start, now);
    }
    o.pending.reset();
    ++n.sessions;
  }

  // The next frame that will be delivered, deciding it (and skipping what a dropout loses) when
  // none is pending.
  const Pending& Next(Fd& o) {
    while (!o.pending) {
      const double t = world->TrueTimeOfHouseFrame(static_cast<double>(o.k) / Ratio(o.node));
      const MonoNs stamp = static_cast<MonoNs>(t) + o.noise->Next();
      const auto sequence = static_cast<uint32_t>(o.counter->Next(t));
      if (world->DroppedOut(actor_index, static_cast<double>(stamp))) {
        ++o.k;  // lost on the bus: the sequence runs on
        continue;
      }
      o.pending = Pending{o.k, stamp, sequence};
    }
    return *o.pending;
  }

  // Renders frame `k` of node `n` into `buf`; returns the bytes used.
  size_t Render(NodeKind kind, int64_t k, std::vector<uint8_t>& buf) {
    Node& n = nodes[kind];
    if (kind == kColorNode) {
      n.luma = n.base;  // same size: a copy into the kept buffer, no allocation
      BurnIn(n.luma.data(), n.mode.width, n.mode.height, n.mode.width, static_cast<uint32_t>(k),
             static_cast<uint32_t>(std::floor(static_cast<double>(k) / Ratio(kind) + 1e-9)));
      if (!n.jpeg.Encode(n.luma.data(), n.mode.width, n.mode.height, 80, &jpeg_out).ok() || jpeg_out.size() > buf.size()) return 0;
      std::memcpy(buf.data(), jpeg_out.data(), jpeg_out.size());
      return jpeg_out.size();
    }
    FillDepth(n, k, reinterpret_cast<uint16_t*>(buf.data()));
    return BufferBytes(kind);
  }

  // Z16 in millimetres: a slanted plane 1.5-2.5 m away with a sensor's noise on top (a few
  // millimetres either way, different in every frame, so the files compress the way real depth
  // does rather than like a synthetic ramp); the first two pixels hold the frame index (low, high
  // 16 bits) so a reader can check which frame it has. Rendered from two tables made once (the
  // ramp, and a noise field read at an offset that moves every frame): a row is one add of two
  // arrays (a per-pixel random generator cost about 4 ms a frame at 1280x720, 0.8 ms this way).
  void FillDepth(Node& n, int64_t k, uint16_t* px) {
    const int w = n.mode.width, h = n.mode.height;
    const size_t pixels = static_cast<size_t>(w) * static_cast<size_t>(h);
    constexpr size_t kNoiseSpan = 4099;  // prime: frame offsets do not repeat with the ramp's period
    if (n.ramp.empty()) {
      n.ramp.resize(1000 + static_cast<size_t>(w));
      for (size_t i = 0; i < n.ramp.size(); ++i) n.ramp[i] = static_cast<uint16_t>(1497 + i % 1000);
      n.noise.resize(pixels + kNoiseSpan);
      uint32_t noise = 0x9e3779b9u ^ static_cast<uint32_t>(actor_index + 1) * 2654435761u;
      for (uint16_t& v : n.noise) {
        noise ^= noise << 13, noise ^= noise >> 17, noise ^= noise << 5;
        v = static_cast<uint16_t>(noise & 7);  // with the ramp's 1497: -3..+4 mm about the plane
      }
    }
    const uint16_t* noise = n.noise.data() + (static_cast<uint64_t>(k) * 2654435761u) % kNoiseSpan;
    for (int y = 0; y < h; ++y) {
      const uint16_t* ramp = n.ramp.data() + static_cast<size_t>((y + k) % 1000);
      const uint16_t* nz = noise + static_cast<size_t>(y) * static_cast<size_t>(w);
      uint16_t* row = px + static_cast<size_t>(y) * static_cast<size_t>(w);
      for (int x = 0; x < w; ++x) row[x] = static_cast<uint16_t>(ramp[x] + nz[x]);
    }
    px[0] = static_cast<uint16_t>(k & 0xFFFF);
    px[1] = static_cast<uint16_t>((k >> 16) & 0xFFFF);
  }

  const std::shared_ptr<const SimWorld> world;
  const RigConfig config;
  const int actor_index;
  Node nodes[2];
  std::string jpeg_out;  // color thread only
  mutable std::mutex mu;
  std::mutex wait_mu;
  std::condition_variable cv;  // Poll waits on the world's clock with these
  std::map<int, std::shared_ptr<Fd>> fds;
  int next_fd = 3000;
};

SimCamera::SimCamera(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index)
    : impl_(std::make_unique<Impl>(std::move(world), std::move(config), actor_index)) {}

SimCamera::~SimCamera() = default;

std::string SimCamera::serial() const { return absl::StrCat("sim-", impl_->config.actor); }

std::vector<v4l2::NodeInfo> SimCamera::Nodes() const {
  std::vector<v4l2::NodeInfo> out;
  for (const Impl::Node& n : impl_->nodes) {
    v4l2::NodeInfo info;
    info.dev_path = n.path;
    info.name = absl::StrCat("Duet sim head rig ", impl_->config.actor, n.kind == kColorNode ? " color" : " depth");
    info.interface = absl::StrCat("sim-", impl_->config.actor, n.kind == kColorNode ? ":1.0" : ":1.1");
    info.usb_path = serial();
    info.sysfs_device = absl::StrCat("/sys/devices/sim/", serial());
    info.serial = serial();
    info.vid = "1d6b";
    info.pid = "0104";
    out.push_back(std::move(info));
  }
  return out;
}

int SimCamera::Open(const std::string& path, int) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  for (const Impl::Node& n : impl_->nodes) {
    if (n.path != path) continue;
    auto o = std::make_shared<Impl::Fd>();
    o->node = n.kind;
    const int fd = impl_->next_fd++;
    impl_->fds[fd] = std::move(o);
    return fd;
  }
  return -ENOENT;
}

void SimCamera::Close(int fd) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  impl_->fds.erase(fd);
}

int SimCamera::Ioctl(int fd, unsigned long request, void* arg) {
  std::shared_ptr<Impl::Fd> fo;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    auto it = impl_->fds.find(fd);
    if (it == impl_->fds.end()) return -EBADF;
    fo = it->second;
  }
  // One descriptor's calls come from one thread: from here on only its own state is touched.
  Impl::Fd& o = *fo;
  Impl::Node& n = impl_->nodes[o.node];
  const v4l2::Mode& mode = n.mode;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      *c = {};
      Copy(c->driver, sizeof c->driver, "uvcvideo");
      Copy(c->card, sizeof c->card, absl::StrCat("Duet sim ", impl_->config.actor));
      Copy(c->bus_info, sizeof c->bus_info, absl::StrCat("usb-sim-", impl_->config.actor));
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index != 0) return -EINVAL;
      f->pixelformat = mode.fourcc;
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* f = static_cast<v4l2_frmsizeenum*>(arg);
      if (f->pixel_format != mode.fourcc || f->index != 0) return -EINVAL;
      f->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      f->discrete.width = static_cast<uint32_t>(mode.width);
      f->discrete.height = static_cast<uint32_t>(mode.height);
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* f = static_cast<v4l2_frmivalenum*>(arg);
      if (f->pixel_format != mode.fourcc || f->width != static_cast<uint32_t>(mode.width) ||
          f->height != static_cast<uint32_t>(mode.height) || f->index != 0) {
        return -EINVAL;
      }
      f->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      f->discrete.numerator = static_cast<uint32_t>(mode.fps.den);
      f->discrete.denominator = static_cast<uint32_t>(mode.fps.num);
      return 0;
    }
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return -EINVAL;
      if (o.streaming) return -EBUSY;
      // Like a driver: it can do one mode, so that is what it sets.
      f->fmt.pix.pixelformat = mode.fourcc;
      f->fmt.pix.width = static_cast<uint32_t>(mode.width);
      f->fmt.pix.height = static_cast<uint32_t>(mode.height);
      f->fmt.pix.sizeimage = static_cast<uint32_t>(impl_->BufferBytes(o.node));
      return 0;
    }
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      p->parm.capture.timeperframe.numerator = static_cast<uint32_t>(mode.fps.den);
      p->parm.capture.timeperframe.denominator = static_cast<uint32_t>(mode.fps.num);
      return 0;
    }
    case VIDIOC_REQBUFS:
      return o.bufs.Request(static_cast<v4l2_requestbuffers*>(arg), V4L2_BUF_TYPE_VIDEO_CAPTURE, impl_->BufferBytes(o.node));
    case VIDIOC_QUERYBUF:
      return o.bufs.Query(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_QBUF:
      return o.bufs.Queue(static_cast<v4l2_buffer*>(arg));
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (!o.streaming) return -EINVAL;
      if (!o.bufs.has_queued()) return -EAGAIN;
      const Pending p = impl_->Next(o);
      if (impl_->world->clock()->Now() < p.stamp) return -EAGAIN;
      o.pending.reset();
      ++o.k;
      const uint32_t index = *o.bufs.Take();
      const size_t used = impl_->Render(o.node, p.k, o.bufs[index]);
      b->index = index;
      b->bytesused = static_cast<uint32_t>(used);
      b->sequence = p.sequence;
      b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE | (used == 0 ? V4L2_BUF_FLAG_ERROR : 0u);
      b->timestamp.tv_sec = static_cast<time_t>(p.stamp / kNsPerSecond);
      b->timestamp.tv_usec = static_cast<suseconds_t>(p.stamp % kNsPerSecond / 1000);
      dequeued_[o.node].fetch_add(1);
      return 0;
    }
    case VIDIOC_STREAMON: {
      if (o.bufs.empty()) return -EINVAL;
      {
        std::lock_guard<std::mutex> lock(impl_->mu);  // the node's session count
        impl_->StartSession(o);
      }
      o.streaming = true;
      streamons_[o.node].fetch_add(1);
      return 0;
    }
    case VIDIOC_STREAMOFF: {
      o.streaming = false;
      o.bufs.ClearQueue();
      return 0;
    }
    default:
      return -ENOTTY;  // no metadata node, no controls
  }
}

void* SimCamera::Mmap(size_t length, int fd, int64_t offset) {
  std::lock_guard<std::mutex> lock(impl_->mu);
  auto it = impl_->fds.find(fd);
  return it == impl_->fds.end() ? nullptr : it->second->bufs.Map(length, offset);
}

void SimCamera::Munmap(void*, size_t) {}

int SimCamera::Poll(int fd, int timeout_ms) {
  std::shared_ptr<Impl::Fd> fo;
  {
    std::lock_guard<std::mutex> lock(impl_->mu);
    auto it = impl_->fds.find(fd);
    if (it == impl_->fds.end()) return -EBADF;
    fo = it->second;
  }
  if (!fo->streaming) return 1;  // POLLERR: the DQBUF that follows says why
  const Clock& clock = *impl_->world->clock();
  const MonoNs deadline = clock.Now() + int64_t{timeout_ms} * kNsPerMs;
  const MonoNs ready = impl_->Next(*fo).stamp;
  {
    std::unique_lock<std::mutex> lock(impl_->wait_mu);
    WaitUntilOr(clock, lock, impl_->cv, std::min(ready, deadline), [] { return false; });
  }
  return clock.Now() >= ready ? 1 : 0;
}

}  // namespace duet::sim
