#include "daemon/core/verify.h"

#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "duet/time/cut.h"
#include "daemon/core/manifest.h"
#include "daemon/core/paths.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "duet/base/timecode.h"
#include "duet/v1/face.pb.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawImage.pb.h"
#include "duet/motion/bvh.h"
#include "nlohmann/json.hpp"

namespace duet {
namespace {

struct Timing {
  int64_t house_frame = 0;
  int64_t stream_frame = 0;
};

template <typename M>
bool Decode(std::string_view data, Timing* t) {
  M m;
  if (!m.ParseFromArray(data.data(), static_cast<int>(data.size()))) return false;
  *t = {m.house_frame(), m.stream_frame()};
  return true;
}

bool DecodeTiming(const std::string& schema, std::string_view data, Timing* t) {
  if (schema == "foxglove.CompressedImage") return Decode<foxglove::CompressedImage>(data, t);
  if (schema == "foxglove.RawImage") return Decode<foxglove::RawImage>(data, t);
  if (schema == "foxglove.FrameTransforms") return Decode<foxglove::FrameTransforms>(data, t);
  if (schema == "duet.v1.FaceWeights") return Decode<duet::v1::FaceWeights>(data, t);
  return false;
}

// preview/ against its files.json: every file listed is there whole, nothing else is.
void VerifyPreview(const std::string& dir, VerifyReport* rep) {
  namespace fs = std::filesystem;
  const fs::path preview = fs::path(dir) / "preview";
  std::error_code ec;
  if (!fs::is_directory(fs::symlink_status(preview, ec))) return;
  auto text = ReadFileToString((preview / kPreviewDigestsFile).string());
  if (!text.ok()) {
    rep->checked.push_back(absl::StrCat("preview/: no ", kPreviewDigestsFile, " (written by an older duetd), not checked"));
    return;
  }
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.contains("files") || !j.at("files").is_array()) {
    rep->problems.push_back(absl::StrCat("preview/", kPreviewDigestsFile, ": not a file list"));
    return;
  }
  std::set<std::string> listed = {std::string(kPreviewDigestsFile)};
  for (const nlohmann::json& f : j.at("files")) {
    if (!f.is_object() || !f.contains("file") || !f.at("file").is_string()) {
      rep->problems.push_back(absl::StrCat("preview/", kPreviewDigestsFile, ": an entry without a file name"));
      continue;
    }
    const std::string name = f.at("file").get<std::string>();
    listed.insert(name);
    auto file = BundleFile(preview.string(), name);
    if (!file.ok()) {
      rep->problems.push_back(absl::StrCat("preview/", name, ": ", file.status().message()));
      continue;
    }
    const int64_t bytes = f.value("bytes", int64_t{-1});
    const auto size = fs::file_size(*file, ec);
    auto sha = Sha256File(*file);
    if (ec || static_cast<int64_t>(size) != bytes || !sha.ok() || *sha != f.value("sha256", "")) {
      rep->problems.push_back(absl::StrCat("preview/", name, ": missing, not ", bytes, " bytes, or sha256 mismatch"));
      continue;
    }
    rep->checked.push_back(absl::StrCat("preview/", name, ": ", bytes, " bytes"));
  }
  for (const auto& e : fs::recursive_directory_iterator(preview, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string rel = fs::relative(e.path(), preview, ec).generic_string();
    if (!listed.count(rel)) rep->problems.push_back(absl::StrCat("preview/", rel, ": not in ", kPreviewDigestsFile));
  }
}

}  // namespace

absl::StatusOr<VerifyReport> VerifyBundle(const std::string& dir) {
  DUET_ASSIGN_OR_RETURN(TakeManifest m, ReadManifest(dir));
  VerifyReport rep;
  auto problem = [&](std::string p) { rep.problems.push_back(std::move(p)); };
  auto rate = FrameRate::Make(m.house_rate_num, m.house_rate_den, m.drop_frame);
  if (!rate.ok()) return rate.status();
  const bool exact = m.state == "complete";
  const bool aborted = m.state == "aborted";
  // Where it was aborted: the abort's own history entry, else whether it ever started.
  std::string aborted_while = m.start_frame < 0 ? "while armed" : "while recording";
  for (const CommandRecord& h : m.history) {
    if (h.command == "abort" && (h.detail == "while armed" || h.detail == "while recording")) aborted_while = h.detail;
  }
  if (aborted && aborted_while == "while armed") {
    rep.state = "aborted while armed: nothing was recorded";
    if (!m.streams.empty() || !m.exports.empty()) problem("aborted while armed, yet take.json lists files");
    rep.ok = rep.problems.empty();
    return rep;
  }
  rep.state = aborted ? "aborted while recording: what it kept is checked"
              : m.state == "failed" ? absl::StrCat("failed: ", m.failure, "; what it kept is checked")
                                    : m.state;
  if (m.state != "complete" && m.state != "recovered" && m.state != "failed" && m.state != "aborted") {
    problem(absl::StrCat("take is still ", m.state));
  }
  if (Timecode::OfFrameCount(m.start_frame, *rate).ToString() != m.start_timecode) {
    problem("start_timecode does not match start_frame");
  }
  for (const StreamRecord& s : m.streams) {
    auto file = BundleFile(dir, s.file);
    if (!file.ok()) {
      problem(absl::StrCat(s.name, ": ", file.status().message()));
      continue;
    }
    const std::string& path = *file;
    if (s.sha256.empty() && (aborted || m.state == "failed")) {
      // Takes aborted before their checksums were kept (duet before 2026-12-23): the file's
      // structure is still checked below.
      rep.checked.push_back(absl::StrCat(s.file, ": no checksum in take.json (kept by an older duetd)"));
    } else if (auto sha = BundleFileSha256(path, m.schema_version); !sha.ok() || *sha != s.sha256) {
      problem(absl::StrCat(s.name, ": sha256 mismatch"));
    }
    const int64_t gap_total = [&] {
      int64_t g = 0;
      for (const GapRecord& gr : s.gaps) g += gr.count;
      return g;
    }();
    if (s.kind == "audio") {
      auto w = ReadWavSummary(path);
      if (!w.ok()) {
        problem(absl::StrCat(s.name, ": ", w.status().message()));
        continue;
      }
      if (w->frames != s.count) problem(absl::StrCat(s.name, ": ", w->frames, " samples, manifest says ", s.count));
      // The header's other fields (its digest covers the samples alone).
      if (absl::StrCat(w->sample_rate) != s.rate) problem(absl::StrCat(s.name, ": ", w->sample_rate, " Hz, manifest says ", s.rate));
      if (auto f = ParseStreamSampleFormat(s.sample_format);
          f.ok() && (w->bits != BwfSampleBits(*f) || w->float_samples != (*f == SampleFormat::kFloatLe))) {
        problem(absl::StrCat(s.name, ": the file's samples are not ", s.sample_format));
      }
      if (!w->has_bext || w->time_reference != s.time_reference) problem(absl::StrCat(s.name, ": bext TimeReference differs"));
      if (s.time_reference != Timecode::OfFrameCount(m.start_frame, *rate).SamplesSinceMidnight(w->sample_rate)) {
        problem(absl::StrCat(s.name, ": TimeReference is not the start timecode"));
      }
      if (exact && s.expected_count > 0) {
        // A drifting device gives a few samples more or fewer: within 200 ppm of nominal.
        const double ppm = (static_cast<double>(s.count) / static_cast<double>(s.expected_count) - 1) * 1e6;
        if (std::abs(ppm) > 200) problem(absl::StrCat(s.name, ": ", s.count, " samples is ", ppm, " ppm off nominal"));
      }
      rep.checked.push_back(absl::StrCat(s.file, ": ", w->frames, " samples at ", w->sample_rate,
                                         " Hz, TimeReference ", w->time_reference));
      continue;
    }
    auto map = MappedFile::Open(path);
    if (!map.ok()) {
      problem(absl::StrCat(s.name, ": ", map.status().message()));
      continue;
    }
    auto scan = mcap::Scan(map->view());
    if (!scan.ok()) {
      problem(absl::StrCat(s.name, ": ", scan.status().message()));
      continue;
    }
    // A failed take may end in a file that is readable linearly but not closed. A file that ends
    // in the closing magic yet reads short is damaged (a chunk failing its CRC), not unclosed.
    const std::string_view bytes = map->view();
    constexpr std::string_view kMagic("\x89MCAP0\r\n", 8);
    const bool closed_magic = bytes.size() >= kMagic.size() && bytes.substr(bytes.size() - kMagic.size()) == kMagic;
    if (!scan->tail_problem.empty() && closed_magic) {
      problem(absl::StrCat(s.name, ": damaged: ", scan->tail_problem));
    } else if ((!scan->has_footer || !scan->summary_present) && m.state != "failed") {
      problem(absl::StrCat(s.name, ": MCAP is not closed (", scan->tail_problem, ")"));
    }
    if (scan->messages.size() != static_cast<size_t>(s.count)) {
      problem(absl::StrCat(s.name, ": ", scan->messages.size(), " messages, manifest says ", s.count));
    }
    if (exact && s.count + gap_total != s.expected_count) {
      problem(absl::StrCat(s.name, ": ", s.count, " frames + ", gap_total, " in gaps != ", s.expected_count));
    }
    int64_t prev = -1;
    bool order_ok = true, decode_ok = true;
    Timing first{};
    for (size_t i = 0; i < scan->messages.size(); ++i) {
      const mcap::Message& msg = scan->messages[i];
      auto ch = scan->channels.find(msg.channel_id);
      if (ch == scan->channels.end()) { decode_ok = false; break; }
      Timing t;
      if (!DecodeTiming(scan->schemas[ch->second.schema_id].name, msg.data, &t)) { decode_ok = false; break; }
      if (i == 0) first = t;
      if (t.stream_frame <= prev) order_ok = false;
      prev = t.stream_frame;
    }
    if (!decode_ok) problem(absl::StrCat(s.name, ": a message does not decode"));
    if (!order_ok) problem(absl::StrCat(s.name, ": stream frames not strictly increasing"));
    if (!scan->messages.empty()) {
      if (first.stream_frame != s.first_frame) problem(absl::StrCat(s.name, ": first frame ", first.stream_frame, " != manifest ", s.first_frame));
      if (exact && s.gaps.empty() && first.house_frame != m.start_frame) {
        problem(absl::StrCat(s.name, ": first frame is at house frame ", first.house_frame, ", take starts at ", m.start_frame));
      }
    }
    rep.checked.push_back(absl::StrCat(s.file, ": ", scan->messages.size(), " frames in ",
                                       scan->chunk_count, " chunks, first at ", s.first_frame_timecode));
  }
  for (const PhoneRecord& p : m.phones) {
    for (const PhoneFileRecord& f : p.files) {
      auto file = BundleFile(dir, f.file);
      if (!file.ok()) {
        problem(absl::StrCat(p.actor, "'s phone: ", file.status().message()));
        continue;
      }
      const std::string& path = *file;
      std::error_code ec;
      const auto size = std::filesystem::file_size(path, ec);
      if (ec || static_cast<int64_t>(size) != f.bytes) {
        problem(absl::StrCat(f.file, ": missing or not ", f.bytes, " bytes"));
        continue;
      }
      if (auto sha = Sha256File(path); !sha.ok() || *sha != f.sha256) {
        problem(absl::StrCat(f.file, ": sha256 mismatch"));
        continue;
      }
      rep.checked.push_back(absl::StrCat(f.file, ": ", f.bytes, " bytes from ", p.actor, "'s phone"));
    }
  }
  for (const DeviceLogRecord& d : m.device_logs) {
    if (d.file.empty()) continue;  // a device whose records were all dropped: no file
    auto file = BundleFile(dir, d.file);
    if (!file.ok() || !d.file.starts_with("devicelog/")) {
      problem(absl::StrCat(d.file, ": ", file.ok() ? "not a device log inside the bundle" : file.status().message()));
      continue;
    }
    const std::string& path = *file;
    if (auto sha = Sha256File(path); !sha.ok() || *sha != d.sha256) {
      problem(absl::StrCat(d.file, ": missing or sha256 mismatch"));
      continue;
    }
    auto map = MappedFile::Open(path);
    if (!map.ok()) {
      problem(absl::StrCat(d.file, ": ", map.status().message()));
      continue;
    }
    auto scan = mcap::Scan(map->view());  // every chunk's CRC, decompressed
    if (!scan.ok() || !scan->has_footer || !scan->tail_problem.empty()) {
      problem(absl::StrCat(d.file, ": ", scan.ok() ? scan->tail_problem : std::string(scan.status().message())));
      continue;
    }
    if (static_cast<int64_t>(scan->messages.size()) != d.messages) {
      problem(absl::StrCat(d.file, ": ", scan->messages.size(), " records, take.json says ", d.messages));
      continue;
    }
    rep.checked.push_back(absl::StrCat(d.file, ": ", d.messages, " records of ", d.device_id));
  }
  const int64_t take_frames = m.stop_frame - m.start_frame;
  int audio_exports = 0;
  for (const ExportRecord& e : m.exports) {
    auto file = BundleFile(dir, e.file);
    if (!file.ok()) {
      problem(absl::StrCat("export ", file.status().message()));
      continue;
    }
    const std::string& path = *file;
    if (auto sha = BundleFileSha256(path, m.schema_version); !sha.ok() || *sha != e.sha256) {
      problem(absl::StrCat(e.file, ": missing or sha256 mismatch"));
      continue;
    }
    if (e.kind == "audio") {
      ++audio_exports;
      auto w = ReadWavSummary(path);
      if (!w.ok()) {
        problem(absl::StrCat(e.file, ": ", w.status().message()));
        continue;
      }
      const int64_t want = ExpectedSamples(m.start_frame, m.stop_frame, e.sample_rate, *rate);
      if (w->frames != want || e.count != want) problem(absl::StrCat(e.file, ": ", w->frames, " samples, take is ", want));
      rep.checked.push_back(absl::StrCat(e.file, ": ", w->frames, " samples (conformed)"));
    } else if (e.kind == "bvh") {
      auto bvh = motion::ReadBvhFile(path);
      if (!bvh.ok()) {
        problem(absl::StrCat(e.file, ": ", bvh.status().message()));
        continue;
      }
      if (static_cast<int64_t>(bvh->frames.size()) != take_frames) {
        problem(absl::StrCat(e.file, ": ", bvh->frames.size(), " frames, take is ", take_frames));
      }
      rep.checked.push_back(absl::StrCat(e.file, ": ", bvh->frames.size(), " frames, ",
                                         bvh->skeleton.joints.size(), " joints"));
    } else if (e.kind == "actions" || e.kind == "face") {
      auto text = ReadFileToString(path);
      const int64_t lines = text.ok() ? std::count(text->begin(), text->end(), '\n') : 0;
      if (lines != take_frames + 1) problem(absl::StrCat(e.file, ": ", lines - 1, " rows, take is ", take_frames));
      rep.checked.push_back(absl::StrCat(e.file, ": ", lines - 1, " frames of ", e.kind == "face" ? "face weights" : "action labels"));
    } else {
      rep.checked.push_back(absl::StrCat(e.file, ": present"));
    }
  }
  if (exact && audio_exports != static_cast<int>(m.actors.size())) problem("export/ lacks a WAV per actor");
  VerifyPreview(dir, &rep);
  rep.ok = rep.problems.empty();
  return rep;
}

}  // namespace duet
