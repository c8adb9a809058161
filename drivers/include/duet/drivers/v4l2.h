#pragma once
// Video and depth over V4L2: the syscall seam, node discovery through sysfs, one streaming node,
// UVC metadata, and the head-rig device built on them.
//
// Everything above the seam (format negotiation, mmap streaming, sequence gaps, error buffers,
// ENODEV and re-open, the metadata node) is the code that runs on a real camera; tests give the
// seam a fake device instead of the kernel. What has and has not run on real hardware is in
// docs/backend-v4l2.md.

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "duet/base/jpeg.h"
#include "duet/base/clock.h"
#include "duet/drivers/device.h"
#include "duet/drivers/device_log.h"
#include "duet/drivers/replay.h"
#include "duet/drivers/usb.h"

namespace duet::v4l2 {

// The system calls V4L2 capture makes. The real one forwards to the kernel; a test's fake
// device implements the same calls. Thread-safe: one node's calls come from one thread, but
// several nodes stream at once.
class Syscalls {
 public:
  virtual ~Syscalls() = default;
  // A file descriptor, or -errno.
  virtual int Open(const std::string& path, int flags) = 0;
  virtual void Close(int fd) = 0;
  // 0, or -errno.
  virtual int Ioctl(int fd, unsigned long request, void* arg) = 0;
  // nullptr on failure.
  virtual void* Mmap(size_t length, int fd, int64_t offset) = 0;
  virtual void Munmap(void* addr, size_t length) = 0;
  // > 0 when readable (or in error: the ioctl that follows says which), 0 on timeout, -errno.
  virtual int Poll(int fd, int timeout_ms) = 0;
};

// The kernel's.
Syscalls* SystemSyscalls();

// A video4linux node, as sysfs describes it.
struct NodeInfo {
  std::string dev_path;      // "/dev/video2"
  std::string name;          // sysfs name: "Intel(R) RealSense(TM) Depth Ca"
  std::string interface;     // the USB interface it belongs to: "1-2:1.0" ("" when not USB)
  std::string usb_path;      // its USB device: "1-2"
  std::string sysfs_device;  // the USB device's resolved sysfs path: "/sys/devices/.../1-2"
  std::string serial;        // the USB device's serial ("" when it has none)
  std::string vid, pid;      // "8086", "0b07"
};

// Every node under `sysfs_root`/class/video4linux, device files under `dev_root`, sorted by
// device path. Empty when there is none (or no sysfs).
std::vector<NodeInfo> ListNodes(const std::string& sysfs_root = "/sys", const std::string& dev_root = "/dev");

// The nodes of the USB device that `selector` names: its serial number, its USB path ("1-2",
// "3-1.4") or its sysfs path ("/sys/devices/..."). NOT_FOUND listing the devices seen.
absl::StatusOr<std::vector<NodeInfo>> NodesOf(const std::vector<NodeInfo>& all, const std::string& selector);

// "MJPG", "YUYV", "NV12", "Z16 " (a trailing space may be left out), "Y16 ", "UVCH", "D4XX".
uint32_t FourCc(std::string_view name);
std::string FourCcName(uint32_t code);  // trailing spaces trimmed: "Z16"

// One way a node can stream.
struct Mode {
  uint32_t fourcc = 0;
  int width = 0;
  int height = 0;
  Rational fps;  // frames per second (the inverse of V4L2's timeperframe)
  std::string ToString() const;  // "MJPG 1280x720@30"
  friend bool operator==(const Mode&, const Mode&) = default;
};

// A dequeued buffer: valid until it is requeued.
struct Buffer {
  uint32_t index = 0;
  std::span<const uint8_t> data;  // bytesused bytes
  uint32_t flags = 0;
  MonoNs timestamp_ns = 0;
  uint32_t sequence = 0;
  bool error() const;             // V4L2_BUF_FLAG_ERROR: the driver says the data may be corrupt
  bool monotonic() const;         // the timestamp is CLOCK_MONOTONIC
};

// One opened node, streaming through mmap buffers. Owned by one thread.
class Node {
 public:
  // Opens `path` (O_RDWR | O_NONBLOCK) and queries its capabilities. UNAVAILABLE when it cannot
  // be opened; FAILED_PRECONDITION when it is not a V4L2 node.
  static absl::StatusOr<std::unique_ptr<Node>> Open(Syscalls* sys, const std::string& path);
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  const std::string& path() const { return path_; }
  const std::string& card() const { return card_; }
  const std::string& bus_info() const { return bus_info_; }
  bool video_capture() const;  // single-planar video capture with streaming I/O
  bool meta_capture() const;   // a metadata node (UVC payload headers)

  // Every discrete format x size x interval the node offers (stepwise sizes as their maximum).
  absl::StatusOr<std::vector<Mode>> Modes();
  // Sets the format and the frame interval. INVALID_ARGUMENT listing what the node offers when
  // `want` is not among them, or when the driver adjusted it to something else.
  absl::Status SetMode(const Mode& want);
  // A metadata node: its data format ("UVCH", "D4XX") and buffer size.
  absl::StatusOr<uint32_t> MetaFormat();

  // Requests, maps and queues `count` buffers (the driver may give more), then STREAMON.
  absl::Status StartStreaming(int count);
  // Waits up to `timeout_ms` for a filled buffer. DEADLINE_EXCEEDED when none came; UNAVAILABLE
  // when the device went away (ENODEV: close and re-open it); INTERNAL for other errors.
  absl::StatusOr<Buffer> Dequeue(int timeout_ms);
  // Gives the buffer back to the driver; do it promptly or the driver drops frames.
  absl::Status Requeue(const Buffer& buffer);
  int buffers() const { return static_cast<int>(maps_.size()); }
  // Every dequeued buffer, its bytes copied, goes to `log` (a devicelog V4l2Buffer) stamped with
  // `clock`; both borrowed.
  void set_seam_log(SeamLog* log, const Clock* clock) {
    log_ = log;
    log_clock_ = clock;
  }

 private:
  Node(Syscalls* sys, int fd, std::string path) : sys_(sys), fd_(fd), path_(std::move(path)) {}
  uint32_t buf_type() const;
  void StopStreaming();

  struct Map {
    void* addr = nullptr;
    size_t length = 0;
  };
  Syscalls* sys_;
  int fd_;
  std::string path_;
  std::string card_, bus_info_;
  uint32_t caps_ = 0;
  bool streaming_ = false;
  std::vector<Map> maps_;
  Mode mode_;
  SeamLog* log_ = nullptr;
  const Clock* log_clock_ = nullptr;
};

// What a UVC metadata buffer says about its frame (device.h's HardwareClock).
using UvcMeta = HardwareClock;

// Parses one metadata buffer (blocks of {u64 ns, u16 sof, u8 length, u8 flags, ...}). The
// frame's values come from its last header. INVALID_ARGUMENT for a truncated or empty buffer.
absl::StatusOr<UvcMeta> ParseUvcMeta(std::span<const uint8_t> buffer);

// Color pixel formats the rig accepts, and what becomes of them: MJPEG is stored as sent, YUYV
// and NV12 are JPEG-encoded off the capture thread.
absl::StatusOr<uint32_t> ParseColorFormat(std::string_view name);  // "MJPG"|"MJPEG"|"YUYV"|"NV12"
absl::StatusOr<uint32_t> ParseDepthFormat(std::string_view name);  // "Z16"|"Y16"

// YUYV (4:2:2 packed) or NV12 (4:2:0, interleaved chroma) to JPEG with libturbojpeg. Not
// thread-safe: one encoder per thread.
class JpegEncoder {
 public:
  // INVALID_ARGUMENT when `raw` is shorter than the image needs.
  absl::Status Encode(uint32_t fourcc, int width, int height, std::span<const uint8_t> raw, int quality,
                      std::string* jpeg);

 private:
  jpeg::Compressor compressor_;
  std::vector<uint8_t> planes_;  // the planar copy turbojpeg compresses from
};

struct ImageStreamConfig {
  bool enabled = true;
  uint32_t fourcc = 0;        // what to ask the node for
  int width = 0;
  int height = 0;
  Rational fps;
};

struct RigConfig {
  std::string actor;               // "A"
  std::string device;              // USB serial, USB path or sysfs path of the rig's camera
  ImageStreamConfig color;         // stored as JPEG
  ImageStreamConfig depth;         // stored as 16UC1
  int buffers = 6;                 // mmap buffers per node
  int watchdog_periods = 10;       // no frame for this many periods: the node is re-opened
  int jpeg_quality = 90;
  int jpeg_queue = 8;              // raw frames waiting for the encoder; more are dropped, counted
  std::string sysfs_root = "/sys";
  std::string dev_root = "/dev";
  // Where the nodes are found instead of sysfs (the simulated studio's camera lists its own).
  // Empty: ListNodes(sysfs_root, dev_root).
  std::function<std::vector<NodeInfo>()> list_nodes;
  // The rig's USB identity (`actors[].rig_usb`): its arrivals re-open the nodes at once, its
  // departures are reported on every stream. Absent: no hotplug watch.
  std::optional<RigUsb> rig_usb;
  UsbContextFactory usb_context;   // MakeLibusbContext when empty
  // Device logs (borrowed; null: none): each dequeued buffer of each node (seams "color",
  // "depth", "color_meta", "depth_meta") and each USB arrival or departure ("hotplug").
  DeviceLogSink* log = nullptr;
  // Replay (duet/drivers/replay.h; borrowed): the rig's logged buffers, losses and USB events
  // are handed to the same buffer path at their arrivals on the studio's clock, and no node is
  // opened. Null: live.
  const DeviceReplay* replay = nullptr;
};

struct NodeStats {
  std::string path;
  uint64_t frames = 0;          // pushed to the stream
  uint64_t sequence_gaps = 0;   // frames the driver's sequence skipped
  uint64_t error_buffers = 0;   // flagged V4L2_BUF_FLAG_ERROR, dropped
  uint64_t bad_size = 0;        // bytesused not what the format needs, dropped
  uint64_t reopens = 0;         // after ENODEV or the watchdog
  uint64_t watchdog = 0;        // times no frame came for watchdog_periods
  uint64_t encoder_drops = 0;   // YUYV/NV12 frames the JPEG worker could not take
  uint64_t metadata = 0;        // frames with UVC metadata beside them
  bool non_monotonic = false;   // the driver's timestamps are not CLOCK_MONOTONIC
};

class RigDevice : public Device {
 public:
  virtual std::vector<NodeStats> node_stats() const = 0;
  virtual uint64_t usb_arrivals() const = 0;    // hotplug arrivals of the rig's USB device
  virtual uint64_t usb_departures() const = 0;
};

// A head rig's color and depth over V4L2. The nodes are found through sysfs by the rig's USB
// identity when the device starts (and again on each re-open); the color node is the video
// node offering the color format, the depth node the one offering the depth format, and a
// metadata node on the same USB interface is read beside each.
// `clock` stands in for the driver's timestamps where they are not CLOCK_MONOTONIC.
std::unique_ptr<RigDevice> MakeRigDevice(RigConfig config, Syscalls* sys, const Clock* clock);

}  // namespace duet::v4l2
