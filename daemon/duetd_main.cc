// duetd: the studio daemon. Exit codes: 0 after a clean shutdown (SIGINT/SIGTERM), 1 when it
// cannot start (bad config, port in use, unreadable root), 2 for bad flags.

#include <signal.h>

#include <cstdio>
#include <iostream>

#include "CLI/CLI.hpp"
#include "daemon/core/config.h"
#include "daemon/service/server.h"
#include "duet/base/file.h"
#include "spdlog/spdlog.h"

int main(int argc, char** argv) {
  CLI::App app{"duetd - two-person performance-capture studio daemon"};
  std::string config_path, listen, root, log_level = "info";
  app.add_option("--config", config_path, "JSON config (default: the built-in simulated studio)");
  app.add_option("--listen", listen, "gRPC address (default 127.0.0.1:50051)");
  app.add_option("--root", root, "folder for take bundles");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  spdlog::set_level(spdlog::level::from_str(log_level));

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
  if (!listen.empty()) config.listen = listen;
  if (!root.empty()) config.root = root;

  auto studio = duet::BuildStudio(config, duet::SystemClock::Get());
  if (!studio.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(studio.status().message()).c_str());
    return 1;
  }
  if (absl::Status s = (*studio)->Start(); !s.ok()) {
    std::fprintf(stderr, "duetd: cannot start: %s\n", std::string(s.message()).c_str());
    return 1;
  }

  auto server = duet::StudioServer::Start(studio->get(), config.listen);
  if (!server.ok()) {
    std::fprintf(stderr, "duetd: %s\n", std::string(server.status().message()).c_str());
    (*studio)->Shutdown();
    return 1;
  }
  const int port = (*server)->port();
  spdlog::info("duetd listening on {} (port {}), bundles in {}", config.listen, port, config.root);

  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("signal {}: finishing the current take and shutting down", sig);
  (*studio)->Shutdown();
  (*server)->Shutdown(2000);
  spdlog::info("duetd stopped");
  return 0;
}
