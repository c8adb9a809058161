#pragma once
// CRC-32 (ISO-HDLC, as zlib and MCAP use) and SHA-256, incremental.

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace duet {

// Continue a CRC-32: Crc32Update(0, data) for a fresh one.
uint32_t Crc32Update(uint32_t crc, const void* data, size_t size);

class Sha256 {
 public:
  Sha256();
  void Update(const void* data, size_t size);
  std::array<uint8_t, 32> Finish();
  std::string FinishHex();

 private:
  void Block(const uint8_t* p);
  std::array<uint32_t, 8> h_;
  std::array<uint8_t, 64> buf_{};
  size_t buf_len_ = 0;
  uint64_t total_ = 0;
};

// SHA-256 of a whole file, lowercase hex.
absl::StatusOr<std::string> Sha256File(const std::string& path);

}  // namespace duet
