// duet_bench_monitor: live meters while a take records on the default simulated studio, with 1,
// 4 and 16 consoles watching over TCP (gRPC, one connection each), as `duetctl monitor` does:
//   - meter latency: from the capture time of a meter window's last sample (the earliest moment
//     that meter can exist; the message carries its first sample's, 50 ms earlier) to the
//     client's receipt, on the same CLOCK_MONOTONIC, p50 / p99 / worst;
//   - CPU: the process's cores in use during each phase (studio, recorder, monitor, server and
//     the in-process clients together), against the same take with no console;
//   - what the take lost: ring overruns and gaps over every stream (must be none).
// Usage: duet_bench_monitor [--seconds S] [--clients 1,4,16] [--face] [--root DIR]
//   --face: each console also watches both actors' face previews (the heavy stream).

#include <grpcpp/grpcpp.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/service/monitor_service.h"
#include "duet/v1/monitor.grpc.pb.h"
#include "duet/base/log_to_stderr.h"

namespace {

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

struct Phase {
  int clients = 0;
  double cores = 0;
  std::vector<int64_t> latency_ns;
  int64_t messages = 0, dropped = 0;
  int64_t overruns = 0, gaps = 0;
};

double Percentile(std::vector<int64_t> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return static_cast<double>(v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))]) / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  duet::LogToStderr();
  CLI::App app{"live-monitor latency and CPU with 1, 4 and 16 consoles while a take records"};
  double seconds = 10;
  std::vector<int> counts = {1, 4, 16};
  bool face = false;
  std::string root = (std::filesystem::temp_directory_path() / "duet-bench-monitor").string();
  app.add_option("--seconds", seconds, "per phase")->capture_default_str();
  app.add_option("--clients", counts, "console counts, one phase each (0: none)")->delimiter(',');
  app.add_flag("--face", face, "consoles also watch both actors' face previews");
  app.add_option("--root", root, "folder for the takes (emptied first)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  std::filesystem::remove_all(root);

  duet::StudioConfig config = duet::DefaultStudioConfig();
  config.root = root;
  auto built = duet::BuildStudio(config, duet::SystemClock::Get());
  if (!built.ok() || !(*built)->Start().ok() || !(*built)->WaitForLock(10000).ok()) {
    std::fprintf(stderr, "the studio did not start and lock\n");
    return 1;
  }
  duet::Studio* studio = built->get();
  duet::MonitorService service(studio);
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  auto server = builder.BuildAndStart();
  const std::string address = absl::StrCat("127.0.0.1:", port);
  std::this_thread::sleep_for(std::chrono::seconds(1));

  std::vector<int> phases = {0};
  for (int n : counts) {
    if (n > 0) phases.push_back(n);
  }
  std::vector<Phase> results;
  int take_no = 0;
  for (int n : phases) {
    Phase ph;
    ph.clients = n;
    struct Console {
      std::unique_ptr<duet::v1::Monitor::Stub> stub;
      grpc::ClientContext ctx, face_ctx[2];
      std::thread thread, face_thread[2];
      std::vector<int64_t> latency;
      int64_t messages = 0, dropped = 0;
    };
    std::vector<std::unique_ptr<Console>> consoles;
    std::atomic<bool> measuring{false};
    for (int i = 0; i < n; ++i) {
      auto c = std::make_unique<Console>();
      grpc::ChannelArguments args;
      args.SetInt("duet.bench.console", i + 100 * n);  // a connection of its own
      c->stub = duet::v1::Monitor::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
      Console* raw = c.get();
      raw->thread = std::thread([raw, &measuring] {
        auto reader = raw->stub->WatchMeters(&raw->ctx, {});
        duet::v1::Meters m;
        while (reader->Read(&m)) {
          const int64_t now = duet::SystemClock::Get()->Now();
          if (!measuring.load()) continue;
          // The window's last sample: its first plus the window (at the microphones' 48 kHz).
          const int64_t last_sample = m.capture_monotonic_ns() + int64_t{m.window_samples()} * duet::kNsPerSecond / 48000;
          raw->latency.push_back(now - last_sample);
          ++raw->messages;
          raw->dropped += static_cast<int64_t>(m.dropped_before());
        }
        reader->Finish();
      });
      if (face) {
        for (int a = 0; a < 2; ++a) {
          raw->face_thread[a] = std::thread([raw, a] {
            duet::v1::WatchFaceRequest req;
            req.set_actor(a == 0 ? "A" : "B");
            auto reader = raw->stub->WatchFace(&raw->face_ctx[a], req);
            duet::v1::FaceUpdate u;
            while (reader->Read(&u)) {
            }
            reader->Finish();
          });
        }
      }
      consoles.push_back(std::move(c));
    }
    std::this_thread::sleep_for(std::chrono::seconds(1));
    auto armed = studio->Arm({.slate = "monitor", .take_number = ++take_no});
    auto take = armed.ok() ? studio->StartTake(std::nullopt, 300) : armed;
    if (!take.ok()) {
      std::fprintf(stderr, "take: %s\n", std::string(take.status().message()).c_str());
      return 1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    measuring = true;
    const double cpu0 = ProcessCpuSeconds();
    const auto t0 = std::chrono::steady_clock::now();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ph.cores = (ProcessCpuSeconds() - cpu0) / wall;
    measuring = false;
    (void)studio->StopTake({});
    auto done = studio->WaitForTake(take->id, 60000);
    for (auto& c : consoles) {
      c->ctx.TryCancel();
      for (auto& f : c->face_ctx) f.TryCancel();
    }
    for (auto& c : consoles) {
      c->thread.join();
      for (auto& f : c->face_thread) {
        if (f.joinable()) f.join();
      }
      ph.latency_ns.insert(ph.latency_ns.end(), c->latency.begin(), c->latency.end());
      ph.messages += c->messages;
      ph.dropped += c->dropped;
    }
    if (done.ok()) {
      if (auto m = duet::ReadManifest(done->path); m.ok()) {
        for (const duet::StreamRecord& r : m->streams) {
          ph.gaps += static_cast<int64_t>(r.gaps.size());
          if (auto it = r.drops.find("ring_overrun"); it != r.drops.end()) ph.overruns += it->second;
        }
      }
    }
    results.push_back(std::move(ph));
  }
  std::printf("duet_bench_monitor: default studio, %.0f s per phase, meters%s over TCP, take recording\n", seconds,
              face ? " + both faces" : "");
  std::printf("%8s %8s %9s %9s %9s %8s %8s %10s %6s\n", "clients", "cores", "p50 ms", "p99 ms", "worst ms", "msgs",
              "dropped", "overruns", "gaps");
  for (const Phase& p : results) {
    std::printf("%8d %8.3f %9.1f %9.1f %9.1f %8lld %8lld %10lld %6lld\n", p.clients, p.cores,
                Percentile(p.latency_ns, 0.5), Percentile(p.latency_ns, 0.99), Percentile(p.latency_ns, 1.0),
                static_cast<long long>(p.messages), static_cast<long long>(p.dropped), static_cast<long long>(p.overruns),
                static_cast<long long>(p.gaps));
  }
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(1));
  studio->Shutdown();
  return 0;
}
