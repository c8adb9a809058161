#include "generator/data/conversation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "generator/features/audio_io.h"
#include "duet/motion/bvh.h"

namespace duet::gen {

namespace fs = std::filesystem;

absl::StatusOr<std::vector<SpeakerTurn>> ReadRttm(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  std::vector<SpeakerTurn> turns;
  int line_no = 0;
  const std::vector<std::string> lines = absl::StrSplit(text, '\n');
  for (const std::string& line : lines) {
    ++line_no;
    std::istringstream in(line);
    std::string type, file, channel, na1, na2, who;
    if (!(in >> type) || type != "SPEAKER") continue;
    SpeakerTurn t;
    if (!(in >> file >> channel >> t.start >> t.duration >> na1 >> na2 >> who) || !(t.start >= 0) || !(t.duration >= 0)) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": not SPEAKER file channel start duration <NA> <NA> who"));
    }
    t.speaker = who;
    turns.push_back(std::move(t));
  }
  if (turns.empty()) return absl::NotFoundError(absl::StrCat(path, ": no SPEAKER lines"));
  return turns;
}

std::vector<std::string> Speakers(const std::vector<SpeakerTurn>& turns) {
  std::vector<SpeakerTurn> by_time = turns;
  std::stable_sort(by_time.begin(), by_time.end(), [](const SpeakerTurn& a, const SpeakerTurn& b) { return a.start < b.start; });
  std::vector<std::string> out;
  for (const SpeakerTurn& t : by_time) {
    if (std::find(out.begin(), out.end(), t.speaker) == out.end()) out.push_back(t.speaker);
  }
  return out;
}

std::vector<std::vector<float>> SplitBySpeaker(const std::vector<float>& mono, int rate, const std::vector<SpeakerTurn>& turns,
                                               const std::vector<std::string>& speakers, double seconds) {
  const size_t len = mono.size();
  const size_t n = seconds > 0 ? static_cast<size_t>(std::llround(seconds * rate)) : len;
  std::vector<std::vector<float>> out(speakers.size(), std::vector<float>(n, 0.0f));
  if (len == 0) return out;
  for (const SpeakerTurn& t : turns) {
    const auto who = static_cast<size_t>(std::find(speakers.begin(), speakers.end(), t.speaker) - speakers.begin());
    if (who >= speakers.size()) continue;
    const auto s0 = static_cast<size_t>(std::llround(t.start * rate));
    const auto s1 = std::min(len, static_cast<size_t>(std::llround((t.start + t.duration) * rate)));
    for (size_t rep = 0; rep * len < n; ++rep) {
      for (size_t i = s0; i < s1 && rep * len + i < n; ++i) out[who][rep * len + i] = mono[i];
    }
  }
  return out;
}

absl::StatusOr<ClipPairReport> MakeClipPairs(const ClipPairOptions& o) {
  std::vector<fs::path> clips;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(o.mocap, ec)) {
    if (e.path().extension() == ".bvh") clips.push_back(e.path());
  }
  if (ec) return absl::NotFoundError(absl::StrCat(o.mocap, ": ", ec.message()));
  std::sort(clips.begin(), clips.end());
  if (clips.size() < 2) return absl::InvalidArgumentError(absl::StrCat(o.mocap, ": ", clips.size(), " .bvh clips, pairs need two"));
  DUET_ASSIGN_OR_RETURN(features::Audio audio, features::ReadAudio(o.audio));
  DUET_ASSIGN_OR_RETURN(std::vector<float> mono, features::Mixdown(audio));
  DUET_ASSIGN_OR_RETURN(std::vector<SpeakerTurn> turns, ReadRttm(o.rttm));
  std::vector<std::string> speakers = Speakers(turns);
  if (speakers.size() < 2) return absl::InvalidArgumentError(absl::StrCat(o.rttm, ": one speaker, pairs need two"));
  speakers.resize(2);
  for (const std::string& s : speakers) {
    if (s.find('_') != std::string::npos || s.find('/') != std::string::npos) {
      return absl::InvalidArgumentError(absl::StrCat(o.rttm, ": speaker \"", s, "\" cannot name an actor in <date>_<actor>_<scenario>"));
    }
  }
  std::vector<double> seconds;
  std::vector<std::string> texts;
  for (const fs::path& c : clips) {
    DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(c.string()));
    DUET_ASSIGN_OR_RETURN(motion::Bvh bvh, motion::ParseBvh(text));
    seconds.push_back(static_cast<double>(bvh.frames.size()) * bvh.frame_time);
    texts.push_back(std::move(text));
  }
  const double total = static_cast<double>(mono.size()) / audio.sample_rate;
  fs::create_directories(fs::path(o.out) / "bvhs", ec);
  fs::create_directories(fs::path(o.out) / "wav", ec);
  if (ec) return absl::InternalError(absl::StrCat(o.out, ": ", ec.message()));
  ClipPairReport report;
  for (size_t k = 0; k < clips.size(); ++k) {
    const std::array<size_t, 2> clip = {k, (k + 1) % clips.size()};
    const double dur = std::min(seconds[clip[0]], seconds[clip[1]]);
    const double start = std::fmod(7.5 * static_cast<double>(k), std::max(1e-9, total));
    // The conversation from `start` on (wrapping), split into the two voices.
    std::vector<float> window;
    const auto first = static_cast<size_t>(std::llround(start * audio.sample_rate));
    const auto n = static_cast<size_t>(std::llround(dur * audio.sample_rate));
    std::vector<SpeakerTurn> shifted;
    for (size_t i = 0; i < n; ++i) window.push_back(mono[(first + i) % mono.size()]);
    for (double wrap : {0.0, total}) {
      for (const SpeakerTurn& t : turns) shifted.push_back({t.start - start + wrap, t.duration, t.speaker});
    }
    for (SpeakerTurn& t : shifted) {  // clip to the window
      const double end = t.start + t.duration;
      t.start = std::max(0.0, t.start);
      t.duration = std::max(0.0, end - t.start);
    }
    const auto voices = SplitBySpeaker(window, audio.sample_rate, shifted, speakers);
    const std::string scenario = absl::StrFormat("pair%02d", k + 1);
    std::string line;
    for (size_t a = 0; a < 2; ++a) {
      const std::string stem = absl::StrCat("real_", speakers[a], "_", scenario);
      DUET_RETURN_IF_ERROR(WriteFileAtomically((fs::path(o.out) / "bvhs" / (stem + ".bvh")).string(), texts[clip[a]]));
      DUET_RETURN_IF_ERROR(features::WriteMonoWav((fs::path(o.out) / "wav" / (stem + ".wav")).string(), audio.sample_rate, voices[a]));
      absl::StrAppend(&line, a ? " + " : "", stem, " (", clips[clip[a]].filename().string(), ")");
    }
    report.takes.push_back(absl::StrFormat("%s: %.2f s, audio from %.1f s", line, dur, start));
  }
  return report;
}

}  // namespace duet::gen
