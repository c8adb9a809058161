// duetctl: the operator's console for duetd. Human output by default, --json for scripts.
// Exit codes: 0 success, 1 the daemon refused or the take failed, 2 bad usage, 3 daemon
// unreachable.

#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>

#include <chrono>
#include <csignal>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <thread>

#include <unistd.h>

#include "CLI/CLI.hpp"
#include "duet/v1/generator.grpc.pb.h"
#include "duetctl_channel.h"
#include "duetctl_context.h"
#include "duetctl_preview.h"
#include "duetctl_shoot.h"
#include "duetctl_monitor.h"
#include "duetctl_interrupt.h"
#include "duetctl_json.h"
#include "daemon/core/access.h"
#include "daemon/core/take_times.h"
#include "duet/v1/monitor.grpc.pb.h"
#include "duet/v1/studio.grpc.pb.h"
#include "nlohmann/json.hpp"

namespace {

namespace v1 = duet::v1;

using duet::ctl::Call;
using duet::ctl::Context;
using duet::ctl::Fail;
using duet::ctl::Preview;
using duet::ctl::PrintJson;
using duet::ctl::Snapshot;

std::string StateName(v1::TakeState s) {
  std::string n = v1::TakeState_Name(s);
  n = n.substr(std::string("TAKE_STATE_").size());
  for (char& ch : n) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return n;
}

std::string Rate(const v1::FrameRate& r) {
  if (r.den() == 1) return std::to_string(r.num());
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f%s", static_cast<double>(r.num()) / static_cast<double>(r.den()),
                r.drop_frame() ? " DF" : " NDF");
  return buf;
}

void PrintTake(const v1::Take& t) {
  std::cout << t.id() << "  " << StateName(t.state());
  if (t.has_start()) std::cout << "  start " << t.start().label();
  if (t.has_stop()) std::cout << "  stop " << t.stop().label();
  if (!t.failure().empty()) std::cout << "  (" << t.failure() << ")";
  if (!t.select().empty()) std::cout << "  " << t.select();
  if (!t.shot().empty()) std::cout << "  shot " << t.shot();
  if (t.offload_size() > 0) std::cout << "  offload " << duet::ctl::OffloadSummary(t);
  if (t.released()) std::cout << "  (local copy freed)";
  std::cout << "\n";
}

// After a take's line: the devices an arm found not ready, and where each device's data began.
void PrintTakeDevices(const v1::Take& t);

// A take as `arm` and `start` answer with it: JSON alone, or the take and its devices.
void PrintArmedOrStarted(const v1::Take& t, const Context& c) {
  if (c.json) {
    PrintJson(t);
  } else {
    PrintTake(t);
    PrintTakeDevices(t);
  }
}

void PrintTakeDevices(const v1::Take& t) {
  for (const v1::DeviceReadiness& r : t.not_ready()) {
    std::printf("  not ready  %-14s %s\n", r.device_id().c_str(), r.reason().c_str());
  }
  for (const v1::DeviceStart& d : t.device_starts()) {
    if (!d.has_first()) {
      std::string missing;
      for (const v1::StreamStart& s : d.streams()) {
        if (!s.has_first()) missing += (missing.empty() ? "" : ", ") + s.stream();
      }
      std::printf("  first      %-14s no data yet from %s\n", d.device_id().c_str(), missing.c_str());
    } else if (d.late_frames() == 0) {
      std::printf("  first      %-14s %s  on the start frame\n", d.device_id().c_str(), d.first().label().c_str());
    } else {
      std::printf("  first      %-14s %s  %lld frames late\n", d.device_id().c_str(), d.first().label().c_str(),
                  static_cast<long long>(d.late_frames()));
    }
  }
}

void PrintDevice(const v1::Device& d) {
  const char* health = d.health() == v1::DEVICE_HEALTH_OK ? "ok" : d.health() == v1::DEVICE_HEALTH_LOST ? "LOST" : "degraded";
  std::printf("  %-10s %-9s %-10s %-5s %s\n", d.id().c_str(), d.kind().c_str(), d.backend().c_str(), health,
              d.detail().c_str());
  for (const v1::Stream& s : d.streams()) {
    std::printf("      %-10s %-6s %6s/s  fitted %.4f  jitter %.2f ms  received %llu\n", s.name().c_str(),
                s.kind().c_str(), s.rate().c_str(), s.fitted_rate_hz(), s.jitter_rms_ms(),
                static_cast<unsigned long long>(s.received()));
  }
}

int Status(Context& c) {
  v1::StudioStatus st;
  auto ctx = Call();
  if (auto s = c.stub->GetStatus(ctx.get(), {}, &st); !s.ok()) return Fail(s, c);
  if (c.json) {
    PrintJson(st);
    return 0;
  }
  std::printf("house   %s  %s fps  %s  drift %+.2f ppm\n",
              st.has_house_timecode() ? st.house_timecode().label().c_str() : "--:--:--:--",
              st.has_house_timecode() ? Rate(st.house_timecode().rate()).c_str() : "?",
              v1::LockState_Name(st.lock()).substr(11).c_str(), st.house_drift_ppm());
  std::printf("disk    %s  %.1f GiB free of %.1f GiB\n", st.disk().path().c_str(),
              static_cast<double>(st.disk().free_bytes()) / (1 << 30),
              static_cast<double>(st.disk().total_bytes()) / (1 << 30));
  std::printf("disk: %s above the %.1f GiB reserve (rate from %s)\n", st.disk().forecast().c_str(),
              static_cast<double>(st.disk().reserve_bytes()) / (1 << 30), st.disk().basis().c_str());
  std::cout << "take    ";
  if (st.has_current_take()) PrintTake(st.current_take());
  else std::cout << "idle\n";
  if (st.has_last_take()) {
    std::cout << "last    ";
    PrintTake(st.last_take());
  }
  std::cout << "devices\n";
  for (const auto& d : st.devices()) PrintDevice(d);
  return 0;
}

// A stream that ended without the user asking: exit 3, saying why.
int StreamEnded(const grpc::Status& s, const Context& c, const char* what) {
  std::fprintf(stderr, "duetctl: %s ended: duetd at %s went away%s%s\n", what, c.server.c_str(),
               s.error_message().empty() ? "" : ": ", s.error_message().c_str());
  return 3;
}

// Prints events as they come; stops after `max` events (0: until interrupted). Exit 0 on Ctrl-C
// or after `max`, 3 when duetd ends the stream, 1 when it refuses it.
int Events(Context& c, int max) {
  grpc::ClientContext ctx;
  duet::ctl::OnInterrupt([&ctx] { ctx.TryCancel(); });
  auto reader = c.stub->WatchEvents(&ctx, {});
  v1::Event e;
  int n = 0;
  bool enough = false;
  while (reader->Read(&e)) {
    if (c.json) {
      PrintJson(e, /*one_line=*/true);
    } else if (e.has_take_changed()) {
      std::cout << "take    ";
      PrintTake(e.take_changed());
    } else if (e.has_live_mic()) {
      std::cout << "live mic  " << e.live_mic().actor() << "  " << e.live_mic().mic() << " from "
                << e.live_mic().at().label() << "  " << e.live_mic().reason() << "\n";
    } else if (e.has_timecode()) {
      std::cout << "timecode  " << e.timecode().at().label() << "  " << e.timecode().type() << "  "
                << e.timecode().detail() << "\n";
    } else if (e.has_device_fault()) {
      const v1::DeviceHealth h = e.device_fault().health();
      std::cout << "device  " << e.device_fault().device_id() << "  "
                << (h == v1::DEVICE_HEALTH_LOST ? "LOST  " : h == v1::DEVICE_HEALTH_DEGRADED ? "DEGRADED  " : "ok  ")
                << e.device_fault().detail() << "\n";
    }
    if (!c.json && e.dropped_before() > 0) std::cout << "        (" << e.dropped_before() << " events dropped)\n";
    std::cout.flush();
    if (max > 0 && ++n >= max) {
      enough = true;
      ctx.TryCancel();
      break;
    }
  }
  grpc::Status s = reader->Finish();
  duet::ctl::OnInterrupt(nullptr);
  if (enough || duet::ctl::Interrupted()) return 0;
  if (!s.ok() && s.error_code() != grpc::StatusCode::UNAVAILABLE && s.error_code() != grpc::StatusCode::CANCELLED) {
    return Fail(s, c);
  }
  return StreamEnded(s, c, "events");
}

int Devices(Context& c) {
  v1::ListDevicesResponse r;
  auto ctx = Call();
  if (auto s = c.stub->ListDevices(ctx.get(), {}, &r); !s.ok()) return Fail(s, c);
  if (c.json) PrintJson(r);
  else for (const auto& d : r.devices()) PrintDevice(d);
  return 0;
}

int ShowTake(Context& c, const std::string& id, bool summary_only) {
  v1::GetTakeRequest req;
  req.set_id(id);
  v1::TakeDetail d;
  auto ctx = Call();
  if (auto s = c.stub->GetTake(ctx.get(), req, &d); !s.ok()) return Fail(s, c);
  if (c.json) {
    std::cout << d.manifest_json();
    return 0;
  }
  PrintTake(d.take());
  std::cout << "  bundle " << d.take().path() << "\n";
  duet::ctl::PrintOffload(d.take());
  if (summary_only) return 0;
  try {
    const auto m = nlohmann::json::parse(d.manifest_json());
    for (const auto& s : m.at("streams")) {
      std::printf("  %-14s %-6s %-16s %8lld of %8lld  first %s  gaps %zu\n",
                  s.at("name").get<std::string>().c_str(), s.at("kind").get<std::string>().c_str(),
                  s.at("file").get<std::string>().c_str(), static_cast<long long>(s.at("count").get<int64_t>()),
                  static_cast<long long>(s.at("expected_count").get<int64_t>()),
                  s.at("first_frame_timecode").get<std::string>().c_str(), s.at("gaps").size());
    }
    for (const auto& e : m.at("exports")) {
      const std::string kind = e.value("kind", "audio");
      const char* unit = kind == "audio" ? "samples" : kind == "scenario" ? "record" : "frames";
      std::printf("  export %-20s %8lld %s%s%s\n", e.at("file").get<std::string>().c_str(),
                  static_cast<long long>(e.at("count").get<int64_t>()), unit,
                  e.value("source", "").empty() ? "" : " from ", e.value("source", "").c_str());
    }
    for (const auto& n : m.at("recovery_notes")) std::printf("  recovery: %s\n", n.get<std::string>().c_str());
  } catch (const nlohmann::json::exception& e) {
    std::fprintf(stderr, "duetctl: take.json: %s\n", e.what());
    return 1;
  }
  return 0;
}

// Waits for a take to reach a terminal state; exit 1 if it did not complete.
int WaitTake(Context& c, const std::string& id) {
  for (int i = 0; i < 6000; ++i) {
    v1::GetTakeRequest req;
    req.set_id(id);
    v1::TakeDetail d;
    auto ctx = Call();
    if (auto s = c.stub->GetTake(ctx.get(), req, &d); !s.ok()) return Fail(s, c);
    const v1::TakeState st = d.take().state();
    if (st == v1::TAKE_STATE_COMPLETE || st == v1::TAKE_STATE_FAILED || st == v1::TAKE_STATE_ABORTED ||
        st == v1::TAKE_STATE_RECOVERED) {
      if (c.json) PrintJson(d.take());
      else PrintTake(d.take());
      if (st != v1::TAKE_STATE_COMPLETE) {
        std::fprintf(stderr, "duetctl: take %s %s%s%s\n", id.c_str(), StateName(st).c_str(),
                     d.take().failure().empty() ? "" : ": ", d.take().failure().c_str());
        return 1;
      }
      return 0;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  std::fprintf(stderr, "duetctl: take %s did not finish in 10 minutes\n", id.c_str());
  return 1;
}

int NewToken(const std::string& role_name, const std::string& file, const std::string& name, bool json) {
  auto role = duet::ParseRole(role_name);
  if (!role.ok()) {
    std::fprintf(stderr, "duetctl: %s\n", std::string(role.status().message()).c_str());
    return 2;
  }
  auto t = duet::MakeToken(*role, name);
  if (!t.ok()) {
    std::fprintf(stderr, "duetctl: %s\n", std::string(t.status().message()).c_str());
    return 2;
  }
  if (absl::Status s = duet::AppendTokenLine(file, t->line); !s.ok()) {
    std::fprintf(stderr, "duetctl: %s\n", std::string(s.message()).c_str());
    return 1;
  }
  if (json) {
    std::printf("%s\n", nlohmann::json{{"file", file}, {"role", role_name}, {"token", t->token}}.dump(2).c_str());
    return 0;
  }
  const bool vowel = !role_name.empty() && std::string("aeiou").find(role_name[0]) != std::string::npos;
  std::printf("added %s %s token to %s (only its hash is kept there; keep the token itself secret):\n%s\n",
              vowel ? "an" : "a", role_name.c_str(), file.c_str(), t->token.c_str());
  return 0;
}

// "unknown command 'bogus' (commands: ...)" for a first word that is no command; "" otherwise.
std::string UnknownCommand(CLI::App& app, int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--") return "";
    if (a.starts_with("-")) {
      if (a.find('=') != std::string::npos) continue;
      const CLI::Option* o = app.get_option_no_throw(a);
      if (o != nullptr && o->get_expected_min() > 0) ++i;  // its value
      continue;
    }
    std::vector<std::string> names;
    for (const CLI::App* sub : app.get_subcommands([](CLI::App*) { return true; })) {
      if (sub->get_name() == a) return "";
      names.push_back(sub->get_name());
    }
    std::string list;
    for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
    return "unknown command '" + a + "' (commands: " + list + ")";
  }
  return "";
}

}  // namespace

int main(int argc, char** argv) {
  duet::ctl::InstallInterruptWatcher();  // before gRPC starts its threads
  Context c;
  CLI::App app{"duetctl - console for duetd"};
  app.add_option("--server", c.server, "duetd address")->capture_default_str();
  app.add_flag("--json", c.json, "machine-readable output");
  duet::ctl::ChannelOptions channel;
  app.add_option("--tls-ca", channel.tls_ca, "talk TLS to duetd: the PEM file of the CA that signed its certificate");
  app.add_option("--tls-cert", channel.tls_cert, "with --tls-ca: this console's certificate (duetd with tls.client_ca)");
  app.add_option("--tls-key", channel.tls_key, "with --tls-cert: its private key");
  app.add_option("--tls-server-name", channel.tls_server_name, "the name on duetd's certificate, when not the --server host");
  app.add_option("--token-file", channel.token_file, "file whose first line is this console's token (else DUET_TOKEN)");

  // `duetctl token new`: no daemon needed.
  auto* token = app.add_subcommand("token", "access tokens for a duetd with auth.tokens");
  token->require_subcommand(1);
  std::string token_role, token_file, token_name;
  auto* token_new = token->add_subcommand("new", "make a token: its hash and role go into FILE, the token is printed last");
  token_new->add_option("--role", token_role, "observer, operator or admin")->required();
  token_new->add_option("--file", token_file, "the token file (config auth.tokens); created 0600")->required();
  token_new->add_option("--name", token_name, "who holds it, for the logs (default: role and hash prefix)");
  app.require_subcommand(1);
  // `duetctl status --json` as well as `duetctl --json status`: a subcommand hands options it
  // does not know to the app.
  app.fallthrough();

  auto* status = app.add_subcommand("status", "house timecode, lock, devices, disk, current take");
  auto* devices = app.add_subcommand("devices", "devices and their streams");
  duet::ctl::MonitorArgs monitor_args;
  auto* monitor = app.add_subcommand("monitor", "live view: meters, timecode, take, devices (Ctrl-C ends it)");
  monitor->add_option("--actor", monitor_args.actor, "only this actor's microphones");
  monitor->add_option("--refreshes", monitor_args.refreshes, "stop after this many screens (for scripts)")->check(CLI::PositiveNumber);
  std::string listen_actor, listen_mic;
  auto* listen = app.add_subcommand("listen", "an actor's live microphone as 16 kHz s16le PCM on stdout (| aplay -f S16_LE -r 16000)");
  listen->add_option("--actor", listen_actor, "actor")->required();
  listen->add_option("--mic", listen_mic, "main or backup (default: the live microphone)");
  std::string snapshot_actor, snapshot_out;
  bool snapshot_depth = false;
  int snapshot_timeout = 5;
  auto* snapshot = app.add_subcommand("snapshot", "save an actor's live face preview as a JPEG");
  snapshot->add_option("--actor", snapshot_actor, "actor")->required();
  snapshot->add_option("--out", snapshot_out, "file to write (face.jpg)")->required();
  snapshot->add_flag("--depth", snapshot_depth, "the false-coloured depth preview instead of color");
  snapshot->add_option("--timeout", snapshot_timeout, "seconds to wait for a frame")->capture_default_str()->check(CLI::Range(1, 600));
  auto* ready = app.add_subcommand("ready", "whether every device can record now (exit 1 when one cannot)");
  int max_events = 0;
  auto* events = app.add_subcommand("events", "take state changes and device faults as they happen");
  events->add_option("--max", max_events, "exit after this many events")->check(CLI::PositiveNumber);
  auto* takes = app.add_subcommand("takes", "every take under the root");
  auto* take = app.add_subcommand("take", "arm, start, stop, abort, show, verify a take");
  take->require_subcommand(1);

  v1::ArmTakeRequest arm_req;
  std::string slate, notes;
  unsigned take_number = 0;
  bool overwrite = false;
  std::vector<std::string> scenario;
  auto* arm = take->add_subcommand("arm", "arm the next take");
  std::string arm_shot;
  bool next_shot = false;
  arm->add_option("--slate", slate, "slate (scene) name (default with --shot: the shot's id)");
  auto* arm_shot_opt = arm->add_option("--shot", arm_shot, "a shot of the shot list: its scenario keys are recorded");
  arm->add_flag("--next-shot", next_shot, "the shot `shots next` names")->excludes(arm_shot_opt);
  arm->add_option("--take", take_number, "take number (default: next free)");
  arm->add_flag("--overwrite", overwrite, "replace an existing take of that name");
  bool device_log = false;
  arm->add_flag("--device-log", device_log, "write what every device read (devicelog/), for replay");
  arm->add_option("--scenario", scenario, "scenario field key=value (relationship, emotion, ...)");
  arm->add_option("--notes", notes, "free text");
  std::string request_id;
  arm->add_option("--request-id", request_id, "a repeat with the same id answers what the first did");

  std::string at;
  unsigned lead_ms = 0;
  auto* start = take->add_subcommand("start", "start the armed take");
  start->add_option("--at", at, "start timecode hh:mm:ss:ff (default: next frame after the lead)");
  start->add_option("--lead-ms", lead_ms, "lead time in ms when --at is not given (default 500)");
  bool when_ready = false, start_no_wait = false;
  double ready_timeout = 60;
  start->add_flag("--when-ready", when_ready, "wait until every device is ready, then start after the lead");
  start->add_option("--ready-timeout", ready_timeout, "seconds --when-ready waits before giving up")
      ->capture_default_str()->check(CLI::Range(0.1, 3600.0));
  start->add_flag("--no-wait", start_no_wait, "reply at once, before each device's first frame is known");
  start->add_option("--request-id", request_id, "a repeat with the same id answers what the first did");

  std::string after;
  bool no_wait = false;
  auto* stop = take->add_subcommand("stop", "stop the recording take and wait until it is finalized");
  auto* stop_at = stop->add_option("--at", at, "exclusive stop timecode hh:mm:ss:ff");
  stop->add_option("--after", after, "seconds (5, 2.5s) or house frames (150f) after the take's start frame")
      ->excludes(stop_at);
  stop->add_flag("--no-wait", no_wait, "return once the stop is scheduled");
  stop->add_option("--request-id", request_id, "a repeat with the same id answers what the first did");

  auto* abort = take->add_subcommand("abort", "abort the armed or recording take");
  std::string id;
  auto* show = take->add_subcommand("show", "a take's streams and files");
  show->add_option("id", id, "take id (YYYY-MM-DD/slate_NNN)")->required();
  auto* fetch_phone = take->add_subcommand("fetch-phone", "fetch a take's phone files the phone did not hand over");
  fetch_phone->add_option("id", id, "take id (YYYY-MM-DD/slate_NNN)")->required();
  auto* verify = take->add_subcommand("verify", "re-read every file of a take and check it");
  verify->add_option("id", id, "take id or bundle folder")->required();

  bool regenerate = false, cancel_preview = false;
  uint64_t preview_seed = 0;
  auto* preview = app.add_subcommand("preview", "a take's generated preview: wait for it (or start it), then print its files");
  preview->add_option("id", id, "take id")->required();
  preview->add_flag("--regenerate", regenerate, "generate again, replacing the preview");
  preview->add_option("--seed", preview_seed, "sampling seed (default: the daemon's)");
  preview->add_flag("--cancel", cancel_preview, "cancel the take's queued or running preview job");

  duet::ctl::ShootCommands shoot;
  duet::ctl::AddShootCommands(app, take, takes, &shoot);

  if (std::string unknown = UnknownCommand(app, argc, argv); !unknown.empty()) {
    std::fprintf(stderr, "duetctl: %s\n", unknown.c_str());
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (token_new->parsed()) return NewToken(token_role, token_file, token_name, c.json);
  channel.server = c.server;
  std::string channel_error;
  c.channel = duet::ctl::MakeChannel(channel, &channel_error);
  if (c.channel == nullptr) {
    std::fprintf(stderr, "duetctl: %s\n", channel_error.c_str());
    return 2;
  }
  c.stub = v1::Studio::NewStub(c.channel);
  c.generator = v1::Generator::NewStub(c.channel);
  if (preview->parsed()) return Preview(c, id, regenerate, preview_seed, cancel_preview);

  monitor_args.json = c.json;
  if (monitor->parsed()) return duet::ctl::RunMonitor(c.channel, monitor_args);
  if (listen->parsed()) {
    if (c.json) {
      std::fprintf(stderr, "duetctl: listen writes raw PCM on stdout; --json does not apply\n");
      return 2;
    }
    std::signal(SIGPIPE, SIG_IGN);  // a reader that goes away is an ending, not a crash
    auto stub = v1::Monitor::NewStub(c.channel);
    grpc::ClientContext ctx;
    v1::WatchAudioRequest req;
    req.set_actor(listen_actor);
    req.set_mic(listen_mic);
    duet::ctl::OnInterrupt([&ctx] { ctx.TryCancel(); });
    auto reader = stub->WatchAudio(&ctx, req);
    v1::AudioChunk chunk;
    bool reader_gone = false;
    while (reader->Read(&chunk)) {
      if (std::fwrite(chunk.pcm_s16le().data(), 1, chunk.pcm_s16le().size(), stdout) != chunk.pcm_s16le().size() ||
          std::fflush(stdout) != 0) {
        reader_gone = true;  // the reader went away (aplay ended)
        ctx.TryCancel();
        break;
      }
    }
    const grpc::Status s = reader->Finish();
    duet::ctl::OnInterrupt(nullptr);
    if (reader_gone || duet::ctl::Interrupted()) return 0;
    if (!s.ok() && s.error_code() != grpc::StatusCode::UNAVAILABLE && s.error_code() != grpc::StatusCode::CANCELLED) {
      return Fail(s, c);
    }
    return StreamEnded(s, c, "listen");
  }
  if (snapshot->parsed()) return Snapshot(c, snapshot_actor, snapshot_out, snapshot_depth, snapshot_timeout);
  if (status->parsed()) return Status(c);
  if (devices->parsed()) return Devices(c);
  if (ready->parsed()) {
    v1::ReadinessResponse r;
    auto ctx = Call();
    if (auto s = c.stub->GetReadiness(ctx.get(), {}, &r); !s.ok()) return Fail(s, c);
    if (c.json) {
      PrintJson(r);
    } else {
      for (const v1::DeviceReadiness& d : r.devices()) {
        std::printf("  %-14s %-9s %s\n", d.device_id().c_str(), d.ready() ? "ready" : "NOT READY", d.reason().c_str());
      }
      std::printf(r.ready() ? "ready to roll\n" : "not ready\n");
    }
    return r.ready() ? 0 : 1;
  }
  if (events->parsed()) return Events(c, max_events);
  if (int rc = duet::ctl::RunShootCommand(c, shoot); rc >= 0) return rc;
  if (takes->parsed()) {
    // Every page (500 takes each), merged into one answer.
    v1::ListTakesResponse r;
    v1::ListTakesRequest req;
    req.set_page_size(500);
    duet::ctl::ApplyTakeFilters(shoot, &req);
    for (bool first = true; first || !req.page_token().empty(); first = false) {
      v1::ListTakesResponse page;
      auto ctx = Call();
      if (auto s = c.stub->ListTakes(ctx.get(), req, &page); !s.ok()) return Fail(s, c);
      for (const auto& t : page.takes()) *r.add_takes() = t;
      if (first) *r.mutable_problems() = page.problems();
      req.set_page_token(page.next_page_token());
    }
    if (c.json) {
      PrintJson(r);
    } else {
      for (const auto& t : r.takes()) PrintTake(t);
    }
    for (const auto& p : r.problems()) std::fprintf(stderr, "duetctl: not listed: %s: %s\n", p.path().c_str(), p.problem().c_str());
    return 0;
  }
  if (arm->parsed()) {
    if (slate.empty() && arm_shot.empty() && !next_shot) {
      std::fprintf(stderr, "duetctl: take arm needs --slate, --shot or --next-shot\n");
      return 2;
    }
    arm_req.set_slate(slate);
    arm_req.set_shot(arm_shot);
    arm_req.set_next_shot(next_shot);
    arm_req.set_take_number(take_number);
    arm_req.set_overwrite(overwrite);
    arm_req.set_device_log(device_log);
    arm_req.set_notes(notes);
    for (const std::string& kv : scenario) {
      const size_t eq = kv.find('=');
      if (eq == std::string::npos || eq == 0) {
        std::fprintf(stderr, "duetctl: --scenario wants key=value, got '%s'\n", kv.c_str());
        return 2;
      }
      (*arm_req.mutable_scenario())[kv.substr(0, eq)] = kv.substr(eq + 1);
    }
    arm_req.set_request_id(request_id);
    v1::Take t;
    auto ctx = Call();
    if (auto s = c.stub->ArmTake(ctx.get(), arm_req, &t); !s.ok()) return Fail(s, c);
    PrintArmedOrStarted(t, c);
    return 0;
  }
  if (start->parsed()) {
    v1::StartTakeRequest req;
    if (!at.empty()) req.mutable_at()->set_label(at);
    req.set_lead_ms(lead_ms);
    req.set_when_ready(when_ready);
    req.set_ready_timeout_ms(static_cast<uint32_t>(ready_timeout * 1000));
    req.set_wait_first_frames(!start_no_wait);
    req.set_request_id(request_id);
    v1::Take t;
    // Long enough for the readiness wait and a start up to 10 s ahead plus the device timeout.
    auto ctx = Call(static_cast<int>((when_ready ? ready_timeout : 0) + 30));
    if (auto s = c.stub->StartTake(ctx.get(), req, &t); !s.ok()) return Fail(s, c);
    PrintArmedOrStarted(t, c);
    return 0;
  }
  if (stop->parsed()) {
    v1::StopTakeRequest req;
    if (!at.empty()) {
      req.mutable_at()->set_label(at);
    } else if (!after.empty()) {
      // The studio applies the same rule; refused here first so a typo never reaches a take.
      auto a = duet::ParseStopAfter(after);
      if (!a.ok()) {
        std::fprintf(stderr, "duetctl: %s\n", std::string(a.status().message()).c_str());
        return 2;
      }
      if (a->seconds) req.set_after_seconds(*a->seconds);
      if (a->frames) req.set_after_frames(*a->frames);
    } else {
      req.set_now(true);
    }
    req.set_request_id(request_id);
    v1::Take t;
    auto ctx = Call();
    if (auto s = c.stub->StopTake(ctx.get(), req, &t); !s.ok()) return Fail(s, c);
    if (no_wait) {
      if (c.json) PrintJson(t);
      else PrintTake(t);
      return 0;
    }
    return WaitTake(c, t.id());
  }
  if (abort->parsed()) {
    v1::Take t;
    auto ctx = Call();
    if (auto s = c.stub->AbortTake(ctx.get(), {}, &t); !s.ok()) return Fail(s, c);
    if (c.json) PrintJson(t);
    else PrintTake(t);
    return 0;
  }
  if (show->parsed()) return ShowTake(c, id, false);
  if (fetch_phone->parsed()) {
    v1::FetchPhoneFilesRequest req;
    req.set_id(id);
    v1::FetchPhoneFilesResponse r;
    // A transfer may take its 30 s timeout, per file and retry.
    auto ctx = Call(300);
    if (auto s = c.stub->FetchPhoneFiles(ctx.get(), req, &r); !s.ok()) return Fail(s, c);
    if (c.json) {
      PrintJson(r);
    } else {
      for (const v1::PhoneTake& p : r.phones()) {
        std::printf("%s  %s%s%s\n", p.actor().c_str(), p.state().c_str(), p.detail().empty() ? "" : ": ",
                    p.detail().c_str());
        for (const v1::PhoneFile& f : p.files()) {
          std::printf("  %-40s %12llu bytes  from %s\n", f.file().c_str(), static_cast<unsigned long long>(f.bytes()),
                      f.phone_path().c_str());
        }
        for (const std::string& w : p.warnings()) std::printf("  warning: %s\n", w.c_str());
      }
    }
    for (const v1::PhoneTake& p : r.phones()) {
      if (p.state() != "fetched") return 1;
    }
    return 0;
  }
  if (verify->parsed()) {
    v1::VerifyTakeRequest req;
    std::error_code ec;
    if (std::filesystem::is_directory(id, ec)) id = std::filesystem::absolute(id).string();
    req.set_id(id);
    v1::VerifyTakeResponse r;
    auto ctx = Call(120);
    if (auto s = c.stub->VerifyTake(ctx.get(), req, &r); !s.ok()) return Fail(s, c);
    if (c.json) {
      PrintJson(r);
    } else {
      if (!r.state().empty()) std::cout << "  take " << r.state() << "\n";
      for (const auto& line : r.checked()) std::cout << "  ok  " << line << "\n";
      for (const auto& p : r.problems()) std::cout << "  BAD " << p << "\n";
      std::cout << (!r.ok() ? "verification FAILED\n"
                    : r.state() == "complete" || r.state() == "recovered" ? "verified: every file matches take.json\n"
                                                                          : "verified: every file it kept matches take.json\n");
    }
    return r.ok() ? 0 : 1;
  }
  return 2;
}
