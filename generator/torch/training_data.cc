#include "generator/torch/training_data.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "absl/strings/str_cat.h"
#include "duet/base/arkit.h"
#include "generator/features/blinks.h"
#include "duet/motion/bvh.h"

namespace duet::gen {
namespace {
constexpr float kPoseStdFloor = 0.05f;  // radians for rotations; the other channels are well above it
}  // namespace

TrainingData::TrainingData(std::vector<Example> examples, int text_dims, uint64_t seed)
    : examples_(std::move(examples)), codec_(examples_.at(0).skeleton), text_dims_(text_dims) {
  std::set<std::string> names;
  std::vector<const std::vector<float>*> mel_rows, face_rows;
  for (const Example& e : examples_) {
    for (const ActorTrack& a : e.actors) {
      names.insert(a.name);
      for (const auto& r : a.mel) mel_rows.push_back(&r);
      for (const auto& r : a.face) face_rows.push_back(&r);
    }
  }
  styles_.assign(names.begin(), names.end());
  mel_ = Scaler::Fit(mel_rows, 1e-2f);
  if (!face_rows.empty()) face_ = Scaler::Fit(face_rows, 1e-2f);
  Prepare();
  // Pose statistics over every frame, in 120-frame crops rebased like training crops (the
  // heading channel is relative to a crop's start). The floor keeps channels that barely move
  // in most takes (legs of standing actors) from blowing rare motion up to thousands of
  // standard deviations.
  (void)seed;
  std::vector<const std::vector<float>*> rows;
  std::vector<std::vector<std::vector<float>>> crops;
  for (const Prepared& p : prepared_) {
    for (size_t a = 0; a < 2; ++a) {
      const int64_t frames = p.pose[a].size(0);
      for (int64_t start = 0; start < frames; start += 60) {
        torch::Tensor c = p.pose[a].narrow(0, start, std::min<int64_t>(120, frames - start)).clone();
        c.select(1, codec_.heading_index()) -= c[0][codec_.heading_index()].item<float>();
        crops.push_back(FromTensor(c));
      }
    }
  }
  for (const auto& c : crops) {
    for (const auto& r : c) rows.push_back(&r);
  }
  pose_ = Scaler::Fit(rows, kPoseStdFloor);
}

TrainingData::TrainingData(std::vector<Example> examples, const TrainingData& fitted)
    : examples_(std::move(examples)), codec_(fitted.codec_.skeleton()), text_dims_(fitted.text_dims_), styles_(fitted.styles_),
      mel_(fitted.mel_), pose_(fitted.pose_), face_(fitted.face_) {
  Prepare();
}

absl::StatusOr<TrainingData> TrainingData::OnScalersOf(std::vector<Example> examples, const TrainingData& fitted) {
  const motion::Skeleton& want = fitted.codec_.skeleton();
  for (const Example& e : examples) {
    if (e.skeleton.channel_count != want.channel_count || e.skeleton.joints.size() != want.joints.size()) {
      return absl::InvalidArgumentError(absl::StrCat(e.name, ": not the training data's skeleton"));
    }
  }
  return TrainingData(std::move(examples), fitted);
}

void TrainingData::Prepare() {
  for (const Example& e : examples_) {
    Prepared p;
    for (size_t i = 0; i < 2; ++i) {
      const ActorTrack& a = e.actors[i];
      p.pose[i] = ToTensor(codec_.Encode(a.bvh, &p.track[i]));
      p.cond[i] = ActorConditioning(a, mel_, e.frames);
      p.mel[i] = mel_.Apply(ToTensor(a.mel));
      if (!a.face.empty()) p.face[i] = face_.Apply(ToTensor(a.face));
      const auto style = std::find(styles_.begin(), styles_.end(), a.name);
      p.style[i] = style == styles_.end() ? 0 : style - styles_.begin();  // a name training never saw: the first style
      // The paper's flag is mutual: each actor's head inside the other's 60-degree arc.
      std::vector<float> f;
      for (size_t t = 0; t < a.facing.size(); ++t) f.push_back(a.facing[t] && e.actors[1 - i].facing[t] ? 1.0f : 0.0f);
      p.facing[i] = torch::tensor(f);
    }
    prepared_.push_back(std::move(p));
  }
}

nlohmann::json TrainingData::Meta() const {
  motion::Bvh skeleton;
  skeleton.skeleton = codec_.skeleton();
  skeleton.frames.assign(1, std::vector<double>(static_cast<size_t>(skeleton.skeleton.channel_count), 0.0));
  nlohmann::json j;
  j["scalers"] = {{"pose", pose_.ToJson()}, {"mel", mel_.ToJson()}};
  if (!face_.mean.empty()) j["scalers"]["face"] = face_.ToJson();
  j["skeleton_bvh"] = motion::WriteBvh(skeleton);
  j["styles"] = styles_;
  // Each actor's own skeleton as their files had it, for output on it (the first take's of each).
  nlohmann::json skeletons = nlohmann::json::object();
  for (const Example& e : examples_) {
    for (const ActorTrack& a : e.actors) {
      if (a.source && !skeletons.contains(a.name)) skeletons[a.name] = SkeletonToJson(*a.source);
    }
  }
  j["skeletons"] = skeletons;
  // Each actor's standing hip height (cm, the mean over their STAND frames; "" over everyone):
  // where the label constraints hold the hips.
  std::map<std::string, std::pair<double, int64_t>> standing;
  std::vector<double> steps;  // ground steps of standing actors, cm per frame
  for (const Example& e : examples_) {
    for (const ActorTrack& a : e.actors) {
      for (size_t t = 0; t < a.bvh.size() && t < a.action.size(); ++t) {
        if (a.action[t] != motion::Action::kStand) continue;
        const motion::Vec3 hips = motion::PoseFromFrame(codec_.skeleton(), a.bvh[t]).translation[0];
        if (t > 0 && a.action[t - 1] == motion::Action::kStand) {
          const motion::Vec3 before = motion::PoseFromFrame(codec_.skeleton(), a.bvh[t - 1]).translation[0];
          steps.push_back(std::hypot(hips[0] - before[0], hips[2] - before[2]));
        }
        const double h = hips[1];
        for (const std::string& who : {a.name, std::string()}) {
          standing[who].first += h;
          ++standing[who].second;
        }
      }
    }
  }
  nlohmann::json standing_hips = nlohmann::json::object();
  for (const auto& [who, sum] : standing) standing_hips[who] = sum.first / static_cast<double>(sum.second);
  j["standing_hips"] = standing_hips;
  // The 95th percentile of those steps: the constraints' limit on a standing actor's step.
  if (!steps.empty()) {
    std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() * 95 / 100), steps.end());
    j["standing_step_p95_cm"] = steps[steps.size() * 95 / 100];
  }
  // The eyes' blinks (features/blinks.h): what the generator draws blinks from.
  std::vector<std::vector<float>> eyes;
  for (const Example& e : examples_) {
    for (const ActorTrack& a : e.actors) {
      if (a.face.empty()) continue;
      for (const char* eye : {"EyeBlinkLeft", "EyeBlinkRight"}) {
        std::vector<float>& w = eyes.emplace_back();
        for (const auto& f : a.face) w.push_back(f[static_cast<size_t>(ArkitIndex(eye))]);
      }
    }
  }
  if (const features::BlinkModel blinks = features::FitBlinks(eyes, 30); !blinks.empty()) j["blinks"] = blinks.ToJson();
  j["text_dims"] = text_dims_;
  j["examples"] = examples_.size();
  int64_t frames = 0;
  for (const Example& e : examples_) frames += e.frames;
  j["frames"] = frames;
  return j;
}

std::pair<size_t, int64_t> TrainingData::Pick(int64_t window, std::mt19937_64& rng) const {
  int64_t total = 0;
  for (const Example& e : examples_) total += std::max<int64_t>(1, e.frames - window + 1);
  int64_t r = std::uniform_int_distribution<int64_t>(0, total - 1)(rng);
  for (size_t i = 0; i < examples_.size(); ++i) {
    const int64_t n = std::max<int64_t>(1, examples_[i].frames - window + 1);
    if (r < n) return {i, r};
    r -= n;
  }
  return {0, 0};
}

torch::Tensor TrainingData::Crop(const Prepared& p, int actor, int64_t start, int64_t window) const {
  torch::Tensor c = p.pose[static_cast<size_t>(actor)].narrow(0, start, window).clone();
  c.select(1, codec_.heading_index()) -= c[0][codec_.heading_index()].item<float>();
  return pose_.Reduce(c);
}

TrainingBatch TrainingData::BodyBatch(int64_t batch, int64_t window, bool partner, std::mt19937_64& rng) const {
  std::vector<torch::Tensor> xs, cs;
  for (int64_t b = 0; b < batch; ++b) {
    const auto [i, start] = Pick(window, rng);
    const Prepared& p = prepared_[i];
    const int first = static_cast<int>(rng() & 1), second = 1 - first;
    if (!partner) {
      xs.push_back(Crop(p, first, start, window));
      cs.push_back(p.cond[static_cast<size_t>(first)].narrow(0, start, window));
      continue;
    }
    xs.push_back(torch::cat({Crop(p, first, start, window), Crop(p, second, start, window)}, 1));
    const RootTrack& me = p.track[static_cast<size_t>(first)];
    const RootTrack& them = p.track[static_cast<size_t>(second)];
    const auto s = static_cast<size_t>(start);
    const torch::Tensor place = PlacementFeatures(me.x[s], me.z[s], me.yaw[s], them.x[s], them.z[s], them.yaw[s]);
    cs.push_back(torch::cat({p.cond[static_cast<size_t>(first)].narrow(0, start, window),
                             p.cond[static_cast<size_t>(second)].narrow(0, start, window),
                             place.unsqueeze(0).expand({window, 4})},
                            1));
  }
  return {torch::stack(xs), torch::stack(cs), {}, {}};
}

TrainingBatch TrainingData::FaceBatch(int64_t batch, int64_t window, std::mt19937_64& rng) const {
  std::vector<torch::Tensor> xs, cs;
  std::vector<int64_t> styles;
  std::vector<float> facing;
  for (int64_t b = 0; b < batch; ++b) {
    const auto [i, start] = Pick(window, rng);
    const Prepared& p = prepared_[i];
    const int me = static_cast<int>(rng() & 1), them = 1 - me;
    xs.push_back(p.face[static_cast<size_t>(me)].narrow(0, start, window));
    cs.push_back(torch::cat({p.mel[static_cast<size_t>(me)].narrow(0, start, window),
                             p.mel[static_cast<size_t>(them)].narrow(0, start, window)},
                            1));
    styles.push_back(p.style[static_cast<size_t>(me)]);
    facing.push_back(p.facing[static_cast<size_t>(me)].narrow(0, start, window).mean().item<float>());
  }
  return {torch::stack(xs), torch::stack(cs), torch::tensor(styles), torch::tensor(facing)};
}

}  // namespace duet::gen
