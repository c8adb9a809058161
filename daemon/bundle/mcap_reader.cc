#include "daemon/bundle/mcap_reader.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/compression.h"
#include "daemon/bundle/mcap_parse.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"

namespace duet::mcap {

absl::StatusOr<std::unique_ptr<ChunkedReader>> ChunkedReader::Open(const std::string& path) {
  std::unique_ptr<ChunkedReader> r(new ChunkedReader());
  r->path_ = path;
  r->fd_.reset(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!r->fd_.valid()) return FileError(errno, "open", path);
  struct stat st {};
  if (::fstat(r->fd_.get(), &st) != 0) return FileError(errno, "fstat", path);
  r->size_ = static_cast<uint64_t>(st.st_size);
  ::posix_fadvise(r->fd_.get(), 0, 0, POSIX_FADV_SEQUENTIAL);
  DUET_RETURN_IF_ERROR(r->Index());
  return r;
}

absl::Status ChunkedReader::ReadExactly(uint64_t offset, size_t size, std::string* out) const {
  out->resize(size);
  size_t done = 0;
  while (done < size) {
    const ssize_t n = ::pread(fd_.get(), out->data() + done, size - done, static_cast<off_t>(offset + done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return FileError(errno, "pread", path_);
    if (n == 0) return absl::DataLossError(absl::StrCat(path_, ": ends at ", offset + done, " inside a record"));
    done += static_cast<size_t>(n);
  }
  return absl::OkStatus();
}

absl::Status ChunkedReader::Unpack(const ChunkAt& c, std::string_view stored, std::string* out) const {
  if (c.compression.empty()) {
    out->assign(stored);
  } else {
    DUET_RETURN_IF_ERROR(Decompress(c.compression, stored, c.uncompressed_size, out));
  }
  if (out->size() != c.uncompressed_size || (c.crc != 0 && Crc32Update(0, out->data(), out->size()) != c.crc)) {
    return absl::DataLossError(absl::StrCat("chunk at ", c.records_offset, " fails its CRC"));
  }
  return absl::OkStatus();
}

absl::Status ChunkedReader::Index() {
  std::string head, body, plain;
  if (size_ < 8 || !ReadExactly(0, 8, &head).ok() || std::memcmp(head.data(), kMagic, 8) != 0) {
    return absl::DataLossError(absl::StrCat(path_, ": not an MCAP file (bad magic)"));
  }
  uint64_t pos = 8;
  bool saw_header = false;
  auto message = [&](std::string_view record_body, uint32_t chunk, uint64_t data_offset) {
    Message m{};
    if (!ParseMessage(record_body, &m)) return false;
    messages_.push_back({m.log_time, m.sequence, m.channel_id, chunk, data_offset,
                         static_cast<uint32_t>(record_body.size() - kMessageDataOffset)});
    return true;
  };
  while (true) {
    if (pos == size_) {
      tail_problem_ = "file ends before the data end record";
      break;
    }
    if (size_ - pos < 9) {
      tail_problem_ = "truncated record header";
      break;
    }
    DUET_RETURN_IF_ERROR(ReadExactly(pos, 9, &head));
    Cursor hc(head);
    uint8_t op = 0;
    uint64_t len = 0;
    hc.U8(&op);
    hc.U64(&len);
    if (len > size_ - pos - 9) {
      tail_problem_ = absl::StrCat("record 0x", absl::Hex(op), " at ", pos, " is cut short");
      break;
    }
    const uint64_t body_at = pos + 9;
    if (!saw_header) {
      if (op != kHeader) return absl::DataLossError(absl::StrCat(path_, ": MCAP file does not start with a header"));
      saw_header = true;
    } else if (op == kDataEnd) {
      break;
    } else if (op == kSchema || op == kChannel) {
      DUET_RETURN_IF_ERROR(ReadExactly(body_at, len, &body));
      Schema sc;
      Channel ch;
      if (op == kSchema ? !ParseSchema(body, &sc) : !ParseChannel(body, &ch)) {
        return absl::DataLossError(absl::StrCat(path_, ": bad MCAP schema or channel record at ", pos));
      }
      if (op == kSchema) schemas_[sc.id] = std::move(sc);
      if (op == kChannel) channels_[ch.id] = std::move(ch);
    } else if (op == kMessage) {
      DUET_RETURN_IF_ERROR(ReadExactly(body_at, std::min<uint64_t>(len, kMessageDataOffset), &body));
      body.resize(len < kMessageDataOffset ? 0 : kMessageDataOffset);
      Message m{};
      if (!ParseMessage(body, &m)) return absl::DataLossError(absl::StrCat(path_, ": bad MCAP message record at ", pos));
      messages_.push_back({m.log_time, m.sequence, m.channel_id, MessageRef::kOutsideChunks,
                           body_at + kMessageDataOffset, static_cast<uint32_t>(len - kMessageDataOffset)});
    } else if (op == kChunk) {
      DUET_RETURN_IF_ERROR(ReadExactly(body_at, len, &body));
      ChunkHead ch;
      if (!ParseChunkHead(body, &ch)) {
        tail_problem_ = "bad chunk record";
        break;
      }
      ChunkAt at;
      at.records_offset = body_at + static_cast<uint64_t>(ch.records.data() - body.data());
      at.records_size = ch.records.size();
      at.uncompressed_size = ch.uncompressed_size;
      at.crc = ch.uncompressed_crc;
      at.compression = ch.compression;
      if (absl::Status u = Unpack(at, ch.records, &plain); !u.ok()) {
        if (u.code() == absl::StatusCode::kUnimplemented) return u;
        tail_problem_ = absl::StrCat("chunk at ", pos, ": ", u.message());
        break;
      }
      const auto chunk = static_cast<uint32_t>(chunks_.size());
      Cursor rc(plain);
      while (rc.left() > 0) {
        uint8_t iop = 0;
        uint64_t ilen = 0;
        if (!rc.U8(&iop) || !rc.U64(&ilen) || ilen > rc.left()) {
          return absl::DataLossError(absl::StrCat(path_, ": bad record inside MCAP chunk at ", pos));
        }
        const size_t at_body = rc.pos();
        const std::string_view ibody = std::string_view(plain).substr(at_body, ilen);
        rc.Skip(ilen);
        if (iop == kMessage) {
          if (!message(ibody, chunk, at_body + kMessageDataOffset)) {
            return absl::DataLossError(absl::StrCat(path_, ": bad MCAP message in chunk at ", pos));
          }
        } else if (iop == kSchema) {
          Schema sc;
          if (ParseSchema(ibody, &sc)) schemas_[sc.id] = std::move(sc);
        } else if (iop == kChannel) {
          Channel c;
          if (ParseChannel(ibody, &c)) channels_[c.id] = std::move(c);
        }
      }
      chunks_.push_back(std::move(at));
    }
    pos = body_at + len;
  }
  if (!saw_header) return absl::DataLossError(absl::StrCat(path_, ": MCAP file has no header"));
  return absl::OkStatus();
}

absl::StatusOr<std::shared_ptr<const std::string>> ChunkedReader::ReadChunk(uint32_t chunk) const {
  if (chunk >= chunks_.size()) return absl::OutOfRangeError(absl::StrCat(path_, ": no chunk ", chunk));
  const ChunkAt& c = chunks_[chunk];
  std::string stored;
  DUET_RETURN_IF_ERROR(ReadExactly(c.records_offset, c.records_size, &stored));
  // The CRC was checked by the pass Open() made; here only the sizes are (a file changed since
  // would still fail to parse as its records).
  if (c.compression.empty()) {
    if (stored.size() != c.uncompressed_size) return absl::DataLossError(absl::StrCat(path_, ": chunk at ", c.records_offset, " changed size"));
    return std::make_shared<const std::string>(std::move(stored));
  }
  auto plain = std::make_shared<std::string>();
  if (absl::Status d = Decompress(c.compression, stored, c.uncompressed_size, plain.get()); !d.ok()) {
    return absl::DataLossError(absl::StrCat(path_, ": chunk at ", c.records_offset, ": ", d.message()));
  }
  return std::shared_ptr<const std::string>(std::move(plain));
}

absl::StatusOr<std::string> ChunkedReader::ReadOutside(const MessageRef& m) const {
  std::string data;
  DUET_RETURN_IF_ERROR(ReadExactly(m.offset, m.size, &data));
  return data;
}

}  // namespace duet::mcap
