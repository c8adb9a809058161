#pragma once
// MCAP (https://mcap.dev/spec, major version 0) written from the public specification:
// chunks (uncompressed, zstd or lz4) with the CRC-32 of their uncompressed records, a Message Index per channel after each chunk, a Data End
// record with the data-section CRC, and a summary (schemas, channels, statistics, chunk indexes)
// with summary offsets and the footer CRC. Schemas and channels are written before the first
// chunk that uses them, so a file cut short by a crash stays readable linearly up to its last
// complete chunk, and RebuildMcap() turns it into an indexed file again.

#include <cstdint>
#include <initializer_list>
#include <optional>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "daemon/bundle/compression.h"
#include "duet/base/file.h"

namespace duet::mcap {

inline constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Opcode : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

struct Schema {
  uint16_t id = 0;
  std::string name;
  std::string encoding;  // "protobuf": data is a serialized FileDescriptorSet
  std::string data;
};

struct Channel {
  uint16_t id = 0;
  uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;
  std::map<std::string, std::string> metadata;
};

struct WriterOptions {
  std::string profile;             // "" or e.g. "duet"
  std::string library = "duet";
  uint64_t chunk_size = 4 << 20;   // a chunk is closed once its records reach this many bytes
  Compression compression = Compression::kNone;
  int zstd_level = 1;
};

// Not thread-safe: one writer thread owns it.
class Writer {
 public:
  // Writes magic and header to `file`, which the writer owns from then on.
  static absl::StatusOr<std::unique_ptr<Writer>> Open(std::unique_ptr<WritableFile> file,
                                                      WriterOptions options);
  ~Writer();

  // Ids are assigned from 1.
  absl::StatusOr<uint16_t> AddSchema(std::string name, std::string encoding, std::string data);
  absl::StatusOr<uint16_t> AddChannel(uint16_t schema_id, std::string topic,
                                      std::string message_encoding,
                                      std::map<std::string, std::string> metadata = {});
  // log_time and publish_time are nanoseconds (Duet: house time since midnight, device time).
  absl::Status Write(uint16_t channel_id, uint32_t sequence, uint64_t log_time,
                     uint64_t publish_time, std::string_view data) {
    return WriteParts(channel_id, sequence, log_time, publish_time, {data});
  }
  // A message whose data is the concatenation of `parts` (a serialized header and the payload
  // it frames), copied once, into the chunk.
  absl::Status WriteParts(uint16_t channel_id, uint32_t sequence, uint64_t log_time,
                          uint64_t publish_time, std::initializer_list<std::string_view> parts);
  // Closes the open chunk (if any) so everything written so far is on disk as a complete chunk.
  absl::Status FlushChunk();
  // fdatasync: what was written so far survives a power cut.
  absl::Status Sync() { return file_->Sync(); }
  // Writes the tail (data end, summary, footer). The writer is unusable afterwards. After a
  // failed write it may be called again once there is room: nothing is written twice.
  absl::Status Close();

  const std::string& path() const { return file_->path(); }
  // The closed file's SHA-256 (lowercase hex), hashed while it was written; nullopt before
  // Close() succeeded.
  std::optional<std::string> sha256() const { return closed_ ? sha256_ : std::nullopt; }
  // Bytes of message records written so far, before and after compression (closed chunks).
  uint64_t records_bytes() const { return records_bytes_; }
  uint64_t stored_bytes() const { return stored_bytes_; }

 private:
  struct ChunkIndexEntry {
    uint64_t start_time, end_time, offset, length, index_length, uncompressed_size, compressed_size;
    Compression compression;
    std::map<uint16_t, uint64_t> index_offsets;
  };
  Writer(std::unique_ptr<WritableFile> file, WriterOptions options)
      : file_(std::move(file)), options_(std::move(options)),
        compressor_(options_.compression, options_.zstd_level) {}
  absl::Status AppendRecord(uint8_t opcode, std::string_view body);
  // Appends the pieces as one write, or leaves the file as it was (truncating a partial
  // write) and says why.
  absl::Status AppendBytes(std::initializer_list<std::string_view> pieces, bool in_data_section);
  // A chunk record, its records and its message indexes, in the data section, as one write.
  absl::Status AppendChunk(std::string_view head, std::string_view records, std::optional<uint32_t> records_crc,
                           std::string_view indexes);

  std::unique_ptr<WritableFile> file_;
  WriterOptions options_;
  uint32_t data_crc_ = 0;
  int64_t good_size_ = 0;  // the file ends on a whole record here
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  Compressor compressor_;
  std::string chunk_;
  std::string compressed_;  // the last chunk's records compressed (kept: its capacity is reused)
  uint64_t chunk_start_ = 0, chunk_end_ = 0;
  uint64_t records_bytes_ = 0, stored_bytes_ = 0;
  std::optional<std::string> sha256_;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_index_;
  std::vector<ChunkIndexEntry> chunk_indexes_;
  std::map<uint16_t, uint64_t> channel_counts_;
  uint64_t message_count_ = 0, first_time_ = UINT64_MAX, last_time_ = 0;
  bool closed_ = false;
};

struct Message {
  uint16_t channel_id;
  uint32_t sequence;
  uint64_t log_time;
  uint64_t publish_time;
  std::string_view data;  // points into the reader's mapping
};

// The result of a linear read, which checks every CRC it meets.
struct ScanResult {
  std::string profile;
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  std::vector<Message> messages;   // file order
  // Decompressed chunks the messages of compressed chunks point into.
  std::vector<std::shared_ptr<const std::string>> chunk_buffers;
  uint64_t compressed_chunks = 0;
  bool has_footer = false;         // the file was closed properly
  bool summary_present = false;
  uint64_t summary_message_count = 0;  // from the Statistics record, when present
  uint64_t chunk_count = 0;
  uint64_t valid_data_end = 0;     // offset just past the last complete, valid data record
  std::string tail_problem;        // why the scan stopped early, empty when it did not
};

// Reads the whole file linearly. A file that ends early (crash) is not an error: the scan
// stops at the first incomplete or corrupt record and says so in tail_problem. DATA_LOSS for a
// file that is not MCAP at all or whose closed structure fails a CRC.
absl::StatusOr<ScanResult> Scan(std::string_view bytes);

// Reads `path` (possibly cut short) and writes an indexed, closed copy over it, keeping every
// message of its complete chunks. Returns how many messages it kept.
absl::StatusOr<uint64_t> RebuildMcap(const std::string& path);

}  // namespace duet::mcap
