#include "daemon/config_schema.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "daemon/config.h"
#include "daemon/core/take_times.h"
#include "sim/sim_backends.h"

namespace duet {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

// 3 for 3.0, 0.05 for 0.05: as the guide writes numbers.
std::string Num(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return absl::StrCat(static_cast<int64_t>(v));
  return absl::StrFormat("%g", v);
}
json JNum(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e15) return json(static_cast<int64_t>(v));
  return json(v);
}
std::string Code(const std::string& s) { return absl::StrCat("`", s, "`"); }

}  // namespace

std::vector<ConfigKey> ConfigSchema() {
  const StudioConfig d = DefaultStudioConfig();
  const StudioConfig calm = CalmStudioConfig();
  // The generic keys' defaults are the parser's; the simulated devices' are the sim family's.
  const ActorConfig& a = d.actors[0];
  const ActorConfig& b = d.actors[1];
  const sim::SimSettings& sim_d = sim::SettingsIn(d.families);
  const sim::SimSettings& sim_calm = sim::SettingsIn(calm.families);
  const sim::RigLies& lies_a = sim_d.actors[0];
  const sim::RigLies& lies_b = sim_d.actors[1];
  const sim::RigLies& calm_a = sim_calm.actors[0];
  const sim::RigLies& calm_b = sim_calm.actors[1];
  const StudioOptions& o = d.options;
  std::vector<ConfigKey> k;
  const auto add = [&k](std::string path, json example, json hardware, std::string def, std::string meaning,
                        std::string backend = "", std::string not_in = "") {
    k.push_back({std::move(path), std::move(backend), std::move(example), std::move(hardware), std::move(def),
                 std::move(meaning), std::move(not_in)});
  };
  const auto pair = [](json x, json y) { return json::array({std::move(x), std::move(y)}); };

  add("root", d.root, d.root, Code(d.root), "the folder take bundles go to (`--root` overrides it)");
  add("listen", d.listen, d.listen, Code(d.listen), "the gRPC address (`--listen` overrides it); off loopback only with tokens, and TLS unless `--insecure`");
  add("tls.cert", nullptr, "/etc/duet/tls/duetd.crt", "absent (plain text)", "PEM file: TLS on the gRPC port, with `tls.key` ([security.md](security.md))");
  add("tls.key", nullptr, "/etc/duet/tls/duetd.key", "absent", "PEM file: the certificate's private key");
  add("tls.client_ca", nullptr, "/etc/duet/tls/consoles-ca.crt", "absent", "PEM file: consoles must present a certificate it signed");
  add("auth.tokens", nullptr, "/etc/duet/tokens", "absent (no token asked; loopback only)",
      "the token file `duetctl token new --role observer\\|operator\\|admin --file FILE` appends to (hashes and roles, mode 0600)");
  add("preroll_s", JNum(o.preroll_s), JNum(o.preroll_s), Num(o.preroll_s), "history kept per stream, 1-60 s (also bounds how far in the past `take start --at` may be)");
  add("device_timeout_s", JNum(o.device_timeout_s), JNum(o.device_timeout_s), Num(o.device_timeout_s),
      "a stream silent this long is reported lost; past a stop it ends with a `device_lost` gap");
  add("fit_window_s", JNum(o.fit_window_s), JNum(o.fit_window_s), Num(o.fit_window_s), "clock-fit history of every stream and of the house clock (one window, so a cut compares lines fitted over the same span), 2-600 s");
  add("default_lead_ms", o.default_lead_ms, o.default_lead_ms, Num(o.default_lead_ms), "lead time of `take start` without `--at`, 1-60000 ms");
  add("max_take_s", JNum(o.max_take_s), JNum(o.max_take_s), absl::StrCat(Num(o.max_take_s), " (", DurationText(o.max_take_s), ")"),
      "the longest take, from `preroll_s` + 2 to 43200 s: a stop further after the start is refused, and a take given no stop stops itself there");
  add("reserve_bytes", o.reserve_bytes, o.reserve_bytes, Num(static_cast<double>(o.reserve_bytes)),
      "space each take reserves, released when the disk fills so the bundle can be closed, 0-17179869184");
  add("fault_write_budget_bytes", o.write_budget_bytes, nullptr, Num(static_cast<double>(o.write_budget_bytes)), "testing: bytes after which every bundle write fails with ENOSPC (-1: off)");
  add("disk.reserve_mb", JNum(static_cast<double>(o.disk_reserve_bytes >> 20)), JNum(static_cast<double>(o.disk_reserve_bytes >> 20)),
      Num(static_cast<double>(o.disk_reserve_bytes >> 20)),
      "the disk guard: MiB kept free on the take root's filesystem; a take is stopped cleanly (`stop_reason: low_disk`) 5 s before it would reach them, with warning events at 10 and 2 minutes left");
  add("disk.min_take_s", JNum(o.min_take_s), JNum(o.min_take_s), Num(o.min_take_s),
      "the disk guard: `take start` is refused (and readiness and `take arm` say so) when fewer seconds than this (or the shot's `planned_s`) are left above the reserve, 0-43200");
  add("disk.guard", o.disk_guard, nullptr, o.disk_guard ? "true" : "false",
      "the disk guard on; `false` only to let a take run into a full disk (tests of that path)");
  add("offload.targets", nullptr, json::array({"/mnt/nas/duet"}), "absent (no offload)",
      "folders (a mounted NAS, a second disk; absolute, never made by duetd) each finished take is copied to in the background, every file fsynced, read back and checked against take.json before it counts");
  add("offload.max_mb_per_s", nullptr, JNum(o.offload.max_bytes_per_s / 1e6), Num(o.offload.max_bytes_per_s / 1e6),
      "the offload's bandwidth cap (MB/s of everything it reads and writes; 0: none); it also runs in the idle I/O class");
  add("offload.free_below_gb", nullptr, 0, "0 (off)",
      "retention: while the take root has less free than this, the local copies of takes verified on every target are freed, oldest first, never today's session (take.json and released.json stay)");
  add("offload.retry_max_s", nullptr, JNum(o.offload.retry_max_s), Num(o.offload.retry_max_s),
      "a failed copy (a target gone, a write failing) is tried again after 1 s, doubling up to this");
  add("take_name", o.take_name.text(), o.take_name.text(), Code(o.take_name.text()),
      "how a take's folder is named: literal text and fields, `{slate}`, `{shot}`, any scenario key (`{relationship}`, `{emotion}`, ...) and the take number `{take}` (`{take:03}`: at least three digits), which it needs once; a field value a folder name may not hold refuses the arm");
  add("fault_kill_before_catalog", o.kill_before_catalog, nullptr, "\"\" (off)", "testing: duetd SIGKILLs itself right after a take.json reaches this state, before the take catalog hears of it (the next start repairs the catalog)");
  add("fault_write_mb_s", 0, nullptr, "0 (off)", "testing: a disk this slow (MB/s, one queue for every file; writes under 64 KiB take their share without waiting, as the kernel throttles the heaviest writer)");
  const BundleCompression& bc = o.compression;
  add("compression.color", mcap::CompressionConfigName(bc.color), mcap::CompressionConfigName(bc.color), Code(mcap::CompressionConfigName(bc.color)),
      "MCAP chunk codec of the color stream: `none`, `zstd`, `lz4` (compression runs on each stream's writer thread, never on capture)");
  add("compression.depth", mcap::CompressionConfigName(bc.depth), mcap::CompressionConfigName(bc.depth), Code(mcap::CompressionConfigName(bc.depth)), "of the depth stream");
  add("compression.face", mcap::CompressionConfigName(bc.face), mcap::CompressionConfigName(bc.face), Code(mcap::CompressionConfigName(bc.face)), "of the face stream");
  add("compression.mocap", mcap::CompressionConfigName(bc.mocap), mcap::CompressionConfigName(bc.mocap), Code(mcap::CompressionConfigName(bc.mocap)), "of the mocap stream");
  add("compression.zstd_level", bc.zstd_level, bc.zstd_level, Num(bc.zstd_level), "1-19");
  const DeviceLogOptions& dl = o.device_log;
  add("device_log.enabled", dl.always, dl.always, dl.always ? "true" : "false",
      "every take gets `devicelog/`, what each device read at its seams before parsing, for replay ([bundle-format.md](bundle-format.md#device-logs-devicelog)); `device_log: true` is the same. `duetctl take arm --device-log` logs one take without it");
  add("device_log.preroll_s", JNum(std::max(o.preroll_s, o.fit_window_s)), JNum(std::max(o.preroll_s, o.fit_window_s)),
      "the larger of `preroll_s` and `fit_window_s`", "records kept from before a take, 0-600 s");
  add("device_log.max_preroll_mb", dl.max_preroll_bytes >> 20, dl.max_preroll_bytes >> 20, Num(static_cast<double>(dl.max_preroll_bytes >> 20)), "the rolling window's cap, 1-65536 MiB");
  add("device_log.compression", mcap::CompressionConfigName(dl.compression), mcap::CompressionConfigName(dl.compression),
      Code(mcap::CompressionConfigName(dl.compression)), "the logs' MCAP chunk codec");

  add("house.backend", d.house.backend, "ltc", Code(d.house.backend), "`sim`, `ltc`, `mtc`, `hid` ([backend-timecode.md](backend-timecode.md)); each backend refuses keys that are not its own");
  add("house.rate", d.house_rate.ToString(), d.house_rate.ToString(), absl::StrCat(Code(d.house_rate.ToString()), " (a number is read as a string)"),
      "`23.976`, `24`, `25`, `29.97df`, `29.97ndf`, `30`, `50`, `59.94df`, `59.94ndf`, `60` (`29.97` and `59.94` alone are non-drop)");
  add("house.drift_ppm", JNum(sim_d.world.house.drift_ppm), nullptr, absl::StrCat(Num(sim_d.world.house.drift_ppm), " (calm 0)"), "the simulated generator's drift against true time", "sim");
  add("house.jitter_ms", JNum(sim_d.world.house.jitter_ms), nullptr, absl::StrCat(Num(sim_d.world.house.jitter_ms), " (calm ", Num(sim_calm.world.house.jitter_ms), ")"),
      "half-width of its readings' jitter", "sim");
  add("house.pcm", nullptr, "hw:CARD=USB,DEV=0", "—", "the ALSA capture PCM carrying LTC", "ltc");
  add("house.channel", nullptr, 0, "0", "its 0-based channel", "ltc");
  add("house.sample_rate", nullptr, 48000, "48000", "the PCM's sample rate", "ltc");
  add("house.format", nullptr, "S24_3LE", "`S24_3LE`", "the PCM's sample format", "ltc");
  add("house.rawmidi", nullptr, nullptr, "—", "the ALSA rawmidi port carrying MIDI timecode (`hw:2,0,0`)", "mtc", "house has one backend: the hardware example uses ltc");
  add("house.hid", nullptr, nullptr, "—", "the HID timecode reader as `vid:pid[:serial]` (hex)", "hid", "house has one backend: the hardware example uses ltc");
  add("house.hid_report", nullptr, nullptr, "—",
      "`{\"id\": 1, \"hours\": 1, \"minutes\": 2, \"seconds\": 3, \"frames\": 4, \"flags\": 5}`: report id and byte offsets; flags bit 0 drop-frame, bit 1 generator locked",
      "hid", "house has one backend: the hardware example uses ltc");
  add("ltc_out.backend", nullptr, "alsa", "absent (off)", "house timecode as LTC on an ALSA playback PCM, to jam cameras and recorders ([backend-timecode.md](backend-timecode.md)); `alsa`");
  add("ltc_out.pcm", nullptr, "hw:CARD=USB,DEV=0", "—", "the playback PCM", "alsa");
  add("ltc_out.channel", nullptr, 1, "0", "the channel LTC goes out on", "alsa");
  add("ltc_out.channels", nullptr, 2, "1", "the PCM's channels", "alsa");
  add("ltc_out.rate", nullptr, 48000, "48000", "its sample rate", "alsa");
  add("ltc_out.volume_dbfs", nullptr, -18, "-18", "LTC level", "alsa");

  add("actors[].name", pair(a.name, b.name), pair("A", "B"), "A, B", "the actor's name (letters, digits, `_`, `-`, `.`): streams are `<name>/color`, ...");
  add("actors[].color_width", pair(a.color.width, b.color.width), pair(1280, 1280), absl::StrCat(a.color.width), "color picture width (2-8192; the sim rig at least 512, for its burnt-in numbers)");
  add("actors[].color_height", pair(a.color.height, b.color.height), pair(720, 720), absl::StrCat(a.color.height), "color picture height (2-8192; the sim at least 32)");
  add("actors[].color_rate", pair(a.color.rate.ToString(), b.color.rate.ToString()), pair(30, 30), "twice the house rate",
      "color (and the simulated face) frame rate: an integer multiple or divisor of the house rate, in any spelling `house.rate` takes");
  add("actors[].depth_width", pair(a.depth.width, b.depth.width), pair(848, 848), absl::StrCat(a.depth.width), "depth picture width");
  add("actors[].depth_height", pair(a.depth.height, b.depth.height), pair(480, 480), absl::StrCat(a.depth.height), "depth picture height");
  add("actors[].depth_rate", pair(a.depth.rate.ToString(), b.depth.rate.ToString()), pair(30, 30), "the house rate", "depth frame rate (as `color_rate`)");
  add("actors[].audio_rate", pair(a.audio_rate, b.audio_rate), pair(48000, 48000), absl::StrCat(a.audio_rate), "the microphones' sample rate, 8000-192000 (audio is exempt from the house-rate rule)");
  add("actors[].audio_drift_ppm", pair(JNum(lies_a.audio_drift_ppm), JNum(lies_b.audio_drift_ppm)), nullptr,
      absl::StrCat("A ", absl::StrFormat("%+g", lies_a.audio_drift_ppm), ", B ", absl::StrFormat("%+g", lies_b.audio_drift_ppm), " (calm ",
                   absl::StrFormat("%+g", calm_a.audio_drift_ppm), ", ", absl::StrFormat("%+g", calm_b.audio_drift_ppm), ")"),
      "the rig's audio clock against true time (each rig drifts its own way)", "sim");
  add("actors[].audio_jitter_ms", pair(JNum(lies_a.audio_jitter_ms), JNum(lies_b.audio_jitter_ms)), nullptr,
      absl::StrCat(Num(lies_a.audio_jitter_ms), " (calm ", Num(calm_a.audio_jitter_ms), ")"), "spread of the audio periods' timestamps", "sim");
  add("actors[].frame_jitter_ms", pair(JNum(lies_a.frame_jitter_ms), JNum(lies_b.frame_jitter_ms)), nullptr,
      absl::StrCat(Num(lies_a.frame_jitter_ms), " (calm ", Num(calm_a.frame_jitter_ms), ")"), "spread of the video, depth and face timestamps", "sim");
  add("actors[].frame_latency_ms", pair(JNum(lies_a.frame_latency_ms), JNum(lies_b.frame_latency_ms)), nullptr,
      absl::StrCat(Num(lies_a.frame_latency_ms), " (calm ", Num(calm_a.frame_latency_ms), ")"), "color timestamps this much after the exposure (depth 0.8x, face 1.3x)", "sim");
  add("actors[].voice_pitch_hz", pair(JNum(lies_a.voice_pitch_hz), JNum(lies_b.voice_pitch_hz)), nullptr,
      absl::StrCat("A ", Num(lies_a.voice_pitch_hz), ", B ", Num(lies_b.voice_pitch_hz)), "the simulated voice", "sim");
  add("actors[].skeleton_bvh", nullptr, nullptr, "absent (the studio skeleton)",
      "a BVH whose hierarchy, offsets and channels export/<actor>.bvh is written on; its joint names are the mocap objects' names after `<actor>_`",
      "", "it names a file the parser reads");
  add("actors[].rig_usb", nullptr, pair("8086:0b07:RIG-A-SERIAL", "8086:0b07:RIG-B-SERIAL"), "absent",
      "the rig's USB device as `\"vid:pid:serial\"`: followed through USB hotplug (its departure and return are events, a return re-opens the camera at once); names the camera when `video.device` is absent ([backend-v4l2.md](backend-v4l2.md))");
  add("actors[].mics.backend", pair("sim", "sim"), pair("alsa", "alsa"), "`sim`", "`sim` (the simulated rig's own microphones) or `alsa` ([backend-alsa.md](backend-alsa.md))");
  add("actors[].mics.rate", nullptr, pair(48000, 48000), "the actor's `audio_rate`", "the microphones' sample rate (sets `audio_rate`)");
  add("actors[].mics.pcm", nullptr, pair("hw:CARD=RigA,DEV=0", "hw:CARD=RigB,DEV=0"), "—", "one capture PCM with both microphones (`\"rig\"`: the card on the actor's rig, found by its USB device)", "alsa");
  add("actors[].mics.channels", nullptr, pair(json{{"main", 0}, {"backup", 1}}, json{{"main", 0}, {"backup", 1}}), "`{\"main\": 0, \"backup\": 1}`",
      "each microphone's 0-based channel; `ltc`: a spare input of that interface carrying the house LTC, so the BWFs are cut on the interface's own sample clock (`start_cut: ltc` in `take.json`)", "alsa");
  add("actors[].mics.format", nullptr, pair("S24_3LE", "S24_3LE"), "`S24_3LE`", "`S24_3LE`, `S32_LE`, `S16_LE`, `FLOAT_LE`", "alsa");
  add("actors[].video.backend", pair("sim", "sim"), pair("v4l2", "v4l2"), "`sim`",
      "the head rig: `sim` (color and depth from a simulated camera through the V4L2 backend, and a face tracker) or `v4l2` (color and depth from a UVC camera; [backend-v4l2.md](backend-v4l2.md)); the `sim` microphones ride on the `sim` rig and stand alone beside a `v4l2` one");
  add("actors[].video.device", nullptr, pair("RIG-A-SERIAL", "RIG-B-SERIAL"), "the `rig_usb` serial", "the camera by USB serial or `/dev/videoN` path", "v4l2");
  add("actors[].video.color_format", nullptr, pair("MJPG", "MJPG"), "`MJPG`", "the color node's pixel format", "v4l2");
  add("actors[].video.depth_format", nullptr, pair("Z16", "Z16"), "`Z16`", "the depth node's pixel format", "v4l2");
  add("actors[].video.buffers", nullptr, pair(6, 6), "6", "mmap buffers per node, 2-32", "v4l2");
  add("actors[].video.watchdog_periods", nullptr, pair(10, 10), "10", "frame periods without a frame before the node is re-opened, 2-600", "v4l2");
  add("actors[].video.jpeg_quality", nullptr, pair(90, 90), "90", "quality of color re-encoded to JPEG (a camera without MJPG), 10-100", "v4l2");
  add("actors[].phone.backend", nullptr, pair("livelink", "livelink"), "absent (no phone)",
      "the actor's iPhone running Live Link Face: `livelink` ([backend-livelink.md](backend-livelink.md)) or `sim` (a simulated phone streaming to the same receiver, [backend-sim.md](backend-sim.md)); with a phone, the face stream comes from it");
  add("actors[].phone.osc", nullptr, pair("192.168.20.11:8000", "192.168.20.12:8000"), "— (required)", "`\"ip:port\"` of the app's OSC listener", "livelink");
  add("actors[].phone.reply_port", nullptr, pair(9001, 9002), "0 (any)", "where Duet hears the app's replies", "livelink");
  add("actors[].phone.livelink_port", nullptr, pair(11111, 11112), "11111", "where Duet hears its Live Link stream", "livelink");
  add("actors[].phone.battery_floor", nullptr, pair(0.25, 0.25), "0.2", "below this battery share the phone is not ready", "livelink");
  add("actors[].phone.confirm_timeout_ms", nullptr, pair(1000, 1000), "1000", "how long a record command waits for the app's confirm", "livelink");
  add("actors[].phone.retries", nullptr, pair(3, 3), "3", "record commands sent again without a confirm", "livelink");
  add("actors[].phone.udid", nullptr, pair("00008110-000A1B2C3D4E5F60", "00008110-000B1B2C3D4E5F61"), "absent",
      "the phone's UDID: its files over USB through libimobiledevice instead of the network", "livelink");
  add("actors[].phone.app_id", nullptr, pair("com.epicgames.LiveLinkFace", "com.epicgames.LiveLinkFace"), "`com.epicgames.LiveLinkFace`", "the app's bundle id", "livelink");

  add("mocap.backend", d.mocap.backend, "vicon", Code(d.mocap.backend), "`sim` (sim sender and the real receiver) or `vicon` (the receiver alone, for a real Tracker); each refuses keys that are not its own");
  add("mocap.rate", d.mocap_rate.ToString(), 120, "four times the house rate", "the mocap frame rate (as `color_rate`)");
  add("mocap.host", "127.0.0.1", "0.0.0.0", "`127.0.0.1`", "where the receiver binds");
  add("mocap.port", 0, 51001, "0", "its UDP port; 0 picks a free one (sim)");
  add("mocap.latency_ms", JNum(sim_d.mocap.latency_ms), nullptr, absl::StrCat(Num(sim_d.mocap.latency_ms), " (calm ", Num(sim_calm.mocap.latency_ms), ")"),
      "the Tracker's send delay after the frame's time", "sim");
  add("mocap.packet_jitter_ms", JNum(sim_d.mocap.packet_jitter_ms), nullptr,
      absl::StrCat(Num(sim_d.mocap.packet_jitter_ms), " (calm ", Num(sim_calm.mocap.packet_jitter_ms), ")"), "its spread around the delay", "sim");
  add("mocap.source", nullptr, "192.168.10.2", "any", "the Tracker's IP address; datagrams from any other address are ignored and counted", "vicon");
  add("triggers.vicon.send", nullptr, json::array({"192.168.10.2:30"}), "none",
      "list of `\"host:port\"` (Vicon's default port is 30): each take's start and stop go there as CaptureStart/CaptureStop ([backend-vicon.md](backend-vicon.md))");
  add("triggers.vicon.listen", nullptr, "0.0.0.0:30", "none", "`\"host:port\"`: a CaptureStart received there starts a take (arming one with its Name as slate), a CaptureStop stops it");
  add("triggers.vicon.database_path", nullptr, "D:/Shogun/InterAct", "`\"\"`", "the DatabasePath sent with each trigger");

  const sim::WorldConfig& w = sim_d.world;
  add("sim.seed", w.seed, nullptr, Num(w.seed), "the simulated studio's random seed");
  add("sim.clap_period_frames", w.clap_period_frames, nullptr, Num(static_cast<double>(w.clap_period_frames)), "a slate clap on every microphone each this many house frames");
  add("sim.clap_phase_frames", w.clap_phase_frames, nullptr, Num(static_cast<double>(w.clap_phase_frames)), "at this frame of the period");
  add("sim.turn_seconds", JNum(w.turn_seconds), nullptr, Num(w.turn_seconds), "dialogue: A speaks this long, then B");
  add("sim.start_timecode", nullptr, nullptr, "the time of day", "the simulated generator's label at start-up (`\"23:59:50:00\"` rehearses a take across midnight)",
      "", "it is the time of day unless a rehearsal sets it");
  add("sim.calm", false, nullptr, "false", "true: the calm simulated studio (latency-only jitter; no latency, outliers, counter jumps or drift of the house generator); the other sim keys then start from the calm values");
  add("sim.two_sided_jitter", w.hostility.two_sided, nullptr, w.hostility.two_sided ? "true" : "false", "the sim's devices jitter both ways around their latency");
  add("sim.outlier_rate", JNum(w.hostility.outlier_rate), nullptr, Num(w.hostility.outlier_rate), "the share of timestamps 5-30 ms late, 0-0.5");
  add("sim.early_rate", JNum(w.hostility.early_rate), nullptr, Num(w.hostility.early_rate), "the share 1-3 ms early, 0-0.5");
  add("sim.counter_jump_s", JNum(w.hostility.counter_jump_s), nullptr, Num(w.hostility.counter_jump_s), "mean seconds between a frame counter's restarts from 0 (0: never)");
  add("sim.random_counters", w.hostility.random_counters, nullptr, w.hostility.random_counters ? "true" : "false",
      "counters start anywhere (color just before its 32-bit wrap, depth 16-bit, face 8-bit)");
  return k;
}

namespace {

// Sets `value` at `path` ("a.b.c"; "actors[].x" per actor from a two-value array).
void Put(ordered_json* root, const std::string& path, const json& value) {
  std::vector<std::string> parts = absl::StrSplit(path, '.');
  if (parts[0] == "actors[]") {
    ordered_json& actors = (*root)["actors"];
    if (!actors.is_array()) actors = ordered_json::array();
    for (size_t i = 0; i < value.size(); ++i) {
      while (actors.size() <= i) actors.push_back(ordered_json::object());
      ordered_json* at = &actors[i];
      for (size_t p = 1; p + 1 < parts.size(); ++p) at = &(*at)[parts[p]];
      (*at)[parts.back()] = value[i];
    }
    return;
  }
  ordered_json* at = root;
  for (size_t p = 0; p + 1 < parts.size(); ++p) at = &(*at)[parts[p]];
  (*at)[parts.back()] = value;
}

ordered_json Build(bool hardware) {
  ordered_json out = ordered_json::object();
  for (const ConfigKey& k : ConfigSchema()) {
    const json& v = hardware ? k.hardware : k.example;
    if (!v.is_null()) Put(&out, k.path, v);
  }
  return out;
}

}  // namespace

nlohmann::ordered_json ExampleConfig() { return Build(false); }
nlohmann::ordered_json HardwareExampleConfig() { return Build(true); }

std::string ConfigFileText(const nlohmann::ordered_json& config) { return config.dump(2) + "\n"; }

std::string ConfigTableMarkdown() {
  std::string out = "| key | default | meaning |\n|---|---|---|\n";
  for (const ConfigKey& k : ConfigSchema()) {
    const std::string who = k.backend.empty() ? "" : absl::StrCat(k.backend, ": ");
    absl::StrAppend(&out, "| `", k.path, "` | ", k.default_text, " | ", who, k.meaning, " |\n");
  }
  return out;
}

}  // namespace duet
