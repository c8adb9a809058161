// duet eval: the model card's metrics (docs/generator.md, "Metrics") for the model, ground
// truth and three baselines on held-out takes, the trained systems over every training seed
// and several samples per input; and, given a real recording, the trained systems' plausibility
// on it.

#include <algorithm>
#include <array>
#include <filesystem>
#include <optional>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "duet/base/arkit.h"
#include "duet/base/status_macros.h"
#include "generator/data/conversation.h"
#include "generator/features/audio_io.h"
#include "generator/features/mel.h"
#include "generator/generator.h"
#include "duet/motion/studio_skeleton.h"
#include "generator/torch/common.h"
#include "generator/torch/metrics.h"

namespace duet::gen {
namespace {

using Motion = std::array<std::vector<std::vector<double>>, 2>;  // BVH frames per actor, model frame
using Faces = std::array<std::vector<std::vector<float>>, 2>;

struct Sample {  // one generation (or the truth, or a baseline) for one input
  Motion bvh;
  Faces face;
};
using Run = std::vector<std::vector<Sample>>;  // [input][sample]

// The joints the metrics read, in the model frame, from the skeleton reading's roles.
struct MetricJoints {
  std::vector<int> key;    // hips, head, hands, feet: the two-person distance map
  std::vector<int> upper;  // from the hips up to the head and out to the hands, hips excluded
  std::vector<int> feet;
};

MetricJoints JointsFor(const Example& e) {
  MetricJoints j;
  const motion::Skeleton& s = e.skeleton;
  std::array<int, motion::kJointRoles> roles{};
  roles.fill(-1);
  if (e.actors[0].source) {
    for (size_t r = 0; r < motion::kJointRoles; ++r) roles[r] = e.actors[0].source->model_joint(static_cast<motion::JointRole>(r));
  }
  for (int r : roles) {
    if (r >= 0) j.key.push_back(r);
  }
  auto role = [&](motion::JointRole r) { return roles[static_cast<size_t>(r)]; };
  for (motion::JointRole end : {motion::JointRole::kHead, motion::JointRole::kLeftHand, motion::JointRole::kRightHand}) {
    for (int k = role(end); k > 0; k = s.joints[static_cast<size_t>(k)].parent) {
      if (std::find(j.upper.begin(), j.upper.end(), k) == j.upper.end()) j.upper.push_back(k);
    }
  }
  for (motion::JointRole f : {motion::JointRole::kLeftFoot, motion::JointRole::kRightFoot}) {
    if (role(f) >= 0) j.feet.push_back(role(f));
  }
  return j;
}

// Per frame: root height (m), the root's heading-free rotation and every joint's rotation as
// exp maps: the "pose vector" of the FD_g / FD_k / diversity metrics.
metrics::Rows PoseRows(const PoseVectorCodec& codec, const std::vector<std::vector<double>>& bvh) {
  const auto v = codec.Encode(bvh);
  const motion::MotionCodec paper(codec.skeleton());
  metrics::Rows out;
  for (const auto& f : v) {
    std::vector<double> r = {f[0] / 100};
    for (size_t k = static_cast<size_t>(paper.dims()); k + 1 < f.size(); ++k) r.push_back(f[k]);
    out.push_back(std::move(r));
  }
  return out;
}

void AppendWithDifferences(const metrics::Rows& in, metrics::Rows* rows, metrics::Rows* differences) {
  for (size_t t = 0; t < in.size(); ++t) {
    rows->push_back(in[t]);
    if (t == 0) continue;
    std::vector<double> v(in[t].size());
    for (size_t k = 0; k < v.size(); ++k) v[k] = in[t][k] - in[t - 1][k];
    differences->push_back(std::move(v));
  }
}

std::vector<std::vector<motion::Vec3>> Positions(const motion::Skeleton& s, const std::vector<std::vector<double>>& bvh) {
  std::vector<std::vector<motion::Vec3>> out;
  for (const auto& f : bvh) out.push_back(motion::ForwardKinematicsWorld(s, motion::PoseFromFrame(s, f)).position);
  return out;
}

std::vector<motion::Vec3> Hips(const std::vector<std::vector<motion::Vec3>>& pos) {
  std::vector<motion::Vec3> out;
  for (const auto& p : pos) out.push_back(p[0]);
  return out;
}

std::vector<int> BlendshapesWithPrefix(const std::vector<std::string>& prefixes) {
  std::vector<int> out;
  for (size_t k = 0; k < kArkitBlendshapes.size(); ++k) {
    const std::string n = kArkitBlendshapes[k];
    for (const std::string& p : prefixes) {
      if (n.rfind(p, 0) == 0) {
        out.push_back(static_cast<int>(k));
        break;
      }
    }
  }
  return out;
}

// Blinks per minute of a face track: the mean of the two eyes'.
double Blinks(const std::vector<std::vector<float>>& face) {
  if (face.empty()) return 0;
  double sum = 0;
  for (const char* eye : {"EyeBlinkLeft", "EyeBlinkRight"}) {
    const int k = ArkitIndex(eye);
    std::vector<double> w;
    for (const auto& f : face) w.push_back(f[static_cast<size_t>(k)]);
    sum += metrics::BlinksPerMinute(w);
  }
  return sum / 2;
}

// Mean hip height over an actor's STAND frames (cm); NaN without one.
double StandingHeight(const std::vector<motion::Vec3>& hips, const std::vector<motion::Action>& action) {
  double sum = 0;
  int n = 0;
  for (size_t t = 0; t < hips.size() && t < action.size(); ++t) {
    if (action[t] != motion::Action::kStand) continue;
    sum += hips[t][1];
    ++n;
  }
  return n > 0 ? sum / n : NAN;
}

std::vector<bool> Standing(const std::vector<motion::Action>& action) {
  std::vector<bool> out;
  for (motion::Action a : action) out.push_back(a == motion::Action::kStand);
  return out;
}

// Accumulates a per-actor figure and gives the mean.
struct Mean {
  double sum = 0;
  int n = 0;
  void Add(double v) {
    if (std::isnan(v)) return;
    sum += v;
    ++n;
  }
  double Get() const { return n > 0 ? sum / n : 0; }
};

std::map<std::string, double> Score(const std::vector<Example>& truth, const Run& run, const PoseVectorCodec& codec,
                                    const MetricJoints& joints) {
  const motion::Skeleton& s = codec.skeleton();
  metrics::Rows gt_pose, sys_pose, gt_vel, sys_vel, gt_rel, sys_rel;
  const std::vector<int> lips = BlendshapesWithPrefix({"Jaw", "Mouth"});
  const std::vector<int> upper_face = BlendshapesWithPrefix({"Brow", "EyeBlink", "EyeSquint", "EyeWide"});
  Mean sync, skate, travel, drift, hip_err, stand_hip, blinks, fdd, agree;
  double lve = 0;
  int64_t lve_frames = 0;
  std::vector<std::vector<metrics::Rows>> per_input;  // [input x actor][sample]
  using Joints = std::vector<std::vector<motion::Vec3>>;  // world positions per frame, cm
  for (size_t e = 0; e < truth.size(); ++e) {
    const Example& ex = truth[e];
    // Forward kinematics once per actor and sample: the per-actor metrics and the two-person
    // map below share it.
    std::array<Joints, 2> gt_positions;
    std::vector<std::array<Joints, 2>> sample_positions(run[e].size());
    for (size_t a = 0; a < 2; ++a) {
      const auto gp = PoseRows(codec, ex.actors[a].bvh);
      gt_positions[a] = Positions(s, ex.actors[a].bvh);
      const Joints& gpos = gt_positions[a];
      const std::vector<motion::Vec3> ghips = Hips(gpos);
      const double standing_height = StandingHeight(ghips, ex.actors[a].action);
      AppendWithDifferences(gp, &gt_pose, &gt_vel);
      std::vector<metrics::Rows> samples;
      for (size_t k = 0; k < run[e].size(); ++k) {
        const Sample& sample = run[e][k];
        const auto sp = PoseRows(codec, sample.bvh[a]);
        AppendWithDifferences(sp, &sys_pose, &sys_vel);
        samples.push_back(sp);
        sample_positions[k][a] = Positions(s, sample.bvh[a]);
        const Joints& spos = sample_positions[k][a];
        const std::vector<motion::Vec3> ships = Hips(spos);
        // Synchrony: the actor's own speech energy against their upper-body speed.
        std::vector<double> energy, speed;
        for (size_t t = 1; t < spos.size() && t < ex.actors[a].mel.size(); ++t) {
          double p = 0;
          for (float m : ex.actors[a].mel[t]) p += std::exp(static_cast<double>(m));
          energy.push_back(std::log(p / kMelBands + 1e-10));
          double v = 0;
          for (int j : joints.upper) {
            const auto& x1 = spos[t][static_cast<size_t>(j)];
            const auto& x0 = spos[t - 1][static_cast<size_t>(j)];
            v += std::hypot(x1[0] - x0[0], x1[1] - x0[1], x1[2] - x0[2]);
          }
          speed.push_back(joints.upper.empty() ? 0 : v / static_cast<double>(joints.upper.size()));
        }
        sync.Add(metrics::SmoothedPearson(energy, speed, 7));
        if (!joints.feet.empty()) {
          std::vector<std::vector<motion::Vec3>> feet;
          for (const auto& p : spos) {
            std::vector<motion::Vec3> f;
            for (int j : joints.feet) f.push_back(p[static_cast<size_t>(j)]);
            feet.push_back(std::move(f));
          }
          skate.Add(metrics::FootSkate(feet));
        }
        travel.Add(metrics::GroundTravelPerMinute(ships));
        agree.Add(metrics::ActionAgreement(ships, ex.actors[a].action));
        drift.Add(metrics::StandDrift(ships, Standing(ex.actors[a].action)));
        hip_err.Add(metrics::HipHeightError(ships, ghips));
        if (!std::isnan(standing_height)) stand_hip.Add(metrics::StandHipDeviation(ships, Standing(ex.actors[a].action), standing_height));
        // Face: LVE analogue (max squared lip-weight error per frame) and FDD analogue.
        if (!ex.actors[a].face.empty() && !sample.face[a].empty()) {
          const auto& g = ex.actors[a].face;
          const auto& p = sample.face[a];
          const size_t n = std::min(g.size(), p.size());
          for (size_t t = 0; t < n; ++t) {
            double worst = 0;
            for (int k : lips) worst = std::max(worst, std::pow(static_cast<double>(p[t][static_cast<size_t>(k)] - g[t][static_cast<size_t>(k)]), 2));
            lve += worst;
            ++lve_frames;
          }
          auto dynamics = [&](const std::vector<std::vector<float>>& y) {
            double d = 0;
            for (int k : upper_face) {
              double m = 0, m2 = 0;
              for (size_t t = 0; t < n; ++t) {
                const double v = std::pow(static_cast<double>(y[t][static_cast<size_t>(k)]), 2);
                m += v;
                m2 += v * v;
              }
              m /= static_cast<double>(n);
              d += std::sqrt(std::max(0.0, m2 / static_cast<double>(n) - m * m));
            }
            return d / static_cast<double>(upper_face.size());
          };
          fdd.Add(dynamics(g) - dynamics(p));
          blinks.Add(Blinks(p));
        }
      }
      per_input.push_back(std::move(samples));
    }
    // The two-person joint-distance map (metres) per frame, every sample.
    const Joints& g0 = gt_positions[0];
    const Joints& g1 = gt_positions[1];
    for (const std::array<Joints, 2>& sp : sample_positions) {
      const Joints& s0 = sp[0];
      const Joints& s1 = sp[1];
      for (size_t t = 0; t < g0.size() && t < s0.size(); ++t) {
        std::vector<double> gr, sr;
        for (int i : joints.key) {
          for (int j : joints.key) {
            const auto& ga = g0[t][static_cast<size_t>(i)];
            const auto& gb = g1[t][static_cast<size_t>(j)];
            const auto& sa = s0[t][static_cast<size_t>(i)];
            const auto& sb = s1[t][static_cast<size_t>(j)];
            gr.push_back(std::hypot(ga[0] - gb[0], ga[1] - gb[1], ga[2] - gb[2]) / 100);
            sr.push_back(std::hypot(sa[0] - sb[0], sa[1] - sb[1], sa[2] - sb[2]) / 100);
          }
        }
        gt_rel.push_back(std::move(gr));
        sys_rel.push_back(std::move(sr));
      }
    }
  }
  std::map<std::string, double> v;
  v["fd_g"] = metrics::Frechet(gt_pose, sys_pose);
  v["fd_k"] = metrics::Frechet(gt_vel, sys_vel);
  v["fd_r"] = metrics::Frechet(gt_rel, sys_rel);
  v["diversity"] = metrics::Diversity(sys_pose);
  v["sample_diversity"] = metrics::PerInputDiversity(per_input);
  v["sync"] = sync.Get();
  v["foot_skate"] = skate.Get();
  v["travel"] = travel.Get();
  v["actions"] = agree.Get();
  v["stand_drift"] = drift.Get();
  v["hip_error"] = hip_err.Get();
  v["stand_hips"] = stand_hip.Get();
  v["blinks"] = blinks.Get();
  v["lve"] = lve / static_cast<double>(std::max<int64_t>(1, lve_frames));
  v["fdd"] = fdd.Get();
  return v;
}

// The rows of one system over its runs: mean and standard deviation per column.
MetricRow Aggregate(const std::string& name, const std::vector<std::map<std::string, double>>& runs) {
  MetricRow row;
  row.system = name;
  row.runs = static_cast<int>(runs.size());
  for (const auto& [key, unused] : runs.at(0)) {
    double m = 0, m2 = 0;
    for (const auto& r : runs) m += r.at(key);
    m /= static_cast<double>(runs.size());
    for (const auto& r : runs) m2 += (r.at(key) - m) * (r.at(key) - m);
    row.value[key] = m;
    if (runs.size() > 1) row.spread[key] = std::sqrt(m2 / static_cast<double>(runs.size() - 1));
  }
  return row;
}

absl::StatusOr<Run> Generated(Generator& gen, const std::vector<Example>& inputs, const EvalOptions& o) {
  Run run;
  for (const Example& e : inputs) {
    std::array<Placement, 2> place = DefaultPlacement();
    for (size_t a = 0; a < 2; ++a) {
      if (!e.actors[a].bvh.empty()) place[a] = PlacementFromFrame(e.skeleton, e.actors[a].bvh[0]);
    }
    std::vector<Sample> samples;
    for (int k = 0; k < std::max(1, o.samples); ++k) {
      GenerateOptions g = o.generate;
      g.seed = o.generate.seed + static_cast<uint64_t>(k);
      DUET_ASSIGN_OR_RETURN(GenerateResult r, gen.Generate(e, place, g));
      samples.push_back({r.bvh, r.face});
    }
    run.push_back(std::move(samples));
  }
  return run;
}

// The recording split into its two voices, as generation inputs with STAND labels.
absl::StatusOr<Example> ConversationInput(const EvalOptions& o) {
  DUET_ASSIGN_OR_RETURN(features::Audio audio, features::ReadAudio(o.conversation_wav));
  DUET_ASSIGN_OR_RETURN(std::vector<float> mono, features::Mixdown(audio));
  DUET_ASSIGN_OR_RETURN(std::vector<SpeakerTurn> turns, ReadRttm(o.conversation_rttm));
  const std::vector<std::string> speakers = Speakers(turns);
  if (speakers.size() < 2) return absl::InvalidArgumentError(absl::StrCat(o.conversation_rttm, ": one speaker, the model takes two"));
  const auto voices = SplitBySpeaker(mono, audio.sample_rate, turns, {speakers[0], speakers[1]});
  std::array<std::vector<std::vector<float>>, 2> mels;
  for (size_t i = 0; i < 2; ++i) {
    DUET_ASSIGN_OR_RETURN(mels[i], features::LogMel(voices[i], audio.sample_rate));
  }
  return InputsFromMels(o.conversation_wav, std::move(mels), "", 8);
}

// Plausibility of generations with no motion to compare with: ground travel, the hips against
// the training data's standing height, blinks.
std::map<std::string, double> Plausibility(const Example& input, const std::vector<Sample>& samples, const motion::Skeleton& s,
                                           double standing_height) {
  Mean travel, stand_hip, drift, blinks;
  for (const Sample& sample : samples) {
    for (size_t a = 0; a < 2; ++a) {
      const auto hips = Hips(Positions(s, sample.bvh[a]));
      const std::vector<bool> standing = Standing(input.actors[a].action);
      travel.Add(metrics::GroundTravelPerMinute(hips));
      drift.Add(metrics::StandDrift(hips, standing));
      stand_hip.Add(metrics::StandHipDeviation(hips, standing, standing_height));
      if (!sample.face[a].empty()) blinks.Add(Blinks(sample.face[a]));
    }
  }
  return {{"travel", travel.Get()}, {"stand_drift", drift.Get()}, {"stand_hips", stand_hip.Get()}, {"blinks", blinks.Get()}};
}

}  // namespace

const std::vector<MetricColumn>& MetricColumns() {
  static const std::vector<MetricColumn> columns = {
      {"fd_g", "FD_g", 3},           {"fd_k", "FD_k", 4},
      {"fd_r", "FD_r", 3},           {"diversity", "diversity", 3},
      {"sample_diversity", "per-input diversity", 3},
      {"sync", "sync", 3},           {"foot_skate", "foot skate", 4},
      {"travel", "travel m/min", 2}, {"actions", "labels kept", 3},
      {"stand_drift", "STAND drift m", 2},
      {"hip_error", "hip error cm", 1}, {"stand_hips", "STAND hips max cm", 1},
      {"blinks", "blinks/min", 1},   {"lve", "LVE", 5},
      {"fdd", "FDD", 5},
  };
  return columns;
}

std::string MetricTable(const std::vector<MetricRow>& rows) {
  std::vector<const MetricColumn*> shown;
  for (const MetricColumn& c : MetricColumns()) {
    for (const MetricRow& r : rows) {
      if (r.value.contains(c.key)) {
        shown.push_back(&c);
        break;
      }
    }
  }
  std::string out = "| system |";
  for (const MetricColumn* c : shown) absl::StrAppend(&out, " ", c->header, " |");
  out += "\n|---|";
  for (size_t i = 0; i < shown.size(); ++i) out += "---|";
  out += "\n";
  for (const MetricRow& r : rows) {
    absl::StrAppend(&out, "| ", r.system, r.runs > 1 ? absl::StrCat(" (", r.runs, " seeds)") : "", " |");
    for (const MetricColumn* c : shown) {
      const auto v = r.value.find(c->key);
      if (v == r.value.end()) {
        out += " - |";
        continue;
      }
      const auto sd = r.spread.find(c->key);
      const bool signed_column = std::string(c->key) == "fdd";
      absl::StrAppend(&out, " ", absl::StrFormat(signed_column ? "%+.*f" : "%.*f", c->decimals, v->second));
      if (sd != r.spread.end()) absl::StrAppend(&out, absl::StrFormat(" ± %.*f", c->decimals, sd->second));
      out += " |";
    }
    out += "\n";
  }
  return out;
}

absl::StatusOr<Evaluation> Evaluate(const EvalOptions& o) {
  if (o.bodies.empty()) return absl::InvalidArgumentError("no model to evaluate");
  const LoadOptions lo{.text_dims = 8, .require_face = true, .skeleton_map = o.skeleton_map};
  DUET_ASSIGN_OR_RETURN(std::vector<Example> held, LoadExamples(o.data, lo));
  DUET_ASSIGN_OR_RETURN(std::vector<Example> ref, LoadExamples(o.reference, lo));
  const PoseVectorCodec codec(held[0].skeleton);
  const MetricJoints joints = JointsFor(held[0]);
  Evaluation out;
  auto single = [&](const std::string& name, const Run& run) {
    out.heldout.push_back(Aggregate(name, {Score(held, run, codec, joints)}));
    out.heldout.back().value.erase("sample_diversity");  // one sample per input
  };
  // Ground truth against itself: the floor of each metric.
  {
    Run gt;
    for (const Example& e : held) gt.push_back({Sample{{e.actors[0].bvh, e.actors[1].bvh}, {e.actors[0].face, e.actors[1].face}}});
    single("ground truth", gt);
  }
  // The trained systems, every seed.
  std::optional<Example> conversation;
  double standing_height = 0;
  if (!o.conversation_wav.empty()) {
    DUET_ASSIGN_OR_RETURN(conversation, ConversationInput(o));
    Mean h;
    for (const Example& e : ref) {
      for (const ActorTrack& a : e.actors) h.Add(StandingHeight(Hips(Positions(e.skeleton, a.bvh)), a.action));
    }
    standing_height = h.Get();
  }
  struct Trained {
    std::string name;
    const std::vector<std::string>* paths;
    bool constraints;
    bool data_blinks = true;
  };
  // The network's own eyelids, without the blinks drawn from the data: the first seed only (the
  // face model is the same for every seed).
  const std::vector<std::string> first_body(o.bodies.begin(), o.bodies.begin() + 1);
  for (const Trained& sys : {Trained{"model", &o.bodies, true}, Trained{"model, no label constraints", &o.bodies, false},
                             Trained{"model, the network's own blinks", &first_body, true, false},
                             Trained{"single-person ablation", &o.solos, true}}) {
    const std::string& name = sys.name;
    if (sys.paths->empty()) continue;
    EvalOptions with = o;
    with.generate.action_constraints = sys.constraints;
    with.generate.data_blinks = sys.data_blinks && o.generate.data_blinks;  // --network-blinks: none drawn
    std::vector<std::map<std::string, double>> runs, plausible;
    for (const std::string& path : *sys.paths) {
      DUET_ASSIGN_OR_RETURN(std::unique_ptr<Generator> gen, Generator::Load(path, o.face));
      DUET_ASSIGN_OR_RETURN(Run run, Generated(*gen, held, with));
      runs.push_back(Score(held, run, codec, joints));
      if (sys.paths->size() > 1) {
        out.per_seed.push_back(Aggregate(absl::StrCat(name, ", ", std::filesystem::path(path).filename().string()), {runs.back()}));
      }
      if (conversation) {
        DUET_ASSIGN_OR_RETURN(Run talk, Generated(*gen, {*conversation}, with));
        plausible.push_back(Plausibility(*conversation, talk[0], codec.skeleton(), standing_height));
      }
    }
    out.heldout.push_back(Aggregate(name, runs));
    if (conversation) out.conversation.push_back(Aggregate(name, plausible));
  }
  // Mean pose: every frame the training data's mean pose vector (standing where the take starts).
  {
    std::vector<double> mean_face(kFaceDims, 0.0);
    torch::Tensor sum = torch::zeros({codec.dims()}, torch::kDouble);
    int64_t n = 0, nf = 0;
    for (const Example& e : ref) {
      for (const ActorTrack& a : e.actors) {
        for (const auto& v : codec.Encode(a.bvh)) {
          sum += torch::tensor(std::vector<double>(v.begin(), v.end()), torch::kDouble);
          ++n;
        }
        for (const auto& f : a.face) {
          for (size_t k = 0; k < f.size(); ++k) mean_face[k] += f[k];
          ++nf;
        }
      }
    }
    torch::Tensor mean = (sum / static_cast<double>(n)).to(torch::kFloat);
    mean[1] = 0;  // no ground velocity
    mean[2] = 0;
    mean[codec.heading_index()] = 0;
    std::vector<float> mv(mean.data_ptr<float>(), mean.data_ptr<float>() + mean.numel());
    std::vector<float> mf;
    for (double v : mean_face) mf.push_back(static_cast<float>(v / static_cast<double>(std::max<int64_t>(1, nf))));
    Run run;
    for (const Example& e : held) {
      Sample s;
      for (size_t a = 0; a < 2; ++a) {
        const Placement p = PlacementFromFrame(e.skeleton, e.actors[a].bvh[0]);
        s.bvh[a] = codec.Decode(std::vector<std::vector<float>>(static_cast<size_t>(e.frames), mv), p.x, p.z, p.yaw);
        s.face[a].assign(static_cast<size_t>(e.frames), mf);
      }
      run.push_back({std::move(s)});
    }
    single("mean pose", run);
  }
  // A randomly chosen real clip of the same length from the training takes (both actors).
  {
    std::mt19937_64 rng(11);
    Run run;
    for (const Example& e : held) {
      const Example& r = ref[std::uniform_int_distribution<size_t>(0, ref.size() - 1)(rng)];
      const int len = std::min(e.frames, r.frames);
      const int start = std::uniform_int_distribution<int>(0, r.frames - len)(rng);
      Sample s;
      for (size_t a = 0; a < 2; ++a) {
        s.bvh[a].assign(r.actors[a].bvh.begin() + start, r.actors[a].bvh.begin() + start + len);
        s.face[a].assign(r.actors[a].face.begin() + start, r.actors[a].face.begin() + start + len);
        while (static_cast<int>(s.bvh[a].size()) < e.frames) s.bvh[a].push_back(s.bvh[a].back());
        while (static_cast<int>(s.face[a].size()) < e.frames) s.face[a].push_back(s.face[a].back());
      }
      run.push_back({std::move(s)});
    }
    single("random real clip", run);
  }
  return out;
}

}  // namespace duet::gen
