#pragma once
// The preview generator's interface, free of LibTorch headers (duetd, duetctl and the tools
// include this; only generator/torch/*.cc sees torch). Models are loaded from checkpoints
// written by Train; Generate turns both actors' audio (plus optional text, actions and the
// recorded placement) into both actors' body motion (BVH on the model's skeleton) and face
// weights (ARKit, Live Link Face order) at 30 fps.

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "generator/data/dataset.h"

namespace duet::gen {

// Where an actor starts: ground position (BVH units) and heading (radians, 0 = facing +Z).
struct Placement {
  double x = 0, z = 0, yaw = 0;
};
// The studio's default when nothing was recorded: A at x = -100 facing +X, B at +100 facing -X.
std::array<Placement, 2> DefaultPlacement();
// From frame 0 of recorded BVH frames.
Placement PlacementFromFrame(const motion::Skeleton& s, const std::vector<double>& frame);

struct GenerateOptions {
  uint64_t seed = 1;
  int body_steps = 20;          // DDIM steps (of the body model's 150)
  int face_steps = 20;          // DDIM steps (of the face model's schedule)
  double eta = 0;
  int window = 240;             // frames per denoiser window
  int overlap = 48;             // frames each window in-paints from the previous one
  // Hold what the action labels promise (motion/constraints.h): on STAND the actor stays near
  // where the stretch began and the hips near their standing height. Off: the sampler's motion as is.
  bool action_constraints = true;
  // Blinks drawn from the face model's training data (features/blinks.h) over the network's
  // eyelids; off: the network's eyelids alone. Without a blink model in the face file: off.
  bool data_blinks = true;
  // Called from the generating thread: fraction done in [0, 1] and the stage ("body", "face").
  std::function<void(double, const std::string&)> progress;
  const std::atomic<bool>* cancel = nullptr;  // set to stop; Generate returns CANCELLED
};

struct GenerateStats {
  int64_t frames = 0;
  int64_t body_calls = 0, face_calls = 0;
  double body_seconds = 0, face_seconds = 0, total_seconds = 0;
  double body_gmac = 0, face_gmac = 0;  // multiply-accumulates done, 1e9
};

struct GenerateResult {
  motion::Skeleton skeleton;                             // the model frame (motion/conform.h)
  std::array<std::vector<std::vector<double>>, 2> bvh;   // [T][channels] per actor, on `skeleton`
  // Each actor's own skeleton and the way onto it: the input's when it has one that fits the
  // model, else the model's skeleton for an actor of that name, else its first.
  std::array<std::shared_ptr<const motion::SkeletonConformer>, 2> source;
  std::array<std::vector<std::vector<float>>, 2> face;   // [T][52] per actor
  GenerateStats stats;
};

struct ModelInfo {
  std::string body_path, face_path;
  std::string body_summary, face_summary;  // sizes and training steps, one line each
  int64_t body_parameters = 0, face_parameters = 0;
  bool partner = true;
};

class Generator {
 public:
  // `face_path` may be empty (body only). NOT_FOUND / INVALID_ARGUMENT for unreadable files.
  static absl::StatusOr<std::unique_ptr<Generator>> Load(const std::string& body_path, const std::string& face_path);
  virtual ~Generator() = default;
  virtual ModelInfo Info() const = 0;
  // The intra-op threads of the LibTorch this generator runs on (process-wide).
  virtual void SetThreads(int threads) = 0;
  // `input` needs frames and per actor mel (and text/action, else zeros/STAND); `placement`
  // where each actor starts. Thread-compatible: one Generate at a time per Generator.
  virtual absl::StatusOr<GenerateResult> Generate(const Example& input, const std::array<Placement, 2>& placement,
                                                  const GenerateOptions& options) = 0;
};

// An actor's generated motion on their own skeleton (GenerateResult::source), at 30 fps.
motion::Bvh SourceBvh(const GenerateResult& result, size_t actor);

// LibTorch's intra-op threads for this process (duetd's worker uses 1 so capture keeps a core).
void SetGeneratorThreads(int threads);

// Generation inputs from each actor's log-mel (A, B); frames follow the longer one; actions
// from the CSV (empty: STAND).
absl::StatusOr<Example> InputsFromMels(std::string name, std::array<std::vector<std::vector<float>>, 2> mels,
                                       const std::string& actions_csv, int text_dims);
// Generation inputs from two WAVs (any rate) and an optional actions CSV ("frame,A,B" labels
// or the export/actions.csv layout); frames follow the audio (the longer one).
absl::StatusOr<Example> InputsFromAudio(const std::string& wav_a, const std::string& wav_b,
                                        const std::string& actions_csv, int text_dims);
// The same from one two-channel recording: actor A on the left, B on the right. INVALID_ARGUMENT
// for another channel count.
absl::StatusOr<Example> InputsFromStereo(const std::string& wav, const std::string& actions_csv, int text_dims);

struct TrainOptions {
  std::string model = "body";   // "body", "body-solo" (no partner inputs) or "face"
  std::vector<std::string> data;
  // A validation split (folders apart from `data` and from any held-out test): its loss on a
  // fixed batch at every checkpoint, for the choices made on a run (steps, sizes). Empty: none,
  // and the report says so.
  std::vector<std::string> validation;
  std::string out;              // model file; its training state goes beside it (.state)
  bool resume = false;
  int64_t steps = 2000;
  int64_t batch = 16;
  int64_t window = 120;         // frames per training crop
  double learning_rate = 1e-3;
  int64_t warmup = 200;
  double clip = 1.0;
  int64_t checkpoint_every = 250;
  uint64_t seed = 1;
  int threads = 0;              // 0: leave LibTorch's default
  std::string config_json;      // overrides of the model config ({"channels": 128, ...})
  std::map<std::string, std::string> skeleton_map;  // role -> joint name over the table (LoadOptions)
  bool progress = true;         // progress bar on stderr
};
struct TrainReport {
  int64_t steps = 0;
  double first_loss = 0, last_loss = 0;  // mean over the first / last 50 steps
  // Loss on one fixed batch (64 crops, steps spread evenly, fixed noise) before and after this
  // run: the comparable figure, free of the batch-to-batch noise of the training loss.
  double fixed_loss_before = 0, fixed_loss_after = 0;
  double seconds = 0;
  int64_t parameters = 0;
  int examples = 0;
  std::vector<std::pair<int64_t, double>> validation;  // (step, fixed-batch loss on the validation split)
};
absl::StatusOr<TrainReport> Train(const TrainOptions& options);

// Writes into a model file what newer files keep about their training data (each actor's
// skeleton, standing hip height and standing step: the label constraints and the output
// skeletons read them; the face data's blink process), computed from `data`, without touching weights or scalers. For models
// trained before those were kept; the file records the folders in "refit_from".
// INVALID_ARGUMENT when the data's skeleton is not the model's.
absl::Status RefitModelMeta(const std::string& model, const std::vector<std::string>& data);

// Metrics of docs/generator.md on held-out examples: one column per key, in the card's order.
struct MetricColumn {
  const char* key;     // "fd_g", ...
  const char* header;  // the card's column header
  int decimals;
};
const std::vector<MetricColumn>& MetricColumns();

struct MetricRow {
  std::string system;  // "ground truth", "model", "single-person ablation", "mean pose", "random real clip"
  int runs = 1;        // trained systems: one per training seed
  std::map<std::string, double> value;   // by MetricColumn::key: the mean over runs
  std::map<std::string, double> spread;  // the standard deviation over runs (runs > 1)
};
// A markdown table; "mean ± sd" where a row has several runs, "-" for a value a system has not.
std::string MetricTable(const std::vector<MetricRow>& rows);

struct EvalOptions {
  std::vector<std::string> bodies;  // the model, one checkpoint per training seed
  std::vector<std::string> solos;   // the single-person ablation, the same (optional)
  std::string face;
  std::vector<std::string> data;  // held-out folders
  std::vector<std::string> reference;  // training folders for the random-clip and mean-pose baselines
  std::map<std::string, std::string> skeleton_map;
  int samples = 3;                 // generations per held-out input (sampling seeds seed, seed + 1, ...)
  // A real two-person recording with its RTTM (optional): each trained system generates it with
  // STAND labels, scored for plausibility only (it has no motion to compare with).
  std::string conversation_wav, conversation_rttm;
  GenerateOptions generate;
};
struct Evaluation {
  std::vector<MetricRow> heldout;
  std::vector<MetricRow> conversation;  // empty without one
  // Held-out rows of each training seed on its own (systems with several seeds): "model,
  // body_seed2.pt". The spread above says how far seeds disagree; these say which.
  std::vector<MetricRow> per_seed;
};
absl::StatusOr<Evaluation> Evaluate(const EvalOptions& options);


}  // namespace duet::gen
