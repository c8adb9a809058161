#pragma once
// Replay: a device log (device_log.h) read back and handed to the same backend code that read
// the hardware, in place of the hardware. A backend built with BackendContext::replay set takes
// its device's records from it instead of opening a PCM, a socket or a node, and feeds each one,
// at its logged arrival time on the studio's clock (a VirtualClock in `duetd --replay`), to the
// parsing and decoding code its live seam feeds. docs/replay.md.

#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "duet/base/clock.h"

namespace duet {

// One logged read of one seam: the devicelog message serialized whole (payload included).
// `data` points into memory `pin` keeps alive (a chunk of the log, or a record a fault rewrote),
// so a copy of the record keeps its bytes.
struct ReplayRecord {
  std::string seam;    // "udp", "pcm", "frames"
  std::string schema;  // "duet.devicelog.v1.Datagram"
  MonoNs arrival_ns = 0;
  uint64_t sequence = 0;  // the log's own order among records of equal arrival
  std::string_view data;
  std::shared_ptr<const void> pin;
};

// Parses `r` as the devicelog message `M`; false when it is not one.
template <typename M>
bool ParseRecord(const ReplayRecord& r, M* m) {
  return m->ParseFromArray(r.data.data(), static_cast<int>(r.data.size()));
}

// A reader's place in one device's records, which are read as it goes (a long take's log is
// never held whole). Not thread-safe: one reader per cursor.
class ReplayCursor {
 public:
  virtual ~ReplayCursor() = default;
  // The record `ahead` places past the cursor (0: the next one to read); null past the last
  // one. Valid until Next() moves the cursor past it.
  virtual const ReplayRecord* Peek(size_t ahead = 0) = 0;
  // Moves past the next record.
  virtual void Next() = 0;
};

// The records of one device, in arrival order. Immutable once built; thread-safe.
class DeviceReplay {
 public:
  virtual ~DeviceReplay() = default;
  virtual const std::string& device_id() const = 0;
  // How many records there are, and the last one's arrival (0 when there are none).
  virtual size_t size() const = 0;
  virtual MonoNs last_arrival_ns() const = 0;
  // A cursor at the first record. Each reader takes its own.
  virtual std::unique_ptr<ReplayCursor> Read() const = 0;
};

// A device's records held in memory: for logs built by a test or small enough to keep.
class MemoryReplay final : public DeviceReplay {
 public:
  // `records` in arrival order.
  MemoryReplay(std::string device_id, std::vector<ReplayRecord> records)
      : id_(std::move(device_id)), records_(std::move(records)) {}
  const std::string& device_id() const override { return id_; }
  size_t size() const override { return records_.size(); }
  MonoNs last_arrival_ns() const override { return records_.empty() ? 0 : records_.back().arrival_ns; }
  std::unique_ptr<ReplayCursor> Read() const override;

 private:
  std::string id_;
  std::vector<ReplayRecord> records_;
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
  // From inside the handler only: the record `k` places after the one being handled (1: the
  // next), null past the last. Valid until the handler returns. For a seam whose live loop
  // drained what followed a read before handling it (a V4L2 buffer's metadata).
  const ReplayRecord* Ahead(size_t k) { return cursor_ != nullptr ? cursor_->Peek(k) : nullptr; }

 private:
  void Run(Handler handle);

  const Clock* clock_ = nullptr;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stop_ = false;
  size_t fed_ = 0;
  std::unique_ptr<ReplayCursor> cursor_;  // the feeding thread's
  std::thread thread_;
};

}  // namespace duet
