// duet train: the C++ training loop for the body, single-person body and face denoisers.

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/status_macros.h"
#include "generator/generator.h"
#include "duet/motion/bvh.h"
#include "generator/torch/common.h"
#include "generator/torch/diffusion.h"
#include "generator/torch/training_data.h"

namespace duet::gen {
namespace {

std::string Duration(double s) {
  const auto t = static_cast<int64_t>(s);
  return t >= 3600 ? absl::StrFormat("%dh%02dm", t / 3600, t / 60 % 60) : absl::StrFormat("%dm%02ds", t / 60, t % 60);
}

void ProgressBar(int64_t step, int64_t total, double loss, double elapsed, int64_t start_step) {
  const int width = 30;
  const int filled = static_cast<int>(width * step / std::max<int64_t>(1, total));
  const double rate = static_cast<double>(step - start_step) / std::max(1e-9, elapsed);
  const double eta = rate > 0 ? static_cast<double>(total - step) / rate : 0;
  std::fprintf(stderr, "\r[%s%s] %lld/%lld loss %.4f %.2f it/s ETA %s   ", std::string(static_cast<size_t>(filled), '#').c_str(),
               std::string(static_cast<size_t>(width - filled), '.').c_str(), static_cast<long long>(step),
               static_cast<long long>(total), loss, rate, Duration(eta).c_str());
  std::fflush(stderr);
}

}  // namespace

absl::StatusOr<TrainReport> Train(const TrainOptions& o) {
  if (o.model != "body" && o.model != "body-solo" && o.model != "face") {
    return absl::InvalidArgumentError(absl::StrCat("unknown model '", o.model, "' (body, body-solo or face)"));
  }
  if (o.out.empty()) return absl::InvalidArgumentError("--out is required");
  if (o.steps < 1 || o.batch < 1 || o.window < 16) return absl::InvalidArgumentError("steps, batch and window (>= 16) must be positive");
  if (o.threads > 0) torch::set_num_threads(o.threads);
  const nlohmann::json overrides = o.config_json.empty() ? nlohmann::json::object() : nlohmann::json::parse(o.config_json, nullptr, false);
  if (overrides.is_discarded() || !overrides.is_object()) return absl::InvalidArgumentError("--config is not a JSON object");

  const bool face = o.model == "face";
  LoadOptions lo;
  lo.text_dims = overrides.value("text_dims", 8);
  lo.require_face = face;
  lo.skeleton_map = o.skeleton_map;
  DUET_ASSIGN_OR_RETURN(std::vector<Example> examples, LoadExamples(o.data, lo));
  const auto t0 = std::chrono::steady_clock::now();
  TrainingData data(std::move(examples), lo.text_dims, o.seed);
  std::optional<TrainingData> validation;
  if (!o.validation.empty()) {
    DUET_ASSIGN_OR_RETURN(std::vector<Example> held, LoadExamples(o.validation, lo));
    for (const Example& e : held) {
      for (const std::string& d : o.data) {
        if (e.name.rfind(d, 0) == 0) return absl::InvalidArgumentError(absl::StrCat(e.name, ": in the training data and the validation split"));
      }
      if (e.frames < o.window) return absl::InvalidArgumentError(absl::StrCat(e.name, ": ", e.frames, " frames, shorter than the training window ", o.window));
    }
    DUET_ASSIGN_OR_RETURN(TrainingData v, TrainingData::OnScalersOf(std::move(held), data));
    validation.emplace(std::move(v));
  }
  for (const Example& e : data.examples()) {
    if (e.frames < o.window) return absl::InvalidArgumentError(absl::StrCat(e.name, ": ", e.frames, " frames, shorter than the training window ", o.window));
  }

  // Initial weights come from LibTorch's global generator: seed it so a run is a function of
  // its options.
  torch::manual_seed(o.seed);
  std::shared_ptr<torch::nn::Module> module;
  std::function<torch::Tensor(const TrainingBatch&, const torch::Tensor& x_t, const torch::Tensor& t)> forward;
  NoiseSchedule schedule;
  nlohmann::json meta = data.Meta();
  meta["kind"] = o.model;
  meta["data"] = o.data;
  meta["seed"] = o.seed;
  meta["window"] = o.window;
  if (face) {
    FaceConfig c = FaceConfigFromJson(overrides);
    c.audio_dims = 2 * kMelBands;
    c.face_dims = kFaceDims;
    c.styles = std::max<int64_t>(c.styles, static_cast<int64_t>(data.styles().size()));
    auto m = std::make_shared<FaceDenoiserImpl>(c);
    module = m;
    forward = [m](const TrainingBatch& b, const torch::Tensor& x_t, const torch::Tensor& t) {
      return m->forward(x_t, t, b.cond, b.style, b.facing);
    };
    schedule = NoiseSchedule::Linear(c.diffusion_steps, c.beta_start, c.beta_end);
    meta["config"] = FaceConfigToJson(c);
  } else {
    BodyConfig c = BodyConfigFromJson(overrides);
    c.partner = o.model == "body";
    c.pose_dims = data.pose_model_dims();
    c.cond_dims = ActorConditioningDims(lo.text_dims);
    auto m = std::make_shared<BodyDenoiserImpl>(c);
    module = m;
    forward = [m](const TrainingBatch& b, const torch::Tensor& x_t, const torch::Tensor& t) { return m->forward(x_t, t, b.cond); };
    schedule = NoiseSchedule::Linear(c.diffusion_steps, c.beta_start, c.beta_end);
    meta["config"] = BodyConfigToJson(c);
  }
  int64_t parameters = 0;
  for (const auto& p : module->parameters()) parameters += p.numel();
  meta["parameters"] = parameters;

  torch::optim::Adam adam(module->parameters(), torch::optim::AdamOptions(o.learning_rate));
  const std::string state_path = o.out + ".state";
  int64_t start_step = 0;
  if (o.resume && std::filesystem::exists(o.out) && std::filesystem::exists(state_path)) {
    DUET_ASSIGN_OR_RETURN(nlohmann::json saved, LoadCheckpoint(o.out, module.get()));
    if (saved.value("kind", "") != o.model || saved["config"] != meta["config"]) {
      return absl::FailedPreconditionError(absl::StrCat(o.out, ": a different model or config; train into a new file"));
    }
    torch::serialize::InputArchive state;
    state.load_from(state_path);
    adam.load(state);
    start_step = saved.value("step", int64_t{0});
    if (saved.contains("validation")) meta["validation"] = saved["validation"];
    std::fprintf(stderr, "resuming %s at step %lld\n", o.out.c_str(), static_cast<long long>(start_step));
  }

  auto save = [&](int64_t step, double loss) -> absl::Status {
    meta["step"] = step;
    meta["loss"] = loss;
    DUET_RETURN_IF_ERROR(SaveCheckpoint(o.out, meta, *module));
    torch::serialize::OutputArchive state;
    adam.save(state);
    state.save_to(state_path + ".tmp");
    std::filesystem::rename(state_path + ".tmp", state_path);
    return absl::OkStatus();
  };

  // A fixed batch for before/after figures.
  std::mt19937_64 fixed_rng(o.seed ^ 0x5eedULL);
  const TrainingBatch fixed = face ? data.FaceBatch(64, o.window, fixed_rng) : data.BodyBatch(64, o.window, o.model == "body", fixed_rng);
  at::Generator fixed_gen = at::detail::createCPUGenerator(o.seed ^ 0xf17edULL);
  const torch::Tensor fixed_t = torch::linspace(0, static_cast<double>(schedule.steps() - 1), 64).round().to(torch::kLong);
  const torch::Tensor fixed_eps = torch::randn(fixed.x0.sizes(), fixed_gen, torch::kFloat);
  auto batch_loss = [&](const TrainingBatch& batch, const torch::Tensor& eps) {
    torch::NoGradGuard no_grad;
    module->eval();
    const torch::Tensor abar = schedule.alphas_cumprod.index_select(0, fixed_t).to(torch::kFloat).view({-1, 1, 1});
    const torch::Tensor x_t = abar.sqrt() * batch.x0 + (1 - abar).sqrt() * eps;
    const double l = torch::mse_loss(forward(batch, x_t, fixed_t), face ? batch.x0 : eps).item<double>();
    module->train();
    return l;
  };
  auto fixed_loss = [&]() { return batch_loss(fixed, fixed_eps); };
  // The validation split's fixed batch: the same steps and noise draw, its own crops.
  TrainingBatch held_batch;
  torch::Tensor held_eps;
  if (validation) {
    std::mt19937_64 held_rng(o.seed ^ 0x0a11dULL);
    held_batch = face ? validation->FaceBatch(64, o.window, held_rng) : validation->BodyBatch(64, o.window, o.model == "body", held_rng);
    held_eps = torch::randn(held_batch.x0.sizes(), fixed_gen, torch::kFloat);
  }
  nlohmann::json validation_curve = meta.value("validation", nlohmann::json::array());

  TrainReport report;
  report.fixed_loss_before = fixed_loss();
  report.parameters = parameters;
  report.examples = static_cast<int>(data.examples().size());
  std::vector<double> losses;
  double running = 0;
  const auto loop_start = std::chrono::steady_clock::now();
  module->train();
  for (int64_t step = start_step; step < o.steps; ++step) {
    // Every batch is a function of (seed, step), so a resumed run draws what it would have.
    at::Generator gen = at::detail::createCPUGenerator(o.seed * 1000003ULL + static_cast<uint64_t>(step));
    std::mt19937_64 rng(o.seed * 7919ULL + static_cast<uint64_t>(step));
    const TrainingBatch b = face ? data.FaceBatch(o.batch, o.window, rng) : data.BodyBatch(o.batch, o.window, o.model == "body", rng);
    const torch::Tensor t = torch::randint(schedule.steps(), {b.x0.size(0)}, gen, torch::kLong);
    const torch::Tensor eps = torch::randn(b.x0.sizes(), gen, torch::kFloat);
    const torch::Tensor abar = schedule.alphas_cumprod.index_select(0, t).to(torch::kFloat).view({-1, 1, 1});
    const torch::Tensor x_t = abar.sqrt() * b.x0 + (1 - abar).sqrt() * eps;
    const torch::Tensor out = forward(b, x_t, t);
    const torch::Tensor loss = torch::mse_loss(out, face ? b.x0 : eps);
    const double lr = o.learning_rate * std::min(1.0, static_cast<double>(step + 1) / static_cast<double>(std::max<int64_t>(1, o.warmup)));
    for (auto& g : adam.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
    adam.zero_grad();
    loss.backward();
    torch::nn::utils::clip_grad_norm_(module->parameters(), o.clip);
    adam.step();
    const double l = loss.item<double>();
    if (!std::isfinite(l)) return absl::InternalError(absl::StrCat("loss is not finite at step ", step));
    losses.push_back(l);
    running = losses.size() == 1 ? l : 0.98 * running + 0.02 * l;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - loop_start).count();
    if (o.progress && (step % 5 == 0 || step + 1 == o.steps)) ProgressBar(step + 1, o.steps, running, elapsed, start_step);
    if ((step + 1) % o.checkpoint_every == 0 || step + 1 == o.steps) {
      if (validation) {
        const double v = batch_loss(held_batch, held_eps);
        report.validation.emplace_back(step + 1, v);
        validation_curve.push_back({{"step", step + 1}, {"loss", v}});
        meta["validation"] = validation_curve;
      }
      DUET_RETURN_IF_ERROR(save(step + 1, running));
    }
  }
  if (o.progress) std::fprintf(stderr, "\n");
  report.fixed_loss_after = fixed_loss();
  meta["fixed_batch_loss"] = report.fixed_loss_after;
  DUET_RETURN_IF_ERROR(SaveCheckpoint(o.out, meta, *module));
  report.steps = o.steps - start_step;
  const size_t k = std::min<size_t>(50, losses.size());
  for (size_t i = 0; i < k; ++i) {
    report.first_loss += losses[i] / static_cast<double>(k);
    report.last_loss += losses[losses.size() - k + i] / static_cast<double>(k);
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

absl::Status RefitModelMeta(const std::string& model, const std::vector<std::string>& data) {
  DUET_ASSIGN_OR_RETURN(nlohmann::json meta, ReadCheckpointMeta(model));
  const std::string kind = meta.value("kind", "");
  std::shared_ptr<torch::nn::Module> module;
  if (kind == "face") {
    module = std::make_shared<FaceDenoiserImpl>(FaceConfigFromJson(meta.at("config")));
  } else if (kind == "body" || kind == "body-solo") {
    module = std::make_shared<BodyDenoiserImpl>(BodyConfigFromJson(meta.at("config")));
  } else {
    return absl::InvalidArgumentError(absl::StrCat(model, ": a ", kind, " model"));
  }
  DUET_RETURN_IF_ERROR(LoadCheckpoint(model, module.get()).status());
  DUET_ASSIGN_OR_RETURN(std::vector<Example> examples, LoadExamples(data, {.text_dims = meta.value("text_dims", 8)}));
  const TrainingData fitted(std::move(examples), meta.value("text_dims", 8), 1);
  const nlohmann::json fresh = fitted.Meta();
  if (fresh["skeleton_bvh"] != meta["skeleton_bvh"]) return absl::InvalidArgumentError(absl::StrCat(model, ": the data's skeleton is not the model's"));
  for (const char* key : {"skeletons", "standing_hips", "standing_step_p95_cm", "blinks"}) {
    if (fresh.contains(key)) meta[key] = fresh[key];
  }
  meta["refit_from"] = data;
  return SaveCheckpoint(model, meta, *module);
}

}  // namespace duet::gen
