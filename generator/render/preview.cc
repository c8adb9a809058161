#include "generator/render/preview.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "duet/motion/studio_skeleton.h"

namespace duet::gen {
namespace {

constexpr Rgb kBackground{250, 250, 247}, kGrid{222, 222, 216}, kInk{90, 90, 90};
constexpr Rgb kActor[2] = {{31, 119, 180}, {230, 120, 20}};

// Speech envelope per frame: log mean mel power, scaled to [0, 1] over the take.
std::vector<double> Envelope(const ActorTrack& a, int64_t frames) {
  std::vector<double> e;
  for (int64_t t = 0; t < frames && t < static_cast<int64_t>(a.mel.size()); ++t) {
    double p = 0;
    for (float v : a.mel[static_cast<size_t>(t)]) p += std::exp(static_cast<double>(v));
    e.push_back(std::log10(p / static_cast<double>(a.mel[static_cast<size_t>(t)].size()) + 1e-10));
  }
  return e;
}

}  // namespace

Raster RenderPreview(const GenerateResult& r, const Example& in, int instants, int64_t start_frame, FrameRate rate) {
  const int cell = 170, margin = 10, env_h = 120, axis_h = 12;
  const int width = instants * cell + 2 * margin, height = 2 * cell + env_h + axis_h + 4 * margin;
  Raster img(width, height, kBackground);
  const motion::Skeleton& s = r.skeleton;
  const auto frames = static_cast<int64_t>(r.bvh[0].size());
  if (frames == 0) return img;
  // World joint positions at the chosen instants, and the extent they span.
  std::vector<int64_t> at;
  for (int k = 0; k < instants; ++k) at.push_back(std::min<int64_t>(frames - 1, (2 * k + 1) * frames / (2 * instants)));
  std::vector<std::array<std::vector<motion::Vec3>, 2>> pos;
  double lo_x = 1e18, hi_x = -1e18, lo_z = 1e18, hi_z = -1e18, hi_y = 0;
  for (int64_t t : at) {
    std::array<std::vector<motion::Vec3>, 2> p;
    for (size_t i = 0; i < 2; ++i) {
      p[i] = motion::ForwardKinematicsWorld(s, motion::PoseFromFrame(s, r.bvh[i][static_cast<size_t>(t)])).position;
      for (const auto& v : p[i]) {
        lo_x = std::min(lo_x, v[0]);
        hi_x = std::max(hi_x, v[0]);
        lo_z = std::min(lo_z, v[2]);
        hi_z = std::max(hi_z, v[2]);
        hi_y = std::max(hi_y, v[1]);
      }
    }
    pos.push_back(std::move(p));
  }
  const double span = std::max({hi_x - lo_x, hi_z - lo_z, hi_y, 1.0}) * 1.15;
  const double cx = (lo_x + hi_x) / 2, cz = (lo_z + hi_z) / 2;
  const double scale = (cell - 2 * margin) / span;
  for (int k = 0; k < instants; ++k) {
    const int ox = margin + k * cell, top = margin, front = 2 * margin + cell;
    img.Fill(ox + 2, top, ox + cell - 2, top + cell, {242, 242, 236});
    img.Fill(ox + 2, front, ox + cell - 2, front + cell, {242, 242, 236});
    img.Line(ox + 2, front + cell - margin, ox + cell - 2, front + cell - margin, kGrid, 1);  // floor
    for (size_t i = 0; i < 2; ++i) {
      const auto& p = pos[static_cast<size_t>(k)][i];
      for (size_t j = 1; j < s.joints.size(); ++j) {
        const auto& a = p[static_cast<size_t>(s.joints[j].parent)];
        const auto& b = p[j];
        // From above: X to the right, Z up the page.
        img.Line(ox + cell / 2.0 + (a[0] - cx) * scale, top + cell / 2.0 - (a[2] - cz) * scale,
                 ox + cell / 2.0 + (b[0] - cx) * scale, top + cell / 2.0 - (b[2] - cz) * scale, kActor[i], 2);
        // From the front: X to the right, Y up.
        img.Line(ox + cell / 2.0 + (a[0] - cx) * scale, front + cell - margin - a[1] * scale,
                 ox + cell / 2.0 + (b[0] - cx) * scale, front + cell - margin - b[1] * scale, kActor[i], 2);
      }
    }
  }
  // The views and which actor is which.
  img.Text(margin + 6, margin + 5, "from above", kInk);
  img.Text(margin + 6, 2 * margin + cell + 5, "from the front", kInk);
  const int legend = margin + cell - 6 - gen::Raster::TextWidth("A  B");
  img.Text(img.Text(legend, margin + 5, "A  ", kActor[0]), margin + 5, "B", kActor[1]);
  // Envelopes: A above, B below, with the instants marked and their timecodes under them.
  const int ey = 3 * margin + 2 * cell, ew = width - 2 * margin;
  img.Fill(margin, ey, margin + ew, ey + env_h, {242, 242, 236});
  for (int k = 0; k < instants; ++k) {
    const double x = margin + static_cast<double>(at[static_cast<size_t>(k)]) * ew / static_cast<double>(frames);
    img.Line(x, ey, x, ey + env_h, kGrid, 1);
    const int64_t house = start_frame + std::llround(static_cast<double>(at[static_cast<size_t>(k)]) * rate.fps() / 30.0);
    const std::string label = Timecode::OfFrameCount(house, rate).ToString();
    img.Text(static_cast<int>(x) - gen::Raster::TextWidth(label) / 2, ey + env_h + 3, label, kInk);
  }
  img.Text(margin + 4, ey + 3, "A speech", kActor[0]);
  img.Text(margin + 4, ey + env_h / 2 + 3, "B speech", kActor[1]);
  for (size_t i = 0; i < 2; ++i) {
    const std::vector<double> e = Envelope(in.actors[i], frames);
    if (e.empty()) continue;
    const double lo = *std::min_element(e.begin(), e.end()), hi = std::max(lo + 1e-6, *std::max_element(e.begin(), e.end()));
    const double base = ey + (i == 0 ? env_h / 2.0 - 4 : env_h - 4.0), h = env_h / 2.0 - 8;
    img.Line(margin, base, margin + ew, base, kInk, 1);
    for (size_t t = 1; t < e.size(); ++t) {
      const double x0 = margin + static_cast<double>(t - 1) * ew / static_cast<double>(frames);
      const double x1 = margin + static_cast<double>(t) * ew / static_cast<double>(frames);
      img.Line(x0, base - (e[t - 1] - lo) / (hi - lo) * h, x1, base - (e[t] - lo) / (hi - lo) * h, kActor[i], 1);
    }
  }
  return img;
}

absl::StatusOr<std::vector<std::string>> WritePreview(const std::string& dir, const GenerateResult& r, const Example& in,
                                                      int64_t start_frame, FrameRate rate, nlohmann::json generation,
                                                      int64_t frames) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(dir, ": ", ec.message()));
  std::vector<std::string> files;
  const motion::Skeleton& s = r.skeleton;
  for (size_t i = 0; i < 2; ++i) {
    const std::string name = in.actors[i].name.empty() ? (i == 0 ? "A" : "B") : in.actors[i].name;
    int head = r.source[i] ? r.source[i]->model_joint(motion::JointRole::kHead) : -1;
    for (size_t j = 0; head < 0 && j < s.joints.size(); ++j) {
      if (s.joints[j].name == "Head") head = static_cast<int>(j);
    }
    head = std::max(head, 0);
    // On the actor's own skeleton (its hierarchy, units and up axis as the source had them), at
    // the take's rate.
    DUET_ASSIGN_OR_RETURN(motion::Bvh bvh, motion::ResampleBvh(SourceBvh(r, i), 1.0 / rate.fps()));
    bvh.frame_time = 1.0 / rate.fps();
    if (frames > 0 && !bvh.frames.empty()) bvh.frames.resize(static_cast<size_t>(frames), bvh.frames.back());
    DUET_RETURN_IF_ERROR(WriteFileAtomically(dir + "/" + name + ".bvh", motion::WriteBvh(bvh)));
    files.push_back(name + ".bvh");
    if (!r.face[i].empty()) {
      // Each output frame takes the generated 30 fps frame nearest it.
      std::vector<std::vector<float>> face;
      std::vector<std::array<float, 3>> ypr;
      for (size_t k = 0; k < bvh.frames.size(); ++k) {
        const size_t g = std::min(r.face[i].size() - 1, static_cast<size_t>(std::llround(static_cast<double>(k) * 30 / rate.fps())));
        face.push_back(r.face[i][g]);
        const motion::Pose p = motion::PoseFromFrame(s, r.bvh[i][std::min(g, r.bvh[i].size() - 1)]);
        const motion::Vec3 zxy = motion::MatrixToEuler({2, 0, 1}, p.rotation[static_cast<size_t>(head)]);
        const double deg = std::numbers::pi / 180;
        ypr.push_back({static_cast<float>(zxy[2] * deg), static_cast<float>(zxy[1] * deg), static_cast<float>(zxy[0] * deg)});
      }
      DUET_RETURN_IF_ERROR(WriteLiveLinkCsv(dir + "/" + name + "_face.csv", face, ypr, start_frame, rate));
      files.push_back(name + "_face.csv");
    }
  }
  DUET_RETURN_IF_ERROR(RenderPreview(r, in, 6, start_frame, rate).WritePng(dir + "/preview.png"));
  files.push_back("preview.png");
  files.push_back("generation.json");
  generation["files"] = files;
  generation["generated_frames"] = r.stats.frames;  // at the model's 30 fps
  generation["frames"] = frames > 0 ? frames : static_cast<int64_t>(std::floor((r.stats.frames - 1) * rate.fps() / 30 + 1e-9)) + 1;
  generation["fps"] = rate.ToString();
  generation["start_frame"] = start_frame;
  if (auto tc = Timecode::FromFrames(start_frame, rate); tc.ok()) generation["start_timecode"] = tc->ToString();
  generation["timings"] = {{"body_seconds", r.stats.body_seconds}, {"face_seconds", r.stats.face_seconds},
                           {"total_seconds", r.stats.total_seconds}, {"body_calls", r.stats.body_calls},
                           {"face_calls", r.stats.face_calls}, {"body_gmac", r.stats.body_gmac}, {"face_gmac", r.stats.face_gmac}};
  DUET_RETURN_IF_ERROR(WriteFileAtomically(dir + "/generation.json", generation.dump(2) + "\n"));
  return files;
}

}  // namespace duet::gen
