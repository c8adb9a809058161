#include "daemon/bundle/mcap.h"

#include <cstring>

#include "absl/strings/str_cat.h"
#include "duet/base/checksum.h"
#include "daemon/bundle/mcap_parse.h"
#include "duet/base/status_macros.h"

namespace duet::mcap {
namespace {

void PutU16(std::string* s, uint16_t v) {
  for (int i = 0; i < 2; ++i) s->push_back(static_cast<char>(v >> (8 * i)));
}
void PutU32(std::string* s, uint32_t v) {
  for (int i = 0; i < 4; ++i) s->push_back(static_cast<char>(v >> (8 * i)));
}
void PutU64(std::string* s, uint64_t v) {
  for (int i = 0; i < 8; ++i) s->push_back(static_cast<char>(v >> (8 * i)));
}
void PutStr(std::string* s, std::string_view v) {
  PutU32(s, static_cast<uint32_t>(v.size()));
  s->append(v);
}
void PutRecord(std::string* s, uint8_t op, std::string_view body) {
  s->push_back(static_cast<char>(op));
  PutU64(s, body.size());
  s->append(body);
}

std::string SchemaBody(const Schema& sc) {
  std::string b;
  PutU16(&b, sc.id);
  PutStr(&b, sc.name);
  PutStr(&b, sc.encoding);
  PutStr(&b, sc.data);
  return b;
}

std::string ChannelBody(const Channel& ch) {
  std::string b;
  PutU16(&b, ch.id);
  PutU16(&b, ch.schema_id);
  PutStr(&b, ch.topic);
  PutStr(&b, ch.message_encoding);
  std::string map;
  for (const auto& [k, v] : ch.metadata) {
    PutStr(&map, k);
    PutStr(&map, v);
  }
  PutStr(&b, map);
  return b;
}

}  // namespace

absl::StatusOr<std::unique_ptr<Writer>> Writer::Open(std::unique_ptr<WritableFile> file,
                                                     WriterOptions options) {
  std::unique_ptr<Writer> w(new Writer(std::move(file), std::move(options)));
  std::string head(reinterpret_cast<const char*>(kMagic), sizeof kMagic);
  DUET_RETURN_IF_ERROR(w->AppendBytes({head}, true));
  std::string body;
  PutStr(&body, w->options_.profile);
  PutStr(&body, w->options_.library);
  DUET_RETURN_IF_ERROR(w->AppendRecord(kHeader, body));
  return w;
}

Writer::~Writer() = default;

absl::Status Writer::AppendBytes(std::initializer_list<std::string_view> pieces, bool in_data_section) {
  if (absl::Status s = file_->AppendV(pieces); !s.ok()) {
    // Cut back whatever part of it reached the disk, so the file still ends on a record.
    (void)file_->Truncate(good_size_);
    return s;
  }
  if (in_data_section) {
    ProfileScope timed(&ProcessWriteProfile().hash_ns);
    for (std::string_view p : pieces) data_crc_ = Crc32Update(data_crc_, p.data(), p.size());
  }
  good_size_ = file_->size();
  return absl::OkStatus();
}

absl::Status Writer::AppendChunk(std::string_view head, std::string_view records, std::optional<uint32_t> records_crc,
                                 std::string_view indexes) {
  if (absl::Status s = file_->AppendV({head, records, indexes}); !s.ok()) {
    (void)file_->Truncate(good_size_);
    return s;
  }
  {
    // The data-section CRC continues over the chunk; the records' CRC, when known already,
    // is combined in rather than computed over the same bytes again.
    ProfileScope timed(&ProcessWriteProfile().hash_ns);
    data_crc_ = Crc32Update(data_crc_, head.data(), head.size());
    data_crc_ = records_crc ? Crc32Combine(data_crc_, *records_crc, records.size())
                            : Crc32Update(data_crc_, records.data(), records.size());
    data_crc_ = Crc32Update(data_crc_, indexes.data(), indexes.size());
  }
  good_size_ = file_->size();
  return absl::OkStatus();
}

absl::Status Writer::AppendRecord(uint8_t opcode, std::string_view body) {
  std::string rec;
  PutRecord(&rec, opcode, body);
  return AppendBytes({rec}, true);
}

absl::StatusOr<uint16_t> Writer::AddSchema(std::string name, std::string encoding,
                                           std::string data) {
  if (closed_) return absl::FailedPreconditionError("mcap writer is closed");
  Schema sc{static_cast<uint16_t>(schemas_.size() + 1), std::move(name), std::move(encoding),
            std::move(data)};
  DUET_RETURN_IF_ERROR(AppendRecord(kSchema, SchemaBody(sc)));
  schemas_.push_back(std::move(sc));
  return schemas_.back().id;
}

absl::StatusOr<uint16_t> Writer::AddChannel(uint16_t schema_id, std::string topic,
                                            std::string message_encoding,
                                            std::map<std::string, std::string> metadata) {
  if (closed_) return absl::FailedPreconditionError("mcap writer is closed");
  if (schema_id > schemas_.size()) return absl::InvalidArgumentError("unknown mcap schema id");
  Channel ch{static_cast<uint16_t>(channels_.size() + 1), schema_id, std::move(topic),
             std::move(message_encoding), std::move(metadata)};
  DUET_RETURN_IF_ERROR(AppendRecord(kChannel, ChannelBody(ch)));
  channels_.push_back(std::move(ch));
  return channels_.back().id;
}

absl::Status Writer::WriteParts(uint16_t channel_id, uint32_t sequence, uint64_t log_time,
                                uint64_t publish_time, std::initializer_list<std::string_view> parts) {
  if (closed_) return absl::FailedPreconditionError("mcap writer is closed");
  if (channel_id == 0 || channel_id > channels_.size()) {
    return absl::InvalidArgumentError("unknown mcap channel id");
  }
  if (chunk_.empty()) {
    chunk_start_ = log_time;
    chunk_end_ = log_time;
  }
  chunk_start_ = std::min(chunk_start_, log_time);
  chunk_end_ = std::max(chunk_end_, log_time);
  chunk_index_[channel_id].emplace_back(log_time, chunk_.size());
  size_t data_size = 0;
  for (std::string_view p : parts) data_size += p.size();
  // The record goes straight into the chunk: opcode, length, the message fields, the data.
  {
    ProfileScope timed(&ProcessWriteProfile().copy_ns);
    // Room for a whole chunk plus one message, once: the buffer is reused chunk after chunk.
    const size_t need = chunk_.size() + 31 + data_size;
    if (chunk_.capacity() < need) chunk_.reserve(std::max<size_t>(need, options_.chunk_size + data_size + 64));
    chunk_.push_back(static_cast<char>(kMessage));
    PutU64(&chunk_, 22 + data_size);
    PutU16(&chunk_, channel_id);
    PutU32(&chunk_, sequence);
    PutU64(&chunk_, log_time);
    PutU64(&chunk_, publish_time);
    for (std::string_view p : parts) chunk_.append(p);
  }
  ++message_count_;
  ++channel_counts_[channel_id];
  first_time_ = std::min(first_time_, log_time);
  last_time_ = std::max(last_time_, log_time);
  if (chunk_.size() >= options_.chunk_size) return FlushChunk();
  return absl::OkStatus();
}

absl::Status Writer::FlushChunk() {
  if (chunk_.empty()) return absl::OkStatus();
  ChunkIndexEntry entry{};
  entry.start_time = chunk_start_;
  entry.end_time = chunk_end_;
  entry.offset = static_cast<uint64_t>(file_->size());
  entry.uncompressed_size = chunk_.size();
  entry.compression = compressor_.codec();
  // The CRC covers the uncompressed records (MCAP's uncompressed_crc).
  uint32_t crc = 0;
  {
    ProfileScope timed(&ProcessWriteProfile().hash_ns);
    crc = Crc32Update(0, chunk_.data(), chunk_.size());
  }
  std::string_view records = chunk_;
  if (entry.compression != Compression::kNone) {
    ProfileScope timed(&ProcessWriteProfile().compress_ns);
    DUET_RETURN_IF_ERROR(compressor_.Compress(chunk_, &compressed_));
    records = compressed_;
  }
  entry.compressed_size = records.size();
  const std::string_view compression = CompressionRecordName(entry.compression);
  std::string head;
  head.push_back(static_cast<char>(kChunk));
  PutU64(&head, 8 + 8 + 8 + 4 + 4 + compression.size() + 8 + records.size());
  PutU64(&head, chunk_start_);
  PutU64(&head, chunk_end_);
  PutU64(&head, chunk_.size());
  PutU32(&head, crc);
  PutStr(&head, compression);
  PutU64(&head, records.size());
  entry.length = head.size() + records.size();
  std::string indexes;
  for (const auto& [channel, entries] : chunk_index_) {
    entry.index_offsets[channel] = entry.offset + entry.length + indexes.size();
    std::string mi;
    PutU16(&mi, channel);
    PutU32(&mi, static_cast<uint32_t>(entries.size() * 16));
    for (const auto& [t, off] : entries) {
      PutU64(&mi, t);
      PutU64(&mi, off);
    }
    PutRecord(&indexes, kMessageIndex, mi);
  }
  entry.index_length = indexes.size();
  // The chunk and its message indexes go out in one write (the records straight from their
  // buffer): a crash leaves a prefix of it. On failure the chunk stays buffered, so a later
  // Close() (after space is freed) writes it.
  // Uncompressed, the records are what the chunk CRC covered.
  DUET_RETURN_IF_ERROR(AppendChunk(head, records,
                                   entry.compression == Compression::kNone ? std::optional<uint32_t>(crc) : std::nullopt,
                                   indexes));
  records_bytes_ += chunk_.size();
  stored_bytes_ += records.size();
  chunk_.clear();
  chunk_index_.clear();
  chunk_indexes_.push_back(std::move(entry));
  return absl::OkStatus();
}

absl::Status Writer::Close() {
  if (closed_) return absl::OkStatus();
  DUET_RETURN_IF_ERROR(FlushChunk());
  std::string de;
  PutU32(&de, data_crc_);
  std::string tail;
  PutRecord(&tail, kDataEnd, de);

  const uint64_t summary_start = static_cast<uint64_t>(file_->size()) + tail.size();
  std::string summary;
  struct Group { uint8_t op; uint64_t start, length; };
  std::vector<Group> groups;
  auto group = [&](uint8_t op, auto&& emit) {
    const uint64_t start = summary.size();
    emit();
    if (summary.size() > start) groups.push_back({op, summary_start + start, summary.size() - start});
  };
  group(kSchema, [&] { for (const Schema& s : schemas_) PutRecord(&summary, kSchema, SchemaBody(s)); });
  group(kChannel, [&] { for (const Channel& c : channels_) PutRecord(&summary, kChannel, ChannelBody(c)); });
  group(kStatistics, [&] {
    std::string st;
    PutU64(&st, message_count_);
    PutU16(&st, static_cast<uint16_t>(schemas_.size()));
    PutU32(&st, static_cast<uint32_t>(channels_.size()));
    PutU32(&st, 0);  // attachments
    PutU32(&st, 0);  // metadata
    PutU32(&st, static_cast<uint32_t>(chunk_indexes_.size()));
    PutU64(&st, message_count_ ? first_time_ : 0);
    PutU64(&st, message_count_ ? last_time_ : 0);
    std::string counts;
    for (const auto& [ch, n] : channel_counts_) {
      PutU16(&counts, ch);
      PutU64(&counts, n);
    }
    PutStr(&st, counts);
    PutRecord(&summary, kStatistics, st);
  });
  group(kChunkIndex, [&] {
    for (const ChunkIndexEntry& e : chunk_indexes_) {
      std::string ci;
      PutU64(&ci, e.start_time);
      PutU64(&ci, e.end_time);
      PutU64(&ci, e.offset);
      PutU64(&ci, e.length);
      std::string offs;
      for (const auto& [ch, off] : e.index_offsets) {
        PutU16(&offs, ch);
        PutU64(&offs, off);
      }
      PutStr(&ci, offs);
      PutU64(&ci, e.index_length);
      PutStr(&ci, CompressionRecordName(e.compression));
      PutU64(&ci, e.compressed_size);
      PutU64(&ci, e.uncompressed_size);
      PutRecord(&summary, kChunkIndex, ci);
    }
  });
  const uint64_t summary_offset_start = summary_start + summary.size();
  for (const Group& g : groups) {
    std::string so;
    so.push_back(static_cast<char>(g.op));
    PutU64(&so, g.start);
    PutU64(&so, g.length);
    PutRecord(&summary, kSummaryOffset, so);
  }
  // Footer: the summary CRC covers the summary, the offsets and the footer up to the CRC field.
  std::string footer;
  footer.push_back(static_cast<char>(kFooter));
  PutU64(&footer, 20);
  PutU64(&footer, summary_start);
  PutU64(&footer, summary_offset_start);
  uint32_t crc = Crc32Update(0, summary.data(), summary.size());
  crc = Crc32Update(crc, footer.data(), footer.size());
  PutU32(&footer, crc);
  tail += summary;
  tail += footer;
  tail.append(reinterpret_cast<const char*>(kMagic), sizeof kMagic);
  DUET_RETURN_IF_ERROR(AppendBytes({tail}, false));
  closed_ = true;
  sha256_ = file_->ContentSha256();
  return file_->Sync();
}

absl::StatusOr<ScanResult> Scan(std::string_view bytes) {
  ScanResult r;
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kMagic, 8) != 0) {
    return absl::DataLossError("not an MCAP file (bad magic)");
  }
  uint32_t data_crc = Crc32Update(0, bytes.data(), 8);
  size_t pos = 8;
  r.valid_data_end = 8;
  bool saw_header = false;
  bool data_ended = false;
  auto stop = [&](std::string why) { r.tail_problem = std::move(why); };
  while (pos < bytes.size()) {
    if (bytes.size() - pos < 9) {
      stop("truncated record header");
      break;
    }
    Cursor hc(bytes.substr(pos, 9));
    uint8_t op = 0;
    uint64_t len = 0;
    hc.U8(&op);
    hc.U64(&len);
    if (len > bytes.size() - pos - 9) {
      stop(absl::StrCat("record 0x", absl::Hex(op), " at ", pos, " is cut short"));
      break;
    }
    const std::string_view body = bytes.substr(pos + 9, len);
    const std::string_view whole = bytes.substr(pos, 9 + len);
    if (!saw_header) {
      if (op != kHeader) return absl::DataLossError("MCAP file does not start with a header");
      Cursor c(body);
      std::string library;
      if (!c.Str(&r.profile) || !c.Str(&library)) return absl::DataLossError("bad MCAP header");
      saw_header = true;
    } else if (op == kDataEnd) {
      Cursor c(body);
      uint32_t crc = 0;
      if (!c.U32(&crc)) return absl::DataLossError("bad MCAP data end");
      if (crc != 0 && crc != data_crc) return absl::DataLossError("MCAP data section CRC mismatch");
      data_ended = true;
      pos += 9 + len;
      break;
    } else if (op == kSchema) {
      Schema sc;
      if (!ParseSchema(body, &sc)) return absl::DataLossError("bad MCAP schema record");
      r.schemas[sc.id] = std::move(sc);
    } else if (op == kChannel) {
      Channel ch;
      if (!ParseChannel(body, &ch)) return absl::DataLossError("bad MCAP channel record");
      r.channels[ch.id] = std::move(ch);
    } else if (op == kMessage) {
      Message m{};
      if (!ParseMessage(body, &m)) return absl::DataLossError("bad MCAP message record");
      r.messages.push_back(m);
    } else if (op == kChunk) {
      ChunkHead head;
      if (!ParseChunkHead(body, &head)) {
        stop("bad chunk record");
        break;
      }
      std::string_view records = head.records;
      const uint64_t usize = head.uncompressed_size;
      const uint32_t crc = head.uncompressed_crc;
      if (!head.compression.empty()) {
        auto plain = std::make_shared<std::string>();
        if (absl::Status d = Decompress(head.compression, records, usize, plain.get()); !d.ok()) {
          if (d.code() == absl::StatusCode::kUnimplemented) return d;
          stop(absl::StrCat("chunk at ", pos, ": ", d.message()));
          break;
        }
        records = *plain;
        r.chunk_buffers.push_back(std::move(plain));
        ++r.compressed_chunks;
      }
      if (records.size() != usize || (crc != 0 && Crc32Update(0, records.data(), records.size()) != crc)) {
        stop(absl::StrCat("chunk at ", pos, " fails its CRC"));
        break;
      }
      Cursor rc(records);
      while (rc.left() > 0) {
        uint8_t iop = 0;
        uint64_t ilen = 0;
        std::string_view ibody;
        if (!rc.U8(&iop) || !rc.U64(&ilen) || ilen > rc.left()) {
          return absl::DataLossError("bad record inside MCAP chunk");
        }
        ibody = records.substr(rc.pos(), ilen);
        rc.Skip(ilen);
        if (iop == kMessage) {
          Message m{};
          if (!ParseMessage(ibody, &m)) return absl::DataLossError("bad MCAP message in chunk");
          r.messages.push_back(m);
        } else if (iop == kSchema) {
          Schema sc;
          if (ParseSchema(ibody, &sc)) r.schemas[sc.id] = std::move(sc);
        } else if (iop == kChannel) {
          Channel ch;
          if (ParseChannel(ibody, &ch)) r.channels[ch.id] = std::move(ch);
        }
      }
      ++r.chunk_count;
    }
    data_crc = Crc32Update(data_crc, whole.data(), whole.size());
    pos += 9 + len;
    r.valid_data_end = pos;
  }
  if (!saw_header) return absl::DataLossError("MCAP file has no header");
  if (!data_ended) {
    if (r.tail_problem.empty()) r.tail_problem = "file ends before the data end record";
    return r;
  }
  // Summary section and footer of a closed file.
  if (bytes.size() < pos + 9 + 20 + 8) {
    r.tail_problem = "file ends inside its summary";
    return r;
  }
  const size_t footer_pos = bytes.size() - 8 - 29;
  if (std::memcmp(bytes.data() + bytes.size() - 8, kMagic, 8) != 0 ||
      static_cast<uint8_t>(bytes[footer_pos]) != kFooter) {
    r.tail_problem = "no footer";
    return r;
  }
  Cursor fc(bytes.substr(footer_pos + 9, 20));
  uint64_t summary_start = 0, summary_offset_start = 0;
  uint32_t summary_crc = 0;
  fc.U64(&summary_start);
  fc.U64(&summary_offset_start);
  fc.U32(&summary_crc);
  r.has_footer = true;
  if (summary_start != 0) {
    if (summary_start > footer_pos) return absl::DataLossError("MCAP footer points past itself");
    const std::string_view covered = bytes.substr(summary_start, footer_pos + 9 + 16 - summary_start);
    if (summary_crc != 0 && Crc32Update(0, covered.data(), covered.size()) != summary_crc) {
      return absl::DataLossError("MCAP summary CRC mismatch");
    }
    r.summary_present = true;
    Cursor sc(bytes.substr(summary_start, footer_pos - summary_start));
    while (sc.left() > 0) {
      uint8_t op = 0;
      std::string_view body;
      if (!sc.U8(&op) || !sc.Bytes64(&body)) return absl::DataLossError("bad MCAP summary record");
      if (op == kStatistics) {
        Cursor c(body);
        c.U64(&r.summary_message_count);
      }
    }
  }
  return r;
}

absl::StatusOr<uint64_t> RebuildMcap(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(MappedFile map, MappedFile::Open(path));
  DUET_ASSIGN_OR_RETURN(ScanResult scan, Scan(map.view()));
  const std::string tmp = path + ".rebuild";
  DUET_ASSIGN_OR_RETURN(auto file, WritableFile::Create(tmp));
  DUET_ASSIGN_OR_RETURN(auto w, Writer::Open(std::move(file), WriterOptions{scan.profile}));
  std::map<uint16_t, uint16_t> schema_ids, channel_ids;
  for (const auto& [id, s] : scan.schemas) {
    DUET_ASSIGN_OR_RETURN(schema_ids[id], w->AddSchema(s.name, s.encoding, s.data));
  }
  for (const auto& [id, c] : scan.channels) {
    DUET_ASSIGN_OR_RETURN(channel_ids[id],
                          w->AddChannel(schema_ids[c.schema_id], c.topic, c.message_encoding, c.metadata));
  }
  for (const Message& m : scan.messages) {
    DUET_RETURN_IF_ERROR(w->Write(channel_ids[m.channel_id], m.sequence, m.log_time,
                                  m.publish_time, m.data));
  }
  DUET_RETURN_IF_ERROR(w->Close());
  if (::rename(tmp.c_str(), path.c_str()) != 0) return FileError(errno, "rename", tmp);
  return static_cast<uint64_t>(scan.messages.size());
}

}  // namespace duet::mcap
