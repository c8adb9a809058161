#pragma once
// The record-level parsing both MCAP readers share (mcap.h's Scan, which reads a mapped file
// whole, and mcap_reader.h's ChunkedReader, which reads one chunk at a time): a bounds-checked
// little-endian cursor and the Schema, Channel, Message and Chunk record bodies. Internal to
// daemon/bundle.

#include <cstdint>
#include <string>
#include <string_view>

#include "daemon/bundle/mcap.h"

namespace duet::mcap {

// Bounds-checked little-endian reader.
class Cursor {
 public:
  explicit Cursor(std::string_view s) : s_(s) {}
  bool U8(uint8_t* v) { return Fixed(v, 1); }
  bool U16(uint16_t* v) { return Fixed(v, 2); }
  bool U32(uint32_t* v) { return Fixed(v, 4); }
  bool U64(uint64_t* v) { return Fixed(v, 8); }
  bool Str(std::string* v) {
    std::string_view sv;
    if (!Bytes32(&sv)) return false;
    v->assign(sv);
    return true;
  }
  bool Bytes32(std::string_view* v) {
    uint32_t n = 0;
    if (!U32(&n) || s_.size() - pos_ < n) return false;
    *v = s_.substr(pos_, n);
    pos_ += n;
    return true;
  }
  bool Bytes64(std::string_view* v) {
    uint64_t n = 0;
    if (!U64(&n) || s_.size() - pos_ < n) return false;
    *v = s_.substr(pos_, n);
    pos_ += n;
    return true;
  }
  bool Skip(uint64_t n) {
    if (left() < n) return false;
    pos_ += n;
    return true;
  }
  std::string_view Rest() {
    std::string_view r = s_.substr(pos_);
    pos_ = s_.size();
    return r;
  }
  size_t pos() const { return pos_; }
  size_t left() const { return s_.size() - pos_; }

 private:
  template <typename T>
  bool Fixed(T* v, size_t n) {
    if (s_.size() - pos_ < n) return false;
    uint64_t acc = 0;
    for (size_t i = 0; i < n; ++i) acc |= uint64_t{static_cast<uint8_t>(s_[pos_ + i])} << (8 * i);
    *v = static_cast<T>(acc);
    pos_ += n;
    return true;
  }
  std::string_view s_;
  size_t pos_ = 0;
};

bool ParseSchema(std::string_view body, Schema* sc);
bool ParseChannel(std::string_view body, Channel* ch);
bool ParseMessage(std::string_view body, Message* msg);

// The fields of a Chunk record's body; `records` points into the body (compressed as
// `compression` says).
struct ChunkHead {
  uint64_t message_start_time = 0, message_end_time = 0;
  uint64_t uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;  // 0: not given
  std::string compression;
  std::string_view records;
};
bool ParseChunkHead(std::string_view body, ChunkHead* head);

// Byte offset, inside a Message record's body, of its data (after channel id, sequence, log and
// publish time).
inline constexpr size_t kMessageDataOffset = 2 + 4 + 8 + 8;

}  // namespace duet::mcap
