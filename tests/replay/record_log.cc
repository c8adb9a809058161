// Records a take on the simulated studio with every seam logged and keeps what a replay test
// needs: the take's devicelog/ (with its config.json) and expected.txt, the SHA-256 of every data
// file and of take.json's comparable part, as the original take wrote them. tests/replay/README.md.
//
//   duet_record_replay_log --config tests/replay/sim/config.json --out tests/replay/sim
//       [--seconds 2] [--dropout A:0.8:1.4]   (actor, seconds after the start frame, seconds)
//       [--keep]   (the original take stays where the printed path says)

#include <filesystem>
#include <iostream>
#include <string>
#include <thread>

#include "CLI/CLI.hpp"
#include "daemon/config.h"
#include "duet/base/file.h"
#include "sim/sim.h"
#include "sim/sim_backends.h"
#include "tests/replay/replay_digest.h"
#include "tests/support/service_take.h"
#include "duet/base/log_to_stderr.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  duet::LogToStderr();
  CLI::App app{"record a checked-in replay log"};
  std::string config_path, out, dropout;
  double seconds = 2.0;
  bool keep = false;
  app.add_option("--config", config_path)->required();
  app.add_option("--out", out)->required();
  app.add_option("--seconds", seconds);
  app.add_option("--dropout", dropout, "ACTOR:FROM_S:FOR_S after the start frame");
  app.add_flag("--keep", keep, "keep the original take (its path is printed) to compare a replay with");
  CLI11_PARSE(app, argc, argv);

  auto text = duet::ReadFileToString(config_path);
  if (!text.ok()) return std::cerr << text.status() << "\n", 1;
  auto config = duet::ParseStudioConfig(*text);
  if (!config.ok()) return std::cerr << config.status() << "\n", 1;
  const fs::path work = fs::temp_directory_path() / "duet-record-replay-log";
  fs::remove_all(work);
  config->root = work.string();
  duet::FamilyStates families;
  auto studio = duet::BuildStudio(*config, duet::SystemClock::Get(), &families);
  const std::shared_ptr<duet::sim::SimWorld> world = duet::sim::WorldIn(families);
  if (!studio.ok()) return std::cerr << studio.status() << "\n", 1;
  if (auto s = (*studio)->Start(); !s.ok()) return std::cerr << s << "\n", 1;
  if (auto s = (*studio)->WaitForLock(5000); !s.ok()) return std::cerr << s << "\n", 1;
  std::this_thread::sleep_for(std::chrono::milliseconds(1000));

  int dropout_rig = -1;
  double from_s = 0, for_s = 0;
  if (!dropout.empty()) {
    const auto a = dropout.find(':'), b = dropout.rfind(':');
    if (a == std::string::npos || a == b) return std::cerr << "--dropout is ACTOR:FROM_S:FOR_S\n", 2;
    for (size_t i = 0; i < config->actors.size(); ++i) {
      if (config->actors[i].name == dropout.substr(0, a)) dropout_rig = static_cast<int>(i);
    }
    if (dropout_rig < 0) return std::cerr << "--dropout: no actor " << dropout.substr(0, a) << "\n", 2;
    from_s = std::stod(dropout.substr(a + 1, b - a - 1));
    for_s = std::stod(dropout.substr(b + 1));
  }
  auto done = duet::testing::RecordServiceTake(studio->get(), seconds, "replay", [&](const duet::v1::Take& started) {
    if (dropout_rig < 0) return;
    const double t0 = world->TrueTimeOfHouseFrame(static_cast<double>(started.start().frame())) + from_s * 1e9;
    world->ScheduleDropout(dropout_rig, t0, t0 + for_s * 1e9);
  });
  (*studio)->Shutdown();
  if (!done.ok()) return std::cerr << done.status() << "\n", 1;
  std::cout << done->id << " " << duet::TakeStateName(done->state) << " " << done->path << "\n";

  fs::remove_all(fs::path(out) / "devicelog");
  fs::create_directories(out);
  fs::copy(fs::path(done->path) / "devicelog", fs::path(out) / "devicelog", fs::copy_options::recursive);
  auto digest = duet::testing::ReplayDigest(done->path);
  if (!digest.ok()) return std::cerr << digest.status() << "\n", 1;
  if (auto s = duet::WriteFileAtomically((fs::path(out) / "expected.txt").string(), *digest); !s.ok()) {
    return std::cerr << s << "\n", 1;
  }
  if (!keep) fs::remove_all(work);
  return 0;
}
