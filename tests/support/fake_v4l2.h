#pragma once
// A fake UVC camera behind the V4L2 syscall seam, for tests of everything above the ioctls.
//
// It writes a sysfs tree (class/video4linux/videoN -> a USB interface of a USB device with
// idVendor, idProduct and serial) under a folder of its own, and answers the calls a driver
// would: QUERYCAP, ENUM_FMT/FRAMESIZES/FRAMEINTERVALS, S_FMT, S_PARM, G_FMT (metadata),
// REQBUFS, QUERYBUF, mmap, QBUF, DQBUF, STREAMON/OFF, poll. It lies the way cameras do: its own
// clock (drift), timestamps at the start of exposure with jitter, and on request sequence gaps,
// error buffers, short buffers, slow frames, an unplug (ENODEV on every open descriptor, the
// nodes gone from sysfs) and a return. A metadata node on the same interface delivers a UVCH
// buffer per video frame with the same sequence number, as uvcvideo does.
//
// Every frame it delivers is recorded with its true exposure time: tests check the take's files
// against that, not against what the daemon wrote in its manifest.

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "duet/drivers/v4l2.h"

namespace duet::testing {

class FakeV4l2 final : public v4l2::Syscalls {
 public:
  struct NodeSpec {
    std::string name;                 // "video0"
    std::string interface;            // "1-2:1.0"
    bool meta = false;                // a UVCH metadata node
    std::vector<v4l2::Mode> modes;    // what a video node offers
  };
  struct Faults {
    std::set<uint32_t> skip;          // sequences never delivered (the driver dropped them)
    std::set<uint32_t> error;         // delivered with V4L2_BUF_FLAG_ERROR
    std::set<uint32_t> short_buffer;  // delivered with half the bytes
    std::map<uint32_t, int> slow_ms;  // delivered this much later (the stamp stays true)
  };
  struct Delivered {
    std::string node;                 // "/.../dev/video0"
    uint32_t sequence = 0;            // the driver's, since that node's STREAMON
    MonoNs exposure_ns = 0;           // the truth
    MonoNs stamp_ns = 0;              // what the buffer said
    bool error = false;
  };

  // `root`: a folder for the sysfs tree and device paths.
  explicit FakeV4l2(std::string root);
  ~FakeV4l2() override;

  void AddUsbDevice(const std::string& usb_path, const std::string& vid, const std::string& pid,
                    const std::string& serial, const std::vector<NodeSpec>& nodes);
  std::string sysfs_root() const { return root_ + "/sys"; }
  std::string dev_root() const { return root_ + "/dev"; }

  void set_drift_ppm(double ppm) { drift_ppm_ = ppm; }
  void set_jitter_us(double us) { jitter_us_ = us; }
  void set_latency_ms(double ms) { latency_ms_ = ms; }
  void set_monotonic_flag(bool on) { monotonic_ = on; }
  // Faults for the video nodes, by the sequence number of their current streaming session.
  void set_faults(const Faults& f);
  // The USB device goes away: its nodes leave sysfs, every open descriptor answers ENODEV.
  void Unplug(const std::string& usb_path);
  void Replug(const std::string& usb_path);

  std::vector<Delivered> delivered() const;
  int open_fds() const;
  // Pixels of a frame: every byte pattern depends on the sequence, so files can be checked.
  static uint32_t MarkerOf(std::span<const uint8_t> data);

  // v4l2::Syscalls
  int Open(const std::string& path, int flags) override;
  void Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int fd, int64_t offset) override;
  void Munmap(void* addr, size_t length) override;
  int Poll(int fd, int timeout_ms) override;

 private:
  struct Usb;
  struct Node;
  struct Fd;
  MonoNs ReadyAt(const Fd& o, uint32_t k) const;
  MonoNs ExposureOf(const Fd& o, uint32_t k) const;
  int Dequeue(Fd& o, void* arg);
  void WriteSysfs(const Usb& usb, bool present);

  const std::string root_;
  mutable std::mutex mu_;
  std::map<std::string, std::shared_ptr<Usb>> usbs_;
  std::map<std::string, std::shared_ptr<Node>> nodes_;  // by device path
  std::map<int, std::shared_ptr<Fd>> fds_;
  int next_fd_ = 1000;
  Faults faults_;
  std::vector<Delivered> delivered_;
  double drift_ppm_ = 20;
  double jitter_us_ = 200;
  double latency_ms_ = 4;
  bool monotonic_ = true;
  uint32_t noise_ = 12345;
};

}  // namespace duet::testing
