#include "generator/torch/common.h"

#include <cmath>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "generator/features/mel.h"

namespace duet::gen {

Scaler Scaler::Fit(const std::vector<const std::vector<float>*>& rows, float min_std) {
  Scaler s;
  if (rows.empty()) return s;
  const size_t d = rows[0]->size();
  std::vector<double> sum(d, 0), sq(d, 0);
  for (const auto* r : rows) {
    for (size_t i = 0; i < d; ++i) {
      sum[i] += (*r)[i];
      sq[i] += static_cast<double>((*r)[i]) * (*r)[i];
    }
  }
  const double n = static_cast<double>(rows.size());
  for (size_t i = 0; i < d; ++i) {
    const double m = sum[i] / n;
    const double sd = std::sqrt(std::max(0.0, sq[i] / n - m * m));
    s.mean.push_back(static_cast<float>(m));
    s.std.push_back(std::max(min_std, static_cast<float>(sd)));
    if (sd > 1e-6 * std::max(1.0, std::abs(m))) s.active.push_back(static_cast<int64_t>(i));
  }
  return s;
}

torch::Tensor Scaler::Apply(const torch::Tensor& x) const {
  return (x - torch::tensor(mean)) / torch::tensor(std);
}
torch::Tensor Scaler::Invert(const torch::Tensor& x) const {
  return x * torch::tensor(std) + torch::tensor(mean);
}
torch::Tensor Scaler::Reduce(const torch::Tensor& x) const {
  const torch::Tensor z = Apply(x);
  return active.empty() ? z : z.index_select(-1, torch::tensor(active));
}
torch::Tensor Scaler::Expand(const torch::Tensor& x) const {
  if (active.empty()) return Invert(x);
  std::vector<int64_t> shape(x.sizes().begin(), x.sizes().end());
  shape.back() = static_cast<int64_t>(mean.size());
  torch::Tensor full = torch::zeros(shape);
  full.index_copy_(-1, torch::tensor(active), x);
  return Invert(full);
}
nlohmann::json Scaler::ToJson() const {
  nlohmann::json j = {{"mean", mean}, {"std", std}};
  if (!active.empty()) j["active"] = active;
  return j;
}
Scaler Scaler::FromJson(const nlohmann::json& j) {
  Scaler s;
  s.mean = j.at("mean").get<std::vector<float>>();
  s.std = j.at("std").get<std::vector<float>>();
  if (j.contains("active")) s.active = j["active"].get<std::vector<int64_t>>();
  return s;
}

nlohmann::json BodyConfigToJson(const BodyConfig& c) {
  return {{"pose_dims", c.pose_dims}, {"cond_dims", c.cond_dims}, {"partner", c.partner}, {"layers", c.layers},
          {"channels", c.channels}, {"heads", c.heads}, {"dilation_cycle", c.dilation_cycle},
          {"max_distance", c.max_distance}, {"diffusion_steps", c.diffusion_steps}, {"beta_start", c.beta_start},
          {"beta_end", c.beta_end}};
}
BodyConfig BodyConfigFromJson(const nlohmann::json& j, BodyConfig c) {
  c.pose_dims = j.value("pose_dims", c.pose_dims);
  c.cond_dims = j.value("cond_dims", c.cond_dims);
  c.partner = j.value("partner", c.partner);
  c.layers = j.value("layers", c.layers);
  c.channels = j.value("channels", c.channels);
  c.heads = j.value("heads", c.heads);
  c.dilation_cycle = j.value("dilation_cycle", c.dilation_cycle);
  c.max_distance = j.value("max_distance", c.max_distance);
  c.diffusion_steps = j.value("diffusion_steps", c.diffusion_steps);
  c.beta_start = j.value("beta_start", c.beta_start);
  c.beta_end = j.value("beta_end", c.beta_end);
  return c;
}
nlohmann::json FaceConfigToJson(const FaceConfig& c) {
  return {{"face_dims", c.face_dims}, {"audio_dims", c.audio_dims}, {"styles", c.styles}, {"layers", c.layers},
          {"channels", c.channels}, {"heads", c.heads}, {"period", c.period}, {"align_band", c.align_band},
          {"diffusion_steps", c.diffusion_steps}, {"beta_start", c.beta_start}, {"beta_end", c.beta_end}};
}
FaceConfig FaceConfigFromJson(const nlohmann::json& j, FaceConfig c) {
  c.face_dims = j.value("face_dims", c.face_dims);
  c.audio_dims = j.value("audio_dims", c.audio_dims);
  c.styles = j.value("styles", c.styles);
  c.layers = j.value("layers", c.layers);
  c.channels = j.value("channels", c.channels);
  c.heads = j.value("heads", c.heads);
  c.period = j.value("period", c.period);
  c.align_band = j.value("align_band", c.align_band);
  c.diffusion_steps = j.value("diffusion_steps", c.diffusion_steps);
  c.beta_start = j.value("beta_start", c.beta_start);
  c.beta_end = j.value("beta_end", c.beta_end);
  return c;
}

torch::Tensor ToTensor(const std::vector<std::vector<float>>& rows) {
  if (rows.empty()) return torch::zeros({0, 0});
  const auto t = static_cast<int64_t>(rows.size()), d = static_cast<int64_t>(rows[0].size());
  torch::Tensor out = torch::empty({t, d});
  float* p = out.data_ptr<float>();
  for (const auto& r : rows) p = std::copy(r.begin(), r.end(), p);
  return out;
}

std::vector<std::vector<float>> FromTensor(const torch::Tensor& t) {
  const torch::Tensor c = t.to(torch::kFloat).contiguous();
  std::vector<std::vector<float>> out(static_cast<size_t>(c.size(0)));
  const float* p = c.data_ptr<float>();
  for (auto& r : out) {
    r.assign(p, p + c.size(1));
    p += c.size(1);
  }
  return out;
}

int64_t ActorConditioningDims(int text_dims) { return kMelBands + text_dims + motion::kActionCount; }

torch::Tensor ActorConditioning(const ActorTrack& a, const Scaler& mel, int64_t frames) {
  const torch::Tensor m = mel.Apply(ToTensor(a.mel).narrow(0, 0, frames));
  const torch::Tensor text = ToTensor(a.text).narrow(0, 0, frames);
  torch::Tensor action = torch::zeros({frames, motion::kActionCount});
  for (int64_t t = 0; t < frames; ++t) action[t][static_cast<int64_t>(a.action[static_cast<size_t>(t)])] = 1.0f;
  return torch::cat({m, text, action}, 1);
}

torch::Tensor PlacementFeatures(double x, double z, double yaw, double tx, double tz, double tyaw) {
  const double dx = (tx - x) / 100, dz = (tz - z) / 100;
  // Into my heading frame: rotate by -yaw about +Y (x' = x cos - z sin ... for yaw about Y).
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double lx = c * dx - s * dz, lz = s * dx + c * dz;
  return torch::tensor({static_cast<float>(lx), static_cast<float>(lz), static_cast<float>(std::sin(tyaw - yaw)),
                        static_cast<float>(std::cos(tyaw - yaw))});
}

absl::Status SaveCheckpoint(const std::string& path, const nlohmann::json& meta, torch::nn::Module& model) {
  try {
    torch::serialize::OutputArchive root, weights;
    model.save(weights);
    root.write("model", weights);
    const std::string text = meta.dump();
    torch::Tensor bytes = torch::empty({static_cast<int64_t>(text.size())}, torch::kUInt8);
    std::memcpy(bytes.data_ptr<uint8_t>(), text.data(), text.size());
    root.write("meta", bytes);
    const std::string tmp = path + ".tmp";
    root.save_to(tmp);
    std::filesystem::rename(tmp, path);
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat(path, ": cannot write the checkpoint: ", e.what()));
  }
  return absl::OkStatus();
}

namespace {
absl::StatusOr<nlohmann::json> MetaOf(torch::serialize::InputArchive& root, const std::string& path) {
  torch::Tensor bytes;
  root.read("meta", bytes);
  const std::string text(reinterpret_cast<const char*>(bytes.data_ptr<uint8_t>()), static_cast<size_t>(bytes.numel()));
  nlohmann::json meta = nlohmann::json::parse(text, nullptr, false);
  if (meta.is_discarded()) return absl::InvalidArgumentError(absl::StrCat(path, ": bad checkpoint metadata"));
  return meta;
}
}  // namespace

absl::StatusOr<nlohmann::json> ReadCheckpointMeta(const std::string& path) {
  if (!std::filesystem::exists(path)) return absl::NotFoundError(absl::StrCat(path, ": no such checkpoint"));
  try {
    torch::serialize::InputArchive root;
    root.load_from(path);
    return MetaOf(root, path);
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a Duet checkpoint: ", e.what()));
  }
}

absl::StatusOr<nlohmann::json> LoadCheckpoint(const std::string& path, torch::nn::Module* model) {
  if (!std::filesystem::exists(path)) return absl::NotFoundError(absl::StrCat(path, ": no such checkpoint"));
  try {
    torch::serialize::InputArchive root;
    root.load_from(path);
    auto meta = MetaOf(root, path);
    if (!meta.ok()) return meta.status();
    if (model != nullptr) {
      torch::serialize::InputArchive weights;
      root.read("model", weights);
      model->load(weights);
    }
    return meta;
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": cannot load: ", e.what()));
  }
}

}  // namespace duet::gen
