#pragma once
// A take bundle's last step, beside the manifest (manifest.h), its check (verify.h) and its
// recovery (recovery.h): once every writer has closed its files, the exports are made (each
// actor's conformed live-mic WAV, the InterAct BVH/face files) and every file's SHA-256 goes
// into the manifest. Also what an aborted or failed take's files hold, read from the disk.

#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/manifest.h"
#include "duet/base/file.h"
#include "duet/base/timecode.h"
#include "duet/motion/bvh.h"

namespace duet {

struct FinalizeParams {
  std::string dir;  // the take's folder
  FrameRate house;
  int export_sample_rate = 48000;
  std::shared_ptr<WriteBudget> budget;
  std::map<std::string, motion::Skeleton> skeletons;  // per actor for export/; absent: the studio skeleton
  // A stream file's SHA-256 as its sink hashed it while writing; nullopt: read the file back.
  std::function<std::optional<std::string>(const std::string& rel_file)> written_digest;
};

// Writes the exports into `m` (as ExportRecords) and the folder, then fills every stream's
// sha256, and marks `m` complete. The manifest itself is written by the caller.
absl::Status FinalizeBundle(const FinalizeParams& p, TakeManifest* m);

// Per actor: the live microphone stretch by stretch as the selector chose it while recording
// (LiveMicPlan), resampled to `export_sample_rate` over exactly the take's house duration, as
// export/<actor>.wav.
absl::Status WriteAudioExports(const FinalizeParams& p, TakeManifest* m);

// The streams' counts and checksums as the files on disk now hold them (after a salvage or an
// abort closed them).
void ListWhatIsOnDisk(const std::string& dir, TakeManifest* m);

// Resamples `in_count` mono full-scale int32 samples, pushed in blocks of any size, to exactly
// `out_count` with libsoxr (very high quality): the first and last samples land on the first and
// last output samples. The output does not depend on how the input is cut into blocks.
// Not thread-safe.
class AudioConformer {
 public:
  static absl::StatusOr<std::unique_ptr<AudioConformer>> Create(int64_t in_count, int64_t out_count);
  ~AudioConformer();
  AudioConformer(const AudioConformer&) = delete;
  AudioConformer& operator=(const AudioConformer&) = delete;

  // Appends to `out` what the samples so far give (never past out_count in all).
  absl::Status Push(const int32_t* in, size_t n, std::vector<int32_t>* out);
  // The rest: the resampler flushed, then silence up to out_count.
  absl::Status Finish(std::vector<int32_t>* out);

 private:
  AudioConformer() = default;
  absl::Status Drain(bool flush, const int32_t* in, size_t n, std::vector<int32_t>* out);
  void* soxr_ = nullptr;  // soxr_t
  int64_t out_count_ = 0;
  int64_t given_ = 0;     // output samples handed out so far
  std::vector<int32_t> buffer_;
};

// `in` whole through AudioConformer.
absl::StatusOr<std::vector<int32_t>> ConformAudio(const std::vector<int32_t>& in, int64_t out_count);

}  // namespace duet
