#pragma once
// Replay: a device log (device_log.h) read back and handed to the same backend code that read
// the hardware, in place of the hardware. A backend built with BackendContext::replay set takes
// its device's records from it instead of opening a PCM, a socket or a node, and feeds each one,
// at its logged arrival time on the studio's clock (a VirtualClock in `duetd --replay`), to the
// parsing and decoding code its live seam feeds. docs/replay.md.

#include <condition_variable>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "duet/base/clock.h"

namespace duet {

// One logged read of one seam: the devicelog message serialized whole (payload included), in
// the log's own memory (it lives as long as the DeviceReplay).
struct ReplayRecord {
  std::string seam;    // "udp", "pcm", "frames"
  std::string schema;  // "duet.devicelog.v1.Datagram"
  MonoNs arrival_ns = 0;
  uint64_t sequence = 0;  // the log's own order among records of equal arrival
  std::string_view data;
};

// Parses `r` as the devicelog message `M`; false when it is not one.
template <typename M>
bool ParseRecord(const ReplayRecord& r, M* m) {
  return m->ParseFromArray(r.data.data(), static_cast<int>(r.data.size()));
}

// The records of one device, in arrival order. Immutable once built.
class DeviceReplay {
 public:
  virtual ~DeviceReplay() = default;
  virtual const std::string& device_id() const = 0;
  virtual const std::vector<ReplayRecord>& records() const = 0;
};

// Where a backend finds its device's log. Thread-safe.
class ReplaySource {
 public:
  virtual ~ReplaySource() = default;
  // The log of `device_id` ("A/rig", "house-tc"), never null: one without records when the log
  // has none (the device said nothing, or was not logged), and the device replays as silent.
  virtual const DeviceReplay* For(const std::string& device_id) const = 0;
};

// Hands a device's records back at their arrival times: one thread, registered with the clock,
// that waits on it until each record's arrival and then calls `handle` with it. Stop() (or the
// destructor) ends it early and joins it.
class ReplayFeeder {
 public:
  using Handler = std::function<void(const ReplayRecord&)>;
  ReplayFeeder() = default;
  ~ReplayFeeder() { Stop(); }
  ReplayFeeder(const ReplayFeeder&) = delete;
  ReplayFeeder& operator=(const ReplayFeeder&) = delete;

  // `replay` may be null (nothing to feed). `replay` and `clock` are borrowed until Stop().
  void Start(const Clock* clock, const DeviceReplay* replay, Handler handle);
  void Stop();
  // Records handed over so far.
  size_t fed() const;

 private:
  void Run(const DeviceReplay* replay, Handler handle);

  const Clock* clock_ = nullptr;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  size_t fed_ = 0;
  std::thread thread_;
};

}  // namespace duet
