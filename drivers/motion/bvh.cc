#include "duet/motion/bvh.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <functional>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"

namespace duet::motion {
namespace {

// Splits BVH text into whitespace-separated tokens, remembering each token's line.
class Tokens {
 public:
  explicit Tokens(std::string_view text) : text_(text) {}
  bool Next(std::string_view* tok) {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const size_t start = pos_;
    while (pos_ < text_.size() && !std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
    *tok = text_.substr(start, pos_ - start);
    return true;
  }
  int line() const { return line_; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  int line_ = 1;
};

absl::Status Error(const Tokens& t, const std::string& what) {
  return absl::InvalidArgumentError(absl::StrCat("BVH line ", t.line(), ": ", what));
}

bool ToDouble(std::string_view s, double* v) {
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  return ec == std::errc() && p == s.data() + s.size();
}

const char* kChannelNames[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};

}  // namespace

int Skeleton::Find(std::string_view name) const {
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

absl::StatusOr<Bvh> ParseBvh(std::string_view text) {
  Tokens t(text);
  std::string_view tok;
  Bvh bvh;
  if (!t.Next(&tok) || tok != "HIERARCHY") return Error(t, "expected HIERARCHY");
  std::vector<int> stack;  // open joints; -2 marks an End Site block
  auto read_vec = [&](Vec3* v) -> absl::Status {
    for (double& x : *v) {
      if (!t.Next(&tok) || !ToDouble(tok, &x)) return Error(t, "expected a number");
    }
    return absl::OkStatus();
  };
  int pending = -1;  // joint whose '{' is expected next
  bool pending_end = false;
  while (t.Next(&tok)) {
    // A joint's name, or End Site, opens its block at once (found by the BVH fuzzer: a ROOT
    // without its '{' was taken as a joint of its own).
    if ((pending >= 0 || pending_end) && tok != "{") return Error(t, absl::StrCat("expected '{', not '", std::string(tok), "'"));
    if (tok == "ROOT" || tok == "JOINT") {
      if ((tok == "ROOT") != stack.empty()) return Error(t, "ROOT must be the outermost joint");
      Joint j;
      if (!t.Next(&tok)) return Error(t, "joint without a name");
      for (const char c : tok) {
        if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return Error(t, "a joint name with a control character");
      }
      j.name = std::string(tok);
      j.parent = stack.empty() ? -1 : stack.back();
      if (j.parent == -2) return Error(t, "a joint inside an End Site");
      bvh.skeleton.joints.push_back(std::move(j));
      pending = static_cast<int>(bvh.skeleton.joints.size()) - 1;
    } else if (tok == "End") {
      if (!t.Next(&tok) || tok != "Site") return Error(t, "expected 'End Site'");
      if (stack.empty() || stack.back() < 0) return Error(t, "End Site outside a joint");
      pending_end = true;
    } else if (tok == "{") {
      if (pending_end) {
        stack.push_back(-2);
        pending_end = false;
      } else if (pending >= 0) {
        stack.push_back(pending);
        pending = -1;
      } else {
        return Error(t, "unexpected '{'");
      }
    } else if (tok == "}") {
      if (stack.empty()) return Error(t, "unbalanced '}'");
      stack.pop_back();
      if (stack.empty()) break;  // end of the hierarchy
    } else if (tok == "OFFSET") {
      if (stack.empty()) return Error(t, "OFFSET outside a joint");
      Vec3 v;
      DUET_RETURN_IF_ERROR(read_vec(&v));
      if (stack.back() == -2) {
        Joint& owner = bvh.skeleton.joints[static_cast<size_t>(stack[stack.size() - 2])];
        owner.has_end_site = true;
        owner.end_site = v;
      } else {
        bvh.skeleton.joints[static_cast<size_t>(stack.back())].offset = v;
      }
    } else if (tok == "CHANNELS") {
      if (stack.empty() || stack.back() < 0) return Error(t, "CHANNELS outside a joint");
      Joint& j = bvh.skeleton.joints[static_cast<size_t>(stack.back())];
      double n = 0;
      if (!t.Next(&tok) || !ToDouble(tok, &n) || n < 0 || n > 6) return Error(t, "bad channel count");
      j.first_channel = bvh.skeleton.channel_count;
      for (int c = 0; c < static_cast<int>(n); ++c) {
        if (!t.Next(&tok)) return Error(t, "missing channel name");
        int type = -1;
        for (int k = 0; k < 6; ++k) {
          if (tok == kChannelNames[k]) type = k;
        }
        if (type < 0) return Error(t, absl::StrCat("unknown channel '", std::string(tok), "'"));
        if (type < 3) {
          j.position_channel[static_cast<size_t>(type)] = c;
        } else {
          if (j.rotation_count == 3) return Error(t, "more than three rotation channels");
          j.rotation_axes[static_cast<size_t>(j.rotation_count)] = type - 3;
          j.rotation_channel[static_cast<size_t>(j.rotation_count)] = c;
          ++j.rotation_count;
        }
        j.channels.push_back(static_cast<ChannelType>(type));
      }
      if (j.rotation_count != 0 && j.rotation_count != 3) return Error(t, "a joint needs 0 or 3 rotation channels");
      if (j.rotation_count == 3 && (j.rotation_axes[0] == j.rotation_axes[1] || j.rotation_axes[1] == j.rotation_axes[2] ||
                                    j.rotation_axes[0] == j.rotation_axes[2])) {
        return Error(t, "repeated rotation axis");
      }
      bvh.skeleton.channel_count += static_cast<int>(n);
    } else {
      return Error(t, absl::StrCat("unexpected '", std::string(tok), "'"));
    }
  }
  if (!stack.empty() || bvh.skeleton.joints.empty()) return Error(t, "hierarchy is not closed");
  if (!t.Next(&tok) || tok != "MOTION") return Error(t, "expected MOTION");
  double frames = 0;
  // A whole number of frames, and few enough to hold (found by the BVH fuzzer: 3.4e37 frames).
  constexpr double kMaxFrames = 1e7;  // 23 hours at 120 fps
  if (!t.Next(&tok) || tok != "Frames:" || !t.Next(&tok) || !ToDouble(tok, &frames) || !(frames >= 0) ||
      frames > kMaxFrames || frames != std::floor(frames)) {
    return Error(t, "expected 'Frames: N' (a whole number up to 10000000)");
  }
  if (!t.Next(&tok) || tok != "Frame" || !t.Next(&tok) || tok != "Time:" || !t.Next(&tok) ||
      !ToDouble(tok, &bvh.frame_time) || bvh.frame_time <= 0) {
    return Error(t, "expected 'Frame Time: seconds'");
  }
  const auto want = static_cast<size_t>(frames);
  const auto channels = static_cast<size_t>(bvh.skeleton.channel_count);
  if (want > 0 && channels == 0) return Error(t, "motion frames, but no joint has channels");
  // Room for what the text can hold, not for what it claims: a value takes at least two bytes
  // (found by the BVH fuzzer: 4.5 million frames claimed by 127 bytes took seconds to allocate).
  bvh.frames.reserve(std::min(want, text.size() / (2 * std::max<size_t>(channels, 1)) + 1));
  for (size_t i = 0; i < want; ++i) {
    std::vector<double> f(channels);
    for (double& v : f) {
      if (!t.Next(&tok) || !ToDouble(tok, &v)) return Error(t, "motion data ends early or is not a number");
    }
    bvh.frames.push_back(std::move(f));
  }
  return bvh;
}

absl::StatusOr<Bvh> ReadBvhFile(const std::string& path) {
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  auto bvh = ParseBvh(text);
  if (!bvh.ok()) return absl::Status(bvh.status().code(), absl::StrCat(path, ": ", bvh.status().message()));
  return bvh;
}

std::string WriteBvh(const Bvh& bvh) {
  std::string out = "HIERARCHY\n";
  const auto& joints = bvh.skeleton.joints;
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof buf, "%.10g", v == 0 ? 0.0 : v);
    return std::string(buf);
  };
  // Children of each joint, in file order.
  std::vector<std::vector<int>> children(joints.size());
  for (size_t i = 0; i < joints.size(); ++i) {
    if (joints[i].parent >= 0) children[static_cast<size_t>(joints[i].parent)].push_back(static_cast<int>(i));
  }
  std::function<void(int, int)> emit = [&](int j, int depth) {
    const Joint& jt = joints[static_cast<size_t>(j)];
    const std::string pad(static_cast<size_t>(depth) * 2, ' ');
    out += pad + (jt.parent < 0 ? "ROOT " : "JOINT ") + jt.name + "\n" + pad + "{\n";
    out += pad + "  OFFSET " + num(jt.offset[0]) + " " + num(jt.offset[1]) + " " + num(jt.offset[2]) + "\n";
    out += pad + "  CHANNELS " + std::to_string(jt.channels.size());
    for (ChannelType c : jt.channels) out += std::string(" ") + kChannelNames[static_cast<int>(c)];
    out += "\n";
    for (int c : children[static_cast<size_t>(j)]) emit(c, depth + 1);
    if (jt.has_end_site) {
      out += pad + "  End Site\n" + pad + "  {\n" + pad + "    OFFSET " + num(jt.end_site[0]) + " " +
             num(jt.end_site[1]) + " " + num(jt.end_site[2]) + "\n" + pad + "  }\n";
    }
    out += pad + "}\n";
  };
  emit(0, 0);
  out += "MOTION\nFrames: " + std::to_string(bvh.frames.size()) + "\nFrame Time: " + num(bvh.frame_time) + "\n";
  for (const auto& f : bvh.frames) {
    for (size_t i = 0; i < f.size(); ++i) {
      if (i) out += ' ';
      out += num(f[i]);
    }
    out += '\n';
  }
  return out;
}

Pose PoseFromFrame(const Skeleton& s, const std::vector<double>& frame) {
  Pose p;
  p.rotation.resize(s.joints.size());
  p.translation.resize(s.joints.size());
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const Joint& j = s.joints[i];
    const double* v = frame.data() + j.first_channel;
    Vec3 pos = j.offset;
    for (int a = 0; a < 3; ++a) {
      if (j.position_channel[static_cast<size_t>(a)] >= 0) pos[static_cast<size_t>(a)] = v[j.position_channel[static_cast<size_t>(a)]];
    }
    p.translation[i] = pos;
    if (j.rotation_count == 3) {
      Vec3 deg{v[j.rotation_channel[0]], v[j.rotation_channel[1]], v[j.rotation_channel[2]]};
      p.rotation[i] = EulerToMatrix(j.rotation_axes, deg);
    }
  }
  return p;
}

std::vector<double> FrameFromPose(const Skeleton& s, const Pose& pose, const std::vector<double>* previous) {
  std::vector<double> f(static_cast<size_t>(s.channel_count), 0.0);
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const Joint& j = s.joints[i];
    double* v = f.data() + j.first_channel;
    for (int a = 0; a < 3; ++a) {
      if (j.position_channel[static_cast<size_t>(a)] >= 0) v[j.position_channel[static_cast<size_t>(a)]] = pose.translation[i][static_cast<size_t>(a)];
    }
    if (j.rotation_count == 3) {
      Vec3 near{};
      const Vec3* near_ptr = nullptr;
      if (previous != nullptr) {
        const double* pv = previous->data() + j.first_channel;
        near = {pv[j.rotation_channel[0]], pv[j.rotation_channel[1]], pv[j.rotation_channel[2]]};
        near_ptr = &near;
      }
      const Vec3 deg = MatrixToEuler(j.rotation_axes, pose.rotation[i], near_ptr);
      for (int k = 0; k < 3; ++k) v[j.rotation_channel[static_cast<size_t>(k)]] = deg[static_cast<size_t>(k)];
    }
  }
  return f;
}

std::vector<Vec3> ForwardKinematics(const Skeleton& s, const Pose& pose) {
  std::vector<Mat3> global_rot(s.joints.size());
  std::vector<Vec3> global_pos(s.joints.size());
  for (size_t i = 0; i < s.joints.size(); ++i) {
    const int parent = s.joints[i].parent;
    if (parent < 0) {
      global_rot[i] = pose.rotation[i];
      global_pos[i] = pose.translation[i];
    } else {
      const auto pi = static_cast<size_t>(parent);
      global_rot[i] = global_rot[pi] * pose.rotation[i];
      global_pos[i] = global_pos[pi] + global_rot[pi] * pose.translation[i];
    }
  }
  return global_pos;
}

absl::StatusOr<Bvh> ResampleBvh(const Bvh& in, double frame_time) {
  if (!(frame_time > 0) || !(in.frame_time > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("BVH frame times must be positive (", in.frame_time, " to ", frame_time, ")"));
  }
  Bvh out;
  out.skeleton = in.skeleton;
  out.frame_time = frame_time;
  // BVH files print the frame time to about 7 digits (0.0333333 for 30 fps): within 10 ppm it is
  // the same rate, not a resampling.
  if (std::abs(in.frame_time - frame_time) <= 1e-5 * frame_time || in.frames.size() < 2) {
    out.frames = in.frames;
    return out;
  }
  const Skeleton& sk = in.skeleton;
  std::vector<Pose> poses;
  poses.reserve(in.frames.size());
  for (const auto& f : in.frames) poses.push_back(PoseFromFrame(sk, f));
  const double duration = static_cast<double>(in.frames.size() - 1) * in.frame_time;
  const int64_t n = static_cast<int64_t>(std::floor(duration / frame_time + 1e-9)) + 1;
  out.frames.reserve(static_cast<size_t>(n));
  for (int64_t k = 0; k < n; ++k) {
    const double s = static_cast<double>(k) * frame_time / in.frame_time;
    const size_t i0 = std::min(static_cast<size_t>(std::floor(s + 1e-9)), in.frames.size() - 2);
    const double u = std::clamp(s - static_cast<double>(i0), 0.0, 1.0);
    const Pose& a = poses[i0];
    const Pose& b = poses[i0 + 1];
    Pose p;
    p.rotation.resize(sk.joints.size());
    p.translation.resize(sk.joints.size());
    for (size_t j = 0; j < sk.joints.size(); ++j) {
      const Vec3 w = LogMap(Transpose(a.rotation[j]) * b.rotation[j]);
      p.rotation[j] = a.rotation[j] * ExpMap(Vec3{w[0] * u, w[1] * u, w[2] * u});
      for (int c = 0; c < 3; ++c) p.translation[j][c] = a.translation[j][c] * (1 - u) + b.translation[j][c] * u;
    }
    out.frames.push_back(FrameFromPose(sk, p, out.frames.empty() ? nullptr : &out.frames.back()));
  }
  return out;
}

}  // namespace duet::motion
