// duet eval: the model card's metrics (docs/generator.md, "Metrics") for the model, ground
// truth and three baselines on held-out takes.

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/str_cat.h"
#include "duet/base/arkit.h"
#include "duet/base/status_macros.h"
#include "generator/generator.h"
#include "generator/motion/studio_skeleton.h"
#include "generator/torch/common.h"

namespace duet::gen {
namespace {

using Motion = std::array<std::vector<std::vector<double>>, 2>;  // BVH frames per actor
using Faces = std::array<std::vector<std::vector<float>>, 2>;

struct Sample {  // one system's output for one held-out take
  Motion bvh;
  Faces face;
};

// Frechet distance between Gaussians fitted to the rows of a and b ([N, D] double).
double Frechet(const torch::Tensor& a, const torch::Tensor& b) {
  auto stats = [](const torch::Tensor& x, torch::Tensor* mu, torch::Tensor* cov) {
    *mu = x.mean(0);
    const torch::Tensor c = x - *mu;
    *cov = torch::matmul(c.t(), c) / std::max<int64_t>(1, x.size(0) - 1);
  };
  auto sqrtm = [](const torch::Tensor& m) {
    auto [w, v] = torch::linalg::eigh((m + m.t()) / 2, "L");
    return torch::matmul(v * w.clamp_min(0).sqrt().unsqueeze(0), v.t());
  };
  torch::Tensor m1, c1, m2, c2;
  stats(a, &m1, &c1);
  stats(b, &m2, &c2);
  const torch::Tensor s1 = sqrtm(c1);
  const torch::Tensor cross = sqrtm(torch::matmul(torch::matmul(s1, c2), s1));
  return std::max(0.0, ((m1 - m2).pow(2).sum() + c1.trace() + c2.trace() - 2 * cross.trace()).item<double>());
}

torch::Tensor Rows(const std::vector<std::vector<double>>& rows) {
  if (rows.empty()) return torch::zeros({0, 0}, torch::kDouble);
  torch::Tensor t = torch::empty({static_cast<int64_t>(rows.size()), static_cast<int64_t>(rows[0].size())}, torch::kDouble);
  double* p = t.data_ptr<double>();
  for (const auto& r : rows) p = std::copy(r.begin(), r.end(), p);
  return t;
}

// Per frame: root height (m), the root's heading-free rotation and every joint's rotation as
// exp maps: the "pose vector" of the FD_g / FD_k / diversity metrics.
std::vector<std::vector<double>> PoseRows(const PoseVectorCodec& codec, const std::vector<std::vector<double>>& bvh) {
  const auto v = codec.Encode(bvh);
  const motion::MotionCodec paper(codec.skeleton());
  std::vector<std::vector<double>> out;
  for (const auto& f : v) {
    std::vector<double> r = {f[0] / 100};
    for (size_t k = static_cast<size_t>(paper.dims()); k + 1 < f.size(); ++k) r.push_back(f[k]);
    out.push_back(std::move(r));
  }
  return out;
}

// Appends the rows to `rows` and their frame-to-frame differences to `differences`.
void AppendWithDifferences(const std::vector<std::vector<double>>& in, std::vector<std::vector<double>>* rows,
                           std::vector<std::vector<double>>* differences) {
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

std::vector<int> JointsNamed(const motion::Skeleton& s, const std::vector<std::string>& names) {
  std::vector<int> out;
  for (const std::string& n : names) {
    const int j = s.Find(n);
    if (j >= 0) out.push_back(j);
  }
  return out;
}

std::vector<double> Smooth(const std::vector<double>& x, int half) {
  std::vector<double> out(x.size());
  for (size_t t = 0; t < x.size(); ++t) {
    double sum = 0;
    int n = 0;
    for (int d = -half; d <= half; ++d) {
      const auto k = static_cast<int64_t>(t) + d;
      if (k >= 0 && k < static_cast<int64_t>(x.size())) {
        sum += x[static_cast<size_t>(k)];
        ++n;
      }
    }
    out[t] = sum / n;
  }
  return out;
}

double Pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const size_t n = std::min(a.size(), b.size());
  if (n < 2) return 0;
  double ma = 0, mb = 0;
  for (size_t i = 0; i < n; ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= static_cast<double>(n);
  mb /= static_cast<double>(n);
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < n; ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0;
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

MetricRow Score(const std::string& name, const std::vector<Example>& truth, const std::vector<Sample>& sys,
                const PoseVectorCodec& codec) {
  const motion::Skeleton& s = codec.skeleton();
  MetricRow row;
  row.system = name;
  std::vector<std::vector<double>> gt_pose, sys_pose, gt_vel, sys_vel, gt_rel, sys_rel;
  const std::vector<int> key = JointsNamed(s, {"Hips", "Head", "LeftHand", "RightHand", "LeftFoot", "RightFoot"});
  const std::vector<int> upper = JointsNamed(s, {"Chest", "Head", "LeftArm", "LeftForeArm", "LeftHand", "RightArm", "RightForeArm", "RightHand"});
  const std::vector<int> feet = JointsNamed(s, {"LeftFoot", "RightFoot"});
  const std::vector<int> lips = BlendshapesWithPrefix({"Jaw", "Mouth"});
  const std::vector<int> upper_face = BlendshapesWithPrefix({"Brow", "EyeBlink", "EyeSquint", "EyeWide"});
  double sync = 0, skate = 0, lve = 0, fdd = 0;
  int sync_n = 0, skate_n = 0, face_n = 0;
  int64_t lve_frames = 0;
  for (size_t e = 0; e < truth.size(); ++e) {
    const Example& ex = truth[e];
    std::array<std::vector<std::vector<motion::Vec3>>, 2> gpos, spos;
    for (size_t a = 0; a < 2; ++a) {
      auto gp = PoseRows(codec, ex.actors[a].bvh), sp = PoseRows(codec, sys[e].bvh[a]);
      AppendWithDifferences(gp, &gt_pose, &gt_vel);
      AppendWithDifferences(sp, &sys_pose, &sys_vel);
      gpos[a] = Positions(s, ex.actors[a].bvh);
      spos[a] = Positions(s, sys[e].bvh[a]);
      // Synchrony: speech energy of the actor's own voice against their upper-body speed.
      std::vector<double> energy, motion;
      for (size_t t = 1; t < spos[a].size() && t < ex.actors[a].mel.size(); ++t) {
        double p = 0;
        for (float m : ex.actors[a].mel[t]) p += std::exp(static_cast<double>(m));
        energy.push_back(std::log(p / kMelBands + 1e-10));
        double speed = 0;
        for (int j : upper) {
          const auto& x1 = spos[a][t][static_cast<size_t>(j)];
          const auto& x0 = spos[a][t - 1][static_cast<size_t>(j)];
          speed += std::hypot(x1[0] - x0[0], x1[1] - x0[1], x1[2] - x0[2]);
        }
        motion.push_back(speed / static_cast<double>(upper.size()));
      }
      sync += Pearson(Smooth(energy, 7), Smooth(motion, 7));
      ++sync_n;
      // Foot skating: a foot within 5 cm of the floor (its lowest point in the take) moving
      // faster than 0.5 m/s, now and over 5 frames.
      if (!feet.empty()) {
        double floor = 1e18;
        for (const auto& f : spos[a]) {
          for (int j : feet) floor = std::min(floor, f[static_cast<size_t>(j)][1]);
        }
        int skating = 0;
        const size_t n = spos[a].size();
        for (size_t t = 0; t + 1 < n; ++t) {
          bool any = false;
          for (int j : feet) {
            const auto ju = static_cast<size_t>(j);
            auto speed = [&](size_t u) {
              return std::hypot(spos[a][u + 1][ju][0] - spos[a][u][ju][0], spos[a][u + 1][ju][2] - spos[a][u][ju][2]) * 30 / 100;
            };
            const bool contact = spos[a][t][ju][1] - floor < 5 && spos[a][t + 1][ju][1] - floor < 5;
            double avg = 0;
            int k = 0;
            for (size_t u = t >= 2 ? t - 2 : 0; u <= t + 2 && u + 1 < n; ++u, ++k) avg += speed(u);
            avg /= std::max(1, k);
            if (contact && speed(t) > 0.5 && avg > 0.5) any = true;
          }
          skating += any;
        }
        skate += n > 1 ? static_cast<double>(skating) / static_cast<double>(n - 1) : 0;
        ++skate_n;
      }
      // Face: LVE analogue (max squared lip-weight error per frame) and FDD analogue.
      if (!ex.actors[a].face.empty() && !sys[e].face[a].empty()) {
        const auto& g = ex.actors[a].face;
        const auto& p = sys[e].face[a];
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
        fdd += dynamics(g) - dynamics(p);
        ++face_n;
      }
    }
    // The two-person joint-distance map (metres) per frame.
    for (size_t t = 0; t < gpos[0].size() && t < spos[0].size(); ++t) {
      std::vector<double> gr, sr;
      for (int i : key) {
        for (int j : key) {
          const auto& ga = gpos[0][t][static_cast<size_t>(i)];
          const auto& gb = gpos[1][t][static_cast<size_t>(j)];
          const auto& sa = spos[0][t][static_cast<size_t>(i)];
          const auto& sb = spos[1][t][static_cast<size_t>(j)];
          gr.push_back(std::hypot(ga[0] - gb[0], ga[1] - gb[1], ga[2] - gb[2]) / 100);
          sr.push_back(std::hypot(sa[0] - sb[0], sa[1] - sb[1], sa[2] - sb[2]) / 100);
        }
      }
      gt_rel.push_back(std::move(gr));
      sys_rel.push_back(std::move(sr));
    }
  }
  row.fd_g = Frechet(Rows(gt_pose), Rows(sys_pose));
  row.fd_k = Frechet(Rows(gt_vel), Rows(sys_vel));
  row.fd_r = Frechet(Rows(gt_rel), Rows(sys_rel));
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<size_t> pick(0, sys_pose.size() - 1);
  double div = 0;
  for (int i = 0; i < 2000; ++i) {
    const auto& x = sys_pose[pick(rng)];
    const auto& y = sys_pose[pick(rng)];
    double d = 0;
    for (size_t k = 0; k < x.size(); ++k) d += (x[k] - y[k]) * (x[k] - y[k]);
    div += std::sqrt(d);
  }
  row.diversity = div / 2000;
  row.sync = sync / std::max(1, sync_n);
  row.foot_skate = skate / std::max(1, skate_n);
  row.lve = lve / static_cast<double>(std::max<int64_t>(1, lve_frames));
  row.fdd = fdd / std::max(1, face_n);
  return row;
}

}  // namespace

absl::StatusOr<std::vector<MetricRow>> Evaluate(const EvalOptions& o) {
  DUET_ASSIGN_OR_RETURN(std::vector<Example> held, LoadExamples(o.data, {.text_dims = 8, .require_face = true, .skeleton_map = o.skeleton_map}));
  DUET_ASSIGN_OR_RETURN(std::vector<Example> ref, LoadExamples(o.reference, {.text_dims = 8, .require_face = true, .skeleton_map = o.skeleton_map}));
  DUET_ASSIGN_OR_RETURN(std::unique_ptr<Generator> model, Generator::Load(o.body, o.face));
  std::unique_ptr<Generator> solo;
  if (!o.solo.empty()) {
    DUET_ASSIGN_OR_RETURN(solo, Generator::Load(o.solo, o.face));
  }
  const PoseVectorCodec codec(held[0].skeleton);
  std::vector<std::pair<std::string, std::vector<Sample>>> systems;
  auto add = [&](const std::string& n) -> std::vector<Sample>& {
    systems.emplace_back(n, std::vector<Sample>{});
    return systems.back().second;
  };
  // Ground truth against itself: the floor of each metric.
  auto& gt = add("ground truth");
  for (const Example& e : held) gt.push_back({{e.actors[0].bvh, e.actors[1].bvh}, {e.actors[0].face, e.actors[1].face}});
  for (auto [name, gen] : {std::pair<std::string, Generator*>{"model", model.get()}, {"single-person ablation", solo.get()}}) {
    if (gen == nullptr) continue;
    auto& out = add(name);
    for (const Example& e : held) {
      std::array<Placement, 2> place;
      for (size_t a = 0; a < 2; ++a) place[a] = PlacementFromFrame(e.skeleton, e.actors[a].bvh[0]);
      DUET_ASSIGN_OR_RETURN(GenerateResult r, gen->Generate(e, place, o.generate));
      out.push_back({r.bvh, r.face});
    }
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
    auto& out = add("mean pose");
    for (const Example& e : held) {
      Sample s;
      for (size_t a = 0; a < 2; ++a) {
        const Placement p = PlacementFromFrame(e.skeleton, e.actors[a].bvh[0]);
        s.bvh[a] = codec.Decode(std::vector<std::vector<float>>(static_cast<size_t>(e.frames), mv), p.x, p.z, p.yaw);
        s.face[a].assign(static_cast<size_t>(e.frames), mf);
      }
      out.push_back(std::move(s));
    }
  }
  // A randomly chosen real clip of the same length from the training takes (both actors).
  {
    std::mt19937_64 rng(11);
    auto& out = add("random real clip");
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
      out.push_back(std::move(s));
    }
  }
  std::vector<MetricRow> rows;
  for (const auto& [name, samples] : systems) rows.push_back(Score(name, held, samples, codec));
  return rows;
}

}  // namespace duet::gen
