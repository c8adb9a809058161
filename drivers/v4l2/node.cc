// One V4L2 node streaming through mmap buffers (kernel docs, "Streaming I/O (Memory Mapping)").

#include <fcntl.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/drivers/v4l2.h"
#include "duet/devicelog/v1/devicelog.pb.h"

namespace duet::v4l2 {
namespace {

std::string Errno(int neg) { return std::strerror(-neg); }

std::string CString(const uint8_t* s, size_t n) {
  const auto* c = reinterpret_cast<const char*>(s);
  return std::string(c, strnlen(c, n));
}

}  // namespace

bool Buffer::error() const { return (flags & V4L2_BUF_FLAG_ERROR) != 0; }
bool Buffer::monotonic() const { return (flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC; }

absl::StatusOr<std::unique_ptr<Node>> Node::Open(Syscalls* sys, const std::string& path) {
  const int fd = sys->Open(path, O_RDWR | O_NONBLOCK);
  if (fd < 0) return absl::UnavailableError(absl::StrCat("open ", path, ": ", Errno(fd)));
  std::unique_ptr<Node> node(new Node(sys, fd, path));
  v4l2_capability cap{};
  if (const int rc = sys->Ioctl(fd, VIDIOC_QUERYCAP, &cap); rc < 0) {
    return absl::FailedPreconditionError(absl::StrCat(path, " is not a V4L2 node (VIDIOC_QUERYCAP: ", Errno(rc), ")"));
  }
  node->card_ = CString(cap.card, sizeof cap.card);
  node->bus_info_ = CString(cap.bus_info, sizeof cap.bus_info);
  node->caps_ = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  return node;
}

Node::~Node() {
  StopStreaming();
  sys_->Close(fd_);
}

bool Node::video_capture() const { return (caps_ & V4L2_CAP_VIDEO_CAPTURE) && (caps_ & V4L2_CAP_STREAMING); }
bool Node::meta_capture() const { return (caps_ & V4L2_CAP_META_CAPTURE) && (caps_ & V4L2_CAP_STREAMING); }

uint32_t Node::buf_type() const { return video_capture() ? V4L2_BUF_TYPE_VIDEO_CAPTURE : V4L2_BUF_TYPE_META_CAPTURE; }

absl::StatusOr<std::vector<Mode>> Node::Modes() {
  std::vector<Mode> modes;
  v4l2_fmtdesc fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  for (fmt.index = 0; sys_->Ioctl(fd_, VIDIOC_ENUM_FMT, &fmt) == 0; ++fmt.index) {
    std::vector<std::pair<int, int>> sizes;
    v4l2_frmsizeenum fs{};
    fs.pixel_format = fmt.pixelformat;
    for (fs.index = 0; sys_->Ioctl(fd_, VIDIOC_ENUM_FRAMESIZES, &fs) == 0; ++fs.index) {
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        sizes.emplace_back(fs.discrete.width, fs.discrete.height);
      } else {
        sizes.emplace_back(fs.stepwise.max_width, fs.stepwise.max_height);
        break;
      }
    }
    for (const auto& [w, h] : sizes) {
      v4l2_frmivalenum fi{};
      fi.pixel_format = fmt.pixelformat;
      fi.width = static_cast<uint32_t>(w);
      fi.height = static_cast<uint32_t>(h);
      for (fi.index = 0; sys_->Ioctl(fd_, VIDIOC_ENUM_FRAMEINTERVALS, &fi) == 0; ++fi.index) {
        const v4l2_fract f = fi.type == V4L2_FRMIVAL_TYPE_DISCRETE ? fi.discrete : fi.stepwise.min;
        if (f.numerator == 0) continue;
        modes.push_back(Mode{fmt.pixelformat, w, h, Rational{f.denominator, f.numerator}});
        if (fi.type != V4L2_FRMIVAL_TYPE_DISCRETE) break;
      }
    }
  }
  return modes;
}

absl::Status Node::SetMode(const Mode& want) {
  auto modes = Modes();
  if (!modes.ok()) return modes.status();
  // Rates compare by value: 30/1 and 30000/1000 are one rate.
  auto same = [&](const Mode& m) {
    return m.fourcc == want.fourcc && m.width == want.width && m.height == want.height &&
           m.fps.num * want.fps.den == want.fps.num * m.fps.den;
  };
  auto offers = [&] {
    std::vector<std::string> s;
    for (const Mode& m : *modes) s.push_back(m.ToString());
    return s.empty() ? std::string("nothing") : absl::StrJoin(s, ", ");
  };
  if (std::none_of(modes->begin(), modes->end(), same)) {
    return absl::InvalidArgumentError(absl::StrCat(path_, " (", card_, ") cannot do ", want.ToString(), "; it offers ", offers()));
  }
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  f.fmt.pix.pixelformat = want.fourcc;
  f.fmt.pix.width = static_cast<uint32_t>(want.width);
  f.fmt.pix.height = static_cast<uint32_t>(want.height);
  f.fmt.pix.field = V4L2_FIELD_NONE;
  if (const int rc = sys_->Ioctl(fd_, VIDIOC_S_FMT, &f); rc < 0) {
    return absl::InvalidArgumentError(absl::StrCat(path_, ": VIDIOC_S_FMT ", want.ToString(), ": ", Errno(rc)));
  }
  if (f.fmt.pix.pixelformat != want.fourcc || static_cast<int>(f.fmt.pix.width) != want.width ||
      static_cast<int>(f.fmt.pix.height) != want.height) {
    return absl::InvalidArgumentError(absl::StrCat(path_, ": asked for ", want.ToString(), ", the driver set ",
                                                   FourCcName(f.fmt.pix.pixelformat), " ", f.fmt.pix.width, "x", f.fmt.pix.height,
                                                   "; it offers ", offers()));
  }
  v4l2_streamparm p{};
  p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  p.parm.capture.timeperframe.numerator = static_cast<uint32_t>(want.fps.den);
  p.parm.capture.timeperframe.denominator = static_cast<uint32_t>(want.fps.num);
  if (const int rc = sys_->Ioctl(fd_, VIDIOC_S_PARM, &p); rc < 0) {
    return absl::InvalidArgumentError(absl::StrCat(path_, ": VIDIOC_S_PARM ", want.ToString(), ": ", Errno(rc)));
  }
  const v4l2_fract got = p.parm.capture.timeperframe;
  if ((p.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) &&
      static_cast<int64_t>(got.denominator) * want.fps.den != want.fps.num * static_cast<int64_t>(got.numerator)) {
    return absl::InvalidArgumentError(absl::StrCat(path_, ": asked for ", want.ToString(), ", the driver set ",
                                                   got.denominator, "/", got.numerator, " fps"));
  }
  mode_ = want;
  return absl::OkStatus();
}

absl::StatusOr<uint32_t> Node::MetaFormat() {
  v4l2_format f{};
  f.type = V4L2_BUF_TYPE_META_CAPTURE;
  if (const int rc = sys_->Ioctl(fd_, VIDIOC_G_FMT, &f); rc < 0) {
    return absl::FailedPreconditionError(absl::StrCat(path_, ": VIDIOC_G_FMT (metadata): ", Errno(rc)));
  }
  const uint32_t format = f.fmt.meta.dataformat;
  return format;
}

absl::Status Node::StartStreaming(int count) {
  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(count);
  req.type = buf_type();
  req.memory = V4L2_MEMORY_MMAP;
  if (const int rc = sys_->Ioctl(fd_, VIDIOC_REQBUFS, &req); rc < 0) {
    return absl::InternalError(absl::StrCat(path_, ": VIDIOC_REQBUFS: ", Errno(rc)));
  }
  if (req.count < 2) return absl::ResourceExhaustedError(absl::StrCat(path_, ": the driver gave ", req.count, " buffers"));
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = req.type;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (const int rc = sys_->Ioctl(fd_, VIDIOC_QUERYBUF, &b); rc < 0) {
      StopStreaming();
      return absl::InternalError(absl::StrCat(path_, ": VIDIOC_QUERYBUF ", i, ": ", Errno(rc)));
    }
    void* addr = sys_->Mmap(b.length, fd_, b.m.offset);
    if (addr == nullptr) {
      StopStreaming();
      return absl::InternalError(absl::StrCat(path_, ": mmap of buffer ", i, " failed"));
    }
    maps_.push_back({addr, b.length});
    if (const int rc = sys_->Ioctl(fd_, VIDIOC_QBUF, &b); rc < 0) {
      StopStreaming();
      return absl::InternalError(absl::StrCat(path_, ": VIDIOC_QBUF ", i, ": ", Errno(rc)));
    }
  }
  int type = static_cast<int>(req.type);
  if (const int rc = sys_->Ioctl(fd_, VIDIOC_STREAMON, &type); rc < 0) {
    StopStreaming();
    // ENOSPC: the USB controller has no bandwidth left for another isochronous stream.
    return absl::UnavailableError(absl::StrCat(path_, ": VIDIOC_STREAMON: ", Errno(rc),
                                               rc == -ENOSPC ? " (USB bandwidth: move the rig to another controller or use MJPEG)" : ""));
  }
  streaming_ = true;
  return absl::OkStatus();
}

void Node::StopStreaming() {
  if (streaming_) {
    int type = static_cast<int>(buf_type());
    (void)sys_->Ioctl(fd_, VIDIOC_STREAMOFF, &type);
    streaming_ = false;
  }
  for (const Map& m : maps_) sys_->Munmap(m.addr, m.length);
  if (!maps_.empty()) {
    maps_.clear();
    v4l2_requestbuffers req{};
    req.type = buf_type();
    req.memory = V4L2_MEMORY_MMAP;
    (void)sys_->Ioctl(fd_, VIDIOC_REQBUFS, &req);
  }
}

absl::StatusOr<Buffer> Node::Dequeue(int timeout_ms) {
  const int ready = sys_->Poll(fd_, timeout_ms);
  if (ready < 0) {
    if (ready == -ENODEV) return absl::UnavailableError(absl::StrCat(path_, ": device gone"));
    return absl::InternalError(absl::StrCat(path_, ": poll: ", Errno(ready)));
  }
  if (ready == 0) return absl::DeadlineExceededError(absl::StrCat(path_, ": no frame in ", timeout_ms, " ms"));
  v4l2_buffer b{};
  b.type = buf_type();
  b.memory = V4L2_MEMORY_MMAP;
  const int rc = sys_->Ioctl(fd_, VIDIOC_DQBUF, &b);
  if (rc == -EAGAIN) return absl::DeadlineExceededError(absl::StrCat(path_, ": no frame ready"));
  if (rc == -ENODEV || rc == -EIO) return absl::UnavailableError(absl::StrCat(path_, ": VIDIOC_DQBUF: ", Errno(rc)));
  if (rc < 0) return absl::InternalError(absl::StrCat(path_, ": VIDIOC_DQBUF: ", Errno(rc)));
  if (b.index >= maps_.size()) return absl::InternalError(absl::StrCat(path_, ": the driver returned buffer ", b.index, " of ", maps_.size()));
  Buffer out;
  out.index = b.index;
  const Map& m = maps_[b.index];
  const size_t used = std::min<size_t>(b.bytesused, m.length);
  out.data = std::span<const uint8_t>(static_cast<const uint8_t*>(m.addr), used);
  out.flags = b.flags;
  out.timestamp_ns = static_cast<MonoNs>(b.timestamp.tv_sec) * 1'000'000'000 + static_cast<MonoNs>(b.timestamp.tv_usec) * 1000;
  out.sequence = b.sequence;
  if (log_ != nullptr && log_->enabled()) {
    devicelog::v1::V4l2Buffer r;
    r.set_node(path_);
    r.set_index(out.index);
    r.set_sequence(out.sequence);
    r.set_flags(out.flags);
    r.set_timestamp_ns(out.timestamp_ns);
    r.set_bytesused(static_cast<uint32_t>(used));
    if (mode_.fourcc != 0) {
      r.set_pixelformat(FourCcName(mode_.fourcc));
      r.set_width(static_cast<uint32_t>(mode_.width));
      r.set_height(static_cast<uint32_t>(mode_.height));
    }
    RecordSeam(log_, log_clock_->Now(), out.timestamp_ns, r,
               std::make_shared<const std::string>(reinterpret_cast<const char*>(out.data.data()), out.data.size()));
  }
  return out;
}

absl::Status Node::Requeue(const Buffer& buffer) {
  v4l2_buffer b{};
  b.type = buf_type();
  b.memory = V4L2_MEMORY_MMAP;
  b.index = buffer.index;
  const int rc = sys_->Ioctl(fd_, VIDIOC_QBUF, &b);
  if (rc == -ENODEV || rc == -EIO) return absl::UnavailableError(absl::StrCat(path_, ": VIDIOC_QBUF: ", Errno(rc)));
  if (rc < 0) return absl::InternalError(absl::StrCat(path_, ": VIDIOC_QBUF: ", Errno(rc)));
  return absl::OkStatus();
}

}  // namespace duet::v4l2
