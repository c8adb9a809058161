// duetd: the studio daemon. Exit codes: 0 after a clean shutdown (SIGINT/SIGTERM), 1 when it
// cannot start (bad config, port in use, unreadable root), 2 for bad flags.

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>
#include <signal.h>

#include <cstdio>
#include <iostream>

#include "CLI/CLI.hpp"
#include "daemon/core/config.h"
#include "daemon/service/studio_service.h"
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

  duet::StudioService service(studio->get());
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);  // a second duetd must not share the port
  builder.AddListeningPort(config.listen, grpc::InsecureServerCredentials(), &port);
  builder.RegisterService(&service);
  std::unique_ptr<grpc::Server> server = builder.BuildAndStart();
  if (server == nullptr || port == 0) {
    std::fprintf(stderr, "duetd: cannot listen on %s\n", config.listen.c_str());
    (*studio)->Shutdown();
    return 1;
  }
  if (auto* health = server->GetHealthCheckService()) {
    health->SetServingStatus("duet.v1.Studio", true);
  }
  spdlog::info("duetd listening on {} (port {}), bundles in {}", config.listen, port, config.root);

  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("signal {}: finishing the current take and shutting down", sig);
  if (auto* health = server->GetHealthCheckService()) health->Shutdown();
  (*studio)->Shutdown();
  server->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(2));
  spdlog::info("duetd stopped");
  return 0;
}
