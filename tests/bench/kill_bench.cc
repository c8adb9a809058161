// duet_bench_kill: crash safety as a loop. Runs the real duetd on the simulated studio and
// SIGKILLs it at random instants while a take records or finalizes, restarts it each time, and
// checks that the take was recovered, that `take verify` passes on it, and how much of each
// stream was lost: the seconds the take had covered when duetd died minus what the recovered
// file holds (DESIGN.md's target: at most 1 s per stream). Prints each kill and the worst loss.
//
//   ./build/tests/duet_bench_kill --kills 50
//
// Exit status 1 when a take was not recovered or failed verify; with --strict also when a
// stream lost more than --max-loss-s.

#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <thread>

#include "CLI/CLI.hpp"
#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/file.h"
#include "tests/support/process.h"
#include "duet/base/log_to_stderr.h"

namespace fs = std::filesystem;

namespace {

const std::string kDuetd = std::string(DUET_BINARY_DIR) + "/daemon/duetd";
const std::string kDuetctl = std::string(DUET_BINARY_DIR) + "/daemon/duetctl";

int64_t MonoNow() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);  // the daemon's one clock domain
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

double RateOf(const std::string& rate) {
  std::vector<std::string> parts = absl::StrSplit(rate, '/');
  double num = 0, den = 1;
  if (parts.empty() || !absl::SimpleAtod(parts[0], &num)) return 0;
  if (parts.size() > 1 && !absl::SimpleAtod(parts[1], &den)) return 0;
  return den > 0 ? num / den : 0;
}

struct Daemon {
  std::unique_ptr<duet::testing::Child> child;
  std::string addr;
  duet::testing::RunResult Ctl(const std::string& args) const {
    return duet::testing::Run(kDuetctl + " --server " + addr + " " + args);
  }
  bool WaitLocked() const {
    for (int i = 0; i < 300; ++i) {
      if (Ctl("--json status").output.find("LOCK_STATE_LOCKED") != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }
};

}  // namespace

int main(int argc, char** argv) {
  duet::LogToStderr();
  CLI::App app{"duet_bench_kill: SIGKILL duetd at random instants of recording and finalizing"};
  int kills = 50;
  unsigned seed = 1;
  double max_loss_s = 1.0;
  bool strict = false;
  std::string config;
  app.add_option("--kills", kills, "how many times to kill duetd")->check(CLI::Range(1, 1000));
  app.add_option("--seed", seed, "random instants from this seed");
  app.add_option("--config", config, "duetd config (default: the default simulated studio)");
  app.add_option("--max-loss-s", max_loss_s, "the loss per stream --strict allows");
  app.add_flag("--strict", strict, "exit 2 when a stream lost more than --max-loss-s");
  CLI11_PARSE(app, argc, argv);

  char tmpl[] = "/var/tmp/duet-kill.XXXXXX";
  if (::mkdtemp(tmpl) == nullptr) return 1;
  const std::string work = tmpl;
  const std::string root = work + "/takes";
  Daemon d;
  d.addr = "127.0.0.1:" + std::to_string(duet::testing::FreePort());
  auto start = [&] {
    std::vector<std::string> args = {kDuetd, "--listen", d.addr, "--root", root};
    if (!config.empty()) args.insert(args.end(), {"--config", config});
    d.child = std::make_unique<duet::testing::Child>(args, work + "/duetd.log");
    return d.WaitLocked();
  };
  if (!start()) {
    std::fprintf(stderr, "duetd did not lock (log in %s/duetd.log)\n", work.c_str());
    return 1;
  }
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int failures = 0, recovered = 0, verified = 0;
  double worst = 0;
  std::string worst_what;
  for (int k = 1; k <= kills; ++k) {
    const bool finalizing = unit(rng) < 0.3;
    const std::string slate = "kill" + std::to_string(k);
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // clock-fit history after the restart
    if (d.Ctl("take arm --slate " + slate).exit_code != 0 || d.Ctl("take start --lead-ms 200 --no-wait").exit_code != 0) {
      std::fprintf(stderr, "kill %d: the take did not start\n", k);
      ++failures;
      if (!start()) return 1;
      continue;
    }
    double after_s = 0;
    if (finalizing) {
      // Stop 1 s after the start, then die within the second after the stop frame.
      d.Ctl("take stop --after 1 --no-wait");
      after_s = 1.2 + unit(rng);
    } else {
      after_s = 0.3 + 3.7 * unit(rng);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(after_s * 1000)));
    const int64_t killed_ns = MonoNow();
    d.child->Signal(SIGKILL);
    d.child->Wait();
    d.child.reset();
    if (!start()) {
      std::fprintf(stderr, "kill %d: duetd did not come back (log in %s/duetd.log)\n", k, work.c_str());
      return 1;
    }
    // The take's folder (today's session folder, this slate).
    std::string dir;
    for (const auto& day : fs::directory_iterator(root)) {
      if (fs::exists(day.path() / (slate + "_001"))) dir = (day.path() / (slate + "_001")).string();
    }
    auto m = duet::ReadManifest(dir);
    if (dir.empty() || !m.ok()) {
      std::fprintf(stderr, "kill %d: no manifest\n", k);
      ++failures;
      continue;
    }
    const bool was_recovered = m->recovered && (m->state == "recovered" || m->state == "aborted");
    const bool done_before = m->state == "complete";  // finalized before the kill landed
    if (was_recovered) ++recovered;
    auto report = duet::VerifyBundle(dir);
    const bool ok = report.ok() && report->ok;
    if (ok) ++verified;
    if ((!was_recovered && !done_before) || !ok) ++failures;
    // What the take had covered when duetd died: from its start frame to the kill (or its stop).
    const duet::ClockFitRecord& f = m->house_clock_fit;
    double loss_max = 0;
    std::string loss_stream;
    if (f.slope_ns > 0 && m->start_frame >= 0) {
      auto mono = [&](int64_t frame) { return f.y0_ns + (static_cast<double>(frame) - f.x0) * f.slope_ns; };
      double end_ns = static_cast<double>(killed_ns);
      if (m->stop_frame > m->start_frame) end_ns = std::min(end_ns, mono(m->stop_frame));
      const double covered_s = std::max(0.0, (end_ns - mono(m->start_frame)) / 1e9);
      for (const duet::StreamRecord& s : m->streams) {
        const double rate = RateOf(s.rate);
        if (rate <= 0) continue;
        int64_t gaps = 0;
        for (const duet::GapRecord& g : s.gaps) gaps += g.count;
        const double loss = std::max(0.0, covered_s - static_cast<double>(s.count + gaps) / rate);
        if (loss > loss_max) {
          loss_max = loss;
          loss_stream = s.name;
        }
      }
    }
    if (loss_max > worst) {
      worst = loss_max;
      worst_what = loss_stream + (finalizing ? " (finalizing)" : " (recording)") + ", kill " + std::to_string(k);
    }
    std::printf("kill %2d %-10s at %.2f s: %s, verify %s, worst loss %.3f s (%s)\n", k,
                finalizing ? "finalizing" : "recording", after_s, m->state.c_str(), ok ? "ok" : "FAILED", loss_max,
                loss_stream.c_str());
    std::fflush(stdout);
    if (ok) fs::remove_all(dir);  // the next take needs the room; a failed one stays for a look
  }
  d.child->Terminate();
  std::printf("%d kills: %d recovered (the others had finished first), %d verified, %d failures; worst loss %.3f s per stream (%s)\n",
              kills, recovered, verified, failures, worst, worst_what.c_str());
  if (failures == 0) fs::remove_all(work);
  if (failures > 0) return 1;
  return strict && worst > max_loss_s ? 2 : 0;
}
