// Generate: windowed DDIM sampling of the body (both actors jointly, or one at a time for the
// single-person ablation) and then the face, from checkpoints written by Train.

#include "generator/generator.h"

#include <chrono>
#include <cmath>
#include <numbers>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/arkit.h"
#include "duet/base/status_macros.h"
#include "generator/features/audio_io.h"
#include "generator/features/blinks.h"
#include "generator/features/mel.h"
#include "generator/motion/constraints.h"
#include "generator/motion/representation.h"
#include "generator/torch/common.h"
#include "generator/torch/diffusion.h"

namespace duet::gen {
namespace {

using Clock = std::chrono::steady_clock;
// A standing actor's largest ground step per frame for models trained before the data's was kept
// (the simulated studio takes' 95th percentile: 0.039 cm, docs/generator.md "Label constraints").
constexpr double kStandingStepCm = 0.04;
double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Windows [a, b) of `window` frames covering [0, frames), each overlapping the last by `overlap`.
std::vector<std::pair<int64_t, int64_t>> Windows(int64_t frames, int64_t window, int64_t overlap) {
  std::vector<std::pair<int64_t, int64_t>> out;
  for (int64_t a = 0;; a += window - overlap) {
    const int64_t b = std::min(frames, a + window);
    out.emplace_back(a, b);
    if (b == frames) break;
  }
  return out;
}

class TorchGenerator final : public Generator {
 public:
  absl::Status Open(const std::string& body_path, const std::string& face_path) {
    info_.body_path = body_path;
    info_.face_path = face_path;
    DUET_ASSIGN_OR_RETURN(body_meta_, ReadCheckpointMeta(body_path));
    const std::string kind = body_meta_.value("kind", "");
    if (kind != "body" && kind != "body-solo") return absl::InvalidArgumentError(absl::StrCat(body_path, ": a ", kind, " model, not a body model"));
    body_config_ = BodyConfigFromJson(body_meta_.at("config"));
    body_ = BodyDenoiser(body_config_);
    DUET_RETURN_IF_ERROR(LoadCheckpoint(body_path, body_.ptr().get()).status());
    body_->eval();
    DUET_ASSIGN_OR_RETURN(motion::Bvh sk, motion::ParseBvh(body_meta_.at("skeleton_bvh").get<std::string>()));
    codec_ = std::make_unique<PoseVectorCodec>(sk.skeleton);
    // The actors' own skeletons (models trained before they were kept: the model's, as it is).
    if (body_meta_.contains("skeletons")) {
      for (const auto& [name, saved] : body_meta_["skeletons"].items()) {
        auto c = SkeletonFromJson(saved);
        if (!c.ok()) return absl::InvalidArgumentError(absl::StrCat(body_path, ": skeleton of ", name, ": ", c.status().message()));
        if (!Fits(c->model())) return absl::InvalidArgumentError(absl::StrCat(body_path, ": skeleton of ", name, " does not fit the model's"));
        skeletons_.emplace_back(name, std::make_shared<const motion::SkeletonConformer>(*std::move(c)));
      }
    }
    if (skeletons_.empty()) {
      DUET_ASSIGN_OR_RETURN(motion::SkeletonConformer own, motion::SkeletonConformer::Identity(sk.skeleton));
      skeletons_.emplace_back("", std::make_shared<const motion::SkeletonConformer>(std::move(own)));
    }
    pose_ = Scaler::FromJson(body_meta_["scalers"]["pose"]);
    if (static_cast<int64_t>(pose_.mean.size()) != codec_->dims() || pose_.active_dims() != body_config_.pose_dims) {
      return absl::InvalidArgumentError(absl::StrCat(body_path, ": skeleton, scalers and config disagree"));
    }
    mel_ = Scaler::FromJson(body_meta_["scalers"]["mel"]);
    text_dims_ = body_meta_.value("text_dims", 8);
    body_schedule_ = NoiseSchedule::Linear(body_config_.diffusion_steps, body_config_.beta_start, body_config_.beta_end);
    info_.partner = body_config_.partner;
    for (const auto& p : body_->parameters()) info_.body_parameters += p.numel();
    info_.body_summary = absl::StrCat(kind, ": ", body_config_.layers, " layers x ", body_config_.channels, " channels, ",
                                      info_.body_parameters, " parameters, ", body_meta_.value("step", 0), " steps");
    if (!face_path.empty()) {
      DUET_ASSIGN_OR_RETURN(face_meta_, ReadCheckpointMeta(face_path));
      if (face_meta_.value("kind", "") != "face") return absl::InvalidArgumentError(absl::StrCat(face_path, ": not a face model"));
      face_config_ = FaceConfigFromJson(face_meta_.at("config"));
      face_ = FaceDenoiser(face_config_);
      DUET_RETURN_IF_ERROR(LoadCheckpoint(face_path, face_.ptr().get()).status());
      face_->eval();
      face_scaler_ = Scaler::FromJson(face_meta_["scalers"]["face"]);
      face_mel_ = Scaler::FromJson(face_meta_["scalers"]["mel"]);
      styles_ = face_meta_.value("styles", std::vector<std::string>{});
      face_schedule_ = NoiseSchedule::Linear(face_config_.diffusion_steps, face_config_.beta_start, face_config_.beta_end);
      if (face_meta_.contains("blinks")) {
        DUET_ASSIGN_OR_RETURN(blinks_, features::BlinkModel::FromJson(face_meta_["blinks"]));
      }
      for (const auto& p : face_->parameters()) info_.face_parameters += p.numel();
      info_.face_summary = absl::StrCat("face: ", face_config_.layers, " layers x ", face_config_.channels, " channels, ",
                                        info_.face_parameters, " parameters, ", face_meta_.value("step", 0), " steps",
                                        blinks_.empty() ? std::string()
                                                        : absl::StrFormat(", blinks drawn from its data's (%.1f a minute)", blinks_.per_minute()));
    }
    return absl::OkStatus();
  }

  ModelInfo Info() const override { return info_; }
  void SetThreads(int threads) override { SetGeneratorThreads(threads); }

  absl::StatusOr<GenerateResult> Generate(const Example& in, const std::array<Placement, 2>& place,
                                          const GenerateOptions& o) override {
    const int64_t frames = in.frames;
    if (frames < 1) return absl::InvalidArgumentError("nothing to generate: no frames");
    if (o.window < 32 || o.overlap < 0 || o.overlap * 2 > o.window) return absl::InvalidArgumentError("window must be >= 32 and overlap at most half of it");
    for (const ActorTrack& a : in.actors) {
      if (static_cast<int64_t>(a.mel.size()) < frames) return absl::InvalidArgumentError(absl::StrCat(a.name, ": fewer audio frames than ", frames));
    }
    c10::InferenceMode guard;
    const auto start = Clock::now();
    GenerateResult result;
    result.skeleton = codec_->skeleton();
    for (size_t i = 0; i < 2; ++i) result.source[i] = SourceFor(in.actors[i]);
    result.stats.frames = frames;
    at::Generator gen = at::detail::createCPUGenerator(o.seed);

    // Conditioning per actor: text and actions default to zeros / STAND.
    std::array<torch::Tensor, 2> cond;
    for (size_t i = 0; i < 2; ++i) {
      ActorTrack a = in.actors[i];
      a.text.resize(static_cast<size_t>(frames), std::vector<float>(static_cast<size_t>(text_dims_), 0.0f));
      for (auto& row : a.text) row.resize(static_cast<size_t>(text_dims_), 0.0f);
      a.action.resize(static_cast<size_t>(frames), motion::Action::kStand);
      cond[i] = ActorConditioning(a, mel_, frames);
    }
    // P: the full pose vector; M: the dims the model samples (the rest are constant).
    const int64_t P = codec_->dims(), M = body_config_.pose_dims, H = codec_->heading_index();
    std::array<torch::Tensor, 2> raw = {torch::zeros({frames, P}), torch::zeros({frames, P})};
    std::array<std::vector<double>, 2> xs, zs;
    for (size_t i = 0; i < 2; ++i) {
      xs[i].assign(static_cast<size_t>(frames), place[i].x);
      zs[i].assign(static_cast<size_t>(frames), place[i].z);
    }
    auto integrate = [&](size_t i, int64_t from, int64_t to) {
      auto acc = raw[i].accessor<float, 2>();
      for (int64_t t = std::max<int64_t>(1, from); t < to; ++t) {
        const double yaw = place[i].yaw + acc[t][H], c = std::cos(yaw), s = std::sin(yaw);
        const double vx = acc[t][1], vz = acc[t][2];
        xs[i][static_cast<size_t>(t)] = xs[i][static_cast<size_t>(t - 1)] + c * vx + s * vz;
        zs[i][static_cast<size_t>(t)] = zs[i][static_cast<size_t>(t - 1)] - s * vx + c * vz;
      }
    };

    // Windows [a, b): each after the first in-paints its first `overlap` frames from the last.
    const std::vector<std::pair<int64_t, int64_t>> windows = Windows(frames, o.window, o.overlap);
    const std::vector<size_t> groups = body_config_.partner ? std::vector<size_t>{2} : std::vector<size_t>{0, 1};
    const double body_share = face_ ? 0.8 : 1.0;
    const auto body_start = Clock::now();
    int64_t done_windows = 0;
    const int64_t total_windows = static_cast<int64_t>(windows.size() * groups.size());
    for (size_t w = 0; w < windows.size(); ++w) {
      const auto [a, b] = windows[w];
      const int64_t len = b - a, known = w == 0 ? 0 : std::min<int64_t>(o.overlap, len);
      for (size_t g : groups) {
        const std::vector<size_t> who = g == 2 ? std::vector<size_t>{0, 1} : std::vector<size_t>{g};
        std::vector<torch::Tensor> known_parts, cond_parts;
        std::vector<float> base;
        for (size_t i : who) {
          const float h = raw[i][a][H].item<float>();
          base.push_back(w == 0 ? 0.0f : h);
          torch::Tensor k = raw[i].narrow(0, a, len).clone();
          k.select(1, H) -= base.back();
          known_parts.push_back(pose_.Reduce(k));
          cond_parts.push_back(cond[i].narrow(0, a, len));
        }
        if (g == 2) {
          const auto sa = static_cast<size_t>(a);
          const double yaw0 = place[0].yaw + base[0], yaw1 = place[1].yaw + base[1];
          cond_parts.push_back(PlacementFeatures(xs[0][sa], zs[0][sa], yaw0, xs[1][sa], zs[1][sa], yaw1).unsqueeze(0).expand({len, 4}));
        }
        const torch::Tensor c = torch::cat(cond_parts, 1).unsqueeze(0);
        DdimOptions d;
        d.steps = o.body_steps;
        d.eta = o.eta;
        d.clip_x0 = 6;
        const int64_t dims = M * static_cast<int64_t>(who.size());
        if (known > 0) {
          d.known = torch::cat(known_parts, 1).unsqueeze(0);
          d.known_mask = torch::zeros({1, len, dims}, torch::kBool);
          d.known_mask.narrow(1, 0, known).fill_(true);
        }
        d.cancelled = [&o] { return o.cancel != nullptr && o.cancel->load(); };
        d.on_step = [&](int64_t s, int64_t n) {
          if (o.progress) o.progress(body_share * (static_cast<double>(done_windows) + static_cast<double>(s) / static_cast<double>(n)) / static_cast<double>(total_windows), "body");
        };
        const Denoiser denoise = [&](const torch::Tensor& x_t, int64_t t) {
          ++result.stats.body_calls;
          return body_->forward(x_t, torch::full({1}, t, torch::kLong), c);
        };
        const torch::Tensor x = SampleDdim(body_schedule_, denoise, Prediction::kEpsilon, {1, len, dims}, d, gen);
        if (!x.defined()) return absl::CancelledError("generation cancelled");
        for (size_t k = 0; k < who.size(); ++k) {
          torch::Tensor v = pose_.Expand(x[0].narrow(1, static_cast<int64_t>(k) * M, M));
          v.select(1, H) += base[k];
          raw[who[k]].narrow(0, a + known, len - known).copy_(v.narrow(0, known, len - known));
          integrate(who[k], a + known, b);
        }
        ++done_windows;
      }
      result.stats.body_gmac += static_cast<double>(groups.size()) * static_cast<double>(o.body_steps) * BodyMacs(body_config_, len) * 1e-9;
    }
    for (size_t i = 0; i < 2; ++i) {
      result.bvh[i] = codec_->Decode(FromTensor(raw[i]), place[i].x, place[i].z, place[i].yaw);
      if (o.action_constraints) {
        std::vector<motion::Action> actions = in.actors[i].action;
        actions.resize(static_cast<size_t>(frames), motion::Action::kStand);
        motion::ActionConstraints limits;
        limits.max_step_cm = body_meta_.value("standing_step_p95_cm", kStandingStepCm);
        motion::ConstrainToActions(codec_->skeleton(), &result.bvh[i], actions, StandingHeight(in.actors[i].name), limits);
      }
    }
    result.stats.body_seconds = Since(body_start);

    if (face_) {
      const auto face_start = Clock::now();
      DUET_RETURN_IF_ERROR(GenerateFace(in, result, o, gen, body_share));
      result.stats.face_seconds = Since(face_start);
    }
    result.stats.total_seconds = Since(start);
    if (o.progress) o.progress(1.0, "done");
    return result;
  }

 private:
  bool Fits(const motion::Skeleton& s) const {
    const motion::Skeleton& m = codec_->skeleton();
    if (s.channel_count != m.channel_count || s.joints.size() != m.joints.size()) return false;
    for (size_t j = 0; j < s.joints.size(); ++j) {
      if (s.joints[j].channels != m.joints[j].channels || s.joints[j].parent != m.joints[j].parent) return false;
    }
    return true;
  }
  // The actor's standing hip height from training (cm); 0 when the model has none (trained before
  // it was kept): the constraints then take the generated STAND frames' median.
  double StandingHeight(const std::string& name) const {
    if (!body_meta_.contains("standing_hips")) return 0;
    const nlohmann::json& s = body_meta_["standing_hips"];
    if (s.contains(name)) return s[name].get<double>();
    return s.contains("") ? s[""].get<double>() : 0;
  }
  std::shared_ptr<const motion::SkeletonConformer> SourceFor(const ActorTrack& a) const {
    if (a.source && Fits(a.source->model())) return a.source;
    for (const auto& [name, c] : skeletons_) {
      if (name == a.name) return c;
    }
    return skeletons_.front().second;
  }

  absl::Status GenerateFace(const Example& in, GenerateResult& result, const GenerateOptions& o, at::Generator& gen,
                            double body_share) {
    const int64_t frames = in.frames;
    std::array<std::vector<uint8_t>, 2> facing;
    for (size_t i = 0; i < 2; ++i) {
      const motion::SkeletonConformer& c = *result.source[i];
      facing[i] = FacingFlags(result.skeleton, result.bvh[i], result.bvh[1 - i], c.model_joint(motion::JointRole::kHead), c.head_forward());
    }
    std::array<torch::Tensor, 2> mel;
    for (size_t i = 0; i < 2; ++i) mel[i] = face_mel_.Apply(ToTensor(in.actors[i].mel).narrow(0, 0, frames));
    std::vector<int64_t> style;
    for (size_t i = 0; i < 2; ++i) {
      const auto it = std::find(styles_.begin(), styles_.end(), in.actors[i].name);
      style.push_back(it != styles_.end() ? it - styles_.begin() : static_cast<int64_t>(i) % face_config_.styles);
    }
    const torch::Tensor style_t = torch::tensor(style);
    const int64_t window = o.window, overlap = std::min<int64_t>(o.overlap, 30);
    torch::Tensor out = torch::zeros({2, frames, face_config_.face_dims});
    const std::vector<std::pair<int64_t, int64_t>> windows = Windows(frames, window, overlap);
    for (size_t w = 0; w < windows.size(); ++w) {
      const auto [a, b] = windows[w];
      const int64_t len = b - a, known = w == 0 ? 0 : std::min<int64_t>(overlap, len);
      const torch::Tensor audio = torch::stack({torch::cat({mel[0].narrow(0, a, len), mel[1].narrow(0, a, len)}, 1),
                                                torch::cat({mel[1].narrow(0, a, len), mel[0].narrow(0, a, len)}, 1)});
      std::vector<float> frac;
      for (size_t i = 0; i < 2; ++i) {
        double sum = 0;
        for (int64_t t = a; t < b; ++t) sum += facing[0][static_cast<size_t>(t)] && facing[1][static_cast<size_t>(t)] ? 1 : 0;
        frac.push_back(static_cast<float>(sum / static_cast<double>(len)));
      }
      const torch::Tensor facing_t = torch::tensor(frac);
      DdimOptions d;
      d.steps = o.face_steps;
      d.eta = o.eta;
      d.clip_x0 = 6;
      if (known > 0) {
        d.known = out.narrow(1, a, len).clone();
        d.known_mask = torch::zeros({2, len, face_config_.face_dims}, torch::kBool);
        d.known_mask.narrow(1, 0, known).fill_(true);
      }
      d.cancelled = [&o] { return o.cancel != nullptr && o.cancel->load(); };
      d.on_step = [&](int64_t s, int64_t n) {
        if (o.progress) o.progress(body_share + (1 - body_share) * (static_cast<double>(w) + static_cast<double>(s) / static_cast<double>(n)) / static_cast<double>(windows.size()), "face");
      };
      const Denoiser denoise = [&](const torch::Tensor& x_t, int64_t t) {
        ++result.stats.face_calls;
        return face_->forward(x_t, torch::full({2}, t, torch::kLong), audio, style_t, facing_t);
      };
      const torch::Tensor x = SampleDdim(face_schedule_, denoise, Prediction::kSample, {2, len, face_config_.face_dims}, d, gen);
      if (!x.defined()) return absl::CancelledError("generation cancelled");
      out.narrow(1, a + known, len - known).copy_(x.narrow(1, known, len - known));
      result.stats.face_gmac += 2.0 * static_cast<double>(o.face_steps) * FaceMacs(face_config_, len) * 1e-9;
    }
    for (size_t i = 0; i < 2; ++i) {
      result.face[i] = FromTensor(face_scaler_.Invert(out[static_cast<int64_t>(i)]).clamp(0, 1));
    }
    if (o.data_blinks && !blinks_.empty()) {
      // The same onsets for both eyes of an actor, a stream of its own per actor and seed.
      for (size_t i = 0; i < 2; ++i) {
        std::mt19937_64 rng(o.seed * 2654435761ull + i + 1);
        const std::vector<int64_t> onsets = features::DrawBlinkOnsets(blinks_, frames, rng);
        for (const char* eye : {"EyeBlinkLeft", "EyeBlinkRight"}) {
          const auto k = static_cast<size_t>(ArkitIndex(eye));
          std::vector<float> w;
          for (const auto& f : result.face[i]) w.push_back(f[k]);
          w = features::WithBlinks(blinks_, w, onsets);
          for (size_t t = 0; t < w.size(); ++t) result.face[i][t][k] = w[t];
        }
      }
    }
    return absl::OkStatus();
  }

  ModelInfo info_;
  nlohmann::json body_meta_, face_meta_;
  BodyConfig body_config_;
  FaceConfig face_config_;
  BodyDenoiser body_{nullptr};
  FaceDenoiser face_{nullptr};
  std::vector<std::pair<std::string, std::shared_ptr<const motion::SkeletonConformer>>> skeletons_;
  std::unique_ptr<PoseVectorCodec> codec_;
  Scaler pose_, mel_, face_scaler_, face_mel_;
  std::vector<std::string> styles_;
  int text_dims_ = 8;
  NoiseSchedule body_schedule_, face_schedule_;
  features::BlinkModel blinks_;  // from the face model's training data; empty: none kept
};

}  // namespace

void SetGeneratorThreads(int threads) {
  if (threads > 0) torch::set_num_threads(threads);
}

absl::StatusOr<std::unique_ptr<Generator>> Generator::Load(const std::string& body_path, const std::string& face_path) {
  auto g = std::make_unique<TorchGenerator>();
  DUET_RETURN_IF_ERROR(g->Open(body_path, face_path));
  return std::unique_ptr<Generator>(std::move(g));
}

absl::StatusOr<Example> InputsFromMels(std::string name, std::array<std::vector<std::vector<float>>, 2> mels,
                                       const std::string& actions_csv, int text_dims) {
  Example e;
  e.name = std::move(name);
  for (size_t i = 0; i < 2; ++i) {
    e.actors[i].name = i == 0 ? "A" : "B";
    e.actors[i].mel = std::move(mels[i]);
    e.frames = std::max(e.frames, static_cast<int>(e.actors[i].mel.size()));
  }
  const std::vector<float> silence(kMelBands, static_cast<float>(std::log(features::MelConfig{}.floor)));
  for (ActorTrack& a : e.actors) {
    a.mel.resize(static_cast<size_t>(e.frames), silence);
    a.text.assign(static_cast<size_t>(e.frames), std::vector<float>(static_cast<size_t>(text_dims), 0.0f));
    if (!actions_csv.empty()) {
      DUET_ASSIGN_OR_RETURN(a.action, ReadActionsCsv(actions_csv, a.name));
    }
    a.action.resize(static_cast<size_t>(e.frames), motion::Action::kStand);
  }
  return e;
}

absl::StatusOr<Example> InputsFromAudio(const std::string& wav_a, const std::string& wav_b, const std::string& actions_csv,
                                        int text_dims) {
  std::array<std::vector<std::vector<float>>, 2> mels;
  DUET_ASSIGN_OR_RETURN(mels[0], features::LogMelFromWav(wav_a));
  DUET_ASSIGN_OR_RETURN(mels[1], features::LogMelFromWav(wav_b));
  return InputsFromMels(wav_a, std::move(mels), actions_csv, text_dims);
}

absl::StatusOr<Example> InputsFromStereo(const std::string& wav, const std::string& actions_csv, int text_dims) {
  DUET_ASSIGN_OR_RETURN(const features::Audio audio, features::ReadAudio(wav));
  if (audio.channels.size() != 2) {
    return absl::InvalidArgumentError(absl::StrCat(wav, " has ", audio.channels.size(),
                                                   " channels: --stereo takes actor A on the left and B on the right"));
  }
  std::array<std::vector<std::vector<float>>, 2> mels;
  for (size_t i = 0; i < 2; ++i) {
    DUET_ASSIGN_OR_RETURN(mels[i], features::LogMel(audio.channels[i], audio.sample_rate));
  }
  return InputsFromMels(wav, std::move(mels), actions_csv, text_dims);
}

}  // namespace duet::gen
