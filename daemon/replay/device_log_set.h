#pragma once
// A take's device logs (devicelog/<device>.mcap, docs/bundle-format.md) read back for replay:
// every record of every seam, per device, in arrival order, with the config the studio ran.
// Read as a stream: loading keeps only where each record lies (its chunk, its place in it, its
// arrival), and each reader's cursor decompresses the chunks it reaches, so memory stays
// bounded by a few chunks per device whatever the take's length.

#include <condition_variable>
#include <deque>
#include <map>
#include <optional>
#include <thread>
#include <utility>
#include <mutex>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/bundle/mcap_reader.h"
#include "daemon/replay/faults.h"
#include "duet/drivers/replay.h"

namespace duet {

class DeviceLogSet final : public ReplaySource {
 public:
  // `dir`: a take folder or its devicelog/ folder. NOT_FOUND when it holds no device log;
  // DATA_LOSS for a log that is not MCAP or whose records do not parse as their schema says.
  static absl::StatusOr<std::unique_ptr<DeviceLogSet>> Load(const std::string& dir);
  ~DeviceLogSet() override;

  const DeviceReplay* For(const std::string& device_id) const override;

  // Alters the records as `faults` say (faults.h; disk faults are the replay's, not the log's),
  // deterministically for one `seed`. INVALID_ARGUMENT for a fault naming no logged device.
  absl::Status ApplyFaults(const std::vector<ReplayFault>& faults, uint64_t seed);

  std::vector<std::string> devices() const;
  size_t records() const;
  MonoNs first_arrival_ns() const { return first_ns_; }
  MonoNs last_arrival_ns() const { return last_ns_; }
  // Wall time minus monotonic time of the logged run (the logs' metadata).
  int64_t utc_minus_mono_ns() const { return utc_minus_mono_ns_; }
  // devicelog/config.json: the config the studio was built from; empty when the log has none.
  const std::string& config_json() const { return config_json_; }
  const std::string& dir() const { return dir_; }
  // The first chunk that could not be read again during the replay (the file changed or the
  // disk failed under it); OK when none. Its device went silent from there.
  absl::Status read_error() const;

 private:
  class Device;
  class Cursor;
  DeviceLogSet() = default;
  using ChunkKey = std::pair<uint32_t, uint32_t>;  // file, chunk
  // Chunk `chunk` of file `file`, shared with every cursor that holds it: the one read ahead
  // when it was, else read now.
  absl::StatusOr<std::shared_ptr<const std::string>> Chunk(uint32_t file, uint32_t chunk) const;
  // Asks for the chunk to be read ahead, by a thread that takes no part in the replay's virtual
  // time, so that a cursor reaching it does not hold time up while it is decompressed.
  void Prefetch(uint32_t file, uint32_t chunk) const;
  void PrefetchLoop();
  void NoteReadError(absl::Status s) const;

  std::string dir_;
  std::map<std::string, std::unique_ptr<Device>> devices_;
  std::unique_ptr<Device> empty_;
  MonoNs first_ns_ = 0, last_ns_ = 0;
  int64_t utc_minus_mono_ns_ = 0;
  std::string config_json_;
  std::vector<std::unique_ptr<mcap::ChunkedReader>> files_;
  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  // Per file, per chunk: the decompressed chunk while some cursor holds it.
  mutable std::vector<std::vector<std::weak_ptr<const std::string>>> chunks_;
  // Read ahead: asked for, being read, and read but not yet taken (at most kMaxReadAhead).
  static constexpr size_t kMaxReadAhead = 8;
  mutable std::deque<ChunkKey> wanted_;
  mutable std::optional<ChunkKey> reading_;
  mutable std::map<ChunkKey, std::shared_ptr<const std::string>> ready_;
  bool stopping_ = false;
  std::thread prefetcher_;
  mutable absl::Status read_error_;
};

}  // namespace duet
