// duetd: the studio daemon. Exit codes: 0 after a clean shutdown (SIGINT/SIGTERM), 1 when it
// cannot start (bad config, port in use, unreadable root), 2 for bad flags.

#include "nlohmann/json.hpp"
#include "duet/drivers/registry.h"
#include <malloc.h>
#include <signal.h>

#include <cctype>
#include <cstdio>
#include <optional>
#include <iostream>

#include "CLI/CLI.hpp"
#include "daemon/config.h"
#include "daemon/core/take_catalog.h"
#include "daemon/config_schema.h"
#include "daemon/preview/preview_worker.h"
#include "daemon/replay/replay.h"
#include "daemon/service/console.h"
#include "daemon/service/foxglove_bridge.h"
#include "daemon/service/phones.h"
#include "daemon/service/server.h"
#include "daemon/service/vicon_triggers.h"
#include "generator/install_paths.h"
#include "generator/loader.h"
#include "duet/base/file.h"
#include "spdlog/spdlog.h"
#include "duet/base/log_to_stderr.h"
#include "duet/base/process.h"

namespace {

// `config`, when given, adds each actor's configured rig and where it was found.
int PrintProbe(bool as_json, const duet::StudioConfig* config) {
  std::vector<duet::ProbeEntry> found = duet::ProbeMachine();
  if (config != nullptr) {
    for (duet::ProbeEntry& e : duet::ConfiguredRigs(*config, found)) found.push_back(std::move(e));
  }
  if (as_json) {
    nlohmann::ordered_json j = nlohmann::ordered_json::array();
    for (const auto& e : found) {
      j.push_back({{"kind", e.kind}, {"name", e.name}, {"description", e.description}, {"config", e.config}});
    }
    std::printf("%s\n", nlohmann::ordered_json{{"devices", j}}.dump(2).c_str());
    return 0;
  }
  if (found.empty()) {
    std::printf("no sound cards, MIDI ports, video nodes, HID or USB devices found; the simulated studio needs none\n");
    return 0;
  }
  for (const auto& e : found) {
    std::printf("%-10s %-16s %s\n", e.kind.c_str(), e.name.c_str(), e.description.c_str());
    if (!e.config.empty()) std::printf("%-27s %s\n", "", e.config.c_str());
  }
  return 0;
}

// duetd --replay: 0 when every replayed take completed, 1 when the replay could not run or a take
// did not complete.
int Replay(const std::string& dir, const std::string& root, const std::string& config_path, bool device_log,
           const std::vector<std::string>& faults, uint64_t fault_seed) {
  if (root.empty()) {
    std::fprintf(stderr, "duetd: --replay needs --root, the folder the replayed takes go to\n");
    return 2;
  }
  // A replay moves a whole log's frames through memory at once: freed frame buffers stay in the
  // heap for the next ones instead of going back to the kernel and faulting in again.
  mallopt(M_MMAP_THRESHOLD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 256 << 20);
  duet::ReplayOptions o;
  o.log_dir = dir;
  o.root = root;
  o.device_log = device_log;
  o.faults = faults;
  o.fault_seed = fault_seed;
  if (!config_path.empty()) {
    auto text = duet::ReadFileToString(config_path);
    if (!text.ok()) {
      std::fprintf(stderr, "duetd: %s\n", std::string(text.status().message()).c_str());
      return 1;
    }
    o.config_json = *text;
  }
  auto r = duet::RunReplay(o);
  if (!r.ok()) {
    std::fprintf(stderr, "duetd: replay %s: %s\n", dir.c_str(), std::string(r.status().message()).c_str());
    return 1;
  }
  bool all_complete = !r->takes.empty();
  for (const auto& t : r->takes) {
    std::printf("%s %s %s\n", t.id.c_str(), t.state.c_str(), t.path.c_str());
    all_complete = all_complete && t.state == "complete";
  }
  const double studio_s = static_cast<double>(r->virtual_ns) / 1e9;
  std::printf("replayed %zu records and %zu commands: %.2f s of studio time in %.2f s (%.1fx real time), peak memory %.0f MB\n",
              r->records, r->commands, studio_s, r->wall_s, r->wall_s > 0 ? studio_s / r->wall_s : 0.0,
              static_cast<double>(duet::PeakResidentBytes()) / 1e6);
  return all_complete ? 0 : 1;
}

// "warn", "WARN", "Warning", ...; nullopt for anything else (spdlog's own parser turns unknown
// names into "off", which logged nothing at all).
std::optional<spdlog::level::level_enum> ParseLogLevel(std::string name) {
  for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  static const std::pair<const char*, spdlog::level::level_enum> kLevels[] = {
      {"trace", spdlog::level::trace}, {"debug", spdlog::level::debug},   {"info", spdlog::level::info},
      {"warn", spdlog::level::warn},   {"warning", spdlog::level::warn},  {"error", spdlog::level::err},
      {"err", spdlog::level::err},     {"critical", spdlog::level::critical}, {"off", spdlog::level::off}};
  for (const auto& [n, l] : kLevels) {
    if (name == n) return l;
  }
  return std::nullopt;
}

}  // namespace

// `duetd --reindex`: the take catalog rebuilt from the folders, without starting a studio. Run
// it while duetd is stopped (a running duetd keeps its catalog current and repairs it at start).
int Reindex(const std::string& root, bool json) {
  duet::CatalogOpenReport opened;
  auto catalog = duet::Catalog::Open(root, &opened);
  if (!catalog.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(catalog.status().message()).c_str());
    return 1;
  }
  duet::ReindexReport report;
  std::vector<duet::TakeFolderProblem> problems;
  if (absl::Status s = duet::ReindexCatalog(root, **catalog, &report, &problems); !s.ok()) {
    std::fprintf(stderr, "duetd: reindex: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  if (json) {
    nlohmann::json j = {{"catalog", (*catalog)->path()},        {"added", report.added},
                        {"updated", report.updated},            {"removed", report.removed},
                        {"unchanged", report.unchanged},        {"moved_aside", opened.moved_aside},
                        {"migrated_from", opened.migrated_from}, {"problems", nlohmann::json::array()}};
    for (const auto& p : problems) j["problems"].push_back({{"path", p.path}, {"id", p.id}, {"problem", p.problem}});
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  if (!opened.moved_aside.empty()) std::printf("unreadable catalog (%s) moved to %s\n", opened.why_moved.c_str(), opened.moved_aside.c_str());
  if (opened.migrated_from > 0) std::printf("schema %d migrated to %d\n", opened.migrated_from, duet::kCatalogSchemaVersion);
  for (const auto& id : report.added) std::printf("added    %s\n", id.c_str());
  for (const auto& id : report.updated) std::printf("updated  %s\n", id.c_str());
  for (const auto& id : report.removed) std::printf("removed  %s (no folder)\n", id.c_str());
  for (const auto& p : problems) std::printf("skipped  %s: %s\n", p.path.c_str(), p.problem.c_str());
  std::printf("%s: %zu added, %zu updated, %zu removed, %lld unchanged\n", (*catalog)->path().c_str(), report.added.size(),
              report.updated.size(), report.removed.size(), static_cast<long long>(report.unchanged));
  return 0;
}

int main(int argc, char** argv) {
  duet::LogToStderr();
  CLI::App app{"duetd - two-person performance-capture studio daemon"};
  std::string config_path, listen, root, log_level = "info";
  app.add_option("--config", config_path, "JSON config (default: the built-in simulated studio)");
  app.add_option("--listen", listen, "gRPC address (default 127.0.0.1:50051)");
  app.add_option("--root", root, "folder for take bundles");
  std::string foxglove;
  app.add_option("--foxglove", foxglove,
                 "serve the live studio to Foxglove (WebSocket protocol v1, read-only) on host:port; off by default");
  std::string http;
  app.add_option("--http", http, "serve the operator's console (a web page and the API as JSON) on host:port; off by default");
  std::string web_root = duet::gen::InstalledOr("share/duet/web", DUET_DEFAULT_WEB_DIR);
  app.add_option("--web-root", web_root, "the console page's files")->capture_default_str();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off (any case)")->capture_default_str();
  bool insecure = false;
  app.add_flag("--insecure", insecure,
               "allow plain-text gRPC (and Foxglove) on an address other than loopback: tokens then cross the network in the clear");
  std::string model_dir = duet::gen::InstalledOr("share/duet/models/default", DUET_DEFAULT_MODEL_DIR);
  bool no_preview = false;
  duet::PreviewOptions preview;
  app.add_option("--model-dir", model_dir, "preview generator models (body.pt, face.pt)")->capture_default_str();
  app.add_flag("--no-preview", no_preview, "no preview jobs after takes (the Generator service still answers)");
  app.add_option("--preview-seed", preview.seed, "seed of automatic previews")->capture_default_str();
  app.add_option("--preview-steps", preview.body_steps, "DDIM steps of automatic previews (body and face)")->capture_default_str();
  bool probe = false, probe_json = false;
  app.add_flag("--probe", probe, "print the ALSA, MIDI, V4L2, HID and USB devices this machine offers, with config lines, and exit");
  app.add_flag("--json", probe_json, "with --probe: one JSON document");
  std::string schema_out;
  app.add_option("--config-schema", schema_out,
                 "print the config's key table (markdown), the simulated example (example) or the hardware one "
                 "(hardware-example), all generated from the one schema, and exit")
      ->check(CLI::IsMember({"markdown", "example", "hardware-example"}));
  bool reindex = false;
  app.add_flag("--reindex", reindex,
               "rebuild the take catalog (<root>/catalog.sqlite) from the take folders, print what it fixed, and exit "
               "(--json: one JSON document)");
  std::string replay_dir;
  bool replay_log = false;
  app.add_option("--replay", replay_dir,
                 "replay a take's device logs (the take folder or its devicelog/) into --root on virtual time, and exit");
  app.add_flag("--replay-device-log", replay_log, "with --replay: log the replay's own seams into the replayed takes");
  std::vector<std::string> faults;
  uint64_t fault_seed = 1;
  app.add_option("--fault", faults, "with --replay: a fault to inject (docs/replay.md#faults), repeatable");
  app.add_option("--fault-seed", fault_seed, "with --replay: the seed of the faults' random choices")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  auto level = ParseLogLevel(log_level);
  if (!level) {
    std::fprintf(stderr, "duetd: --log-level '%s': want trace, debug, info, warn, error or off\n", log_level.c_str());
    return 2;
  }
  spdlog::set_level(*level);
  duet::RouteGrpcLogToSpdlog();
  if (!schema_out.empty()) {
    std::fputs(schema_out == "markdown"  ? duet::ConfigTableMarkdown().c_str()
               : schema_out == "example" ? duet::ConfigFileText(duet::ExampleConfig()).c_str()
                                         : duet::ConfigFileText(duet::HardwareExampleConfig()).c_str(),
               stdout);
    return 0;
  }
  if (probe && config_path.empty()) return PrintProbe(probe_json, nullptr);
  if (!replay_dir.empty()) return Replay(replay_dir, root, config_path, replay_log, faults, fault_seed);

  // Signals are taken by sigwait below; block them before any thread exists.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  duet::StudioConfig config = duet::DefaultStudioConfig();
  if (!config_path.empty()) {
    auto text = duet::ReadFileToString(config_path);
    if (!text.ok()) {
      std::fprintf(stderr, "duetd: %s\n", std::string(text.status().message()).c_str());
      return 1;
    }
    auto parsed = duet::ParseStudioConfig(*text);
    if (!parsed.ok()) {
      std::fprintf(stderr, "duetd: %s: %s\n", config_path.c_str(), std::string(parsed.status().message()).c_str());
      return 1;
    }
    config = *parsed;
  }
  if (probe) return PrintProbe(probe_json, &config);
  if (!listen.empty()) config.listen = listen;
  if (!root.empty()) config.root = root;
  if (reindex) return Reindex(config.root, probe_json);

  // Who may reach the daemon: checked before any device is opened, each refusal one line.
  duet::ServerSecurity security;
  security.tls_cert = config.access.tls_cert;
  security.tls_key = config.access.tls_key;
  security.tls_client_ca = config.access.tls_client_ca;
  if (!config.access.tokens.empty()) {
    auto policy = duet::AccessPolicy::FromTokenFile(config.access.tokens);
    if (!policy.ok()) {
      std::fprintf(stderr, "duetd: %s\n", std::string(policy.status().message()).c_str());
      return 1;
    }
    security.access = std::move(*policy);
  }
  const bool tls = !security.tls_cert.empty();
  // The Foxglove view is read-only and asks no token, but it is plain WebSocket: off loopback
  // only with --insecure.
  absl::Status rule = duet::CheckListenRule("gRPC", config.listen, tls, security.access != nullptr, insecure);
  if (rule.ok() && !foxglove.empty()) rule = duet::CheckListenRule("Foxglove", foxglove, false, true, insecure);
  // The console carries tokens and commands: tokens off loopback, and (until it speaks HTTPS) --insecure.
  if (rule.ok() && !http.empty()) rule = duet::CheckListenRule("console", http, false, security.access != nullptr, insecure);
  if (!rule.ok()) {
    std::fprintf(stderr, "duetd: refusing to listen: %s\n", std::string(rule.message()).c_str());
    return 1;
  }
  if (absl::Status s = duet::CheckTlsFiles(security); !s.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  // A port in use is said in one line before the devices open and the models load.
  absl::Status can = duet::CheckCanListen("gRPC", config.listen);
  if (can.ok() && !foxglove.empty()) can = duet::CheckCanListen("Foxglove", foxglove);
  if (can.ok() && !http.empty()) can = duet::CheckCanListen("console", http);
  if (!can.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(can.message()).c_str());
    return 1;
  }

  auto studio = duet::BuildStudio(config, duet::SystemClock::Get());
  if (!studio.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(studio.status().message()).c_str());
    return 1;
  }
  if (absl::Status s = (*studio)->Start(); !s.ok()) {
    std::fprintf(stderr, "duetd: cannot start: %s\n", std::string(s.message()).c_str());
    return 1;
  }

  preview.face_steps = preview.body_steps;
  preview.automatic = !no_preview;
  std::unique_ptr<duet::gen::Generator> generator;
  std::string unavailable;
  if (auto g = duet::gen::LoadGeneratorFromModule(model_dir + "/body.pt", model_dir + "/face.pt"); g.ok()) {
    generator = std::move(*g);
    spdlog::info("preview generator: {}; {}", generator->Info().body_summary, generator->Info().face_summary);
  } else {
    unavailable = std::string(g.status().message());
    spdlog::warn("no preview generator: {}", unavailable);
  }
  duet::PreviewWorker previews(studio->get(), std::move(generator), preview, unavailable);

  auto server = duet::StudioServer::Start(studio->get(), config.listen, &previews, security);
  if (!server.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(server.status().message()).c_str());
    previews.Shutdown();
    (*studio)->Shutdown();
    return 1;
  }
  std::unique_ptr<duet::ViconTriggers> vicon;
  if (config.vicon_triggers.enabled()) {
    auto v = duet::ViconTriggers::Start(studio->get(), config.vicon_triggers, duet::SystemClock::Get());
    if (!v.ok()) {
      std::fprintf(stderr, "duetd: triggers.vicon: %s\n", std::string(v.status().message()).c_str());
      previews.Shutdown();
      (*studio)->Shutdown();
      return 1;
    }
    vicon = std::move(*v);
    spdlog::info("Vicon capture trigger: sending to {} peer(s){}", config.vicon_triggers.send.size(),
                 config.vicon_triggers.listen.empty() ? "" : ", listening on " + config.vicon_triggers.listen);
  }
  std::unique_ptr<duet::FoxgloveBridge> foxglove_bridge;
  if (!foxglove.empty()) {
    auto f = duet::FoxgloveBridge::Start(studio->get(), foxglove);
    if (!f.ok()) {
      std::fprintf(stderr, "duetd: %s\n", std::string(f.status().message()).c_str());
      vicon.reset();
      previews.Shutdown();
      (*studio)->Shutdown();
      return 1;
    }
    foxglove_bridge = std::move(*f);
    spdlog::info("Foxglove live view on ws://{} (port {})", foxglove, foxglove_bridge->port());
  }
  std::unique_ptr<duet::ConsoleServer> console;
  if (!http.empty()) {
    duet::ConsoleOptions co;
    const size_t colon = http.rfind(':');
    co.host = http.substr(0, colon);
    if (co.host.size() > 1 && co.host.front() == '[') co.host = co.host.substr(1, co.host.size() - 2);
    co.port = static_cast<uint16_t>(std::atoi(http.substr(colon + 1).c_str()));
    co.web_root = web_root;
    auto c = duet::ConsoleServer::Start((*server)->server(), co);
    if (!c.ok()) {
      std::fprintf(stderr, "duetd: %s\n", std::string(c.status().message()).c_str());
      foxglove_bridge.reset();
      vicon.reset();
      previews.Shutdown();
      (*studio)->Shutdown();
      return 1;
    }
    console = std::move(*c);
  }
  // The actors' phones follow the takes (record, stop, hand over their files).
  std::shared_ptr<duet::PhoneTakes> phones = duet::PhoneTakes::Start(studio->get());
  if (phones->phones() > 0) spdlog::info("{} phone(s) record with each take", phones->phones());
  (*server)->studio_service()->SetPhones(phones);
  const int port = (*server)->port();
  spdlog::info("duetd listening on {} (port {}, {}, {}), bundles in {}", config.listen, port,
               tls ? (security.tls_client_ca.empty() ? "TLS" : "TLS with client certificates") : "plain text",
               security.access != nullptr ? "tokens from " + config.access.tokens : "no token asked",
               config.root);
  if (!tls && !duet::IsLoopbackAddress(config.listen)) {
    spdlog::warn("plain-text gRPC on {} (--insecure): tokens and commands cross the network unencrypted", config.listen);
  }

  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("signal {}: finishing the current take and shutting down", sig);
  console.reset();
  foxglove_bridge.reset();
  vicon.reset();
  (*server)->studio_service()->SetPhones(nullptr);
  phones.reset();
  previews.Shutdown();
  (*studio)->Shutdown();
  (*server)->Shutdown(2000);
  spdlog::info("duetd stopped");
  return 0;
}
