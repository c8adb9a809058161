#include "daemon/core/finalize.h"

#include <soxr.h>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "duet/time/cut.h"
#include "daemon/core/interact_export.h"
#include "daemon/core/live_mic.h"
#include "daemon/core/take.h"
#include "duet/base/checksum.h"
#include "duet/base/status_macros.h"

namespace duet {

namespace {

constexpr int64_t kExportBlock = 1 << 16;  // frames read, spliced and resampled at a time

// export/<actor>.wav, a block at a time: the live mic's samples, each later stretch of `plan`
// from the mic it names (`other` when that is not the first stretch's), conformed to `n`.
absl::Status WriteExport(const FinalizeParams& p, const StreamRecord* live, const StreamRecord* other,
                         const std::vector<MicStretch>& plan, int64_t n, const std::string& path) {
  DUET_ASSIGN_OR_RETURN(auto live_in, WavReader::Open(p.dir + "/" + live->file));
  std::unique_ptr<WavReader> other_in;
  if (other != nullptr) {
    DUET_ASSIGN_OR_RETURN(other_in, WavReader::Open(p.dir + "/" + other->file));
  }
  DUET_ASSIGN_OR_RETURN(auto conformer, AudioConformer::Create(live_in->frames(), n));
  DUET_ASSIGN_OR_RETURN(auto out, WavWriter::Create(path, p.export_sample_rate, 1, p.budget));
  std::vector<int32_t> block(kExportBlock), spare(kExportBlock), conformed;
  size_t stretch = 0;
  for (int64_t at = 0;;) {
    DUET_ASSIGN_OR_RETURN(const int64_t got, live_in->Read(block.data(), kExportBlock));
    if (got == 0) break;
    int64_t spare_got = 0;
    if (other_in != nullptr) {
      DUET_ASSIGN_OR_RETURN(spare_got, other_in->Read(spare.data(), kExportBlock));
    }
    for (int64_t i = 0; i < got; ++i) {
      while (stretch + 1 < plan.size() && plan[stretch + 1].from_sample <= at + i) ++stretch;
      // The other mic where the stretch is its, as far as its file goes.
      if (stretch > 0 && plan[stretch].mic != plan[0].mic && i < spare_got) block[static_cast<size_t>(i)] = spare[static_cast<size_t>(i)];
    }
    at += got;
    conformed.clear();
    DUET_RETURN_IF_ERROR(conformer->Push(block.data(), static_cast<size_t>(got), &conformed));
    DUET_RETURN_IF_ERROR(out->Write(conformed.data(), static_cast<int64_t>(conformed.size())));
  }
  conformed.clear();
  DUET_RETURN_IF_ERROR(conformer->Finish(&conformed));
  DUET_RETURN_IF_ERROR(out->Write(conformed.data(), static_cast<int64_t>(conformed.size())));
  return out->Close();
}

}  // namespace

absl::Status FinalizeBundle(const FinalizeParams& p, TakeManifest* m) {
  DUET_RETURN_IF_ERROR(WriteAudioExports(p, m));
  DUET_RETURN_IF_ERROR(WriteInteractExport(p.dir, m, p.budget, p.skeletons));
  for (StreamRecord& r : m->streams) {
    std::optional<std::string> sha = p.written_digest ? p.written_digest(r.file) : std::nullopt;
    if (sha) {
      r.sha256 = *sha;
    } else {
      DUET_ASSIGN_OR_RETURN(r.sha256, BundleFileSha256(p.dir + "/" + r.file));
    }
    if (r.kind == "audio") r.data_offset = WavDataOffset(p.dir + "/" + r.file);
  }
  m->state = TakeStateName(TakeState::kComplete);
  return absl::OkStatus();
}

absl::Status WriteAudioExports(const FinalizeParams& p, TakeManifest* m) {
  const int64_t n = ExpectedSamples(m->start_frame, m->stop_frame, p.export_sample_rate, p.house);
  for (const std::string& actor : m->actors) {
    // The live microphone as the selector chose it while recording (LiveMicPlan): the one the
    // console showed as LIVE, stretch by stretch.
    const StreamRecord* main = nullptr;
    const StreamRecord* backup = nullptr;
    for (const StreamRecord& r : m->streams) {
      if (r.actor != actor || r.kind != "audio") continue;
      if (r.name.ends_with("/main")) main = &r;
      if (r.name.ends_with("/backup")) backup = &r;
    }
    std::vector<LiveMicSwitch> switches;
    for (const LiveMicRecord& sw : m->live_mic) {
      if (sw.actor == actor) switches.push_back({sw.at_sample, sw.mic, sw.reason});
    }
    const std::vector<MicStretch> plan = LiveMicPlan(main != nullptr, backup != nullptr, switches);
    if (plan.empty()) continue;
    const auto stream_of = [&](const std::string& mic) { return mic == "main" ? main : backup; };
    const StreamRecord* live = stream_of(plan[0].mic);
    const StreamRecord* other = plan.size() > 1 ? stream_of(plan[1].mic) : nullptr;
    std::string note;
    for (const LiveMicRecord& sw : m->live_mic) {
      if (plan.size() > 1 && sw.actor == actor) {
        absl::StrAppend(&note, note.empty() ? "follows the live mic: " : ", ", sw.mic, " from ", sw.timecode);
      }
    }
    DUET_RETURN_IF_ERROR(WriteExport(p, live, other, plan, n, p.dir + "/export/" + actor + ".wav"));
    ExportRecord e;
    e.file = "export/" + actor + ".wav";
    e.actor = actor;
    e.note = note;
    e.source = live->name;
    e.count = n;
    e.sample_rate = p.export_sample_rate;
    DUET_ASSIGN_OR_RETURN(e.sha256, BundleFileSha256(p.dir + "/" + e.file));
    e.data_offset = WavDataOffset(p.dir + "/" + e.file);
    m->exports.push_back(std::move(e));
  }
  return absl::OkStatus();
}

void ListWhatIsOnDisk(const std::string& dir, TakeManifest* m) {
  for (StreamRecord& r : m->streams) {
    const std::string path = dir + "/" + r.file;
    if (r.kind == "audio") {
      if (auto w = ReadWavSummary(path); w.ok()) r.count = w->frames;
    } else if (auto map = MappedFile::Open(path); map.ok()) {
      if (auto scan = mcap::Scan(map->view()); scan.ok()) r.count = static_cast<int64_t>(scan->messages.size());
    }
    if (auto sha = BundleFileSha256(path); sha.ok()) r.sha256 = *sha;
    if (r.kind == "audio") r.data_offset = WavDataOffset(path);
  }
}

absl::StatusOr<std::unique_ptr<AudioConformer>> AudioConformer::Create(int64_t in_count, int64_t out_count) {
  std::unique_ptr<AudioConformer> c(new AudioConformer);
  c->out_count_ = out_count;
  if (in_count <= 0) return c;  // silence
  const soxr_io_spec_t io = soxr_io_spec(SOXR_INT32_I, SOXR_INT32_I);
  const soxr_quality_spec_t q = soxr_quality_spec(SOXR_VHQ, 0);
  soxr_error_t err = nullptr;
  // The ratio of the counts: the take's device samples span exactly its house duration.
  c->soxr_ = soxr_create(static_cast<double>(in_count), static_cast<double>(out_count), 1, &err, &io, &q, nullptr);
  if (err != nullptr) return absl::InternalError(absl::StrCat("soxr: ", err));
  return c;
}

AudioConformer::~AudioConformer() {
  if (soxr_ != nullptr) soxr_delete(static_cast<soxr_t>(soxr_));
}

absl::Status AudioConformer::Drain(bool flush, const int32_t* in, size_t n, std::vector<int32_t>* out) {
  if (soxr_ == nullptr) return absl::OkStatus();
  buffer_.resize(std::max<size_t>(n + n / 2, 4096) + 64);
  for (;;) {
    size_t idone = 0, odone = 0;
    const soxr_error_t err = soxr_process(static_cast<soxr_t>(soxr_), flush ? nullptr : in, flush ? 0 : n, &idone,
                                          buffer_.data(), buffer_.size(), &odone);
    if (err != nullptr) return absl::InternalError(absl::StrCat("soxr: ", err));
    const int64_t keep = std::min<int64_t>(static_cast<int64_t>(odone), out_count_ - given_);
    if (keep > 0) out->insert(out->end(), buffer_.begin(), buffer_.begin() + keep);
    given_ += std::max<int64_t>(keep, 0);
    if (!flush) {
      in += idone;
      n -= idone;
      if (n == 0 && odone < buffer_.size()) return absl::OkStatus();
    } else if (odone == 0) {
      return absl::OkStatus();
    }
  }
}

absl::Status AudioConformer::Push(const int32_t* in, size_t n, std::vector<int32_t>* out) {
  return Drain(false, in, n, out);
}

absl::Status AudioConformer::Finish(std::vector<int32_t>* out) {
  DUET_RETURN_IF_ERROR(Drain(true, nullptr, 0, out));
  if (given_ < out_count_) out->insert(out->end(), static_cast<size_t>(out_count_ - given_), 0);  // soxr's rounding
  given_ = out_count_;
  return absl::OkStatus();
}

absl::StatusOr<std::vector<int32_t>> ConformAudio(const std::vector<int32_t>& in, int64_t out_count) {
  DUET_ASSIGN_OR_RETURN(auto c, AudioConformer::Create(static_cast<int64_t>(in.size()), out_count));
  std::vector<int32_t> out;
  out.reserve(static_cast<size_t>(out_count));
  DUET_RETURN_IF_ERROR(c->Push(in.data(), in.size(), &out));
  DUET_RETURN_IF_ERROR(c->Finish(&out));
  return out;
}

}  // namespace duet
