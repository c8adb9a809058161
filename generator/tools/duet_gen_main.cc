// duet_gen: the generator's command line (./duet train | generate | eval | bench generate).
//   duet_gen train body|body-solo|face --data DIR... --out FILE [--steps N] [--resume] ...

#include <cstdio>
#include <string>

#include "CLI/CLI.hpp"
#include "generator/generator.h"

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

  CLI11_PARSE(app, argc, argv);

  if (t->parsed()) {
    auto r = duet::gen::Train(train);
    if (!r.ok()) return Fail(r.status());
    std::printf("trained %s: %lld steps on %d examples, %lld parameters, loss %.4f -> %.4f, %.0f s\n", train.out.c_str(),
                static_cast<long long>(r->steps), r->examples, static_cast<long long>(r->parameters), r->first_loss,
                r->last_loss, r->seconds);
    return 0;
  }
  return 0;
}
