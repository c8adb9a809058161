// duet_bench_catalog: listing a shoot's takes from the SQLite catalog against the folder scan
// the list used before it. Makes N take folders (each a take.json as a complete take writes it,
// with scenario keys and a select on some) under a fresh root, builds the catalog by a reindex,
// then times, each the best of --repeats:
//   - the folder scan (every take.json read and parsed: the list before the catalog),
//   - the whole list from the catalog, a first page of 100, and a filtered list
//     (emotion=anger, select good),
//   - the reindex itself,
// and then the same lists as an operator gets them: duetd started on that root, ListTakes over
// gRPC on loopback (the catalog query, the conversion to protobuf and, on a first page, the walk
// for folders the catalog lacks), each the best of --repeats.
//
//   ./duet bench catalog [--takes 10000] [--repeats 5] [--json]

#include <fcntl.h>
#include <grpcpp/grpcpp.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <thread>
#include <filesystem>
#include <functional>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/strings/str_format.h"
#include "daemon/core/take_catalog.h"
#include "daemon/core/take_list.h"
#include "duet/v1/studio.grpc.pb.h"
#include "nlohmann/json.hpp"

namespace fs = std::filesystem;

namespace {

double BestMs(int repeats, const std::function<void()>& fn) {
  double best = 1e18;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    best = std::min(best, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

// duetd on `root` at `addr`, as a child; 0 when it did not start.
pid_t StartDuetd(const std::string& duetd, const std::string& root, const std::string& addr, const std::string& log) {
  std::vector<std::string> args = {duetd, "--root", root, "--listen", addr};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, duetd.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return rc == 0 ? pid : 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"duet_bench_catalog: the take list from the catalog against the folder scan"};
  int takes = 10000, repeats = 5;
  bool json = false;
  std::string root = (fs::temp_directory_path() / absl::StrFormat("duet-bench-catalog-%d", getpid())).string();
  app.add_option("--takes", takes, "take folders to make")->capture_default_str()->check(CLI::Range(1, 1000000));
  app.add_option("--repeats", repeats, "runs of each timing (the best is printed)")->capture_default_str()->check(CLI::Range(1, 100));
  app.add_flag("--json", json, "one JSON document on stdout");
  std::string keep;
  app.add_option("--keep", keep, "leave the root of take folders at this path (for a look with duetd, sqlite3)");
  CLI11_PARSE(app, argc, argv);

  fs::remove_all(root);
  const char* emotions[] = {"anger", "joy", "sadness", "fear", "disgust", "boredom"};
  const auto t_make = std::chrono::steady_clock::now();
  for (int i = 0; i < takes; ++i) {
    duet::TakeManifest m;
    const std::string day = absl::StrFormat("2026-12-%02d", 1 + i / 500);
    m.slate = absl::StrFormat("s%03d", i % 241);
    m.take_number = 1 + i / 241;
    m.id = absl::StrFormat("%s/%s_%03d", day, m.slate, m.take_number);
    m.shot = m.slate;
    m.state = i % 10 == 0 ? "aborted" : "complete";
    m.select = i % 4 == 0 ? "good" : i % 4 == 1 ? "ng" : "";
    m.scenario = {{"relationship", absl::StrFormat("rel%02d", i % 25)}, {"emotion", emotions[i % 6]},
                  {"character_setup", "Two neighbours in their 40s."}, {"scenario", "They argue over a fence."}};
    m.start_frame = 1'080'000 + i * 2000;
    m.stop_frame = m.start_frame + 1800;
    m.created_utc = m.updated_utc = absl::StrFormat("%sT%02d:%02d:%02dZ", day, 8 + i % 500 / 60, i % 60, i % 60);
    m.history.push_back({absl::StrFormat("%sT%02d:%02d:%02d.000Z", day, 8 + i % 500 / 60, i % 60, i % 60), "local", "arm", ""});
    const std::string dir = (fs::path(root) / m.id).string();
    fs::create_directories(dir);
    if (!duet::WriteManifest(dir, m).ok()) {
      std::fprintf(stderr, "cannot write %s\n", dir.c_str());
      return 1;
    }
  }
  const double make_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_make).count();
  auto catalog = duet::Catalog::Open(root);
  if (!catalog.ok()) {
    std::fprintf(stderr, "%s\n", std::string(catalog.status().message()).c_str());
    return 1;
  }
  duet::ReindexReport report;
  const auto t_reindex = std::chrono::steady_clock::now();
  if (!duet::ReindexCatalog(root, **catalog, &report).ok()) return 1;
  const double reindex_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_reindex).count();

  size_t n_scan = 0, n_all = 0, n_page = 0, n_filtered = 0;
  const double scan_ms = BestMs(repeats, [&] { n_scan = duet::ScanTakeFolders(root, nullptr).size(); });
  const double all_ms = BestMs(repeats, [&] { n_all = (*catalog)->ListTakes({}).value().takes.size(); });
  const double page_ms = BestMs(repeats, [&] {
    duet::TakeQuery q;
    q.page_size = 100;
    n_page = (*catalog)->ListTakes(q).value().takes.size();
  });
  const double filtered_ms = BestMs(repeats, [&] {
    duet::TakeQuery q;
    q.keys = {{"emotion", "anger"}};
    q.select = "good";
    n_filtered = (*catalog)->ListTakes(q).value().takes.size();
  });
  nlohmann::ordered_json out = {{"takes", takes},
                                {"folder_scan_ms", scan_ms},
                                {"catalog_all_ms", all_ms},
                                {"catalog_page100_ms", page_ms},
                                {"catalog_filtered_ms", filtered_ms},
                                {"filtered_takes", n_filtered},
                                {"reindex_ms", reindex_ms}};
  if (!json) {
    std::printf("%d take folders made in %.1f s under %s\n", takes, make_s, root.c_str());
    std::printf("  folder scan (the list before the catalog): %8.1f ms  (%zu takes)\n", scan_ms, n_scan);
    std::printf("  catalog, every take:                        %8.1f ms  (%zu takes)\n", all_ms, n_all);
    std::printf("  catalog, first page of 100:                 %8.1f ms  (%zu takes)\n", page_ms, n_page);
    std::printf("  catalog, emotion=anger and select good:     %8.1f ms  (%zu takes)\n", filtered_ms, n_filtered);
    std::printf("  reindex from the folders:                   %8.1f ms  (%zu added)\n", reindex_ms, report.added.size());
    std::printf("best of %d runs each\n", repeats);
  }
  catalog->reset();

  // The RPC path: duetd on the same root, ListTakes over gRPC.
  const std::string duetd = (fs::path(argv[0]).parent_path() / ".." / "daemon" / "duetd").lexically_normal().string();
  const std::string addr = absl::StrFormat("127.0.0.1:%d", 20000 + getpid() % 20000);
  const std::string log = root + ".duetd.log";
  double rpc_all_ms = -1, rpc_page_ms = -1, rpc_filtered_ms = -1;
  size_t rpc_all = 0;
  if (const pid_t pid = StartDuetd(duetd, root, addr, log); pid > 0) {
    auto stub = duet::v1::Studio::NewStub(grpc::CreateChannel(addr, grpc::InsecureChannelCredentials()));
    bool up = false;
    for (int i = 0; i < 300 && !up; ++i) {
      grpc::ClientContext ctx;
      duet::v1::GetStatusRequest req;
      duet::v1::StudioStatus st;
      up = stub->GetStatus(&ctx, req, &st).ok();
      if (!up) std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    const auto list = [&](const duet::v1::ListTakesRequest& req) {
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
      duet::v1::ListTakesResponse r;
      return stub->ListTakes(&ctx, req, &r).ok() ? static_cast<size_t>(r.takes_size()) : size_t{0};
    };
    if (up) {
      rpc_all_ms = BestMs(repeats, [&] { rpc_all = list({}); });
      duet::v1::ListTakesRequest page;
      page.set_page_size(100);
      rpc_page_ms = BestMs(repeats, [&] { (void)list(page); });
      duet::v1::ListTakesRequest filtered;
      filtered.add_where("emotion=anger");
      filtered.set_select("good");
      rpc_filtered_ms = BestMs(repeats, [&] { (void)list(filtered); });
    } else {
      std::fprintf(stderr, "duetd did not answer on %s (log: %s)\n", addr.c_str(), log.c_str());
    }
    ::kill(pid, SIGTERM);
    int status = 0;
    ::waitpid(pid, &status, 0);
  } else {
    std::fprintf(stderr, "cannot start %s\n", duetd.c_str());
  }
  if (json) {
    out["rpc_all_ms"] = rpc_all_ms;
    out["rpc_page100_ms"] = rpc_page_ms;
    out["rpc_filtered_ms"] = rpc_filtered_ms;
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf("ListTakes over gRPC from duetd on the same root (loopback):\n");
    std::printf("  every take:                                 %8.1f ms  (%zu takes)\n", rpc_all_ms, rpc_all);
    std::printf("  first page of 100:                          %8.1f ms\n", rpc_page_ms);
    std::printf("  emotion=anger and select good:              %8.1f ms\n", rpc_filtered_ms);
  }
  if (!keep.empty()) {
    fs::remove_all(keep);
    fs::rename(root, keep);
  }
  fs::remove_all(root);
  fs::remove(log);
  return n_all == static_cast<size_t>(takes) && n_scan == n_all && rpc_all == n_all ? 0 : 1;
}
