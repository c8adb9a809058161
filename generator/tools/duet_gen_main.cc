// duet_gen: the generator's command line (./duet train | generate | eval | bench generate).
//   duet_gen train body|body-solo|face --data DIR... --out FILE [--steps N] [--resume] ...
//   duet_gen generate (--audio-a A.wav --audio-b B.wav | --stereo AB.wav) [--actions FILE] --out DIR [--seed N]
//   duet_gen eval --data HELDOUT --reference TRAIN [--model-dir DIR]
//   duet_gen pair-clips --mocap DIR --audio WAV --rttm RTTM --out DIR
//   duet_gen bench [--seconds 60]


#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>

#include "CLI/CLI.hpp"
#include "generator/data/conversation.h"
#include "generator/data/inspect.h"
#include "generator/features/audio_io.h"
#include "generator/generator.h"
#include "generator/install_paths.h"
#include "duet/motion/studio_skeleton.h"
#include "generator/render/preview.h"

#ifndef DUET_DEFAULT_MODEL_DIR
#define DUET_DEFAULT_MODEL_DIR "generator/models/default"
#endif

namespace {

// --skeleton-map '{"head": "Skull", ...}': roles to joint names over the mapping table.
bool ParseSkeletonMap(const std::string& text, std::map<std::string, std::string>* out) {
  if (text.empty()) return true;
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return false;
  for (const auto& [role, joint] : j.items()) {
    if (!joint.is_string()) return false;
    (*out)[role] = joint.get<std::string>();
  }
  return true;
}

int Fail(const absl::Status& s) {
  std::fprintf(stderr, "duet: %s\n", std::string(s.message()).c_str());
  return s.code() == absl::StatusCode::kInvalidArgument || s.code() == absl::StatusCode::kNotFound ? 2 : 1;
}

// The shared two-speaker recording split into one track per speaker by its RTTM, tiled to
// `seconds`: the benchmark's input (real speech, real turn-taking).
absl::Status WriteBenchAudio(const std::string& wav, const std::string& rttm, double seconds, const std::string& out_a,
                             const std::string& out_b) {
  auto audio = duet::features::ReadAudio(wav);
  if (!audio.ok()) return audio.status();
  auto mono = duet::features::Mixdown(*audio);
  if (!mono.ok()) return mono.status();
  auto turns = duet::gen::ReadRttm(rttm);
  if (!turns.ok()) return turns.status();
  const std::vector<std::string> speakers = duet::gen::Speakers(*turns);
  const auto tracks = duet::gen::SplitBySpeaker(*mono, audio->sample_rate, *turns, speakers, seconds);
  for (size_t i = 0; i < 2; ++i) {
    const std::vector<float> silent(tracks[0].size(), 0.0f);
    if (auto s = duet::features::WriteMonoWav(i == 0 ? out_a : out_b, audio->sample_rate, i < tracks.size() ? tracks[i] : silent); !s.ok()) return s;
  }
  return absl::OkStatus();
}

// Mean joint speed (BVH units per frame) at the frames where a window's newly sampled part
// starts, and over all frames: equal figures mean the joins do not show.
std::pair<double, double> SeamSpeeds(const duet::gen::GenerateResult& r, const duet::gen::GenerateOptions& o) {
  double at_joins = 0, all = 0;
  int64_t joins = 0, frames = 0;
  for (const auto& bvh : r.bvh) {
    std::vector<std::vector<duet::motion::Vec3>> pos;
    for (const auto& f : bvh) {
      pos.push_back(duet::motion::ForwardKinematicsWorld(r.skeleton, duet::motion::PoseFromFrame(r.skeleton, f)).position);
    }
    auto speed = [&](size_t t) {
      double s = 0;
      for (size_t j = 0; j < pos[t].size(); ++j) {
        s += std::hypot(pos[t][j][0] - pos[t - 1][j][0], pos[t][j][1] - pos[t - 1][j][1], pos[t][j][2] - pos[t - 1][j][2]);
      }
      return s / static_cast<double>(pos[t].size());
    };
    for (size_t t = 1; t < pos.size(); ++t) {
      all += speed(t);
      ++frames;
    }
    for (size_t a = static_cast<size_t>(o.window - o.overlap); a + static_cast<size_t>(o.overlap) < pos.size();
         a += static_cast<size_t>(o.window - o.overlap)) {
      at_joins += speed(a + static_cast<size_t>(o.overlap));
      ++joins;
    }
  }
  return {joins > 0 ? at_joins / static_cast<double>(joins) : 0, frames > 0 ? all / static_cast<double>(frames) : 0};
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
  t->add_option("--validation", train.validation, "validation folders, apart from --data: their fixed-batch loss at every checkpoint");
  std::string skeleton_map;
  auto add_skeleton_map = [&](CLI::App* c) {
    c->add_option("--skeleton-map", skeleton_map, "joints the name table misses, as JSON: '{\"head\": \"Skull\"}' (roles: hips, head, left_hand, right_hand, left_foot, right_foot)");
  };
  add_skeleton_map(t);

  std::string model_dir = duet::gen::InstalledOr("share/duet/models/default", DUET_DEFAULT_MODEL_DIR), body_model, face_model;
  auto add_model_options = [&](CLI::App* c) {
    c->add_option("--model-dir", model_dir, "folder with body.pt and face.pt")->capture_default_str();
    c->add_option("--body", body_model, "body model (default: <model-dir>/body.pt)");
    c->add_option("--face", face_model, "face model (default: <model-dir>/face.pt)");
  };
  duet::gen::GenerateOptions gen_options;
  bool network_blinks = false;
  auto add_sampling_options = [&](CLI::App* c) {
    c->add_option("--seed", gen_options.seed, "sampling seed")->capture_default_str();
    c->add_option("--body-steps", gen_options.body_steps, "DDIM steps of the body model")->capture_default_str();
    c->add_option("--face-steps", gen_options.face_steps, "DDIM steps of the face model")->capture_default_str();
    c->add_option("--eta", gen_options.eta, "DDIM eta (0: deterministic given the seed)")->capture_default_str();
    c->add_option("--window", gen_options.window, "frames per window")->capture_default_str();
    c->add_option("--overlap", gen_options.overlap, "frames each window in-paints from the last")->capture_default_str();
    c->add_flag("--network-blinks", network_blinks, "the face network's own eyelids, without the blinks drawn from its training data");
  };
  std::string audio_a, audio_b, stereo, actions, out_dir;
  CLI::App* g = app.add_subcommand("generate", "both actors' body and face from their audio, any length");
  auto* opt_a = g->add_option("--audio-a", audio_a, "actor A's WAV (any rate and channel count)");
  auto* opt_b = g->add_option("--audio-b", audio_b, "actor B's WAV");
  auto* opt_stereo = g->add_option("--stereo", stereo, "one two-channel recording instead: actor A left, B right");
  opt_a->needs(opt_b)->excludes(opt_stereo);
  opt_b->needs(opt_a)->excludes(opt_stereo);
  g->add_option("--actions", actions, "per-frame SIT/WALK/STAND CSV (columns A and B, as export/actions.csv)");
  g->add_option("--out", out_dir, "folder for A.bvh, B.bvh, *_face.csv, preview.png, generation.json")->required();
  add_model_options(g);
  add_sampling_options(g);

  duet::gen::EvalOptions eval;
  std::vector<std::string> eval_bodies, eval_solos;
  std::string conversation = DUET_SHARED_DATA_DIR "/audio/conversation_16k";
  CLI::App* e = app.add_subcommand("eval", "metrics of the model, ground truth and baselines on held-out takes");
  e->add_option("--data", eval.data, "held-out folders")->required();
  e->add_option("--reference", eval.reference, "training folders (the random-clip and mean-pose baselines)")->required();
  e->add_option("--models", eval_bodies, "body models, one per training seed (default: <model-dir>/body.pt and body_seed*.pt)");
  e->add_option("--solo", eval_solos, "single-person ablations, one per seed (default: <model-dir>/body_solo.pt and body_solo_seed*.pt)");
  e->add_option("--samples", eval.samples, "generations per held-out input (for per-input diversity)")->capture_default_str();
  e->add_option("--conversation", conversation, "a real recording: <stem>.wav with <stem>.rttm, generated with STAND labels (\"\": none)")->capture_default_str();
  add_skeleton_map(e);
  add_model_options(e);
  add_sampling_options(e);

  std::vector<std::string> inspect_data;
  bool inspect_json = false;
  CLI::App* in = app.add_subcommand("inspect", "what the loader makes of DATA: skeleton joints, units, up, rates, audio, actions");
  in->add_option("data", inspect_data, "take bundles, a Duet root above them, or InterAct-layout folders")->required();
  in->add_flag("--json", inspect_json, "one JSON document");
  add_skeleton_map(in);

  duet::gen::ClipPairOptions pair;
  CLI::App* pc = app.add_subcommand("pair-clips", "an InterAct-layout folder from loose mocap clips and a diarized two-person recording");
  pc->add_option("--mocap", pair.mocap, "folder of .bvh clips")->required();
  pc->add_option("--audio", pair.audio, "the conversation (any rate)")->required();
  pc->add_option("--rttm", pair.rttm, "its speaker turns (RTTM)")->required();
  pc->add_option("--out", pair.out, "folder to write bvhs/ and wav/ into")->required();

  std::string refit_model;
  std::vector<std::string> refit_data;
  CLI::App* rf = app.add_subcommand("refit-meta", "add what newer model files keep about their data (skeletons, standing height, blinks) to an older one");
  rf->add_option("--model", refit_model, "model file, rewritten in place")->required();
  rf->add_option("--data", refit_data, "its training folders")->required();

  double bench_seconds = 60;
  std::string shared = DUET_SHARED_DATA_DIR;
  CLI::App* b = app.add_subcommand("bench", "preview cost of a two-person take on this machine");
  b->add_option("--seconds", bench_seconds, "take length")->capture_default_str();
  b->add_option("--shared-data", shared, "folder with audio/conversation_16k.wav and .rttm")->capture_default_str();
  add_model_options(b);
  add_sampling_options(b);

  CLI11_PARSE(app, argc, argv);
  gen_options.data_blinks = !network_blinks;
  std::map<std::string, std::string> roles;
  if (!ParseSkeletonMap(skeleton_map, &roles)) {
    std::fprintf(stderr, "duet: --skeleton-map: not a JSON object of role names to joint names\n");
    return 2;
  }
  train.skeleton_map = eval.skeleton_map = roles;
  if (body_model.empty()) body_model = model_dir + "/body.pt";
  if (face_model.empty()) face_model = model_dir + "/face.pt";

  if (in->parsed()) {
    auto inspection = duet::gen::InspectData(inspect_data, {.skeleton_map = roles});
    if (!inspection.ok()) return Fail(inspection.status());
    std::printf("%s", inspect_json ? (duet::gen::InspectionJson(*inspection).dump(2) + "\n").c_str()
                                   : duet::gen::InspectionText(*inspection).c_str());
    return 0;
  }

  if (rf->parsed()) {
    if (auto s = duet::gen::RefitModelMeta(refit_model, refit_data); !s.ok()) return Fail(s);
    std::printf("%s: skeletons, standing height, standing step and blinks refitted from %zu folders\n", refit_model.c_str(), refit_data.size());
    return 0;
  }

  if (pc->parsed()) {
    auto report = duet::gen::MakeClipPairs(pair);
    if (!report.ok()) return Fail(report.status());
    for (const std::string& t : report->takes) std::printf("%s\n", t.c_str());
    std::printf("%zu takes in %s\n", report->takes.size(), pair.out.c_str());
    return 0;
  }

  if (g->parsed()) {
    auto generator = duet::gen::Generator::Load(body_model, face_model);
    if (!generator.ok()) return Fail(generator.status());
    if (stereo.empty() && audio_a.empty()) {
      std::fprintf(stderr, "duet_gen generate: give --audio-a and --audio-b, or --stereo\n");
      return 2;
    }
    auto input = stereo.empty() ? duet::gen::InputsFromAudio(audio_a, audio_b, actions, 8)
                                : duet::gen::InputsFromStereo(stereo, actions, 8);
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
                                 {"audio", stereo.empty() ? nlohmann::json{audio_a, audio_b} : nlohmann::json{stereo}}};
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
    if (train.validation.empty()) {
      std::printf("no validation split (--validation DIR): nothing in this run checks a choice against data it did not train on\n");
    } else {
      size_t best = 0;
      for (size_t i = 0; i < r->validation.size(); ++i) {
        std::printf("validation loss at step %lld: %.4f\n", static_cast<long long>(r->validation[i].first), r->validation[i].second);
        if (r->validation[i].second < r->validation[best].second) best = i;
      }
      if (!r->validation.empty()) std::printf("lowest validation loss at step %lld\n", static_cast<long long>(r->validation[best].first));
    }
    return 0;
  }
  if (e->parsed()) {
    // The model's seeds: body.pt, then body_seed2.pt, body_seed3.pt, ... beside it.
    auto seeds = [&](const std::string& stem) {
      std::vector<std::string> out;
      if (std::filesystem::exists(model_dir + "/" + stem + ".pt")) out.push_back(model_dir + "/" + stem + ".pt");
      for (int k = 2; std::filesystem::exists(model_dir + "/" + stem + "_seed" + std::to_string(k) + ".pt"); ++k) {
        out.push_back(model_dir + "/" + stem + "_seed" + std::to_string(k) + ".pt");
      }
      return out;
    };
    eval.bodies = !eval_bodies.empty() ? eval_bodies : !body_model.empty() && body_model != model_dir + "/body.pt" ? std::vector<std::string>{body_model} : seeds("body");
    eval.solos = !eval_solos.empty() ? eval_solos : seeds("body_solo");
    eval.face = face_model;
    if (!conversation.empty()) {
      eval.conversation_wav = conversation + ".wav";
      eval.conversation_rttm = conversation + ".rttm";
    }
    eval.generate = gen_options;
    auto result = duet::gen::Evaluate(eval);
    if (!result.ok()) return Fail(result.status());
    std::printf("held-out takes (%zu samples per input for the trained systems):\n\n%s", static_cast<size_t>(eval.samples),
                duet::gen::MetricTable(result->heldout).c_str());
    if (!result->conversation.empty()) {
      std::printf("\n%s.wav, STAND labels, no motion to compare with:\n\n%s", conversation.c_str(),
                  duet::gen::MetricTable(result->conversation).c_str());
    }
    if (!result->per_seed.empty()) {
      std::printf("\nheld-out takes, each training seed on its own:\n\n%s", duet::gen::MetricTable(result->per_seed).c_str());
    }
    return 0;
  }

  if (b->parsed()) {
    auto generator = duet::gen::Generator::Load(body_model, face_model);
    if (!generator.ok()) return Fail(generator.status());
    const std::string tmp = std::filesystem::temp_directory_path() / "duet-bench-generate";
    std::filesystem::create_directories(tmp);
    if (auto s = WriteBenchAudio(shared + "/audio/conversation_16k.wav", shared + "/audio/conversation_16k.rttm",
                                 bench_seconds, tmp + "/A.wav", tmp + "/B.wav");
        !s.ok()) {
      return Fail(s);
    }
    auto input = duet::gen::InputsFromAudio(tmp + "/A.wav", tmp + "/B.wav", "", 8);
    if (!input.ok()) return Fail(input.status());
    const duet::gen::ModelInfo info = (*generator)->Info();
    std::printf("preview of a %.0f s two-person take (%d frames), DDIM %d body / %d face steps, window %d overlap %d\n",
                bench_seconds, input->frames, gen_options.body_steps, gen_options.face_steps, gen_options.window,
                gen_options.overlap);
    std::printf("  %s\n  %s\n", info.body_summary.c_str(), info.face_summary.c_str());
    for (int threads : {2, 1}) {
      duet::gen::SetGeneratorThreads(threads);
      auto r = (*generator)->Generate(*input, duet::gen::DefaultPlacement(), gen_options);
      if (!r.ok()) return Fail(r.status());
      const auto& st = r->stats;
      std::printf("threads %d: wall %.2f s (%.1fx real time) | body %lld calls, %.1f ms/call, %.1f GFLOP/s | "
                  "face %lld calls, %.1f ms/call, %.1f GFLOP/s\n",
                  threads, st.total_seconds, bench_seconds / st.total_seconds, static_cast<long long>(st.body_calls),
                  1e3 * st.body_seconds / static_cast<double>(std::max<int64_t>(1, st.body_calls)),
                  2 * st.body_gmac / std::max(1e-9, st.body_seconds), static_cast<long long>(st.face_calls),
                  1e3 * st.face_seconds / static_cast<double>(std::max<int64_t>(1, st.face_calls)),
                  2 * st.face_gmac / std::max(1e-9, st.face_seconds));
      if (threads == 1) {
        const auto [joins, all] = SeamSpeeds(*r, gen_options);
        std::printf("seams: mean joint speed %.3f cm/frame where a window's new frames begin, %.3f cm/frame overall\n", joins, all);
      }
    }
    return 0;
  }
  return 0;
}
