#pragma once
// An MCAP file read a chunk at a time with pread(), never mapped or held whole: the reader for
// files larger than memory wants (a long take's device logs, docs/replay.md). Open() makes one
// pass over the data section, decompressing each chunk once into a reused buffer to check its
// CRC and note where each of its messages lies; ReadChunk() decompresses one chunk again when
// its messages are wanted. Like Scan() (mcap.h) it reads a file cut short by a crash up to its
// last complete chunk and says why it stopped in tail_problem().

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/bundle/mcap.h"
#include "duet/base/unique_fd.h"

namespace duet::mcap {

class ChunkedReader {
 public:
  // Where one message lies. `chunk` indexes the reader's chunks; kOutsideChunks for a message
  // record in the data section itself (then `offset` is the file's).
  struct MessageRef {
    static constexpr uint32_t kOutsideChunks = UINT32_MAX;
    uint64_t log_time = 0;
    uint32_t sequence = 0;
    uint16_t channel_id = 0;
    uint32_t chunk = kOutsideChunks;
    uint64_t offset = 0;  // of the message's data, in the chunk's uncompressed records
    uint32_t size = 0;    // of the message's data
  };

  // DATA_LOSS for a file that is not MCAP or whose records inside a checked chunk do not parse.
  static absl::StatusOr<std::unique_ptr<ChunkedReader>> Open(const std::string& path);

  const std::string& path() const { return path_; }
  const std::map<uint16_t, Schema>& schemas() const { return schemas_; }
  const std::map<uint16_t, Channel>& channels() const { return channels_; }
  // Every message, in file order. TakeMessages() hands them over (the reader keeps none).
  const std::vector<MessageRef>& messages() const { return messages_; }
  std::vector<MessageRef> TakeMessages() { return std::move(messages_); }
  size_t chunk_count() const { return chunks_.size(); }
  // Why the pass stopped before the data end record; empty when it did not.
  const std::string& tail_problem() const { return tail_problem_; }

  // The uncompressed records of chunk `chunk` (CRC checked again). Thread-safe.
  absl::StatusOr<std::shared_ptr<const std::string>> ReadChunk(uint32_t chunk) const;
  // The data of a message outside any chunk. Thread-safe.
  absl::StatusOr<std::string> ReadOutside(const MessageRef& m) const;

 private:
  struct ChunkAt {
    uint64_t records_offset = 0;  // in the file
    uint64_t records_size = 0;    // as stored (compressed)
    uint64_t uncompressed_size = 0;
    uint32_t crc = 0;
    std::string compression;
  };
  ChunkedReader() = default;
  absl::Status Index();
  absl::Status ReadExactly(uint64_t offset, size_t size, std::string* out) const;
  // `stored` decompressed as chunk `c` says, its CRC checked, into `out`.
  absl::Status Unpack(const ChunkAt& c, std::string_view stored, std::string* out) const;

  std::string path_;
  UniqueFd fd_;
  uint64_t size_ = 0;
  std::map<uint16_t, Schema> schemas_;
  std::map<uint16_t, Channel> channels_;
  std::vector<MessageRef> messages_;
  std::vector<ChunkAt> chunks_;
  std::string tail_problem_;
};

}  // namespace duet::mcap
