#include "generator/data/dataset.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "duet/base/arkit.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "duet/base/timecode.h"
#include "generator/features/mel.h"
#include "duet/motion/studio_skeleton.h"
#include "nlohmann/json.hpp"

namespace duet::gen {
namespace {

// The model's frame rate: every input is brought to it.
constexpr double kModelFps = 30;

namespace fs = std::filesystem;
using motion::Vec3;
using motion::operator-;
using motion::operator*;

int HeadJoint(const motion::Skeleton& s) {
  for (size_t i = 0; i < s.joints.size(); ++i) {
    std::string n = s.joints[i].name;
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
    if (n.find("head") != std::string::npos && n.find("end") == std::string::npos) return static_cast<int>(i);
  }
  return 0;
}

// Mel frames matched to the motion's frame count: extra frames dropped, missing ones silent.
// Per-frame values at `from_fps` as `n` frames at the model's 30 fps, each the nearest.
template <typename T>
std::vector<T> NearestFrames(const std::vector<T>& v, double from_fps, int n) {
  if (v.empty()) return v;
  std::vector<T> out;
  out.reserve(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    const size_t i = static_cast<size_t>(std::llround(k * from_fps / kModelFps));
    out.push_back(v[std::min(i, v.size() - 1)]);
  }
  return out;
}

absl::StatusOr<std::vector<std::vector<float>>> MelFor(const std::string& wav, int frames) {
  DUET_ASSIGN_OR_RETURN(auto mel, features::LogMelFromWav(wav));
  const std::vector<float> silence(kMelBands, static_cast<float>(std::log(features::MelConfig{}.floor)));
  mel.resize(static_cast<size_t>(frames), silence);
  return mel;
}

// Fills what is derived from the motion (actions when absent, facing flags) and pads the rest.
absl::Status Complete(Example* e, const LoadOptions& options) {
  for (ActorTrack& a : e->actors) {
    if (static_cast<int>(a.bvh.size()) < e->frames) return absl::InvalidArgumentError(absl::StrCat(e->name, ": ", a.name, " motion is short"));
    a.bvh.resize(static_cast<size_t>(e->frames));
    if (a.action.empty()) {
      std::vector<Vec3> hips;
      for (const auto& f : a.bvh) hips.push_back(motion::PoseFromFrame(e->skeleton, f).translation[0]);
      a.action = motion::LabelActions(hips, 30);
    }
    a.action.resize(static_cast<size_t>(e->frames), motion::Action::kStand);
    if (a.text.empty()) a.text.assign(static_cast<size_t>(e->frames), std::vector<float>(static_cast<size_t>(options.text_dims), 0.0f));
    if (!a.face.empty()) {
      if (static_cast<int>(a.face.size()) < e->frames) a.face.resize(static_cast<size_t>(e->frames), a.face.back());
      a.face.resize(static_cast<size_t>(e->frames));
    } else if (options.require_face) {
      return absl::NotFoundError(absl::StrCat(e->name, ": ", a.name, " has no face weights"));
    }
  }
  for (size_t i = 0; i < 2; ++i) {
    const ActorTrack& me = e->actors[i];
    const int head = me.source ? me.source->model_joint(motion::JointRole::kHead) : -1;
    const motion::Vec3 forward = me.source ? me.source->head_forward() : motion::Vec3{0, 0, 1};
    e->actors[i].facing = FacingFlags(e->skeleton, me.bvh, e->actors[1 - i].bvh, head, forward);
  }
  return absl::OkStatus();
}

// The actor's motion on the model frame, checked against the example's skeleton (the first
// actor's): one model learns one skeleton's joints and channels.
absl::Status SetMotion(Example* e, size_t i, motion::Bvh bvh, std::shared_ptr<const motion::SkeletonConformer> source) {
  ActorTrack& a = e->actors[i];
  if (i == 0) {
    e->skeleton = bvh.skeleton;
  } else if (bvh.skeleton.channel_count != e->skeleton.channel_count || bvh.skeleton.joints.size() != e->skeleton.joints.size()) {
    return absl::InvalidArgumentError(absl::StrCat(e->name, ": ", a.name, "'s skeleton has ", bvh.skeleton.joints.size(), " joints and ",
                                                   bvh.skeleton.channel_count, " channels below the hips, ", e->actors[0].name, "'s ",
                                                   e->skeleton.joints.size(), " and ", e->skeleton.channel_count));
  }
  a.bvh = std::move(bvh.frames);
  a.source = std::move(source);
  return absl::OkStatus();
}

absl::StatusOr<std::vector<std::vector<float>>> ReadFaceFile(const std::string& path) {
  if (path.ends_with(".npy")) {
    DUET_ASSIGN_OR_RETURN(auto rows, ReadNpy(path));
    // InterAct's face_arkit arrays have 51 columns: the Live Link order without TongueOut.
    for (auto& r : rows) {
      if (r.size() == kFaceDims - 1) r.push_back(0.0f);
      if (r.size() != kFaceDims) return absl::InvalidArgumentError(absl::StrCat(path, ": ", r.size(), " columns, expected 51 or 52"));
    }
    return rows;
  }
  return ReadLiveLinkCsv(path);
}

// InterAct layout: bvhs/<date>_<actor>_<scenario>.bvh with wav/, face_arkit/, actions/ and
// text/ files of the same stem; the two actors of a take share date and scenario. A file named
// otherwise, and a take without exactly two actors, is skipped and reported.
absl::Status LoadInteractFolder(const fs::path& root, const LoadOptions& options, std::vector<Example>* out, LoadReport* report) {
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> takes;  // date_scenario -> (actor, stem)
  std::vector<fs::path> entries;
  for (const auto& entry : fs::directory_iterator(root / "bvhs")) entries.push_back(entry.path());
  std::sort(entries.begin(), entries.end());
  for (const fs::path& path : entries) {
    const std::string stem = path.stem().string();
    std::vector<std::string> parts = absl::StrSplit(stem, '_');
    if (path.extension() != ".bvh" || parts.size() != 3 || parts[0].empty() || parts[1].empty() || parts[2].empty()) {
      report->skipped.push_back(absl::StrCat(path.string(), ": not <date>_<actor>_<scenario>.bvh"));
      continue;
    }
    if (!fs::exists(root / "wav" / (stem + ".wav"))) {
      report->skipped.push_back(absl::StrCat(path.string(), ": no wav/", stem, ".wav"));
      continue;
    }
    takes[parts[0] + "_" + parts[2]].emplace_back(parts[1], stem);
  }
  for (auto& [key, members] : takes) {
    if (members.size() != 2) {
      std::vector<std::string> who;
      for (const auto& m : members) who.push_back(m.first);
      report->skipped.push_back(absl::StrCat((root / key).string(), ": ", members.size(), " actors (", absl::StrJoin(who, ", "),
                                             "), a take needs two: ", members.size() < 2 ? "its partner is missing" : "too many"));
      continue;
    }
    std::sort(members.begin(), members.end());
    Example e;
    e.name = (root / key).string();
    for (size_t i = 0; i < 2; ++i) {
      ActorTrack& a = e.actors[i];
      const std::string& stem = members[i].second;
      a.name = members[i].first;
      std::shared_ptr<const motion::SkeletonConformer> source;
      DUET_ASSIGN_OR_RETURN(motion::Bvh bvh, LoadModelMotion((root / "bvhs" / (stem + ".bvh")).string(), options, &source));
      e.frames = i == 0 ? static_cast<int>(bvh.frames.size()) : std::min(e.frames, static_cast<int>(bvh.frames.size()));
      DUET_RETURN_IF_ERROR(SetMotion(&e, i, std::move(bvh), std::move(source)));
    }
    for (size_t i = 0; i < 2; ++i) {
      ActorTrack& a = e.actors[i];
      const std::string& stem = members[i].second;
      DUET_ASSIGN_OR_RETURN(a.mel, MelFor((root / "wav" / (stem + ".wav")).string(), e.frames));
      for (const char* ext : {".npy", ".csv"}) {
        const fs::path p = root / "face_arkit" / (stem + ext);
        if (fs::exists(p)) {
          DUET_ASSIGN_OR_RETURN(a.face, ReadFaceFile(p.string()));
          break;
        }
      }
      if (const fs::path p = root / "actions" / (stem + ".csv"); fs::exists(p)) {
        DUET_ASSIGN_OR_RETURN(a.action, ReadActionsCsv(p.string(), "action"));
      }
      if (const fs::path p = root / "text" / (stem + ".csv"); fs::exists(p)) {
        DUET_ASSIGN_OR_RETURN(a.text, ReadTextSidecar(p.string(), e.frames, options.text_dims));
      }
    }
    for (ActorTrack& a : e.actors) a.mel.resize(static_cast<size_t>(e.frames));
    DUET_RETURN_IF_ERROR(Complete(&e, options));
    out->push_back(std::move(e));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::vector<motion::Action>> ReadActionsCsv(const std::string& path, const std::string& column) {
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  if (lines.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": empty"));
  std::vector<std::string> header = absl::StrSplit(lines[0], ',');
  int col = -1;
  for (size_t i = 0; i < header.size(); ++i) {
    if (header[i] == column || header[i] == "action") col = static_cast<int>(i);
  }
  size_t first = 1;
  if (col < 0) {  // one label per line, no header
    if (header.size() != 1) return absl::InvalidArgumentError(absl::StrCat(path, ": no column ", column));
    col = 0;
    first = 0;
  }
  std::vector<motion::Action> out;
  for (size_t i = first; i < lines.size(); ++i) {
    std::vector<std::string> cells = absl::StrSplit(lines[i], ',');
    if (static_cast<int>(cells.size()) <= col) return absl::InvalidArgumentError(absl::StrCat(path, ":", i + 1, ": short row"));
    std::string label = cells[static_cast<size_t>(col)];
    while (!label.empty() && (label.back() == '\r' || label.back() == ' ')) label.pop_back();
    auto a = motion::ParseAction(label);
    if (!a) return absl::InvalidArgumentError(absl::StrCat(path, ":", i + 1, ": unknown action '", label, "'"));
    out.push_back(*a);
  }
  return out;
}

std::vector<uint8_t> FacingFlags(const motion::Skeleton& s, const std::vector<std::vector<double>>& self,
                                 const std::vector<std::vector<double>>& other, int head, motion::Vec3 head_forward) {
  if (head < 0 || static_cast<size_t>(head) >= s.joints.size()) head = HeadJoint(s);
  const double cos_arc = std::cos(kFacingHalfArcDeg * std::numbers::pi / 180);
  std::vector<uint8_t> out;
  for (size_t t = 0; t < self.size() && t < other.size(); ++t) {
    const motion::WorldPose me = motion::ForwardKinematicsWorld(s, motion::PoseFromFrame(s, self[t]));
    const motion::WorldPose them = motion::ForwardKinematicsWorld(s, motion::PoseFromFrame(s, other[t]));
    const Vec3 fwd = me.rotation[static_cast<size_t>(head)] * head_forward;
    const Vec3 to = them.position[static_cast<size_t>(head)] - me.position[static_cast<size_t>(head)];
    const double n = std::sqrt(to[0] * to[0] + to[1] * to[1] + to[2] * to[2]);
    const double c = n > 0 ? (fwd[0] * to[0] + fwd[1] * to[1] + fwd[2] * to[2]) / n : 0;
    out.push_back(c >= cos_arc ? 1 : 0);
  }
  return out;
}

absl::StatusOr<std::vector<std::vector<float>>> ReadTextSidecar(const std::string& path, int frames, int dims) {
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  std::vector<std::vector<float>> out(static_cast<size_t>(frames), std::vector<float>(static_cast<size_t>(dims), 0.0f));
  std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  for (size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> cells = absl::StrSplit(lines[i], ',');
    if (static_cast<int>(cells.size()) > dims + 1) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", i + 1, ": ", cells.size() - 1, " values, the model takes ", dims));
    }
    char* end = nullptr;
    const long frame = std::strtol(cells[0].c_str(), &end, 10);
    if (end == cells[0].c_str() || frame < 0) return absl::InvalidArgumentError(absl::StrCat(path, ":", i + 1, ": bad frame"));
    if (frame >= frames) continue;
    for (size_t c = 1; c < cells.size(); ++c) out[static_cast<size_t>(frame)][c - 1] = std::strtof(cells[c].c_str(), nullptr);
  }
  return out;
}

absl::StatusOr<std::vector<std::vector<float>>> ReadLiveLinkCsv(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  std::vector<std::string> lines = absl::StrSplit(text, '\n', absl::SkipEmpty());
  if (lines.empty()) return absl::InvalidArgumentError(absl::StrCat(path, ": empty"));
  std::vector<std::string> header = absl::StrSplit(lines[0], ',');
  std::vector<int> column(kFaceDims, -1);
  for (size_t i = 0; i < header.size(); ++i) {
    const int k = ArkitIndex(header[i].c_str());
    if (k >= 0) column[static_cast<size_t>(k)] = static_cast<int>(i);
  }
  for (int k = 0; k < kFaceDims; ++k) {
    if (column[static_cast<size_t>(k)] < 0) return absl::InvalidArgumentError(absl::StrCat(path, ": no column ", kArkitBlendshapes[static_cast<size_t>(k)]));
  }
  std::vector<std::vector<float>> out;
  for (size_t i = 1; i < lines.size(); ++i) {
    std::vector<std::string> cells = absl::StrSplit(lines[i], ',');
    if (cells.size() < header.size()) return absl::InvalidArgumentError(absl::StrCat(path, ":", i + 1, ": short row"));
    std::vector<float> row(kFaceDims);
    for (int k = 0; k < kFaceDims; ++k) row[static_cast<size_t>(k)] = std::strtof(cells[static_cast<size_t>(column[static_cast<size_t>(k)])].c_str(), nullptr);
    out.push_back(std::move(row));
  }
  return out;
}

absl::Status WriteLiveLinkCsv(const std::string& path, const std::vector<std::vector<float>>& weights,
                              const std::vector<std::array<float, 3>>& head, int64_t start_frame, FrameRate rate) {
  std::string out = "Timecode,BlendShapeCount";
  for (const char* n : kArkitBlendshapes) out += std::string(",") + n;
  for (const char* n : kLiveLinkHeadColumns) out += std::string(",") + n;
  out += "\n";
  char num[32];
  const size_t columns = kArkitBlendshapes.size() + kLiveLinkHeadColumns.size();
  for (size_t t = 0; t < weights.size(); ++t) {
    DUET_ASSIGN_OR_RETURN(Timecode tc, Timecode::FromFrames(start_frame + static_cast<int64_t>(t), rate));
    out += tc.ToString() + ".000," + std::to_string(columns);
    for (size_t k = 0; k < columns; ++k) {
      float v = 0;
      if (k < kArkitBlendshapes.size()) v = std::clamp(weights[t][k], 0.0f, 1.0f);
      else if (k - kArkitBlendshapes.size() < 3 && t < head.size()) v = head[t][k - kArkitBlendshapes.size()];
      std::snprintf(num, sizeof num, ",%.6g", static_cast<double>(v));
      out += num;
    }
    out += "\n";
  }
  return WriteFileAtomically(path, out);
}

absl::StatusOr<std::vector<std::vector<float>>> ReadNpy(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(std::string data, ReadFileToString(path));
  if (data.size() < 10 || std::memcmp(data.data(), "\x93NUMPY", 6) != 0) return absl::InvalidArgumentError(absl::StrCat(path, ": not a .npy file"));
  const int major = static_cast<unsigned char>(data[6]);
  size_t header_len = 0, offset = 0;
  if (major == 1) {
    header_len = static_cast<unsigned char>(data[8]) | (static_cast<size_t>(static_cast<unsigned char>(data[9])) << 8);
    offset = 10;
  } else {
    if (data.size() < 12) return absl::InvalidArgumentError(absl::StrCat(path, ": truncated header"));
    for (int i = 0; i < 4; ++i) header_len |= static_cast<size_t>(static_cast<unsigned char>(data[8 + static_cast<size_t>(i)])) << (8 * i);
    offset = 12;
  }
  if (offset + header_len > data.size()) return absl::InvalidArgumentError(absl::StrCat(path, ": truncated header"));
  const std::string header = data.substr(offset, header_len);
  const bool f4 = header.find("'<f4'") != std::string::npos, f8 = header.find("'<f8'") != std::string::npos;
  if (!f4 && !f8) return absl::InvalidArgumentError(absl::StrCat(path, ": only little-endian float32/float64 arrays"));
  if (header.find("'fortran_order': False") == std::string::npos) return absl::InvalidArgumentError(absl::StrCat(path, ": Fortran order"));
  const size_t open = header.find("'shape': ("), close = header.find(')', open);
  if (open == std::string::npos || close == std::string::npos) return absl::InvalidArgumentError(absl::StrCat(path, ": no shape"));
  std::vector<std::string> dims = absl::StrSplit(header.substr(open + 10, close - open - 10), ',', absl::SkipWhitespace());
  if (dims.size() != 2) return absl::InvalidArgumentError(absl::StrCat(path, ": expected a 2-D array"));
  const size_t rows = std::stoul(dims[0]), cols = std::stoul(dims[1]), width = f4 ? 4 : 8;
  const size_t start = offset + header_len;
  if (data.size() < start + rows * cols * width) return absl::InvalidArgumentError(absl::StrCat(path, ": truncated data"));
  std::vector<std::vector<float>> out(rows, std::vector<float>(cols));
  for (size_t r = 0; r < rows; ++r) {
    for (size_t c = 0; c < cols; ++c) {
      const char* p = data.data() + start + (r * cols + c) * width;
      if (f4) {
        float v;
        std::memcpy(&v, p, 4);
        out[r][c] = v;
      } else {
        double v;
        std::memcpy(&v, p, 8);
        out[r][c] = static_cast<float>(v);
      }
    }
  }
  return out;
}

absl::StatusOr<Example> LoadBundle(const std::string& dir, const LoadOptions& options) {
  DUET_ASSIGN_OR_RETURN(std::string scen_text, ReadFileToString(dir + "/export/scenario.json"));
  const nlohmann::json scen = nlohmann::json::parse(scen_text, nullptr, false);
  if (scen.is_discarded() || !scen.contains("actors") || scen["actors"].size() != 2) {
    return absl::InvalidArgumentError(absl::StrCat(dir, "/export/scenario.json: needs two actors"));
  }
  Example e;
  e.name = dir;
  // export/ is at the take's house rate; the model runs at 30 fps: a 25, 29.97 or 60 fps take is
  // conformed (the motion resampled, per-frame labels and faces by the nearest frame).
  const auto house = FrameRate::Parse(scen.value("house_rate", "30"));
  if (!house.ok()) return absl::InvalidArgumentError(absl::StrCat(dir, "/export/scenario.json: house_rate: ", house.status().message()));
  const double fps = house->fps();
  const int house_frames = scen.value("frames", 0);
  e.frames = house_frames <= 0 ? 0 : static_cast<int>(std::floor((house_frames - 1) * kModelFps / fps + 1e-9)) + 1;
  for (size_t i = 0; i < 2; ++i) {
    ActorTrack& a = e.actors[i];
    a.name = scen["actors"][i].get<std::string>();
    const std::string base = dir + "/export/" + a.name;
    std::shared_ptr<const motion::SkeletonConformer> source;
    DUET_ASSIGN_OR_RETURN(motion::Bvh bvh, LoadModelMotion(base + ".bvh", options, &source));
    e.frames = std::min<int>(e.frames, static_cast<int>(bvh.frames.size()));
    DUET_RETURN_IF_ERROR(SetMotion(&e, i, std::move(bvh), std::move(source)));
    DUET_ASSIGN_OR_RETURN(a.mel, MelFor(base + ".wav", e.frames));
    if (fs::exists(base + "_face.csv")) {
      DUET_ASSIGN_OR_RETURN(auto face, ReadLiveLinkCsv(base + "_face.csv"));
      a.face = NearestFrames(face, fps, e.frames);
    }
    if (fs::exists(dir + "/export/actions.csv")) {
      DUET_ASSIGN_OR_RETURN(auto action, ReadActionsCsv(dir + "/export/actions.csv", a.name));
      a.action = NearestFrames(action, fps, e.frames);
    }
    if (fs::exists(base + "_text.csv")) {
      DUET_ASSIGN_OR_RETURN(auto text, ReadTextSidecar(base + "_text.csv", house_frames, options.text_dims));
      a.text = NearestFrames(text, fps, e.frames);
    }
  }
  for (ActorTrack& a : e.actors) a.mel.resize(static_cast<size_t>(e.frames));
  DUET_RETURN_IF_ERROR(Complete(&e, options));
  return e;
}

void FindDataFolders(const std::string& folder, std::vector<fs::path>* bundles, std::vector<fs::path>* interact) {
  std::vector<fs::path> stack{folder};
  std::error_code ec;
  while (!stack.empty()) {
    const fs::path p = stack.back();
    stack.pop_back();
    if (fs::exists(p / "take.json") && fs::exists(p / "export" / "scenario.json")) {
      bundles->push_back(p);
      continue;
    }
    if (fs::is_directory(p / "bvhs")) {
      interact->push_back(p);
      continue;
    }
    for (const auto& entry : fs::directory_iterator(p, ec)) {
      if (entry.is_directory()) stack.push_back(entry.path());
    }
  }
  std::sort(bundles->begin(), bundles->end());
  std::sort(interact->begin(), interact->end());
}

nlohmann::json SkeletonToJson(const motion::SkeletonConformer& c) {
  const motion::SkeletonConformer::Saved s = c.Save();
  return {{"bvh", s.source_bvh}, {"joints", s.joints}, {"units", s.units}, {"cm_per_unit", s.cm_per_unit},
          {"up_axis", s.up_axis}, {"up_sign", s.up_sign}, {"basis", s.basis}, {"head_forward", s.head_forward}};
}

absl::StatusOr<motion::SkeletonConformer> SkeletonFromJson(const nlohmann::json& j) {
  motion::SkeletonConformer::Saved s;
  try {
    s.source_bvh = j.at("bvh").get<std::string>();
    s.joints = j.at("joints").get<std::map<std::string, std::string>>();
    s.units = j.at("units").get<std::string>();
    s.cm_per_unit = j.at("cm_per_unit").get<double>();
    s.up_axis = j.at("up_axis").get<int>();
    s.up_sign = j.at("up_sign").get<int>();
    s.basis = j.at("basis").get<std::array<double, 9>>();
    s.head_forward = j.at("head_forward").get<std::array<double, 3>>();
  } catch (const nlohmann::json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("a saved skeleton: ", e.what()));
  }
  return motion::SkeletonConformer::FromSaved(s);
}

absl::StatusOr<motion::Bvh> LoadModelMotion(const std::string& path, const LoadOptions& options,
                                            std::shared_ptr<const motion::SkeletonConformer>* source) {
  DUET_ASSIGN_OR_RETURN(motion::Bvh read, motion::ReadBvhFile(path));
  return ModelMotionOf(read, path, options, source);
}

absl::StatusOr<motion::Bvh> ModelMotionOf(const motion::Bvh& read, const std::string& path, const LoadOptions& options,
                                          std::shared_ptr<const motion::SkeletonConformer>* source) {
  // Any frame time: resampled to the model's 30 fps (slerp on rotations, linear on positions).
  DUET_ASSIGN_OR_RETURN(motion::Bvh bvh, motion::ResampleBvh(read, 1.0 / kModelFps));
  auto reading = motion::ReadSkeleton(bvh, options.skeleton_map);
  if (!reading.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", reading.status().message()));
  auto conformer = motion::SkeletonConformer::Make(bvh, *reading);
  if (!conformer.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", conformer.status().message()));
  motion::Bvh model;
  model.skeleton = conformer->model();
  model.frame_time = bvh.frame_time;
  model.frames = conformer->ToModel(bvh.frames);
  *source = std::make_shared<const motion::SkeletonConformer>(*std::move(conformer));
  return model;
}

absl::StatusOr<std::vector<Example>> LoadExamples(const std::vector<std::string>& folders, const LoadOptions& options,
                                                  LoadReport* report) {
  LoadReport local;
  if (report == nullptr) report = &local;
  std::vector<Example> out;
  int loose_bvh = 0;
  for (const std::string& folder : folders) {
    if (!fs::is_directory(folder)) return absl::NotFoundError(absl::StrCat(folder, ": not a folder"));
    std::vector<fs::path> bundles, interact;
    FindDataFolders(folder, &bundles, &interact);
    for (const fs::path& b : bundles) {
      DUET_ASSIGN_OR_RETURN(Example e, LoadBundle(b.string(), options));
      out.push_back(std::move(e));
    }
    for (const fs::path& p : interact) DUET_RETURN_IF_ERROR(LoadInteractFolder(p, options, &out, report));
    if (bundles.empty() && interact.empty()) {
      std::error_code ec;
      for (const auto& entry : fs::recursive_directory_iterator(folder, ec)) loose_bvh += entry.path().extension() == ".bvh" ? 1 : 0;
    }
  }
  std::erase_if(out, [report](const Example& e) {
    if (e.frames >= 30) return false;
    report->skipped.push_back(absl::StrCat(e.name, ": ", e.frames, " frames, shorter than a second"));
    return true;
  });
  if (out.empty()) {
    std::string why = "no take bundles or InterAct folders with at least a second of motion";
    if (loose_bvh > 0) absl::StrAppend(&why, " (", loose_bvh, " loose .bvh files are not a layout: put each take's two actors in bvhs/<date>_<actor>_<scenario>.bvh with wav/ beside it, docs/generator.md \"Data\")");
    if (!report->skipped.empty()) absl::StrAppend(&why, "; skipped: ", absl::StrJoin(report->skipped, "; "));
    return absl::NotFoundError(why);
  }
  for (const Example& e : out) {
    if (e.skeleton.channel_count != out[0].skeleton.channel_count || e.skeleton.joints.size() != out[0].skeleton.joints.size()) {
      return absl::InvalidArgumentError(absl::StrCat(e.name, ": a different skeleton from ", out[0].name, "; one model learns one skeleton"));
    }
  }
  return out;
}

}  // namespace duet::gen
