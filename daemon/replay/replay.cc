#include "daemon/replay/replay.h"

#include <chrono>
#include <memory>
#include <set>

#include "absl/strings/str_cat.h"
#include "daemon/backends.h"
#include "daemon/config.h"
#include "daemon/replay/device_log_set.h"
#include "daemon/replay/faults.h"
#include "daemon/replay/original_phone_files.h"
#include "daemon/service/phones.h"
#include "daemon/service/studio_commands.h"
#include "daemon/service/vicon_triggers.h"
#include "duet/base/status_macros.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// How long, in virtual time, a replayed take may take to end once the commands are done.
constexpr int kTakeEndTimeoutMs = 10 * 60 * 1000;

// Replays one logged console command through the same commands the gRPC service hands its calls
// to (StudioCommands), from "local" as an in-process caller is. Returns the id of the take it
// answered with ("" on an error, which is logged: the original answered the same).
std::string ReplayCommand(StudioCommands* commands, const devicelog::v1::Command& c, bool keep_device_log) {
  const Caller local{"local", Role::kAdmin};
  absl::StatusOr<TakeInfo> t = absl::InvalidArgumentError("unparsable");
  const std::string& m = c.method();
  if (m == "/duet.v1.Studio/ArmTake") {
    v1::ArmTakeRequest r;
    if (!r.ParseFromString(c.payload())) return "";
    if (!keep_device_log) r.set_device_log(false);
    t = commands->Arm(r, local, "");
  } else if (m == "/duet.v1.Studio/StartTake") {
    v1::StartTakeRequest r;
    if (!r.ParseFromString(c.payload())) return "";
    t = commands->Start(r, local, "");
  } else if (m == "/duet.v1.Studio/StopTake") {
    v1::StopTakeRequest r;
    if (!r.ParseFromString(c.payload())) return "";
    t = commands->Stop(r, local, "");
  } else if (m == "/duet.v1.Studio/AbortTake") {
    v1::AbortTakeRequest r;
    if (!r.ParseFromString(c.payload())) return "";
    t = commands->Abort(r, local, "");
  } else {
    spdlog::warn("replay: skipped a logged command of unknown method {}", m);
    return "";
  }
  if (!t.ok()) {
    spdlog::info("replay: {} answered {}", m, std::string(t.status().message()));
    return "";
  }
  spdlog::info("replay: {} -> take {} {}", m, t->id, TakeStateName(t->state));
  return t->id;
}

}  // namespace

absl::StatusOr<ReplayResult> RunReplay(const ReplayOptions& options) {
  const auto wall_start = std::chrono::steady_clock::now();
  DUET_ASSIGN_OR_RETURN(std::unique_ptr<DeviceLogSet> logs, DeviceLogSet::Load(options.log_dir));
  spdlog::info("replay: {} records of {} devices loaded in {:.2f} s", logs->records(), logs->devices().size(),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count());
  std::vector<ReplayFault> faults;
  for (const std::string& spec : options.faults) {
    DUET_ASSIGN_OR_RETURN(ReplayFault f, ParseReplayFault(spec));
    faults.push_back(std::move(f));
  }
  DUET_RETURN_IF_ERROR(logs->ApplyFaults(faults, options.fault_seed));
  const std::string text = options.config_json.empty() ? logs->config_json() : options.config_json;
  if (text.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(logs->dir(), " has no config.json (the studio's config); give the config to replay with"));
  }
  auto parsed = ParseStudioConfig(text);
  if (!parsed.ok()) return absl::InvalidArgumentError(absl::StrCat("the logged config: ", parsed.status().message()));
  StudioConfig config = *std::move(parsed);
  config.root = options.root;
  config.options.device_log.always = options.device_log;
  for (const ReplayFault& f : faults) {
    if (f.kind == ReplayFault::Kind::kDiskFull) config.options.write_budget_bytes = f.bytes;
    if (f.kind == ReplayFault::Kind::kSlowDisk) config.options.write_latency_ns = static_cast<int64_t>(f.ms * 1e6);
  }

  // Time starts at the first record: every device's log begins at or after it.
  VirtualClock clock(logs->first_arrival_ns(), logs->utc_minus_mono_ns());
  const DeviceReplay* console = logs->For("console");
  std::unique_ptr<Studio> studio;
  std::unique_ptr<StudioCommands> studio_commands;
  std::unique_ptr<ViconTriggers> triggers;
  std::unique_ptr<PhoneTakes> phones;
  const DeviceReplay* trigger_log = logs->For(ViconTriggers::kDeviceId);
  std::set<std::string> before;  // takes already under the root
  std::vector<std::string> ids;
  std::mutex ids_mu;
  ReplayFeeder commands;
  {
    // Nothing moves until every device and the console are in place.
    VirtualClock::Participant setup(&clock);
    auto built = BuildStudio(config, &clock, StudioBackends(), nullptr, logs.get());
    if (!built.ok()) return built.status();
    studio = std::move(*built);
    if (absl::Status s = studio->Start(); !s.ok()) return s;
    studio_commands = std::make_unique<StudioCommands>(studio.get());
    for (const TakeInfo& t : studio->ListTakes()) before.insert(t.id);
    if (config.vicon_triggers.enabled() && trigger_log->size() != 0) {
      // The Vicon capture triggers that came in, through the same parsing and the same studio
      // calls; a take they started is replayed like one the console started.
      auto t = ViconTriggers::Start(studio.get(), config.vicon_triggers, &clock, trigger_log);
      if (!t.ok()) return t.status();
      triggers = std::move(*t);
    }
    // The phones get the take's commands as they did (their confirms come from the log), and
    // their files come from the original take's bundle.
    phones = PhoneTakes::Start(studio.get(), nullptr, std::make_shared<OriginalPhoneFiles>(TakeFolderOfLog(options.log_dir)));
    commands.Start(&clock, console, [&](const ReplayRecord& r) {
      devicelog::v1::Command c;
      if (r.seam != "commands" || !ParseRecord(r, &c)) return;
      const std::string id = ReplayCommand(studio_commands.get(), c, options.device_log);
      std::lock_guard<std::mutex> lock(ids_mu);
      if (!id.empty() && std::find(ids.begin(), ids.end(), id) == ids.end()) ids.push_back(id);
    });
  }
  // This thread takes no part in virtual time: it watches from outside until the commands are
  // replayed and their takes have ended.
  while (commands.fed() < console->size()) SleepUntil(clock, clock.Now() + 100 * kNsPerMs);
  commands.Stop();
  if (triggers != nullptr) {
    // Each trigger is handed over at its arrival: once time has passed the last, all were.
    const MonoNs last = trigger_log->last_arrival_ns();
    while (clock.Now() <= last + 100 * kNsPerMs) SleepUntil(clock, clock.Now() + 100 * kNsPerMs);
  }
  ReplayResult result;
  result.records = logs->records();
  result.commands = console->size();
  std::vector<std::string> taken;
  {
    std::lock_guard<std::mutex> lock(ids_mu);
    taken = ids;
  }
  for (const TakeInfo& t : studio->ListTakes()) {  // the triggers' takes too
    if (!before.count(t.id) && std::find(taken.begin(), taken.end(), t.id) == taken.end()) taken.push_back(t.id);
  }
  for (const std::string& id : taken) {
    auto t = studio->WaitForTake(id, kTakeEndTimeoutMs);
    if (!t.ok()) spdlog::warn("replay: take {} did not end: {}", id, std::string(t.status().message()));
    // The phones' records are written once the take has ended.
    const MonoNs give_up = clock.Now() + 60 * kNsPerSecond;
    while (phones->phones() > 0 && !phones->Settled(id) && clock.Now() < give_up) {
      SleepUntil(clock, clock.Now() + 100 * kNsPerMs);
    }
  }
  result.virtual_ns = clock.Now() - logs->first_arrival_ns();
  for (const TakeInfo& t : studio->ListTakes()) {
    if (std::find(taken.begin(), taken.end(), t.id) == taken.end()) continue;
    result.takes.push_back({t.id, t.path, TakeStateName(t.state)});
  }
  triggers.reset();
  phones.reset();
  studio_commands.reset();
  studio->Shutdown();
  studio.reset();
  // A log that could not be read to its end did not replay what it holds.
  if (absl::Status s = logs->read_error(); !s.ok()) {
    return absl::DataLossError(absl::StrCat("the device logs could not be read to their end: ", s.message()));
  }
  result.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  return result;
}

}  // namespace duet
