#include "daemon/bundle/bwf.h"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/status_macros.h"

namespace duet {
namespace {

using Io = BwfWriter::Io;

constexpr size_t kMaxPending = 1 << 20;

sf_count_t VioLength(void* user) { return static_cast<Io*>(user)->length(); }

sf_count_t VioSeek(sf_count_t offset, int whence, void* user) {
  Io* io = static_cast<Io*>(user);
  switch (whence) {
    case SEEK_SET: io->pos = offset; break;
    case SEEK_CUR: io->pos += offset; break;
    case SEEK_END: io->pos = io->length() + offset; break;
    default: return -1;
  }
  return io->pos;
}

sf_count_t VioRead(void* ptr, sf_count_t count, void* user) {
  Io* io = static_cast<Io*>(user);
  if (!io->FlushPending()) return 0;
  auto n = io->file->ReadAt(io->pos, ptr, static_cast<size_t>(count));
  if (!n.ok()) {
    io->error = n.status();
    return 0;
  }
  io->pos += static_cast<sf_count_t>(*n);
  return static_cast<sf_count_t>(*n);
}

sf_count_t VioWrite(const void* ptr, sf_count_t count, void* user) {
  Io* io = static_cast<Io*>(user);
  if (!io->error.ok()) return 0;
  // A write that does not continue what is pending (a header rewritten at the front) sends that
  // first.
  if (!io->pending.empty() && io->pos != io->pending_at + static_cast<int64_t>(io->pending.size())) {
    if (!io->FlushPending()) return 0;
  }
  if (io->pending.empty()) io->pending_at = io->pos;
  io->pending.append(static_cast<const char*>(ptr), static_cast<size_t>(count));
  io->pos += count;
  if (io->pending.size() >= kMaxPending && !io->FlushPending()) return 0;
  return count;
}

sf_count_t VioTell(void* user) { return static_cast<Io*>(user)->pos; }

SF_VIRTUAL_IO kVio = {VioLength, VioSeek, VioRead, VioWrite, VioTell};

void CopyField(char* dst, size_t n, const std::string& src) {
  std::memset(dst, 0, n);
  std::memcpy(dst, src.data(), std::min(n, src.size()));
}

std::string XmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      default: o.push_back(c);
    }
  }
  return o;
}

std::string MakeIxml(const BwfInfo& info) {
  const uint64_t tr = static_cast<uint64_t>(info.time_reference);
  return absl::StrCat(
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<BWFXML>\n<IXML_VERSION>2.10</IXML_VERSION>\n",
      "<SCENE>", XmlEscape(info.scene), "</SCENE>\n<TAKE>", XmlEscape(info.take), "</TAKE>\n",
      "<NOTE>", XmlEscape(info.note), "</NOTE>\n<SPEED>\n",
      "<TIMECODE_RATE>", info.timecode_rate.num(), "/", info.timecode_rate.den(), "</TIMECODE_RATE>\n",
      "<TIMECODE_FLAG>", info.timecode_rate.drop_frame() ? "DF" : "NDF", "</TIMECODE_FLAG>\n",
      "<FILE_SAMPLE_RATE>", info.sample_rate, "</FILE_SAMPLE_RATE>\n",
      "<AUDIO_BIT_DEPTH>24</AUDIO_BIT_DEPTH>\n",
      "<TIMESTAMP_SAMPLES_SINCE_MIDNIGHT_HI>", tr >> 32, "</TIMESTAMP_SAMPLES_SINCE_MIDNIGHT_HI>\n",
      "<TIMESTAMP_SAMPLES_SINCE_MIDNIGHT_LO>", tr & 0xFFFFFFFFu, "</TIMESTAMP_SAMPLES_SINCE_MIDNIGHT_LO>\n",
      "<TIMESTAMP_SAMPLE_RATE>", info.sample_rate, "</TIMESTAMP_SAMPLE_RATE>\n</SPEED>\n",
      "<TRACK_LIST>\n<TRACK_COUNT>1</TRACK_COUNT>\n<TRACK>\n<CHANNEL_INDEX>1</CHANNEL_INDEX>\n",
      "<INTERLEAVE_INDEX>1</INTERLEAVE_INDEX>\n<NAME>", XmlEscape(info.track_name), "</NAME>\n",
      "</TRACK>\n</TRACK_LIST>\n</BWFXML>\n");
}

// A normalised sample (libsndfile's double, exact for 16, 24 and 32-bit PCM and for float) as
// full-scale int32.
int32_t FullScale(double v) {
  return static_cast<int32_t>(std::clamp<double>(std::llround(v * 2147483648.0), -2147483648.0, 2147483647.0));
}

absl::Status SfError(SNDFILE* sf, const Io& io, std::string_view what) {
  if (!io.error.ok()) return io.error;
  return absl::InternalError(absl::StrCat(std::string(what), ": ", sf_strerror(sf)));
}

int SfSubtype(SampleFormat f) {
  switch (f) {
    case SampleFormat::kS16Le: return SF_FORMAT_PCM_16;
    case SampleFormat::kS24_3Le: return SF_FORMAT_PCM_24;
    case SampleFormat::kS32Le: return SF_FORMAT_PCM_32;
    case SampleFormat::kFloatLe: return SF_FORMAT_FLOAT;
  }
  return SF_FORMAT_PCM_24;
}

}  // namespace

bool BwfWriter::Io::FlushPending() {
  if (pending.empty()) return error.ok();
  absl::Status s = file->WriteAt(pending_at, pending.data(), pending.size());
  pending.clear();
  if (!s.ok() && error.ok()) error = s;
  return error.ok();
}

int64_t BwfWriter::Io::length() const {
  return std::max<int64_t>(file->size(), pending_at + static_cast<int64_t>(pending.size()));
}

int BwfSampleBits(SampleFormat f) { return f == SampleFormat::kS16Le ? 16 : f == SampleFormat::kS24_3Le ? 24 : 32; }

absl::StatusOr<std::unique_ptr<BwfWriter>> BwfWriter::Create(const std::string& path,
                                                             const BwfInfo& info,
                                                             std::shared_ptr<WriteBudget> budget) {
  std::unique_ptr<BwfWriter> w(new BwfWriter());
  w->io_ = std::make_unique<Io>();
  DUET_ASSIGN_OR_RETURN(w->io_->file, WritableFile::Create(path, std::move(budget)));
  SF_INFO sfinfo{};
  sfinfo.samplerate = info.sample_rate;
  sfinfo.channels = info.channels;
  sfinfo.format = SF_FORMAT_WAV | SfSubtype(info.format);
  w->channels_ = info.channels;
  w->frame_bytes_ = BytesPerSample(info.format) * static_cast<size_t>(info.channels);
  w->sf_ = sf_open_virtual(&kVio, SFM_RDWR, &sfinfo, w->io_.get());
  if (w->sf_ == nullptr) return SfError(nullptr, *w->io_, absl::StrCat("sf_open(", path, ")"));
  // Full-scale int32 becomes [-1, 1) in a float file (libsndfile writes the raw integers
  // otherwise).
  if (info.format == SampleFormat::kFloatLe) sf_command(w->sf_, SFC_SET_SCALE_INT_FLOAT_WRITE, nullptr, SF_TRUE);

  SF_BROADCAST_INFO bext{};
  CopyField(bext.description, sizeof bext.description, info.description);
  CopyField(bext.originator, sizeof bext.originator, info.originator);
  CopyField(bext.originator_reference, sizeof bext.originator_reference, info.originator_reference);
  const std::time_t now = info.origination_utc_ns != 0 ? static_cast<std::time_t>(info.origination_utc_ns / 1000000000)
                                                      : std::time(nullptr);
  std::tm tm{};
  localtime_r(&now, &tm);
  CopyField(bext.origination_date, sizeof bext.origination_date,
            absl::StrFormat("%04d-%02d-%02d", tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday));
  CopyField(bext.origination_time, sizeof bext.origination_time,
            absl::StrFormat("%02d:%02d:%02d", tm.tm_hour, tm.tm_min, tm.tm_sec));
  const uint64_t tr = static_cast<uint64_t>(info.time_reference);
  bext.time_reference_low = static_cast<uint32_t>(tr & 0xFFFFFFFFu);
  bext.time_reference_high = static_cast<uint32_t>(tr >> 32);
  bext.version = 1;
  const std::string history =
      absl::StrFormat("A=%s,F=%d,W=%d,M=%s,T=duet\r\n",
                      info.format == SampleFormat::kFloatLe ? "PCM_FLOAT" : "PCM", info.sample_rate,
                      BwfSampleBits(info.format),
                      info.channels == 1 ? "mono" : "multi");
  CopyField(bext.coding_history, sizeof bext.coding_history, history);
  bext.coding_history_size = static_cast<uint32_t>(history.size());
  if (sf_command(w->sf_, SFC_SET_BROADCAST_INFO, &bext, sizeof bext) != SF_TRUE) {
    return SfError(w->sf_, *w->io_, "SFC_SET_BROADCAST_INFO");
  }
  w->ixml_ = MakeIxml(info);
  SF_CHUNK_INFO chunk{};
  std::strcpy(chunk.id, "iXML");
  chunk.id_size = 4;
  chunk.datalen = static_cast<unsigned>(w->ixml_.size());
  chunk.data = w->ixml_.data();
  if (sf_set_chunk(w->sf_, &chunk) != SF_ERR_NO_ERROR) {
    return SfError(w->sf_, *w->io_, "sf_set_chunk(iXML)");
  }
  if (!w->io_->FlushPending()) return w->io_->error;  // the header on disk from the start
  return w;
}

BwfWriter::~BwfWriter() {
  if (sf_ != nullptr) sf_close(sf_);
  if (io_ != nullptr) io_->FlushPending();
}

absl::Status BwfWriter::Write(const int32_t* samples, int64_t frames) {
  if (sf_ == nullptr) return absl::FailedPreconditionError("BWF writer is closed");
  if (frames <= 0) return absl::OkStatus();
  hashing_ = false;  // libsndfile converts these: the stored bytes are not seen here
  const sf_count_t n = sf_writef_int(sf_, samples, frames);
  if (n > 0) frames_ += n;
  if (n != frames) return SfError(sf_, *io_, "sf_writef_int");
  if (!io_->FlushPending()) return io_->error;
  return absl::OkStatus();
}

absl::Status BwfWriter::WriteRaw(const uint8_t* data, int64_t frames) {
  if (sf_ == nullptr) return absl::FailedPreconditionError("BWF writer is closed");
  if (frames <= 0) return absl::OkStatus();
  const sf_count_t bytes = static_cast<sf_count_t>(frames) * static_cast<sf_count_t>(frame_bytes_);
  const sf_count_t n = sf_write_raw(sf_, data, bytes);
  if (n > 0) {
    frames_ += n / static_cast<sf_count_t>(frame_bytes_);
    data_hash_.Update(data, static_cast<size_t>(n));
  }
  if (n != bytes) return SfError(sf_, *io_, "sf_write_raw");
  if (!io_->FlushPending()) return io_->error;
  return absl::OkStatus();
}

absl::Status BwfWriter::RefreshHeader() {
  if (sf_ == nullptr) return absl::OkStatus();
  sf_command(sf_, SFC_UPDATE_HEADER_NOW, nullptr, 0);
  io_->FlushPending();
  return io_->error;
}

absl::Status BwfWriter::Close() {
  if (sf_ == nullptr) return absl::OkStatus();
  const int rc = sf_close(sf_);
  sf_ = nullptr;
  if (!io_->FlushPending()) return io_->error;
  if (rc != 0) return absl::InternalError(absl::StrCat("sf_close: ", sf_error_number(rc)));
  DUET_RETURN_IF_ERROR(io_->file->Sync());
  if (hashing_) data_sha256_ = data_hash_.FinishHex();
  return absl::OkStatus();
}

absl::StatusOr<WavData> FindWavData(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return absl::NotFoundError(absl::StrCat("cannot open ", path));
  f.seekg(0, std::ios::end);
  const int64_t size = f.tellg();
  auto read = [&f](int64_t at, char* out, size_t n) {
    f.clear();
    f.seekg(at);
    f.read(out, static_cast<std::streamsize>(n));
    return static_cast<size_t>(f.gcount()) == n;
  };
  char riff[12];
  if (!read(0, riff, 12) || std::memcmp(riff, "RIFF", 4) != 0 || std::memcmp(riff + 8, "WAVE", 4) != 0) {
    return absl::DataLossError(absl::StrCat(path, " is not a RIFF/WAVE file"));
  }
  for (int64_t pos = 12; pos + 8 <= size;) {
    unsigned char hdr[8];
    if (!read(pos, reinterpret_cast<char*>(hdr), 8)) break;
    const uint32_t n = uint32_t{hdr[4]} | uint32_t{hdr[5]} << 8 | uint32_t{hdr[6]} << 16 | uint32_t{hdr[7]} << 24;
    if (std::memcmp(hdr, "data", 4) == 0) return WavData{pos + 8, std::min<int64_t>(n, size - pos - 8)};
    pos += 8 + int64_t{n} + (n & 1);  // in 64 bits: a size near 2^32 must not wrap to a step of 0
  }
  return absl::DataLossError(absl::StrCat(path, ": no data chunk"));
}

absl::StatusOr<std::string> WavDataSha256(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(const WavData d, FindWavData(path));
  std::ifstream f(path, std::ios::binary);
  f.seekg(d.offset);
  Sha256 h;
  std::vector<char> block(1 << 20);
  for (int64_t left = d.bytes; left > 0;) {
    f.read(block.data(), static_cast<std::streamsize>(std::min<int64_t>(left, static_cast<int64_t>(block.size()))));
    const std::streamsize got = f.gcount();
    if (got <= 0) return absl::DataLossError(absl::StrCat(path, ": data chunk cut short"));
    h.Update(block.data(), static_cast<size_t>(got));
    left -= got;
  }
  return h.FinishHex();
}

absl::StatusOr<WavSummary> ReadWavSummary(const std::string& path) {
  SF_INFO info{};
  SNDFILE* sf = sf_open(path.c_str(), SFM_READ, &info);
  if (sf == nullptr) {
    return absl::DataLossError(absl::StrCat("cannot read ", path, ": ", sf_strerror(nullptr)));
  }
  WavSummary s;
  s.frames = info.frames;
  s.sample_rate = info.samplerate;
  s.channels = info.channels;
  switch (info.format & SF_FORMAT_SUBMASK) {
    case SF_FORMAT_PCM_16: s.bits = 16; break;
    case SF_FORMAT_PCM_24: s.bits = 24; break;
    case SF_FORMAT_PCM_32: s.bits = 32; break;
    case SF_FORMAT_FLOAT: s.bits = 32; s.float_samples = true; break;
    default: break;
  }
  SF_BROADCAST_INFO bext{};
  if (sf_command(sf, SFC_GET_BROADCAST_INFO, &bext, sizeof bext) == SF_TRUE) {
    s.has_bext = true;
    s.time_reference = static_cast<int64_t>((uint64_t{bext.time_reference_high} << 32) |
                                            bext.time_reference_low);
  }
  SF_CHUNK_INFO ci{};
  std::strcpy(ci.id, "iXML");
  ci.id_size = 4;
  if (SF_CHUNK_ITERATOR* it = sf_get_chunk_iterator(sf, &ci)) {
    // The size is what the chunk's header claims: no more than the file holds (found by the
    // WAV fuzzer: a claim of gigabytes was allocated).
    std::error_code ec;
    const uintmax_t file_size = std::filesystem::file_size(path, ec);
    if (sf_get_chunk_size(it, &ci) == SF_ERR_NO_ERROR && ci.datalen > 0) {
      if (ec || ci.datalen > file_size) {
        sf_close(sf);
        return absl::DataLossError(
            absl::StrCat(path, ": its iXML chunk claims ", ci.datalen, " bytes, the file holds ", file_size));
      }
      std::string buf(ci.datalen, '\0');
      ci.data = buf.data();
      if (sf_get_chunk_data(it, &ci) == SF_ERR_NO_ERROR) s.ixml = buf;
    }
  }
  sf_close(sf);
  return s;
}

absl::StatusOr<std::vector<int32_t>> ReadWavSamples(const std::string& path, WavSummary* summary) {
  SF_INFO info{};
  SNDFILE* sf = sf_open(path.c_str(), SFM_READ, &info);
  if (sf == nullptr) {
    return absl::DataLossError(absl::StrCat("cannot read ", path, ": ", sf_strerror(nullptr)));
  }
  // Read as normalised doubles (exact for 16, 24 and 32-bit PCM and for float), then scaled to
  // full-scale int32: one path for every sample format.
  std::vector<double> norm(static_cast<size_t>(info.frames * info.channels));
  const sf_count_t got = sf_readf_double(sf, norm.data(), info.frames);
  sf_close(sf);
  if (got != info.frames) return absl::DataLossError(absl::StrCat(path, ": short read"));
  std::vector<int32_t> out(norm.size());
  for (size_t i = 0; i < norm.size(); ++i) out[i] = FullScale(norm[i]);
  if (summary != nullptr) {
    DUET_ASSIGN_OR_RETURN(*summary, ReadWavSummary(path));
  }
  return out;
}

absl::StatusOr<int64_t> RepairWavHeader(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(auto f, WritableFile::OpenExisting(path));
  uint8_t riff[12];
  DUET_ASSIGN_OR_RETURN(size_t n, f->ReadAt(0, riff, sizeof riff));
  if (n != 12 || std::memcmp(riff, "RIFF", 4) != 0 || std::memcmp(riff + 8, "WAVE", 4) != 0) {
    return absl::DataLossError(absl::StrCat(path, " is not a RIFF/WAVE file"));
  }
  int64_t pos = 12;
  int block_align = 0;
  while (pos + 8 <= f->size()) {
    uint8_t hdr[8];
    DUET_ASSIGN_OR_RETURN(n, f->ReadAt(pos, hdr, 8));
    if (n != 8) break;
    const uint32_t size = uint32_t{hdr[4]} | uint32_t{hdr[5]} << 8 | uint32_t{hdr[6]} << 16 |
                          uint32_t{hdr[7]} << 24;
    if (std::memcmp(hdr, "fmt ", 4) == 0) {
      uint8_t fmt[16];
      DUET_ASSIGN_OR_RETURN(n, f->ReadAt(pos + 8, fmt, 16));
      if (n == 16) block_align = fmt[12] | fmt[13] << 8;
    }
    if (std::memcmp(hdr, "data", 4) == 0) {
      if (block_align <= 0) return absl::DataLossError(absl::StrCat(path, ": data before fmt"));
      const int64_t data_start = pos + 8;
      const int64_t bytes = (f->size() - data_start) / block_align * block_align;
      const uint32_t data_size = static_cast<uint32_t>(bytes);
      const uint32_t riff_size = static_cast<uint32_t>(data_start + bytes - 8);
      uint8_t le[4];
      for (int i = 0; i < 4; ++i) le[i] = static_cast<uint8_t>(data_size >> (8 * i));
      DUET_RETURN_IF_ERROR(f->WriteAt(pos + 4, le, 4));
      for (int i = 0; i < 4; ++i) le[i] = static_cast<uint8_t>(riff_size >> (8 * i));
      DUET_RETURN_IF_ERROR(f->WriteAt(4, le, 4));
      if (data_start + bytes < f->size()) DUET_RETURN_IF_ERROR(f->Truncate(data_start + bytes));
      DUET_RETURN_IF_ERROR(f->Sync());
      return bytes / block_align;
    }
    // In 64 bits: a chunk size near 2^32 wrapped to a step of 0 in 32 and looped for ever
    // (found by the WAV fuzzer).
    pos += 8 + int64_t{size} + (size & 1);
  }
  return absl::DataLossError(absl::StrCat(path, ": no data chunk"));
}

absl::StatusOr<std::unique_ptr<WavWriter>> WavWriter::Create(const std::string& path, int sample_rate, int channels,
                                                             std::shared_ptr<WriteBudget> budget) {
  std::unique_ptr<WavWriter> w(new WavWriter);
  w->io_ = std::make_unique<Io>();
  DUET_ASSIGN_OR_RETURN(w->io_->file, WritableFile::Create(path, std::move(budget)));
  SF_INFO sfinfo{};
  sfinfo.samplerate = sample_rate;
  sfinfo.channels = channels;
  sfinfo.format = SF_FORMAT_WAV | SF_FORMAT_PCM_24;
  w->sf_ = sf_open_virtual(&kVio, SFM_RDWR, &sfinfo, w->io_.get());
  if (w->sf_ == nullptr) return SfError(nullptr, *w->io_, absl::StrCat("sf_open(", path, ")"));
  return w;
}

WavWriter::~WavWriter() {
  if (sf_ != nullptr) sf_close(sf_);
  if (io_ != nullptr) io_->FlushPending();
}

absl::Status WavWriter::Write(const int32_t* samples, int64_t frames) {
  if (sf_ == nullptr) return absl::FailedPreconditionError("WAV writer is closed");
  if (frames <= 0) return absl::OkStatus();
  const sf_count_t n = sf_writef_int(sf_, samples, frames);
  if (n != frames) return SfError(sf_, *io_, "sf_writef_int");
  if (!io_->FlushPending()) return io_->error;
  return absl::OkStatus();
}

absl::Status WavWriter::Close() {
  if (sf_ == nullptr) return absl::OkStatus();
  sf_close(sf_);
  sf_ = nullptr;
  if (!io_->FlushPending()) return io_->error;
  DUET_RETURN_IF_ERROR(io_->error);
  return io_->file->Sync();
}

absl::Status WriteWav(const std::string& path, int sample_rate, int channels,
                      const std::vector<int32_t>& samples, std::shared_ptr<WriteBudget> budget) {
  DUET_ASSIGN_OR_RETURN(auto w, WavWriter::Create(path, sample_rate, channels, std::move(budget)));
  DUET_RETURN_IF_ERROR(w->Write(samples.data(), static_cast<int64_t>(samples.size() / static_cast<size_t>(channels))));
  return w->Close();
}

absl::StatusOr<std::unique_ptr<WavReader>> WavReader::Open(const std::string& path) {
  std::unique_ptr<WavReader> r(new WavReader);
  SF_INFO info{};
  r->sf_ = sf_open(path.c_str(), SFM_READ, &info);
  if (r->sf_ == nullptr) return absl::DataLossError(absl::StrCat("cannot read ", path, ": ", sf_strerror(nullptr)));
  r->path_ = path;
  r->frames_ = info.frames;
  r->channels_ = info.channels;
  return r;
}

WavReader::~WavReader() {
  if (sf_ != nullptr) sf_close(sf_);
}

absl::StatusOr<int64_t> WavReader::Read(int32_t* out, int64_t frames) {
  block_.resize(static_cast<size_t>(frames * channels_));
  const sf_count_t got = sf_readf_double(sf_, block_.data(), frames);
  if (got < 0) return absl::DataLossError(absl::StrCat(path_, ": ", sf_strerror(sf_)));
  for (size_t i = 0; i < static_cast<size_t>(got * channels_); ++i) out[i] = FullScale(block_[i]);
  return static_cast<int64_t>(got);
}

}  // namespace duet
