#pragma once
// The simulated head rig's camera behind the V4L2 syscall seam, so that a simulated take runs
// through the V4L2 backend a studio runs (node discovery, format negotiation, mmap streaming,
// sequence gaps and restarts, the rig's watchdog and re-open), as libcamera's vimc exercises its
// pipeline. One USB device per actor ("sim-<actor>", serial of the same name) with a color node
// (MJPEG, the sim's picture with its burnt-in numbers) and a depth node (Z16), each offering the
// actor's configured mode alone.
//
// It lies the way a UVC camera does, at that level: frames are genlocked to house sync but
// stamped late by the rig's latency, with jitter both ways and the studio's outliers; the first
// streaming session's sequence starts anywhere, later ones at 0 (a re-open), and now and then
// the sequence restarts from 0 mid-stream; during a scripted dropout (SimWorld::ScheduleDropout)
// the frames are lost on the bus: the sequence runs on and nothing is delivered. Timestamps have
// the microsecond resolution of a v4l2_buffer.

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "duet/drivers/v4l2.h"
#include "sim/sim.h"

namespace duet::sim {

class SimCamera final : public v4l2::Syscalls {
 public:
  enum NodeKind { kColorNode = 0, kDepthNode = 1 };

  SimCamera(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index);
  ~SimCamera() override;
  SimCamera(const SimCamera&) = delete;
  SimCamera& operator=(const SimCamera&) = delete;

  // What sysfs would list for the camera: /dev/sim-<actor>-color and -depth on its USB device.
  std::vector<v4l2::NodeInfo> Nodes() const;
  // The USB serial that selects it (the rig's `device`).
  std::string serial() const;
  // Seam counts, for tests: buffers handed out by VIDIOC_DQBUF on a node, and STREAMON calls.
  uint64_t dequeued(NodeKind node) const { return dequeued_[node].load(); }
  uint64_t streamons(NodeKind node) const { return streamons_[node].load(); }

  // v4l2::Syscalls
  int Open(const std::string& path, int flags) override;
  void Close(int fd) override;
  int Ioctl(int fd, unsigned long request, void* arg) override;
  void* Mmap(size_t length, int fd, int64_t offset) override;
  void Munmap(void* addr, size_t length) override;
  int Poll(int fd, int timeout_ms) override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<uint64_t> dequeued_[2]{};
  std::atomic<uint64_t> streamons_[2]{};
};

}  // namespace duet::sim
