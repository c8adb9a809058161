#pragma once
// Broadcast Wave (EBU Tech 3285) through libsndfile: PCM at the device's native depth (16, 24
// or 32-bit integer, or 32-bit float), a `bext` chunk whose
// TimeReference is the first sample's count since midnight, and an iXML chunk with scene, take
// and the timecode rate. All file I/O goes through WritableFile (libsndfile virtual I/O), so the
// take's write budget and error reporting apply to audio as to everything else.

#include <sndfile.h>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "duet/base/audio_format.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/timecode.h"

namespace duet {

// A BWF stores each sample in the capture's native format (duet/base/audio_format.h).
int BwfSampleBits(SampleFormat f);

struct BwfInfo {
  int sample_rate = 48000;
  SampleFormat format = SampleFormat::kS24_3Le;
  int channels = 1;
  int64_t time_reference = 0;  // samples since midnight of the first sample
  FrameRate timecode_rate;
  std::string description;
  std::string originator = "duet";
  std::string originator_reference;
  std::string scene;  // slate
  std::string take;
  std::string track_name;
  std::string note;
  // The origination date and time (local), ns since the epoch; 0: when the file is created.
  int64_t origination_utc_ns = 0;
};

// Not thread-safe: owned by one writer thread.
class BwfWriter {
 public:
  static absl::StatusOr<std::unique_ptr<BwfWriter>> Create(
      const std::string& path, const BwfInfo& info, std::shared_ptr<WriteBudget> budget = nullptr);
  ~BwfWriter();
  BwfWriter(const BwfWriter&) = delete;
  BwfWriter& operator=(const BwfWriter&) = delete;

  // `frames` interleaved frames of full-scale int32 samples (the file keeps the top 16 or 24
  // bits, all 32, or their value as float).
  absl::Status Write(const int32_t* samples, int64_t frames);
  // `frames` interleaved frames already in the file's format (BwfInfo::format), as they are;
  // hashed as they go (data_sha256).
  absl::Status WriteRaw(const uint8_t* data, int64_t frames);
  // After Close: the SHA-256 of the data chunk's payload, hashed while it was written (what
  // take.json keeps for a WAV, WavDataSha256); nullopt when Write (int32) was used or the
  // close failed.
  std::optional<std::string> data_sha256() const { return data_sha256_; }
  // Rewrites the RIFF and data sizes so a crash loses only what came after.
  absl::Status RefreshHeader();
  absl::Status Close();
  int64_t frames_written() const { return frames_; }

  // libsndfile virtual I/O callbacks reach these.
  // libsndfile writes in pieces of 8 KiB; they are gathered here and reach the file as one write
  // per Write() (or per MiB), so a disk whose every write is slow costs time, not samples.
  struct Io {
    std::unique_ptr<WritableFile> file;
    int64_t pos = 0;
    absl::Status error;
    std::string pending;     // bytes written at `pending_at`, not yet in the file
    int64_t pending_at = 0;
    // Writes `pending` to the file; false (and `error` set) when that failed.
    bool FlushPending();
    int64_t length() const;  // the file's size with what is pending
  };

 private:
  BwfWriter() = default;
  std::unique_ptr<Io> io_;
  SNDFILE* sf_ = nullptr;
  std::string ixml_;
  int channels_ = 1;
  size_t frame_bytes_ = 3;
  int64_t frames_ = 0;
  Sha256 data_hash_;
  bool hashing_ = true;  // every sample so far went through WriteRaw
  std::optional<std::string> data_sha256_;
};

struct WavSummary {
  int64_t frames = 0;
  int bits = 0;            // 16, 24 or 32
  bool float_samples = false;
  int sample_rate = 0;
  int channels = 0;
  bool has_bext = false;
  int64_t time_reference = 0;
  std::string ixml;
};

// Reads the header and metadata of a WAV/BWF (libsndfile).
absl::StatusOr<WavSummary> ReadWavSummary(const std::string& path);
// Reads all samples as full-scale int32, interleaved.
absl::StatusOr<std::vector<int32_t>> ReadWavSamples(const std::string& path, WavSummary* summary);
// Rewrites the RIFF and `data` sizes of a WAV whose writer died from the bytes actually on disk
// (rounded down to whole frames). Returns the frame count it found.
absl::StatusOr<int64_t> RepairWavHeader(const std::string& path);
// Where a WAV's data chunk's payload lies, from its chunks (clamped to the file's length).
struct WavData {
  int64_t offset = 0;  // bytes from the start of the file
  int64_t bytes = 0;
};
absl::StatusOr<WavData> FindWavData(const std::string& path);
// The SHA-256 of that payload, read in blocks: the samples as stored, without the header (whose
// sizes a writer rewrites at close). Lowercase hex.
absl::StatusOr<std::string> WavDataSha256(const std::string& path);

// Writes a plain 24-bit mono/multichannel WAV (for export/), through WritableFile.
absl::Status WriteWav(const std::string& path, int sample_rate, int channels,
                      const std::vector<int32_t>& samples, std::shared_ptr<WriteBudget> budget);

// A WAV/BWF read a block at a time, as full-scale int32 (the values ReadWavSamples gives), so a
// take of any length is read in constant memory. Not thread-safe.
class WavReader {
 public:
  static absl::StatusOr<std::unique_ptr<WavReader>> Open(const std::string& path);
  ~WavReader();
  WavReader(const WavReader&) = delete;
  WavReader& operator=(const WavReader&) = delete;

  int64_t frames() const { return frames_; }
  int channels() const { return channels_; }
  // Up to `frames` interleaved frames into `out`; how many there were (0 at the end).
  absl::StatusOr<int64_t> Read(int32_t* out, int64_t frames);

 private:
  WavReader() = default;
  std::string path_;
  SNDFILE* sf_ = nullptr;
  int64_t frames_ = 0;
  int channels_ = 0;
  std::vector<double> block_;
};

// A plain 24-bit WAV written a block at a time (WriteWav's file), through WritableFile; the
// header's sizes are set at Close. Not thread-safe.
class WavWriter {
 public:
  static absl::StatusOr<std::unique_ptr<WavWriter>> Create(const std::string& path, int sample_rate, int channels,
                                                          std::shared_ptr<WriteBudget> budget);
  ~WavWriter();
  WavWriter(const WavWriter&) = delete;
  WavWriter& operator=(const WavWriter&) = delete;

  absl::Status Write(const int32_t* samples, int64_t frames);
  absl::Status Close();  // sizes, then fdatasync

 private:
  WavWriter() = default;
  std::unique_ptr<BwfWriter::Io> io_;
  SNDFILE* sf_ = nullptr;
};

}  // namespace duet
