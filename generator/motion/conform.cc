#include "generator/motion/conform.h"

#include <cmath>
#include <numbers>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"
#include "duet/motion/studio_skeleton.h"

namespace duet::motion {
namespace {

constexpr double kSnapDegrees = 20;  // body axes this close to a skeleton axis are taken as it

double Dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 Cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 Scale(const Vec3& v, double s) { return {v[0] * s, v[1] * s, v[2] * s}; }
double Norm(const Vec3& v) { return std::sqrt(Dot(v, v)); }
Vec3 Unit(const Vec3& v) {
  const double n = Norm(v);
  return n > 0 ? Scale(v, 1 / n) : v;
}

// The signed axis nearest to unit vector v, when within kSnapDegrees of it.
bool SnapToAxis(Vec3* v) {
  int axis = 0;
  for (int a = 1; a < 3; ++a) {
    if (std::abs((*v)[static_cast<size_t>(a)]) > std::abs((*v)[static_cast<size_t>(axis)])) axis = a;
  }
  if (std::abs((*v)[static_cast<size_t>(axis)]) < std::cos(kSnapDegrees * std::numbers::pi / 180)) return false;
  Vec3 s{0, 0, 0};
  s[static_cast<size_t>(axis)] = (*v)[static_cast<size_t>(axis)] > 0 ? 1 : -1;
  *v = s;
  return true;
}

// Source world -> model world: the source's up axis onto +Y by one proper rotation.
Mat3 UpRotation(int axis, int sign) {
  if (axis == 1) return sign > 0 ? Mat3::Identity() : AxisRotation(0, 180);
  if (axis == 2) return AxisRotation(0, sign > 0 ? -90 : 90);  // +Z -> +Y
  return AxisRotation(2, sign > 0 ? 90 : -90);                 // +X -> +Y
}

Mat3 FromColumns(const Vec3& x, const Vec3& y, const Vec3& z) {
  Mat3 m;
  m.m = {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
  return m;
}

bool IsIdentity(const Mat3& m) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (m(r, c) != (r == c ? 1.0 : 0.0)) return false;
    }
  }
  return true;
}

// The child of `hips` on the way from `hips` down to `joint` (-1 when `joint` is not below it).
int ChildTowards(const Skeleton& s, int hips, int joint) {
  while (joint >= 0 && s.joints[static_cast<size_t>(joint)].parent != hips) joint = s.joints[static_cast<size_t>(joint)].parent;
  return joint;
}

// The chain from the root down to `j`, root first.
std::vector<int> Chain(const Skeleton& s, int j) {
  std::vector<int> out;
  for (; j >= 0; j = s.joints[static_cast<size_t>(j)].parent) out.insert(out.begin(), j);
  return out;
}

const char* kChannelText[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};

}  // namespace

absl::StatusOr<SkeletonConformer> SkeletonConformer::Identity(const Skeleton& skeleton) {
  SkeletonConformer c;
  c.source_ = c.model_ = skeleton;
  c.identity_ = true;
  c.up_ = c.basis_ = Mat3::Identity();
  c.reading_.units = "cm";
  c.reading_.joints.fill(-1);
  Bvh rest;
  rest.skeleton = skeleton;
  auto reading = ReadSkeleton(rest);
  if (reading.ok()) c.reading_ = *reading;
  c.model_roles_ = c.reading_.joints;
  for (size_t j = 0; j < skeleton.joints.size(); ++j) c.model_to_source_.push_back(static_cast<int>(j));
  c.reference_.assign(static_cast<size_t>(skeleton.channel_count), 0.0);
  return c;
}

absl::StatusOr<SkeletonConformer> SkeletonConformer::Make(const Bvh& source, const SkeletonReading& reading) {
  const Skeleton& s = source.skeleton;
  const int hips = reading.joint(JointRole::kHips);
  SkeletonConformer c;
  c.source_ = s;
  c.reading_ = reading;
  c.up_ = UpRotation(reading.up_axis, reading.up_sign);

  // The root's axes in the hips' frame: left from the two legs where they part below the hips,
  // up as the motion carries the world's up into the hips' frame (the rest pose's feet-to-head
  // without frames), forward = left x up.
  const std::vector<double> reference = source.frames.empty() ? std::vector<double>(static_cast<size_t>(s.channel_count), 0.0) : source.frames[0];
  const int lf = reading.joint(JointRole::kLeftFoot), rf = reading.joint(JointRole::kRightFoot);
  std::vector<int> lchain = Chain(s, lf), rchain = Chain(s, rf);
  size_t split = 0;
  while (split < lchain.size() && split < rchain.size() && lchain[split] == rchain[split]) ++split;
  const bool below_hips = split > 0 && ChildTowards(s, hips, lf) >= 0 && ChildTowards(s, hips, rf) >= 0;
  if (!below_hips || split >= lchain.size() || split >= rchain.size()) {
    return absl::InvalidArgumentError(absl::StrCat("the feet (", s.joints[static_cast<size_t>(lf)].name, ", ", s.joints[static_cast<size_t>(rf)].name,
                                                   ") are not two legs below the hips (", s.joints[static_cast<size_t>(hips)].name, ")"));
  }
  std::vector<Vec3> local(s.joints.size());  // every joint in the hips' frame at the reference frame
  {
    const WorldPose w = ForwardKinematicsWorld(s, PoseFromFrame(s, reference));
    const Mat3 rt = Transpose(w.rotation[static_cast<size_t>(hips)]);
    for (size_t j = 0; j < s.joints.size(); ++j) local[j] = rt * (w.position[j] - w.position[static_cast<size_t>(hips)]);
  }
  Vec3 left = Unit(local[static_cast<size_t>(lchain[split])] - local[static_cast<size_t>(rchain[split])]);
  if (Norm(left) == 0) return absl::InvalidArgumentError("the two legs start at one point: left and right cannot be told apart");
  Vec3 world_up{0, 0, 0};
  world_up[static_cast<size_t>(reading.up_axis)] = reading.up_sign;
  Vec3 up{0, 0, 0};
  if (source.frames.empty()) {
    const Vec3 feet = Scale(local[static_cast<size_t>(lf)] + local[static_cast<size_t>(rf)], 0.5);
    up = local[static_cast<size_t>(reading.joint(JointRole::kHead))] - feet;
  } else {
    const size_t step = std::max<size_t>(1, source.frames.size() / 100);
    for (size_t f = 0; f < source.frames.size(); f += step) {
      const Mat3 r = ForwardKinematicsWorld(s, PoseFromFrame(s, source.frames[f])).rotation[static_cast<size_t>(hips)];
      up = up + Transpose(r) * world_up;
    }
  }
  up = Unit(up - Scale(left, Dot(up, left)));
  if (Norm(up) == 0) return absl::InvalidArgumentError("the hips' up is along the legs' left-right line: no body frame");
  Vec3 snapped_left = left, snapped_up = up;
  if (SnapToAxis(&snapped_left) && SnapToAxis(&snapped_up) && Dot(snapped_left, snapped_up) == 0) {
    left = snapped_left;
    up = snapped_up;
  }
  c.basis_ = FromColumns(left, up, Cross(left, up));
  DUET_RETURN_IF_ERROR(c.Build(reference));

  // The head's forward in its own frame: where the body faces, carried into the head's frame,
  // averaged over the motion (a head faces where the body does, on the whole).
  const int head = c.model_joint(JointRole::kHead);
  if (!source.frames.empty() && head >= 0) {
    std::vector<std::vector<double>> sampled;  // a hundred frames suffice
    for (size_t f = 0; f < source.frames.size(); f += std::max<size_t>(1, source.frames.size() / 100)) sampled.push_back(source.frames[f]);
    const auto model_frames = c.ToModel(sampled);
    Vec3 fwd{0, 0, 0};
    for (size_t f = 0; f < model_frames.size(); ++f) {
      const WorldPose w = ForwardKinematicsWorld(c.model_, PoseFromFrame(c.model_, model_frames[f]));
      fwd = fwd + Transpose(w.rotation[static_cast<size_t>(head)]) * (w.rotation[0] * Vec3{0, 0, 1});
    }
    fwd = Unit(fwd);
    Vec3 snapped = fwd;
    c.head_forward_ = Norm(fwd) == 0 ? Vec3{0, 0, 1} : SnapToAxis(&snapped) ? snapped : fwd;
  }
  return c;
}

absl::Status SkeletonConformer::Build(const std::vector<double>& reference) {
  const Skeleton& s = source_;
  const int hips = reading_.joint(JointRole::kHips);
  reference_ = reference;
  ancestors_ = Chain(s, hips);
  ancestors_.pop_back();
  const Joint& h = s.joints[static_cast<size_t>(hips)];
  const bool hips_positions = h.position_channel[0] >= 0 && h.position_channel[1] >= 0 && h.position_channel[2] >= 0;
  if (!hips_positions) {
    for (int a : ancestors_) {
      const Joint& j = s.joints[static_cast<size_t>(a)];
      if (j.position_channel[0] >= 0 || j.position_channel[1] >= 0 || j.position_channel[2] >= 0) {
        return absl::InvalidArgumentError(absl::StrCat("the hips (", h.name, ") have no position channels and ", j.name,
                                                       " above them has: name the moving joint as the hips in the skeleton map"));
      }
    }
  }
  const double k = reading_.cm_per_unit;
  const Mat3 bt = Transpose(basis_);
  // The model hierarchy as BVH text, parsed back so that its channel bookkeeping is the parser's.
  std::vector<int> in_model(s.joints.size(), -1);
  std::string text = "HIERARCHY\n";
  std::vector<int> open;  // source joints whose braces are open
  auto num = [](double v) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.12g", v == 0 ? 0.0 : v);
    return std::string(buf);
  };
  auto close_to = [&](int parent) {
    while (!open.empty() && open.back() != parent) {
      const Joint& j = s.joints[static_cast<size_t>(open.back())];
      const std::string pad(open.size() * 2 - 2, ' ');
      if (j.has_end_site) {
        Vec3 e = Scale(j.end_site, k);
        if (open.back() == hips) e = bt * e;
        text += pad + "  End Site\n" + pad + "  {\n" + pad + "    OFFSET " + num(e[0]) + " " + num(e[1]) + " " + num(e[2]) + "\n" + pad + "  }\n";
      }
      text += pad + "}\n";
      open.pop_back();
    }
  };
  int count = 0;
  for (size_t j = 0; j < s.joints.size(); ++j) {
    const Joint& jt = s.joints[j];
    const bool is_hips = static_cast<int>(j) == hips;
    if (!is_hips && (jt.parent < 0 || in_model[static_cast<size_t>(jt.parent)] < 0)) continue;
    in_model[j] = count++;
    model_to_source_.push_back(static_cast<int>(j));
    close_to(is_hips ? -1 : jt.parent);
    const std::string pad(open.size() * 2, ' ');
    Vec3 offset = Scale(jt.offset, k);
    std::vector<ChannelType> channels = jt.channels;
    if (is_hips) {
      offset = up_ * Scale(jt.offset, k);
      channels = {ChannelType::kXposition, ChannelType::kYposition, ChannelType::kZposition};
      if (jt.rotation_count == 3) {
        for (int r = 0; r < 3; ++r) channels.push_back(jt.channels[static_cast<size_t>(jt.rotation_channel[static_cast<size_t>(r)])]);
      } else {
        channels.insert(channels.end(), {ChannelType::kZrotation, ChannelType::kXrotation, ChannelType::kYrotation});
      }
    } else if (jt.parent == hips) {
      offset = bt * offset;
      // Re-expressed in the root's axes, a hips child turns by the basis: it needs rotations.
      if (jt.rotation_count != 3 && !IsIdentity(basis_)) {
        std::erase_if(channels, [](ChannelType c) { return c >= ChannelType::kXrotation; });
        channels.insert(channels.end(), {ChannelType::kZrotation, ChannelType::kXrotation, ChannelType::kYrotation});
      }
    }
    text += pad + (is_hips ? "ROOT " : "JOINT ") + jt.name + "\n" + pad + "{\n" + pad + "  OFFSET " + num(offset[0]) + " " + num(offset[1]) + " " + num(offset[2]) + "\n";
    text += pad + "  CHANNELS " + std::to_string(channels.size());
    for (ChannelType ch : channels) text += std::string(" ") + kChannelText[static_cast<int>(ch)];
    text += "\n";
    open.push_back(static_cast<int>(j));
  }
  close_to(-1);
  text += "MOTION\nFrames: 0\nFrame Time: 0.0333333333333\n";
  auto parsed = ParseBvh(text);
  if (!parsed.ok()) return absl::InternalError(absl::StrCat("the model skeleton: ", parsed.status().message()));
  model_ = parsed->skeleton;
  for (size_t m = 0; m < model_.joints.size(); ++m) {
    if (model_.joints[m].parent == 0) hips_children_.push_back(static_cast<int>(m));
  }
  for (size_t r = 0; r < kJointRoles; ++r) {
    const int j = reading_.joints[r];
    model_roles_[r] = j >= 0 ? in_model[static_cast<size_t>(j)] : -1;
  }
  identity_ = ancestors_.empty() && model_to_source_.size() == s.joints.size() && k == 1 && IsIdentity(up_) && IsIdentity(basis_) &&
              model_.channel_count == s.channel_count;
  for (size_t m = 0; identity_ && m < model_.joints.size(); ++m) identity_ = model_.joints[m].channels == s.joints[m].channels;
  if (identity_) model_ = s;  // the very same offsets, not their printed digits
  return absl::OkStatus();
}

std::vector<std::vector<double>> SkeletonConformer::ToModel(const std::vector<std::vector<double>>& frames) const {
  if (identity_) return frames;
  const double k = reading_.cm_per_unit;
  const Mat3 bt = Transpose(basis_);
  std::vector<std::vector<double>> out;
  out.reserve(frames.size());
  Pose q;
  q.rotation.assign(model_.joints.size(), Mat3::Identity());
  q.translation.resize(model_.joints.size());
  for (const auto& frame : frames) {
    const Pose p = PoseFromFrame(source_, frame);
    Mat3 r = Mat3::Identity();
    Vec3 t{0, 0, 0};
    for (int a : ancestors_) {
      t = t + r * p.translation[static_cast<size_t>(a)];
      r = r * p.rotation[static_cast<size_t>(a)];
    }
    const auto hips = static_cast<size_t>(model_to_source_[0]);
    q.rotation[0] = up_ * r * p.rotation[hips] * basis_;
    q.translation[0] = up_ * Scale(t + r * p.translation[hips], k);
    for (size_t m = 1; m < model_.joints.size(); ++m) {
      const auto j = static_cast<size_t>(model_to_source_[m]);
      q.rotation[m] = p.rotation[j];
      q.translation[m] = Scale(p.translation[j], k);
    }
    for (int m : hips_children_) {
      q.rotation[static_cast<size_t>(m)] = bt * q.rotation[static_cast<size_t>(m)];
      q.translation[static_cast<size_t>(m)] = bt * q.translation[static_cast<size_t>(m)];
    }
    out.push_back(FrameFromPose(model_, q, out.empty() ? nullptr : &out.back()));
  }
  return out;
}

std::vector<std::vector<double>> SkeletonConformer::ToSource(const std::vector<std::vector<double>>& frames) const {
  if (identity_) return frames;
  const double k = reading_.cm_per_unit;
  const Mat3 ut = Transpose(up_), bt = Transpose(basis_);
  Pose p = PoseFromFrame(source_, reference_);
  Mat3 r = Mat3::Identity();
  Vec3 t{0, 0, 0};
  for (int a : ancestors_) {
    t = t + r * p.translation[static_cast<size_t>(a)];
    r = r * p.rotation[static_cast<size_t>(a)];
  }
  const Mat3 rt = Transpose(r);
  std::vector<std::vector<double>> out;
  out.reserve(frames.size());
  for (const auto& frame : frames) {
    const Pose q = PoseFromFrame(model_, frame);
    const auto hips = static_cast<size_t>(model_to_source_[0]);
    p.rotation[hips] = rt * ut * q.rotation[0] * bt;
    p.translation[hips] = rt * (Scale(ut * q.translation[0], 1 / k) - t);
    for (size_t m = 1; m < model_.joints.size(); ++m) {
      const auto j = static_cast<size_t>(model_to_source_[m]);
      const bool child = model_.joints[m].parent == 0;
      p.rotation[j] = child ? basis_ * q.rotation[m] : q.rotation[m];
      p.translation[j] = Scale(child ? basis_ * q.translation[m] : q.translation[m], 1 / k);
    }
    out.push_back(FrameFromPose(source_, p, out.empty() ? &reference_ : &out.back()));
  }
  return out;
}

SkeletonConformer::Saved SkeletonConformer::Save() const {
  Saved out;
  Bvh b;
  b.skeleton = source_;
  b.frames = {reference_};
  out.source_bvh = WriteBvh(b);
  for (size_t r = 0; r < kJointRoles; ++r) {
    if (reading_.joints[r] >= 0) out.joints[JointRoleName(static_cast<JointRole>(r))] = source_.joints[static_cast<size_t>(reading_.joints[r])].name;
  }
  out.units = reading_.units;
  out.cm_per_unit = reading_.cm_per_unit;
  out.up_axis = reading_.up_axis;
  out.up_sign = reading_.up_sign;
  out.basis = basis_.m;
  out.head_forward = head_forward_;
  return out;
}

absl::StatusOr<SkeletonConformer> SkeletonConformer::FromSaved(const Saved& saved) {
  DUET_ASSIGN_OR_RETURN(Bvh b, ParseBvh(saved.source_bvh));
  if (b.frames.size() != 1) return absl::InvalidArgumentError("a saved skeleton has one reference frame");
  SkeletonConformer c;
  c.source_ = b.skeleton;
  c.reading_.joints.fill(-1);
  for (const auto& [role, name] : saved.joints) {
    for (size_t r = 0; r < kJointRoles; ++r) {
      if (role == JointRoleName(static_cast<JointRole>(r))) c.reading_.joints[r] = b.skeleton.Find(name);
    }
  }
  if (c.reading_.joint(JointRole::kHips) < 0) return absl::InvalidArgumentError("a saved skeleton names no hips joint");
  if (!(saved.cm_per_unit > 0) || saved.up_axis < 0 || saved.up_axis > 2) return absl::InvalidArgumentError("a saved skeleton's units or up axis are out of range");
  c.reading_.units = saved.units;
  c.reading_.cm_per_unit = saved.cm_per_unit;
  c.reading_.up_axis = saved.up_axis;
  c.reading_.up_sign = saved.up_sign >= 0 ? 1 : -1;
  c.up_ = UpRotation(c.reading_.up_axis, c.reading_.up_sign);
  c.basis_.m = saved.basis;
  c.head_forward_ = saved.head_forward;
  DUET_RETURN_IF_ERROR(c.Build(b.frames[0]));
  return c;
}

}  // namespace duet::motion
