#include "daemon/core/interact_export.h"

#include <cmath>
#include <cstdio>
#include <map>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/mcap.h"
#include "duet/base/checksum.h"
#include "duet/base/status_macros.h"
#include "duet/base/timecode.h"
#include "duet/base/arkit.h"
#include "duet/v1/face.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "duet/motion/studio_skeleton.h"
#include "duet/motion/actions.h"
#include "nlohmann/json.hpp"

namespace duet {
namespace {

using motion::Mat3;
using motion::Vec3;

Mat3 QuaternionToMatrix(double x, double y, double z, double w) {
  Mat3 r;
  r.m = {1 - 2 * (y * y + z * z), 2 * (x * y - z * w),     2 * (x * z + y * w),
         2 * (x * y + z * w),     1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
         2 * (x * z - y * w),     2 * (y * z + x * w),     1 - 2 * (x * x + y * y)};
  return r;
}

absl::Status WriteWhole(const std::string& path, const std::string& text, std::shared_ptr<WriteBudget> budget) {
  DUET_ASSIGN_OR_RETURN(auto f, WritableFile::Create(path, std::move(budget)));
  DUET_RETURN_IF_ERROR(f->Append(text));
  return f->Sync();
}

}  // namespace

absl::Status WriteInteractExport(const std::string& dir, TakeManifest* m, std::shared_ptr<WriteBudget> budget,
                                 const std::map<std::string, motion::Skeleton>& skeletons) {
  DUET_ASSIGN_OR_RETURN(FrameRate rate, FrameRate::Make(m->house_rate_num, m->house_rate_den, m->drop_frame));
  const int64_t frames = m->stop_frame - m->start_frame;
  const StreamRecord* mocap = nullptr;
  for (const StreamRecord& s : m->streams) {
    if (s.kind == "mocap") mocap = &s;
  }
  auto skeleton_of = [&skeletons](const std::string& actor) -> const motion::Skeleton& {
    const auto it = skeletons.find(actor);
    return it != skeletons.end() ? it->second : motion::StudioSkeleton();
  };
  // poses[actor][k] for house frame start + k, world transforms per joint (BVH frame).
  std::map<std::string, std::vector<std::optional<motion::WorldPose>>> poses;
  for (const std::string& a : m->actors) poses[a].resize(static_cast<size_t>(frames));
  if (mocap != nullptr) {
    DUET_ASSIGN_OR_RETURN(MappedFile map, MappedFile::Open(dir + "/" + mocap->file));
    DUET_ASSIGN_OR_RETURN(mcap::ScanResult scan, mcap::Scan(map.view()));
    for (const mcap::Message& msg : scan.messages) {
      foxglove::FrameTransforms ft;
      if (!ft.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size()))) continue;
      const int64_t k = ft.house_frame() - m->start_frame;
      if (k < 0 || k >= frames) continue;
      for (auto& [actor, list] : poses) {
        const motion::Skeleton& sk = skeleton_of(actor);
        auto& slot = list[static_cast<size_t>(k)];
        if (slot) continue;  // the first mocap frame on each house frame
        motion::WorldPose w;
        w.rotation.resize(sk.joints.size());
        w.position.resize(sk.joints.size());
        size_t found = 0;
        for (const auto& tf : ft.transforms()) {
          const std::string& name = tf.child_frame_id();
          if (name.size() <= actor.size() + 1 || name.compare(0, actor.size() + 1, actor + "_") != 0) continue;
          const int j = sk.Find(std::string_view(name).substr(actor.size() + 1));
          if (j < 0) continue;
          const auto& q = tf.rotation();
          w.rotation[static_cast<size_t>(j)] = motion::ViconToBvhRotation(QuaternionToMatrix(q.x(), q.y(), q.z(), q.w()));
          w.position[static_cast<size_t>(j)] = motion::ViconToBvhPosition(
              {tf.translation().x() * 1000, tf.translation().y() * 1000, tf.translation().z() * 1000});
          ++found;
        }
        if (found == sk.joints.size()) slot = std::move(w);
      }
    }
  }
  std::map<std::string, std::vector<std::string>> actions;
  for (const std::string& actor : m->actors) {
    const auto& list = poses[actor];
    const motion::Skeleton& sk = skeleton_of(actor);
    motion::Bvh bvh;
    bvh.skeleton = sk;
    bvh.frame_time = static_cast<double>(rate.den()) / static_cast<double>(rate.num());
    int64_t held = 0;
    std::optional<motion::WorldPose> last;
    std::vector<Vec3> hips;
    for (int64_t k = 0; k < frames; ++k) {
      if (list[static_cast<size_t>(k)]) last = list[static_cast<size_t>(k)];
      else ++held;
      motion::Pose p;
      p.rotation.assign(sk.joints.size(), Mat3::Identity());
      p.translation.resize(sk.joints.size());
      for (size_t j = 0; j < sk.joints.size(); ++j) p.translation[j] = sk.joints[j].offset;
      if (last) {
        for (size_t j = 0; j < sk.joints.size(); ++j) {
          const int parent = sk.joints[j].parent;
          p.rotation[j] = parent < 0 ? last->rotation[j]
                                     : Transpose(last->rotation[static_cast<size_t>(parent)]) * last->rotation[j];
        }
        p.translation[0] = last->position[0];
      }
      hips.push_back(p.translation[0]);
      bvh.frames.push_back(motion::FrameFromPose(sk, p, bvh.frames.empty() ? nullptr : &bvh.frames.back()));
    }
    ExportRecord e;
    e.kind = "bvh";
    e.file = "export/" + actor + ".bvh";
    e.actor = actor;
    e.source = mocap != nullptr ? mocap->name : "";
    e.count = frames;
    e.sample_rate = 0;
    e.note = held > 0 ? absl::StrCat(held, " frames without mocap hold the previous pose") : "";
    DUET_RETURN_IF_ERROR(WriteWhole(dir + "/" + e.file, motion::WriteBvh(bvh), budget));
    DUET_ASSIGN_OR_RETURN(e.sha256, Sha256File(dir + "/" + e.file));
    m->exports.push_back(std::move(e));
    for (motion::Action a : motion::LabelActions(hips, rate.fps())) actions[actor].push_back(motion::ActionName(a));
  }
  std::string csv = "frame,timecode";
  for (const std::string& actor : m->actors) csv += "," + actor;
  csv += "\n";
  for (int64_t k = 0; k < frames; ++k) {
    csv += absl::StrCat(k, ",", Timecode::OfFrameCount(m->start_frame + k, rate).ToString());
    for (const std::string& actor : m->actors) csv += "," + actions[actor][static_cast<size_t>(k)];
    csv += "\n";
  }
  ExportRecord ae;
  ae.kind = "actions";
  ae.file = "export/actions.csv";
  ae.count = frames;
  ae.sample_rate = 0;
  ae.note = absl::StrCat("SIT: hips below ", motion::kSitHipHeightCm, " cm; WALK: hips faster than ", motion::kWalkSpeedMps,
                         " m/s over 0.5 s; STAND otherwise");
  DUET_RETURN_IF_ERROR(WriteWhole(dir + "/" + ae.file, csv, budget));
  DUET_ASSIGN_OR_RETURN(ae.sha256, Sha256File(dir + "/" + ae.file));
  m->exports.push_back(std::move(ae));

  // Face weights per actor, Live Link Face CSV layout, one row per house frame.
  for (const std::string& actor : m->actors) {
    const StreamRecord* face = nullptr;
    for (const StreamRecord& r : m->streams) {
      if (r.kind == "face" && r.actor == actor) face = &r;
    }
    if (face == nullptr) continue;
    DUET_ASSIGN_OR_RETURN(MappedFile map, MappedFile::Open(dir + "/" + face->file));
    DUET_ASSIGN_OR_RETURN(mcap::ScanResult scan, mcap::Scan(map.view()));
    std::vector<std::vector<float>> rows(static_cast<size_t>(frames));
    for (const mcap::Message& msg : scan.messages) {
      duet::v1::FaceWeights fw;
      if (!fw.ParseFromArray(msg.data.data(), static_cast<int>(msg.data.size()))) continue;
      const int64_t k = fw.house_frame() - m->start_frame;
      if (k < 0 || k >= frames || !rows[static_cast<size_t>(k)].empty()) continue;
      rows[static_cast<size_t>(k)].assign(fw.weights().begin(), fw.weights().end());
    }
    const size_t columns = kArkitBlendshapes.size() + kLiveLinkHeadColumns.size();
    std::string out = "Timecode,BlendShapeCount";
    for (const char* n : kArkitBlendshapes) out += std::string(",") + n;
    for (const char* n : kLiveLinkHeadColumns) out += std::string(",") + n;
    out += "\n";
    std::vector<float> last(columns, 0.0f);
    int64_t held = 0;
    char num[32];
    for (int64_t k = 0; k < frames; ++k) {
      const auto& row = rows[static_cast<size_t>(k)];
      if (row.size() == columns) last = row;
      else ++held;
      // Live Link Face writes hh:mm:ss:ff.fff; here ff counts house frames.
      out += Timecode::OfFrameCount(m->start_frame + k, rate).ToString() + ".000," + std::to_string(columns);
      for (float v : last) {
        std::snprintf(num, sizeof num, ",%.6g", static_cast<double>(v));
        out += num;
      }
      out += "\n";
    }
    ExportRecord fe;
    fe.kind = "face";
    fe.file = "export/" + actor + "_face.csv";
    fe.actor = actor;
    fe.source = face->name;
    fe.count = frames;
    fe.sample_rate = 0;
    fe.note = held > 0 ? absl::StrCat(held, " frames without face data repeat the previous row") : "";
    DUET_RETURN_IF_ERROR(WriteWhole(dir + "/" + fe.file, out, budget));
    DUET_ASSIGN_OR_RETURN(fe.sha256, Sha256File(dir + "/" + fe.file));
    m->exports.push_back(std::move(fe));
  }

  nlohmann::ordered_json scen;
  scen["take"] = m->id;
  scen["slate"] = m->slate;
  scen["take_number"] = m->take_number;
  scen["actors"] = m->actors;
  scen["scenario"] = m->scenario;
  scen["notes"] = m->notes;
  scen["house_rate"] = m->house_rate;
  scen["start_timecode"] = m->start_timecode;
  scen["stop_timecode"] = m->stop_timecode;
  scen["frames"] = frames;
  ExportRecord se;
  se.kind = "scenario";
  se.file = "export/scenario.json";
  se.count = 1;
  se.sample_rate = 0;
  DUET_RETURN_IF_ERROR(WriteWhole(dir + "/" + se.file, scen.dump(2) + "\n", budget));
  DUET_ASSIGN_OR_RETURN(se.sha256, Sha256File(dir + "/" + se.file));
  m->exports.push_back(std::move(se));
  return absl::OkStatus();
}

}  // namespace duet
