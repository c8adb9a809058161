#include "daemon/core/finalize.h"

#include <soxr.h>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/cut.h"
#include "daemon/core/interact_export.h"
#include "daemon/core/live_mic.h"
#include "daemon/core/take.h"
#include "duet/base/checksum.h"
#include "duet/base/status_macros.h"

namespace duet {

absl::Status FinalizeBundle(const FinalizeParams& p, TakeManifest* m) {
  DUET_RETURN_IF_ERROR(WriteAudioExports(p, m));
  DUET_RETURN_IF_ERROR(WriteInteractExport(p.dir, m, p.budget, p.skeletons));
  for (StreamRecord& r : m->streams) {
    std::optional<std::string> sha = p.written_digest ? p.written_digest(r.file) : std::nullopt;
    if (sha) {
      r.sha256 = *sha;
    } else {
      DUET_ASSIGN_OR_RETURN(r.sha256, Sha256File(p.dir + "/" + r.file));
    }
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
    DUET_ASSIGN_OR_RETURN(auto samples, ReadWavSamples(p.dir + "/" + live->file, nullptr));
    std::string note;
    if (plan.size() > 1) {
      const StreamRecord* other = stream_of(plan[1].mic);
      DUET_ASSIGN_OR_RETURN(auto other_samples, ReadWavSamples(p.dir + "/" + other->file, nullptr));
      const std::vector<int32_t> live_samples = samples;
      for (size_t k = 1; k < plan.size(); ++k) {
        const std::vector<int32_t>& from = plan[k].mic == plan[0].mic ? live_samples : other_samples;
        const int64_t end = k + 1 < plan.size() ? plan[k + 1].from_sample : static_cast<int64_t>(samples.size());
        for (int64_t i = plan[k].from_sample; i < end && i < static_cast<int64_t>(samples.size()) &&
                                              i < static_cast<int64_t>(from.size());
             ++i) {
          samples[static_cast<size_t>(i)] = from[static_cast<size_t>(i)];
        }
      }
      for (const LiveMicRecord& sw : m->live_mic) {
        if (sw.actor == actor) absl::StrAppend(&note, note.empty() ? "follows the live mic: " : ", ", sw.mic, " from ", sw.timecode);
      }
    }
    DUET_ASSIGN_OR_RETURN(auto conformed, ConformAudio(samples, n));
    ExportRecord e;
    e.file = "export/" + actor + ".wav";
    e.actor = actor;
    e.note = note;
    e.source = live->name;
    e.count = n;
    e.sample_rate = p.export_sample_rate;
    DUET_RETURN_IF_ERROR(WriteWav(p.dir + "/" + e.file, e.sample_rate, 1, conformed,
                                  p.budget));
    DUET_ASSIGN_OR_RETURN(e.sha256, Sha256File(p.dir + "/" + e.file));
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
    if (auto sha = Sha256File(path); sha.ok()) r.sha256 = *sha;
  }
}

absl::StatusOr<std::vector<int32_t>> ConformAudio(const std::vector<int32_t>& in, int64_t out_count) {
  std::vector<int32_t> out(static_cast<size_t>(out_count) + 64, 0);
  if (in.empty()) {
    out.resize(static_cast<size_t>(out_count));
    return out;
  }
  const soxr_io_spec_t io = soxr_io_spec(SOXR_INT32_I, SOXR_INT32_I);
  const soxr_quality_spec_t q = soxr_quality_spec(SOXR_VHQ, 0);
  size_t idone = 0, odone = 0;
  // The take's device samples span exactly the take's house duration: resample by the ratio of
  // the counts so the first and last samples land on the first and last export samples.
  const soxr_error_t err = soxr_oneshot(static_cast<double>(in.size()), static_cast<double>(out_count),
                                        1, in.data(), in.size(), &idone, out.data(), out.size(),
                                        &odone, &io, &q, nullptr);
  if (err != nullptr) return absl::InternalError(absl::StrCat("soxr: ", err));
  out.resize(static_cast<size_t>(out_count));  // pads with silence or trims soxr's rounding
  return out;
}

}  // namespace duet
