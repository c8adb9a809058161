#pragma once
// CRC-32 (ISO-HDLC, as zlib and MCAP use; zlib's table-driven implementation) and SHA-256
// (OpenSSL's libcrypto), incremental.

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace duet {

// Continue a CRC-32: Crc32Update(0, data) for a fresh one.
uint32_t Crc32Update(uint32_t crc, const void* data, size_t size);
// The CRC-32 of A followed by B from crc(A), crc(B) and B's length, without reading either.
uint32_t Crc32Combine(uint32_t crc_a, uint32_t crc_b, size_t size_b);

// Thread-compatible. Movable; Finish() ends it (a finished hash hashes nothing more).
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(Sha256&&) noexcept;
  Sha256& operator=(Sha256&&) noexcept;
  void Update(const void* data, size_t size);
  std::array<uint8_t, 32> Finish();
  std::string FinishHex();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

// SHA-256 of a whole file, lowercase hex.
absl::StatusOr<std::string> Sha256File(const std::string& path);

}  // namespace duet
