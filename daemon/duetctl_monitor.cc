#include "duetctl_monitor.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "duetctl_interrupt.h"
#include "duetctl_json.h"

namespace duet::ctl {
namespace {

namespace v1 = duet::v1;
using Clock = std::chrono::steady_clock;

// One microphone as the screen shows it.
struct MicView {
  std::string actor, mic;
  double rms_dbfs = -120, peak_dbfs = -120, peak_hold_dbfs = -120;
  bool live = false, clipping = false;
  unsigned long long clips = 0;
};

constexpr double kBarFloorDbfs = -60.0;
constexpr auto kPeakHold = std::chrono::milliseconds(1500);
constexpr auto kClipShow = std::chrono::seconds(2);

struct Screen {
  int width = 80, height = 24;
  bool tty = false, color = false;
};

Screen DetectScreen() {
  Screen s;
  s.tty = isatty(STDOUT_FILENO) == 1;
  const char* no_color = std::getenv("NO_COLOR");
  s.color = s.tty && (no_color == nullptr || no_color[0] == '\0');
  winsize ws{};
  // A terminal that reports no size (a pty of 0x0) is drawn at 80x24; COLUMNS/LINES alone are
  // not trusted (they are the shell's, not necessarily this terminal's).
  if (s.tty && ioctl(STDOUT_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col >= 80 && ws.ws_row >= 24) {
    s.width = ws.ws_col;
    s.height = ws.ws_row;
  }
  return s;
}

std::string Paint(const Screen& s, const char* code, const std::string& text) {
  if (!s.color) return text;
  return std::string("\033[") + code + "m" + text + "\033[0m";
}

// A meter bar of `cells` from kBarFloorDbfs to 0 dBFS: '#' up to the RMS, '=' on to the peak,
// '|' at the held peak.
std::string Bar(const MicView& m, int cells, const Screen& s) {
  auto cell = [&](double dbfs) {
    const double f = std::clamp((dbfs - kBarFloorDbfs) / -kBarFloorDbfs, 0.0, 1.0);
    return static_cast<int>(std::lround(f * cells));
  };
  const int rms = cell(m.rms_dbfs), peak = std::max(rms, cell(m.peak_dbfs)), hold = cell(m.peak_hold_dbfs);
  std::string bar;
  for (int i = 0; i < cells; ++i) {
    if (i < rms) {
      bar += '#';
    } else if (i < peak) {
      bar += '=';
    } else if (hold > 0 && i == hold - 1) {
      bar += '|';
    } else {
      bar += '-';
    }
  }
  const char* code = m.peak_hold_dbfs > -3 ? "31" : m.peak_hold_dbfs > -12 ? "33" : "32";
  return "[" + Paint(s, code, bar) + "]";
}

std::string Db(double v) {
  char buf[16];
  if (v <= -119.5) return "  -inf";
  std::snprintf(buf, sizeof buf, "%6.1f", v);
  return buf;
}

struct State {
  std::mutex mu;
  std::map<std::pair<std::string, std::string>, MicView> mics;
  std::map<std::pair<std::string, std::string>, std::deque<std::pair<Clock::time_point, double>>> peaks;
  std::map<std::pair<std::string, std::string>, Clock::time_point> last_clip;
  std::string timecode = "--:--:--:--";
  std::string lock = "NO_SIGNAL";
  double drift_ppm = 0;
  unsigned long long missed = 0;  // meter messages this console missed (its queue overflowed)
  std::string meters_error;
  bool meters_refused = false;  // duetd refused the watch (INVALID_ARGUMENT, PERMISSION_DENIED)
  bool meters_ended = false;    // the stream ended without this console cancelling it
  std::map<std::string, v1::Meters> last_meters;  // per actor, for --json
};

void ReadMeters(v1::Monitor::Stub* stub, grpc::ClientContext* ctx, State* st, const std::string& actor) {
  v1::WatchMetersRequest req;
  req.set_actor(actor);
  auto reader = stub->WatchMeters(ctx, req);
  v1::Meters m;
  while (reader->Read(&m)) {
    const auto now = Clock::now();
    std::lock_guard<std::mutex> lock(st->mu);
    st->last_meters[m.actor()] = m;
    st->missed += m.dropped_before();
    for (const v1::MicMeter& mic : m.mics()) {
      const auto key = std::make_pair(m.actor(), mic.mic());
      MicView& v = st->mics[key];
      v.actor = m.actor();
      v.mic = mic.mic();
      v.rms_dbfs = mic.rms_dbfs();
      v.peak_dbfs = mic.peak_dbfs();
      v.live = mic.live();
      if (mic.clips() > v.clips) st->last_clip[key] = now;
      v.clips = mic.clips();
      auto& q = st->peaks[key];
      q.emplace_back(now, mic.peak_dbfs());
      while (!q.empty() && now - q.front().first > kPeakHold) q.pop_front();
      v.peak_hold_dbfs = -120;
      for (const auto& [t, p] : q) v.peak_hold_dbfs = std::max(v.peak_hold_dbfs, p);
      v.clipping = st->last_clip.count(key) != 0 && now - st->last_clip[key] < kClipShow;
    }
  }
  const grpc::Status s = reader->Finish();
  std::lock_guard<std::mutex> lock(st->mu);
  if (!s.ok() && s.error_code() != grpc::StatusCode::CANCELLED) st->meters_error = s.error_message();
  st->meters_refused = s.error_code() == grpc::StatusCode::INVALID_ARGUMENT ||
                       s.error_code() == grpc::StatusCode::PERMISSION_DENIED ||
                       s.error_code() == grpc::StatusCode::UNAUTHENTICATED;
  st->meters_ended = s.error_code() != grpc::StatusCode::CANCELLED;
}

// One line of --json: {"status": StudioStatus, "meters": [Meters per actor]} in protobuf's JSON.
std::string JsonFrame(State* st, const v1::StudioStatus& status) {
  std::string out = "{\"status\": " + ToJson(status, true) + ", \"meters\": [";
  std::lock_guard<std::mutex> lock(st->mu);
  bool first = true;
  for (const auto& [actor, m] : st->last_meters) {
    out += (first ? "" : ", ") + ToJson(m, true);
    first = false;
  }
  return out + "]}";
}

void ReadTimecode(v1::Monitor::Stub* stub, grpc::ClientContext* ctx, State* st) {
  auto reader = stub->WatchTimecode(ctx, {});
  v1::TimecodeStatus t;
  while (reader->Read(&t)) {
    std::lock_guard<std::mutex> lock(st->mu);
    st->timecode = t.has_timecode() ? t.timecode().label() : "--:--:--:--";
    std::string lock_name = v1::LockState_Name(t.lock());
    st->lock = lock_name.substr(std::string("LOCK_STATE_").size());
    st->drift_ppm = t.drift_ppm();
  }
  (void)reader->Finish();
}

std::string Fit(std::string line, int width) {
  if (static_cast<int>(line.size()) > width) line.resize(static_cast<size_t>(width));
  return line;
}

std::vector<std::string> Draw(State* st, const v1::StudioStatus& status, const Screen& s) {
  std::vector<std::string> lines;
  std::lock_guard<std::mutex> lock(st->mu);
  char buf[256];
  const std::string lock_text = st->lock == "LOCKED" ? Paint(s, "32", st->lock) : Paint(s, "31;1", st->lock);
  std::snprintf(buf, sizeof buf, "duet monitor   house %s  %s  drift %+.2f ppm", st->timecode.c_str(),
                lock_text.c_str(), st->drift_ppm);
  lines.push_back(buf);
  if (status.has_current_take()) {
    const v1::Take& t = status.current_take();
    std::string state = v1::TakeState_Name(t.state()).substr(std::string("TAKE_STATE_").size());
    std::string elapsed;
    if (t.has_start() && status.has_house_timecode() && t.start().rate().num() > 0) {
      const double fps = static_cast<double>(t.start().rate().num()) / static_cast<double>(t.start().rate().den());
      const double secs = static_cast<double>(status.house_timecode().frame() - t.start().frame()) / fps;
      if (secs >= 0) {
        std::snprintf(buf, sizeof buf, "  elapsed %02d:%04.1f", static_cast<int>(secs) / 60, std::fmod(secs, 60.0));
        elapsed = buf;
      }
    }
    lines.push_back("take  " + t.id() + "  " + (state == "RECORDING" ? Paint(s, "31;1", state) : state) +
                    (t.has_start() ? "  start " + t.start().label() : "") + elapsed);
  } else {
    lines.push_back("take  none armed" +
                    (status.has_last_take() ? "   last " + status.last_take().id() + " " +
                                                  v1::TakeState_Name(status.last_take().state()).substr(11)
                                            : std::string()));
  }
  lines.push_back("");
  const int bar_cells = std::max(20, s.width - 48);
  std::vector<const MicView*> order;
  for (const auto& [key, m] : st->mics) order.push_back(&m);
  // By actor, the main microphone first.
  std::sort(order.begin(), order.end(), [](const MicView* a, const MicView* b) {
    return std::make_tuple(a->actor, a->mic != "main", a->mic) < std::make_tuple(b->actor, b->mic != "main", b->mic);
  });
  for (const MicView* mp : order) {
    const MicView& m = *mp;
    std::snprintf(buf, sizeof buf, "%-2s %-6s ", m.actor.c_str(), m.mic.c_str());
    std::string line = buf + Bar(m, bar_cells, s) + " " + Db(m.rms_dbfs) + " dB  pk" + Db(m.peak_hold_dbfs);
    if (m.live) line += " " + Paint(s, "1", "LIVE");
    if (m.clipping) line += " " + Paint(s, "41;37;1", "CLIP");
    lines.push_back(line);
  }
  if (st->mics.empty()) lines.push_back(st->meters_error.empty() ? "(waiting for meters)" : "meters: " + st->meters_error);
  lines.push_back("");
  for (const v1::Device& d : status.devices()) {
    const std::string health = d.health() == v1::DEVICE_HEALTH_OK       ? Paint(s, "32", "ok")
                               : d.health() == v1::DEVICE_HEALTH_LOST   ? Paint(s, "31;1", "LOST")
                                                                        : Paint(s, "33", "DEGRADED");
    std::snprintf(buf, sizeof buf, "%-12s ", d.id().c_str());
    lines.push_back(buf + health + (d.health() == v1::DEVICE_HEALTH_OK ? "" : "  " + d.detail()));
  }
  // GiB, as `status` says it.
  std::snprintf(buf, sizeof buf, "disk %.1f GiB free   this console missed %llu meter updates",
                static_cast<double>(status.disk().free_bytes()) / (1 << 30), st->missed);
  lines.push_back(buf);
  return lines;
}

}  // namespace

int RunMonitor(const std::shared_ptr<grpc::Channel>& channel, const MonitorArgs& args) {
  OnInterrupt([] {});  // from the start: the loop below sees Interrupted() and ends cleanly
  auto studio = v1::Studio::NewStub(channel);
  auto monitor = v1::Monitor::NewStub(channel);
  {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    v1::StudioStatus st;
    if (auto s = studio->GetStatus(&ctx, {}, &st); !s.ok()) {
      OnInterrupt(nullptr);
      if (Interrupted()) return 0;
      std::fprintf(stderr, "duetctl: cannot reach duetd: %s\n", s.error_message().c_str());
      return 3;
    }
  }
  State state;
  grpc::ClientContext meters_ctx, tc_ctx;
  std::thread meters([&] { ReadMeters(monitor.get(), &meters_ctx, &state, args.actor); });
  std::thread timecode([&] { ReadTimecode(monitor.get(), &tc_ctx, &state); });
  const Screen screen = args.json ? Screen{} : DetectScreen();
  if (screen.tty) std::fputs("\033[?25l\033[2J", stdout);  // hide the cursor, clear once
  int code = 0;
  for (int n = 0; args.refreshes == 0 || n < args.refreshes; ++n) {
    // Short sleeps, so that Ctrl-C ends the view within 50 ms.
    for (int slept = 0; slept < (n == 0 ? 400 : 200) && !Interrupted(); slept += 50) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    if (Interrupted()) break;
    {
      std::lock_guard<std::mutex> lock(state.mu);
      if (state.meters_refused) {
        std::fprintf(stderr, "duetctl: %s\n", state.meters_error.c_str());
        code = 1;
        break;
      }
    }
    v1::StudioStatus status;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(2));
    if (auto s = studio->GetStatus(&ctx, {}, &status); !s.ok()) {
      std::fprintf(stderr, "%sduetctl: duetd went away: %s\n", screen.tty ? "\n" : "", s.error_message().c_str());
      code = 3;
      break;
    }
    {
      std::lock_guard<std::mutex> lock(state.mu);
      if (state.meters_ended) {
        std::fprintf(stderr, "%sduetctl: duetd went away: the meters stream ended%s%s\n", screen.tty ? "\n" : "",
                     state.meters_error.empty() ? "" : ": ", state.meters_error.c_str());
        code = 3;
        break;
      }
    }
    if (args.json) {
      std::fputs((JsonFrame(&state, status) + "\n").c_str(), stdout);
      std::fflush(stdout);
      continue;
    }
    std::vector<std::string> lines = Draw(&state, status, screen);
    if (static_cast<int>(lines.size()) > screen.height) lines.resize(static_cast<size_t>(screen.height));
    std::string out = screen.tty ? "\033[H" : "";
    for (const std::string& l : lines) {
      // Colour codes are not printed columns; cut plain lines only.
      out += (screen.color ? l : Fit(l, screen.width)) + (screen.tty ? "\033[K\n" : "\n");
    }
    if (screen.tty) out += "\033[J";
    if (!screen.tty) out += "\n";
    std::fputs(out.c_str(), stdout);
    std::fflush(stdout);
  }
  if (screen.tty) std::fputs("\033[?25h", stdout);
  meters_ctx.TryCancel();
  tc_ctx.TryCancel();
  meters.join();
  timecode.join();
  OnInterrupt(nullptr);
  return code;
}

}  // namespace duet::ctl
