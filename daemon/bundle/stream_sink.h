#pragma once
// One stream's file in a take bundle, as the recorder's writers see it (rosbag2 splits its
// writer the same way: the recorder decides what goes in, a storage plugin holds the bytes).
// A sink knows its file format and nothing of timing: which frame or sample goes where was
// decided before it is handed over. Writers settle their cuts before they write, so a sink is
// only ever appended to; nothing is cut back.
//
// Lifetime: a sink is opened by its format's Open(), written by one thread, made durable by
// Flush(), finished by Close() (or, after a write error, Salvage()), then asked for its digest.

#include <cstdint>
#include <initializer_list>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "duet/base/file.h"

namespace duet {

class StreamSink {
 public:
  virtual ~StreamSink() = default;
  // Makes what was written durable (fdatasync, or a header that names it).
  virtual absl::Status Flush() = 0;
  // Writes the file's tail; the sink takes no more writes afterwards.
  virtual absl::Status Close() = 0;
  // After a write error: leaves the file as readable as it can be (the last complete chunk, a
  // header that matches the data). Errors are not reported: the take has failed already.
  virtual void Salvage() = 0;
  // Items (messages, sample frames) that a crash now would not lose.
  virtual int64_t durable_count() const = 0;
  // The closed file's SHA-256 (lowercase hex) as take.json keeps it (an MCAP whole, a WAV's
  // data chunk: BundleFileSha256), hashed while it was written; nullopt when it must be read
  // back (before Close, after a failed one).
  virtual std::optional<std::string> digest() const = 0;
};

// One channel of protobuf messages in an MCAP file, chunked by the writer's own periods.
class McapSink final : public StreamSink {
 public:
  struct Options {
    mcap::Compression compression = mcap::Compression::kNone;
    int zstd_level = 1;
    std::string schema_name;   // the message's full protobuf name
    std::string schema_data;   // its FileDescriptorSet
    std::string topic;
    std::map<std::string, std::string> metadata;
  };
  // Chunks go to the disk past the page cache (WritableFile::Create's `direct`).
  static absl::StatusOr<std::unique_ptr<McapSink>> Open(const std::string& path, std::shared_ptr<WriteBudget> budget,
                                                        Options options);

  // A message whose data is the concatenation of `parts`; its sequence is its index in the file.
  absl::Status Write(uint64_t log_time, uint64_t publish_time, std::initializer_list<std::string_view> parts);
  // Closes the open chunk: a chunk boundary is the writer's decision (a period of the take).
  absl::Status CloseChunk();

  absl::Status Flush() override;
  absl::Status Close() override;
  void Salvage() override;
  int64_t durable_count() const override { return durable_; }
  std::optional<std::string> digest() const override { return sha256_; }
  // The messages' bytes as stored (after compression), as of the close.
  int64_t stored_bytes() const { return stored_bytes_; }

 private:
  McapSink() = default;
  std::unique_ptr<mcap::Writer> mcap_;
  uint16_t channel_ = 0;
  int64_t written_ = 0;          // messages handed to the writer
  int64_t in_closed_chunks_ = 0;  // of them, in complete chunks
  int64_t durable_ = 0;          // of them, in complete, synced chunks
  int64_t stored_bytes_ = 0;
  std::optional<std::string> sha256_;
};

// One mono BWF (a microphone) in the capture's native sample format.
class BwfSink final : public StreamSink {
 public:
  static absl::StatusOr<std::unique_ptr<BwfSink>> Open(const std::string& path, const BwfInfo& info,
                                                       std::shared_ptr<WriteBudget> budget);

  // `frames` samples in the file's format, as the device gave them.
  absl::Status Write(const uint8_t* data, int64_t frames) { return bwf_->WriteRaw(data, frames); }

  // Rewrites the header's sizes so a crash loses only what came after.
  absl::Status Flush() override { return bwf_->RefreshHeader(); }
  absl::Status Close() override { return bwf_->Close(); }
  void Salvage() override;
  int64_t durable_count() const override { return bwf_->frames_written(); }
  // The data chunk's payload, hashed while written (take.json's digest of a WAV: its header's
  // sizes are rewritten at close, its samples never are).
  std::optional<std::string> digest() const override { return bwf_->data_sha256(); }

 private:
  BwfSink() = default;
  std::string path_;
  std::unique_ptr<BwfWriter> bwf_;
};

}  // namespace duet
