#pragma once
// MCAP chunk compression: zstd (libzstd) and lz4 (liblz4's frame format), the two codecs the
// MCAP specification names, so Foxglove and the reference readers open the files unchanged.

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace duet::mcap {

enum class Compression { kNone = 0, kZstd = 1, kLz4 = 2 };

// "none", "zstd", "lz4"; INVALID_ARGUMENT naming the choices otherwise.
absl::StatusOr<Compression> ParseCompression(std::string_view name);
// The name in a Chunk record: "", "zstd", "lz4".
const char* CompressionRecordName(Compression c);
// The name in the config: "none", "zstd", "lz4".
const char* CompressionConfigName(Compression c);

// Compresses chunks one after another, reusing its codec state. Thread-compatible.
class Compressor {
 public:
  // `zstd_level`: 1 (fast) to 19.
  Compressor(Compression codec, int zstd_level);
  ~Compressor();
  Compressor(const Compressor&) = delete;
  Compressor& operator=(const Compressor&) = delete;
  Compression codec() const { return codec_; }
  // Replaces `out` with `in` compressed. INTERNAL on a codec error.
  absl::Status Compress(std::string_view in, std::string* out);

 private:
  struct State;
  Compression codec_;
  int zstd_level_;
  std::unique_ptr<State> state_;
};

// Decompresses a chunk's records. `record_name` is the Chunk record's compression field;
// DATA_LOSS when the data does not decompress to exactly `uncompressed_size` bytes,
// UNIMPLEMENTED for a codec other than zstd and lz4.
absl::Status Decompress(std::string_view record_name, std::string_view in, size_t uncompressed_size,
                        std::string* out);

}  // namespace duet::mcap
