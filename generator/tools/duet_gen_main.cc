// duet_gen: the generator's command line (./duet train | generate | eval | bench generate).
//   duet_gen train body|body-solo|face --data DIR... --out FILE [--steps N] [--resume] ...
//   duet_gen generate --audio-a A.wav --audio-b B.wav [--actions FILE] --out DIR [--seed N]

#include <cstdio>
#include <string>

#include "CLI/CLI.hpp"
#include "generator/generator.h"
#include "generator/render/preview.h"

#ifndef DUET_DEFAULT_MODEL_DIR
#define DUET_DEFAULT_MODEL_DIR "generator/models/default"
#endif

namespace {

int Fail(const absl::Status& s) {
  std::fprintf(stderr, "duet: %s\n", std::string(s.message()).c_str());
  return s.code() == absl::StatusCode::kInvalidArgument || s.code() == absl::StatusCode::kNotFound ? 2 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"duet generator: train, generate, eval, bench"};
  app.require_subcommand(1);

  duet::gen::TrainOptions train;
  CLI::App* t = app.add_subcommand("train", "train a denoiser on take bundles or InterAct folders");
  t->add_option("model", train.model, "body, body-solo (no partner inputs) or face")->required();
  t->add_option("--data", train.data, "data folders (bundles, Duet roots or InterAct layout)")->required();
  t->add_option("--out", train.out, "model file to write")->required();
  t->add_option("--steps", train.steps, "optimizer steps")->capture_default_str();
  t->add_option("--batch", train.batch, "crops per step")->capture_default_str();
  t->add_option("--window", train.window, "frames per crop")->capture_default_str();
  t->add_option("--lr", train.learning_rate, "Adam learning rate after warm-up")->capture_default_str();
  t->add_option("--warmup", train.warmup, "linear warm-up steps")->capture_default_str();
  t->add_option("--clip", train.clip, "gradient norm clip")->capture_default_str();
  t->add_option("--checkpoint-every", train.checkpoint_every, "steps between checkpoints")->capture_default_str();
  t->add_option("--seed", train.seed, "seed of crops, steps and noise")->capture_default_str();
  t->add_option("--threads", train.threads, "LibTorch threads (0: default)")->capture_default_str();
  t->add_option("--config", train.config_json, "model config overrides as JSON, e.g. '{\"channels\":128}'");
  t->add_flag("--resume", train.resume, "continue from --out and its .state file");

  std::string model_dir = DUET_DEFAULT_MODEL_DIR, body_model, face_model;
  auto add_model_options = [&](CLI::App* c) {
    c->add_option("--model-dir", model_dir, "folder with body.pt and face.pt")->capture_default_str();
    c->add_option("--body", body_model, "body model (default: <model-dir>/body.pt)");
    c->add_option("--face", face_model, "face model (default: <model-dir>/face.pt)");
  };
  duet::gen::GenerateOptions gen_options;
  auto add_sampling_options = [&](CLI::App* c) {
    c->add_option("--seed", gen_options.seed, "sampling seed")->capture_default_str();
    c->add_option("--body-steps", gen_options.body_steps, "DDIM steps of the body model")->capture_default_str();
    c->add_option("--face-steps", gen_options.face_steps, "DDIM steps of the face model")->capture_default_str();
    c->add_option("--eta", gen_options.eta, "DDIM eta (0: deterministic given the seed)")->capture_default_str();
    c->add_option("--window", gen_options.window, "frames per window")->capture_default_str();
    c->add_option("--overlap", gen_options.overlap, "frames each window in-paints from the last")->capture_default_str();
  };
  std::string audio_a, audio_b, actions, out_dir;
  CLI::App* g = app.add_subcommand("generate", "both actors' body and face from their audio, any length");
  g->add_option("--audio-a", audio_a, "actor A's WAV")->required();
  g->add_option("--audio-b", audio_b, "actor B's WAV")->required();
  g->add_option("--actions", actions, "per-frame SIT/WALK/STAND CSV (columns A and B, as export/actions.csv)");
  g->add_option("--out", out_dir, "folder for A.bvh, B.bvh, *_face.csv, preview.png, generation.json")->required();
  add_model_options(g);
  add_sampling_options(g);

  CLI11_PARSE(app, argc, argv);
  if (body_model.empty()) body_model = model_dir + "/body.pt";
  if (face_model.empty()) face_model = model_dir + "/face.pt";

  if (g->parsed()) {
    auto generator = duet::gen::Generator::Load(body_model, face_model);
    if (!generator.ok()) return Fail(generator.status());
    auto input = duet::gen::InputsFromAudio(audio_a, audio_b, actions, 8);
    if (!input.ok()) return Fail(input.status());
    int last = -1;
    gen_options.progress = [&last](double f, const std::string& stage) {
      const int pct = static_cast<int>(f * 100);
      if (pct == last) return;
      last = pct;
      std::fprintf(stderr, "\r%-5s [%-30s] %3d%%", stage.c_str(), std::string(static_cast<size_t>(pct * 30 / 100), '#').c_str(), pct);
      std::fflush(stderr);
    };
    auto result = (*generator)->Generate(*input, duet::gen::DefaultPlacement(), gen_options);
    std::fprintf(stderr, "\n");
    if (!result.ok()) return Fail(result.status());
    const duet::gen::ModelInfo info = (*generator)->Info();
    nlohmann::json generation = {{"body_model", info.body_path}, {"face_model", info.face_path},
                                 {"body", info.body_summary}, {"face", info.face_summary},
                                 {"seed", gen_options.seed}, {"body_steps", gen_options.body_steps},
                                 {"face_steps", gen_options.face_steps}, {"eta", gen_options.eta},
                                 {"window", gen_options.window}, {"overlap", gen_options.overlap},
                                 {"audio", {audio_a, audio_b}}};
    auto files = duet::gen::WritePreview(out_dir, *result, *input, 0, duet::FrameRate(), generation);
    if (!files.ok()) return Fail(files.status());
    std::printf("%lld frames in %.1f s (body %.1f s, %lld calls; face %.1f s, %lld calls)\n",
                static_cast<long long>(result->stats.frames), result->stats.total_seconds, result->stats.body_seconds,
                static_cast<long long>(result->stats.body_calls), result->stats.face_seconds,
                static_cast<long long>(result->stats.face_calls));
    for (const std::string& f : *files) std::printf("%s/%s\n", out_dir.c_str(), f.c_str());
    return 0;
  }

  if (t->parsed()) {
    auto r = duet::gen::Train(train);
    if (!r.ok()) return Fail(r.status());
    std::printf("trained %s: %lld steps on %d examples, %lld parameters, loss %.4f -> %.4f (fixed batch %.4f -> %.4f), %.0f s\n",
                train.out.c_str(), static_cast<long long>(r->steps), r->examples, static_cast<long long>(r->parameters),
                r->first_loss, r->last_loss, r->fixed_loss_before, r->fixed_loss_after, r->seconds);
    return 0;
  }
  return 0;
}
