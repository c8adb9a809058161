#pragma once
// The mmap buffers of one emulated V4L2 descriptor, as a driver keeps them: VIDIOC_REQBUFS,
// QUERYBUF and QBUF, the queue DQBUF takes from, and mmap's lookup by offset. Shared by the
// simulated camera (sim_camera.cc) and the tests' fake kernel device (tests/support/fake_v4l2.cc).
// Thread-compatible: one descriptor's calls come from one thread.

#include <linux/videodev2.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <deque>
#include <optional>
#include <vector>

namespace duet::sim {

class MmapBuffers {
 public:
  static constexpr int64_t kOffsetStep = 1 << 26;  // QUERYBUF's m.offset of buffer i: i * kOffsetStep

  // VIDIOC_REQBUFS for buffers of `bytes` each on a queue of `type`: 0 or -errno.
  int Request(v4l2_requestbuffers* r, uint32_t type, size_t bytes) {
    if (r->type != type || r->memory != V4L2_MEMORY_MMAP) return -EINVAL;
    bufs_.clear();
    queued_.clear();
    if (r->count == 0) return 0;
    r->count = std::max<uint32_t>(r->count, 2);
    bufs_.assign(r->count, std::vector<uint8_t>(bytes));
    return 0;
  }
  int Query(v4l2_buffer* b) const {
    if (b->index >= bufs_.size()) return -EINVAL;
    b->length = static_cast<uint32_t>(bufs_[b->index].size());
    b->m.offset = static_cast<uint32_t>(b->index * kOffsetStep);
    return 0;
  }
  int Queue(const v4l2_buffer* b) {
    if (b->index >= bufs_.size()) return -EINVAL;
    if (std::find(queued_.begin(), queued_.end(), b->index) != queued_.end()) return -EINVAL;
    queued_.push_back(b->index);
    return 0;
  }
  // The buffer DQBUF fills next, taken off the queue; nullopt when none is queued.
  std::optional<uint32_t> Take() {
    if (queued_.empty()) return std::nullopt;
    const uint32_t i = queued_.front();
    queued_.pop_front();
    return i;
  }
  bool has_queued() const { return !queued_.empty(); }
  void ClearQueue() { queued_.clear(); }  // STREAMOFF
  bool empty() const { return bufs_.empty(); }
  std::vector<uint8_t>& operator[](uint32_t i) { return bufs_[i]; }
  // mmap(offset, length): the buffer's memory, or nullptr.
  void* Map(size_t length, int64_t offset) {
    const auto index = static_cast<size_t>(offset / kOffsetStep);
    if (index >= bufs_.size() || bufs_[index].size() < length) return nullptr;
    return bufs_[index].data();
  }

 private:
  std::vector<std::vector<uint8_t>> bufs_;
  std::deque<uint32_t> queued_;
};

}  // namespace duet::sim
