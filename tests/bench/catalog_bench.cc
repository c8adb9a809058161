// duet_bench_catalog: listing a shoot's takes from the SQLite catalog against the folder scan
// the list used before it. Makes N take folders (each a take.json as a complete take writes it,
// with scenario keys and a select on some) under a fresh root, builds the catalog by a reindex,
// then times, each the best of --repeats:
//   - the folder scan (every take.json read and parsed: the list before the catalog),
//   - the whole list from the catalog, a first page of 100, and a filtered list
//     (emotion=anger, select good),
//   - the reindex itself.
//
//   ./duet bench catalog [--takes 10000] [--repeats 5] [--json]

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/strings/str_format.h"
#include "daemon/core/take_catalog.h"
#include "daemon/core/take_list.h"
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"duet_bench_catalog: the take list from the catalog against the folder scan"};
  int takes = 10000, repeats = 5;
  bool json = false;
  std::string root = (fs::temp_directory_path() / absl::StrFormat("duet-bench-catalog-%d", getpid())).string();
  app.add_option("--takes", takes, "take folders to make")->capture_default_str()->check(CLI::Range(1, 1000000));
  app.add_option("--repeats", repeats, "runs of each timing (the best is printed)")->capture_default_str()->check(CLI::Range(1, 100));
  app.add_flag("--json", json, "one JSON document on stdout");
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
  if (json) {
    nlohmann::ordered_json j = {{"takes", takes},
                                {"folder_scan_ms", scan_ms},
                                {"catalog_all_ms", all_ms},
                                {"catalog_page100_ms", page_ms},
                                {"catalog_filtered_ms", filtered_ms},
                                {"filtered_takes", n_filtered},
                                {"reindex_ms", reindex_ms}};
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%d take folders made in %.1f s under %s\n", takes, make_s, root.c_str());
    std::printf("  folder scan (the list before the catalog): %8.1f ms  (%zu takes)\n", scan_ms, n_scan);
    std::printf("  catalog, every take:                        %8.1f ms  (%zu takes)\n", all_ms, n_all);
    std::printf("  catalog, first page of 100:                 %8.1f ms  (%zu takes)\n", page_ms, n_page);
    std::printf("  catalog, emotion=anger and select good:     %8.1f ms  (%zu takes)\n", filtered_ms, n_filtered);
    std::printf("  reindex from the folders:                   %8.1f ms  (%zu added)\n", reindex_ms, report.added.size());
    std::printf("best of %d runs each\n", repeats);
  }
  catalog->reset();
  fs::remove_all(root);
  return n_all == static_cast<size_t>(takes) && n_scan == n_all ? 0 : 1;
}
