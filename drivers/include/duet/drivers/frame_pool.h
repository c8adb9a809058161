#pragma once
// Recycled frames for devices: a frame handed out by Acquire() goes back to its pool when the
// last reference to it drops (the core's ring evicting it, a writer done with it), keeping its
// buffers' capacity, so a device at 30 or 60 fps does not allocate, zero and map a fresh
// megabyte buffer per frame. At most `keep` idle frames are kept; the rest are freed. Frames
// may outlive the pool object.
//
// Thread-safe.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

namespace duet {

struct FramePoolStats {
  uint64_t allocated = 0;  // frames created
  uint64_t reused = 0;     // acquisitions served from the idle list
};

template <typename F>
class FramePool {
 public:
  explicit FramePool(size_t keep = 64) : shared_(std::make_shared<Shared>()) { shared_->keep = keep; }

  // A frame with whatever its last use left in it: the caller sets every field.
  std::shared_ptr<F> Acquire() {
    std::unique_ptr<F> f;
    {
      std::lock_guard<std::mutex> lock(shared_->mu);
      if (!shared_->idle.empty()) {
        f = std::move(shared_->idle.back());
        shared_->idle.pop_back();
        ++shared_->stats.reused;
      } else {
        ++shared_->stats.allocated;
      }
    }
    if (f == nullptr) f = std::make_unique<F>();
    return std::shared_ptr<F>(f.release(), [shared = shared_](F* frame) {
      std::unique_ptr<F> owned(frame);
      std::lock_guard<std::mutex> lock(shared->mu);
      if (shared->idle.size() < shared->keep) shared->idle.push_back(std::move(owned));
    });
  }

  FramePoolStats stats() const {
    std::lock_guard<std::mutex> lock(shared_->mu);
    return shared_->stats;
  }

 private:
  struct Shared {
    std::mutex mu;
    std::vector<std::unique_ptr<F>> idle;
    size_t keep = 64;
    FramePoolStats stats;
  };
  std::shared_ptr<Shared> shared_;
};

}  // namespace duet
