#include "generator/data/inspect.h"

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "duet/base/file.h"
#include "generator/data/dataset.h"
#include "duet/motion/actions.h"
#include "generator/motion/skeleton_map.h"

namespace duet::gen {
namespace {

namespace fs = std::filesystem;
constexpr double kModelFps = 30;

void InspectAudio(const std::string& path, InspectedActor* a) {
  a->audio = path;
  SF_INFO info{};
  SNDFILE* sf = sf_open(path.c_str(), SFM_READ, &info);
  if (sf == nullptr) {
    a->warnings.push_back(absl::StrCat("audio ", path, ": ", sf_strerror(nullptr)));
    return;
  }
  sf_close(sf);
  a->audio_rate = info.samplerate;
  a->audio_channels = info.channels;
  a->audio_seconds = info.samplerate > 0 ? static_cast<double>(info.frames) / info.samplerate : 0;
}

// The motion, its skeleton and its action counts; `labels` (may be empty) the labelled actions
// at the file's rate.
void InspectMotion(const std::string& path, const std::vector<motion::Action>& labels, const LoadOptions& options, InspectedActor* a) {
  a->bvh = path;
  auto bvh = motion::ReadBvhFile(path);
  if (!bvh.ok()) {
    a->warnings.push_back(std::string(bvh.status().message()));
    return;
  }
  a->source_fps = bvh->frame_time > 0 ? 1.0 / bvh->frame_time : 0;
  a->source_frames = static_cast<int64_t>(bvh->frames.size());
  const bool same_rate = std::abs(bvh->frame_time * kModelFps - 1) <= 1e-5;  // as motion::ResampleBvh
  a->model_frames = a->source_frames <= 0 || same_rate
                        ? a->source_frames
                        : static_cast<int64_t>(std::floor((a->source_frames - 1) * bvh->frame_time * kModelFps + 1e-9)) + 1;
  if (!same_rate) {
    a->warnings.push_back(absl::StrFormat("motion at %.3f fps: resampled to 30 fps on load", a->source_fps));
  }
  // What the loader makes of it: the skeleton read and brought to the model frame.
  std::shared_ptr<const motion::SkeletonConformer> source;
  auto model = ModelMotionOf(*bvh, path, options, &source);
  if (!model.ok()) {
    a->warnings.push_back(std::string(model.status().message()));
    return;
  }
  const motion::SkeletonReading& reading = source->reading();
  for (size_t k = 0; k < motion::kJointRoles; ++k) {
    a->joints[motion::JointRoleName(static_cast<motion::JointRole>(k))] = bvh->skeleton.joints[static_cast<size_t>(reading.joints[k])].name;
  }
  a->units = reading.units;
  a->up = reading.UpName();
  for (const std::string& w : reading.warnings) a->warnings.push_back(w);
  if (a->up != "+Y") a->warnings.push_back(absl::StrCat("up is ", a->up, ": turned to +Y on load"));
  if (reading.units != "cm") a->warnings.push_back(absl::StrCat("units are ", reading.units, ": converted to cm on load"));
  for (const char* n : {"SIT", "WALK", "STAND"}) a->actions[n] = 0;
  if (labels.empty()) {
    // From the hips in the model frame (cm, Y up) at 30 fps, as the loader labels them.
    std::vector<motion::Vec3> hips_cm;
    for (const auto& f : model->frames) hips_cm.push_back(motion::PoseFromFrame(model->skeleton, f).translation[0]);
    for (motion::Action x : motion::LabelActions(hips_cm, kModelFps)) ++a->actions[motion::ActionName(x)];
    a->actions_from = "hips";
    return;
  }
  // Counted at the model's rate: each 30 fps frame takes the label of the source frame nearest it.
  a->actions_from = "labels";
  for (int64_t k = 0; k < a->model_frames; ++k) {
    const size_t i = std::min(labels.size() - 1, static_cast<size_t>(std::llround(k * a->source_fps / kModelFps)));
    ++a->actions[motion::ActionName(labels[i])];
  }
}

void InspectBundle(const fs::path& dir, const LoadOptions& options, Inspection* out) {
  InspectedTake t;
  t.path = dir.string();
  t.layout = "bundle";
  const std::string text = ReadFileToString((dir / "export" / "scenario.json").string()).value_or("");
  const nlohmann::json scen = nlohmann::json::parse(text, nullptr, false);
  if (scen.is_discarded() || !scen.contains("actors") || !scen["actors"].is_array()) {
    out->skipped.push_back(absl::StrCat((dir / "export" / "scenario.json").string(), ": not a scenario with actors"));
    return;
  }
  if (scen["actors"].size() != 2) t.warnings.push_back(absl::StrCat(scen["actors"].size(), " actors, the model takes 2"));
  for (const auto& actor : scen["actors"]) {
    if (!actor.is_string()) continue;
    InspectedActor a;
    a.name = actor.get<std::string>();
    const fs::path base = dir / "export" / a.name;
    std::vector<motion::Action> labels;
    if (const fs::path p = dir / "export" / "actions.csv"; fs::exists(p)) {
      auto l = ReadActionsCsv(p.string(), a.name);
      if (l.ok()) labels = *l;
      else a.warnings.push_back(std::string(l.status().message()));
    }
    InspectMotion(base.string() + ".bvh", labels, options, &a);
    InspectAudio(base.string() + ".wav", &a);
    t.actors.push_back(std::move(a));
  }
  out->takes.push_back(std::move(t));
}

void InspectInteract(const fs::path& root, const LoadOptions& options, Inspection* out) {
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> takes;  // date_scenario -> (actor, stem)
  for (const auto& entry : fs::directory_iterator(root / "bvhs")) {
    const std::string stem = entry.path().stem().string();
    const std::vector<std::string> parts = absl::StrSplit(stem, '_');
    if (entry.path().extension() != ".bvh" || parts.size() != 3) {
      out->skipped.push_back(absl::StrCat(entry.path().string(), ": not <date>_<actor>_<scenario>.bvh"));
      continue;
    }
    takes[parts[0] + "_" + parts[2]].emplace_back(parts[1], stem);
  }
  for (auto& [key, members] : takes) {
    std::sort(members.begin(), members.end());
    InspectedTake t;
    t.path = (root / key).string();
    t.layout = "interact";
    if (members.size() != 2) t.warnings.push_back(absl::StrCat(members.size(), " actors, the model takes 2: its partner is missing"));
    for (const auto& [actor, stem] : members) {
      InspectedActor a;
      a.name = actor;
      std::vector<motion::Action> labels;
      if (const fs::path p = root / "actions" / (stem + ".csv"); fs::exists(p)) {
        auto l = ReadActionsCsv(p.string(), "action");
        if (l.ok()) labels = *l;
        else a.warnings.push_back(std::string(l.status().message()));
      }
      InspectMotion((root / "bvhs" / (stem + ".bvh")).string(), labels, options, &a);
      InspectAudio((root / "wav" / (stem + ".wav")).string(), &a);
      t.actors.push_back(std::move(a));
    }
    out->takes.push_back(std::move(t));
  }
}

}  // namespace

absl::StatusOr<Inspection> InspectData(const std::vector<std::string>& folders, const LoadOptions& options) {
  Inspection out;
  for (const std::string& folder : folders) {
    if (!fs::is_directory(folder)) return absl::NotFoundError(absl::StrCat(folder, ": not a folder"));
    std::vector<fs::path> bundles, interact;
    FindDataFolders(folder, &bundles, &interact);
    for (const fs::path& b : bundles) InspectBundle(b, options, &out);
    for (const fs::path& p : interact) InspectInteract(p, options, &out);
  }
  return out;
}

nlohmann::json InspectionJson(const Inspection& in) {
  nlohmann::json takes = nlohmann::json::array();
  for (const InspectedTake& t : in.takes) {
    nlohmann::json actors = nlohmann::json::array();
    for (const InspectedActor& a : t.actors) {
      actors.push_back({{"name", a.name}, {"bvh", a.bvh}, {"audio", a.audio}, {"joints", a.joints}, {"units", a.units},
                        {"up", a.up}, {"source_fps", a.source_fps}, {"source_frames", a.source_frames},
                        {"frames_at_30fps", a.model_frames}, {"audio_rate", a.audio_rate},
                        {"audio_channels", a.audio_channels}, {"audio_seconds", a.audio_seconds}, {"actions", a.actions},
                        {"actions_from", a.actions_from}, {"warnings", a.warnings}});
    }
    takes.push_back({{"path", t.path}, {"layout", t.layout}, {"actors", actors}, {"warnings", t.warnings}});
  }
  return {{"takes", takes}, {"skipped", in.skipped}};
}

std::string InspectionText(const Inspection& in) {
  std::string out;
  for (const InspectedTake& t : in.takes) {
    absl::StrAppend(&out, t.path, " (", t.layout, ")\n");
    for (const std::string& w : t.warnings) absl::StrAppend(&out, "  warning: ", w, "\n");
    for (const InspectedActor& a : t.actors) {
      absl::StrAppendFormat(&out, "  %s: %lld frames at %.3f fps (%lld at 30), %s, up %s; audio %d Hz x %d, %.1f s\n", a.name,
                            static_cast<long long>(a.source_frames), a.source_fps, static_cast<long long>(a.model_frames),
                            a.units.empty() ? "units ?" : a.units, a.up.empty() ? "?" : a.up, a.audio_rate, a.audio_channels,
                            a.audio_seconds);
      std::string joints;
      for (const auto& [role, name] : a.joints) absl::StrAppend(&joints, joints.empty() ? "" : ", ", role, " ", name);
      if (!joints.empty()) absl::StrAppend(&out, "    joints: ", joints, "\n");
      if (!a.actions.empty()) {
        absl::StrAppend(&out, "    actions (from the ", a.actions_from, "): SIT ", a.actions.at("SIT"), ", WALK ",
                        a.actions.at("WALK"), ", STAND ", a.actions.at("STAND"), "\n");
      }
      for (const std::string& w : a.warnings) absl::StrAppend(&out, "    warning: ", w, "\n");
    }
  }
  absl::StrAppend(&out, in.takes.size(), " takes");
  if (!in.skipped.empty()) absl::StrAppend(&out, "; ", in.skipped.size(), " files skipped");
  absl::StrAppend(&out, "\n");
  for (const std::string& s : in.skipped) absl::StrAppend(&out, "  skipped: ", s, "\n");
  return out;
}

}  // namespace duet::gen
