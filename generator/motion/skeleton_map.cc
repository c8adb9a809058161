#include "generator/motion/skeleton_map.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace duet::motion {
namespace {

// The mapping table: per role, the joint names of each convention, normalized
// (NormalizedJointName). Vicon Blade and Shogun, Mixamo and the studio skeleton use Hips, Head,
// LeftHand, LeftFoot; Bandai Namco's motion dataset Hips, Head, Hand_L, Foot_L (under a static
// joint_Root); CMU's converted BVHs hip, head, lHand, lFoot (or LeftHand, LeftFoot); others
// Pelvis, L_Wrist, LeftAnkle.
struct RoleNames {
  JointRole role;
  std::vector<std::string> names;
};
const std::vector<RoleNames>& Table() {
  static const std::vector<RoleNames> table = {
      {JointRole::kHips, {"hips", "hip", "pelvis", "hipsjnt", "bip01pelvis", "root"}},
      {JointRole::kHead, {"head", "headjnt", "bip01head", "headtop"}},
      {JointRole::kLeftHand, {"lefthand", "handl", "lhand", "lwrist", "leftwrist", "wristl", "bip01lhand"}},
      {JointRole::kRightHand, {"righthand", "handr", "rhand", "rwrist", "rightwrist", "wristr", "bip01rhand"}},
      {JointRole::kLeftFoot, {"leftfoot", "footl", "lfoot", "lankle", "leftankle", "anklel", "bip01lfoot"}},
      {JointRole::kRightFoot, {"rightfoot", "footr", "rfoot", "rankle", "rightankle", "ankler", "bip01rfoot"}},
  };
  return table;
}

// World positions of the rest pose (every channel 0: offsets only).
std::vector<Vec3> RestPositions(const Skeleton& s) {
  Pose rest;
  rest.rotation.assign(s.joints.size(), EulerToMatrix({0, 1, 2}, {0, 0, 0}));
  rest.translation.resize(s.joints.size());
  for (size_t j = 0; j < s.joints.size(); ++j) rest.translation[j] = s.joints[j].offset;
  return ForwardKinematics(s, rest);
}

bool Moves(const Bvh& bvh, const Joint& j) {
  for (int a = 0; a < 3; ++a) {
    const int c = j.position_channel[static_cast<size_t>(a)];
    if (c < 0) continue;
    const int index = j.first_channel + c;
    double lo = INFINITY, hi = -INFINITY;
    for (const auto& f : bvh.frames) {
      if (static_cast<size_t>(index) >= f.size()) continue;
      lo = std::min(lo, f[static_cast<size_t>(index)]);
      hi = std::max(hi, f[static_cast<size_t>(index)]);
    }
    if (hi - lo > 1e-6) return true;
  }
  return false;
}

}  // namespace

const char* JointRoleName(JointRole r) {
  switch (r) {
    case JointRole::kHips: return "hips";
    case JointRole::kHead: return "head";
    case JointRole::kLeftHand: return "left_hand";
    case JointRole::kRightHand: return "right_hand";
    case JointRole::kLeftFoot: return "left_foot";
    case JointRole::kRightFoot: return "right_foot";
  }
  return "?";
}

std::string SkeletonReading::UpName() const {
  return absl::StrCat(up_sign > 0 ? "+" : "-", std::string(1, static_cast<char>('X' + up_axis)));
}

std::string NormalizedJointName(const std::string& name) {
  const size_t colon = name.rfind(':');
  const std::string base = colon == std::string::npos ? name : name.substr(colon + 1);
  std::string out;
  for (char c : base) {
    if (std::isalnum(static_cast<unsigned char>(c))) out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out;
}

absl::StatusOr<SkeletonReading> ReadSkeleton(const Bvh& bvh, const std::map<std::string, std::string>& overrides) {
  const Skeleton& s = bvh.skeleton;
  if (s.joints.empty()) return absl::InvalidArgumentError("the skeleton has no joints");
  SkeletonReading r;
  r.joints.fill(-1);
  for (const auto& [role, name] : overrides) {
    int found = -1;
    for (size_t j = 0; j < s.joints.size() && found < 0; ++j) {
      if (s.joints[j].name == name) found = static_cast<int>(j);
    }
    bool known = false;
    for (size_t k = 0; k < kJointRoles; ++k) {
      if (role != JointRoleName(static_cast<JointRole>(k))) continue;
      known = true;
      if (found < 0) return absl::InvalidArgumentError(absl::StrCat("the skeleton map names ", role, " \"", name, "\": no such joint"));
      r.joints[k] = found;
    }
    if (!known) return absl::InvalidArgumentError(absl::StrCat("the skeleton map's \"", role, "\": not a role (hips, head, left_hand, right_hand, left_foot, right_foot)"));
  }
  for (const RoleNames& row : Table()) {
    int& slot = r.joints[static_cast<size_t>(row.role)];
    if (slot >= 0) continue;
    // The first joint, in the table's order of names, then the file's.
    for (const std::string& want : row.names) {
      for (size_t j = 0; j < s.joints.size() && slot < 0; ++j) {
        if (NormalizedJointName(s.joints[j].name) != want) continue;
        // A root that never moves (Bandai's joint_Root) is not the hips.
        if (row.role == JointRole::kHips && want == "root" && !Moves(bvh, s.joints[j])) continue;
        slot = static_cast<int>(j);
      }
      if (slot >= 0) break;
    }
  }
  int& hips = r.joints[static_cast<size_t>(JointRole::kHips)];
  if (hips < 0) {
    for (size_t j = 0; j < s.joints.size() && hips < 0; ++j) {
      if (s.joints[j].position_channel[0] >= 0 || s.joints[j].position_channel[1] >= 0 || s.joints[j].position_channel[2] >= 0) {
        if (Moves(bvh, s.joints[j])) hips = static_cast<int>(j);
      }
    }
  }
  if (hips > 0 && s.joints[0].position_channel[1] >= 0 && !Moves(bvh, s.joints[0])) {
    r.warnings.push_back(absl::StrCat("root joint ", s.joints[0].name, " never moves: the hips are ", s.joints[static_cast<size_t>(hips)].name));
  }
  std::vector<std::string> missing;
  for (size_t k = 0; k < kJointRoles; ++k) {
    if (r.joints[k] >= 0) continue;
    missing.push_back(absl::StrCat(JointRoleName(static_cast<JointRole>(k)), " (looked for ",
                                   absl::StrJoin(Table()[k].names, ", "), ")"));
  }
  if (!missing.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("the skeleton has no joint for ", absl::StrJoin(missing, "; "),
                                                   ": name them in the skeleton map"));
  }
  // Units from the bones' length head to foot; up from the
  // motion (a rest pose need not stand upright: Bandai's lies along X), the mean over the frames
  // of feet to head, the rest pose's when there is no frame.
  const size_t head_j = static_cast<size_t>(r.joint(JointRole::kHead));
  const size_t lf_j = static_cast<size_t>(r.joint(JointRole::kLeftFoot));
  const size_t rf_j = static_cast<size_t>(r.joint(JointRole::kRightFoot));
  auto feet_to_head = [&](const std::vector<Vec3>& p) {
    Vec3 v{};
    for (size_t a = 0; a < 3; ++a) v[a] = p[head_j][a] - (p[lf_j][a] + p[rf_j][a]) / 2;
    return v;
  };
  const Vec3 rest_vec = feet_to_head(RestPositions(s));
  Vec3 up = bvh.frames.empty() ? rest_vec : Vec3{0, 0, 0};
  const size_t step = std::max<size_t>(1, bvh.frames.size() / 200);  // a few hundred frames suffice
  for (size_t f = 0; f < bvh.frames.size(); f += step) {
    const Vec3 v = feet_to_head(ForwardKinematics(s, PoseFromFrame(s, bvh.frames[f])));
    for (size_t a = 0; a < 3; ++a) up[a] += v[a];
  }
  int axis = 0;
  for (int a = 1; a < 3; ++a) {
    if (std::abs(up[static_cast<size_t>(a)]) > std::abs(up[static_cast<size_t>(axis)])) axis = a;
  }
  r.up_axis = axis;
  r.up_sign = up[static_cast<size_t>(axis)] >= 0 ? 1 : -1;
  // The length of the bones from the head down to the hips and on to a foot does not depend on
  // the pose (a rest pose need not stand: Bandai's joints carry their orientation in the motion).
  const std::vector<double> first = bvh.frames.empty() ? std::vector<double>(static_cast<size_t>(s.channel_count), 0.0) : bvh.frames[0];
  const Pose pose = PoseFromFrame(s, first);
  auto bone = [&](size_t j) { const Vec3& t = pose.translation[j]; return std::sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2]); };
  auto chain_to = [&](size_t from, size_t to) {  // bone lengths from `from` up to its ancestor `to`
    double sum = 0;
    for (size_t j = from; j != to && s.joints[j].parent >= 0; j = static_cast<size_t>(s.joints[j].parent)) sum += bone(j);
    return sum;
  };
  const auto hips_j = static_cast<size_t>(hips);
  const double length = chain_to(head_j, hips_j) + (chain_to(lf_j, hips_j) + chain_to(rf_j, hips_j)) / 2;
  if (length >= 0.8 && length <= 2.5) {
    r.units = "m";
    r.cm_per_unit = 100;
  } else if (length >= 40 && length < 99) {
    r.units = "in";
    r.cm_per_unit = 2.54;
  } else if (length >= 99 && length <= 250) {
    r.units = "cm";
    r.cm_per_unit = 1;
  } else if (length >= 800 && length <= 2500) {
    r.units = "mm";
    r.cm_per_unit = 0.1;
  } else {
    return absl::InvalidArgumentError(absl::StrCat("the bones from head to foot are ", length,
                                                   " units long: no unit (m, cm, mm, in) makes that a person"));
  }
  return r;
}

}  // namespace duet::motion
