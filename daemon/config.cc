#include "daemon/config.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <ctime>
#include <limits>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "daemon/backends.h"
#include "duet/drivers/config_block.h"
#include "sim/sim_backends.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/usb.h"
#include "duet/motion/bvh.h"
#include "nlohmann/json.hpp"

namespace duet {
namespace {

using nlohmann::json;

// A stream rate as house.rate is written: 60, "60", 59.94, "59.94", 119.88, "60000/1001". A
// decimal that is a whole rate times 1000/1001 (29.97, 59.94, 119.88, 23.976) is exactly that;
// any other decimal must be exact in thousandths (12.5 is 25/2).
absl::StatusOr<Rational> ParseRate(const json& v) {
  // Positive, and small enough that products of two rates stay in 64 bits.
  constexpr int64_t kMax = 10'000'000;
  const auto bad = [&v] {
    return absl::InvalidArgumentError(absl::StrCat("bad rate ", v.dump(), ": a positive rate such as 60, 59.94, \"29.97\" or \"60000/1001\""));
  };
  auto checked = [&v](int64_t num, int64_t den) -> absl::StatusOr<Rational> {
    if (num <= 0 || den <= 0 || num > kMax || den > kMax) {
      return absl::InvalidArgumentError(
          absl::StrCat("bad rate ", v.dump(), ": numerator and denominator must be 1-", kMax));
    }
    const int64_t g = std::gcd(num, den);
    return Rational{num / g, den / g};
  };
  const auto decimal = [&](double x) -> absl::StatusOr<Rational> {
    if (!std::isfinite(x) || x <= 0 || x > kMax) return bad();
    if (x == std::floor(x)) return checked(static_cast<int64_t>(x), 1);
    const double whole = x * 1001.0 / 1000.0;  // 59.94 -> 60.00
    if (std::fabs(whole - std::round(whole)) < 0.005 * std::max(1.0, x / 100)) {
      return checked(static_cast<int64_t>(std::round(whole)) * 1000, 1001);
    }
    const double milli = x * 1000;
    if (std::fabs(milli - std::round(milli)) < 1e-6) return checked(static_cast<int64_t>(std::round(milli)), 1000);
    return bad();
  };
  if (v.is_number_integer()) return checked(v.get<int64_t>(), 1);
  if (v.is_number_float()) return decimal(v.get<double>());
  if (!v.is_string()) return bad();
  const std::string s = v.get<std::string>();
  if (const size_t slash = s.find('/'); slash != std::string::npos) {
    int64_t num = 0, den = 1;
    if (absl::SimpleAtoi(s.substr(0, slash), &num) && absl::SimpleAtoi(s.substr(slash + 1), &den)) return checked(num, den);
    return bad();
  }
  int64_t whole = 0;
  if (absl::SimpleAtoi(s, &whole)) return checked(whole, 1);
  double x = 0;
  if (s.find_first_not_of("0123456789.") == std::string::npos && absl::SimpleAtod(s, &x)) return decimal(x);
  return bad();
}

// `factor` times the house rate, in its 1000/1001 family: 2x 29.97df is 60000/1001.
Rational HouseMultiple(const FrameRate& house, int64_t factor) {
  const int64_t num = house.num() * factor, den = house.den();
  const int64_t g = std::gcd(num, den);
  return Rational{num / g, den / g};
}

// The stream rates a rig and the mocap take when the config names none: color (and the face it
// carries) at twice the house rate, depth at the house rate, mocap at four times it.
void DefaultRatesFromHouse(const FrameRate& house, sim::RigConfig* rig) {
  rig->color_rate = HouseMultiple(house, 2);
  rig->depth_rate = HouseMultiple(house, 1);
}

std::set<std::string>* keys_read = nullptr;  // RecordConfigKeysRead

// Reads known keys from `obj` and refuses the others, so a typo is an error, not a default.
class Reader {
 public:
  Reader(const json& obj, std::string where) : obj_(obj), where_(std::move(where)) {}
  template <typename T>
  void Get(const char* key, T* out) {
    seen_.insert(key);
    if (!status_.ok() || !obj_.contains(key)) return;
    if (!config_block::FitsIntegral<T>(obj_.at(key))) {
      status_ = absl::InvalidArgumentError(absl::StrCat(where_, ".", key, ": must be an integer from ",
                                                        std::numeric_limits<T>::min(), " to ",
                                                        std::numeric_limits<T>::max()));
      return;
    }
    try {
      *out = obj_.at(key).get<T>();
    } catch (const json::exception& e) {
      status_ = absl::InvalidArgumentError(absl::StrCat(where_, ".", key, ": ", e.what()));
    }
  }
  void GetRate(const char* key, Rational* out) {
    seen_.insert(key);
    if (!status_.ok() || !obj_.contains(key)) return;
    auto r = ParseRate(obj_.at(key));
    if (!r.ok()) status_ = absl::InvalidArgumentError(absl::StrCat(where_, ".", key, ": ", r.status().message()));
    else *out = *r;
  }
  const json* Child(const char* key) {
    seen_.insert(key);
    return obj_.contains(key) ? &obj_.at(key) : nullptr;
  }
  absl::Status Finish() {
    if (keys_read != nullptr) {
      // "actors[1].mics" -> "actors[].mics"; the top level is "config".
      std::string block = where_ == "config" ? "" : where_ + ".";
      for (size_t open = block.find('['); open != std::string::npos; open = block.find('[', open + 1)) {
        const size_t close = block.find(']', open);
        if (close != std::string::npos) block.erase(open + 1, close - open - 1);
      }
      for (const std::string& k : seen_) keys_read->insert(block + k);
    }
    if (!status_.ok()) return status_;
    if (!obj_.is_object()) return absl::InvalidArgumentError(absl::StrCat(where_, " must be an object"));
    for (auto it = obj_.begin(); it != obj_.end(); ++it) {
      if (!seen_.count(it.key())) {
        return absl::InvalidArgumentError(absl::StrCat("unknown config key ", where_, ".", it.key()));
      }
    }
    return absl::OkStatus();
  }

 private:
  const json& obj_;
  std::string where_;
  std::set<std::string> seen_;
  absl::Status status_;
};

}  // namespace

sim::RigConfig DefaultRigConfig(size_t index, bool calm) {
  sim::RigConfig r;
  r.actor = index == 0 ? "A" : index == 1 ? "B" : absl::StrCat("P", index);
  r.voice_pitch_hz = index % 2 ? 200 : 130;
  r.audio_drift_ppm = (index % 2 ? -1.0 : 1.0) * (calm ? (index % 2 ? 30 : 50) : (index % 2 ? 70 : 85));
  if (calm) sim::Calm(&r);
  return r;
}

namespace {

// A backend block's `backend` name, `fallback` when absent.
absl::StatusOr<std::string> BackendOf(const json& block, const std::string& where, const std::string& fallback) {
  if (!block.is_object()) return absl::InvalidArgumentError(where + " must be an object");
  if (!block.contains("backend")) return fallback;
  if (!block.at("backend").is_string()) return absl::InvalidArgumentError(where + ".backend must be a string");
  return block.at("backend").get<std::string>();
}

// 17179869184, not 1.71799e+10; 0.5 as 0.5.
std::string Number(double v) {
  if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 9e15) return absl::StrCat(static_cast<int64_t>(v));
  return absl::StrFormat("%.10g", v);
}

absl::Status CheckRange(const std::string& key, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    return absl::InvalidArgumentError(absl::StrCat(key, " must be ", Number(lo), "-", Number(hi), " (got ", Number(v), ")"));
  }
  return absl::OkStatus();
}

// r / R = (r.num * R.den) / (r.den * R.num) is an integer or the inverse of one.
bool RatioOk(const Rational& r, const FrameRate& house) {
  const __int128 a = static_cast<__int128>(r.num) * house.den();
  const __int128 b = static_cast<__int128>(r.den) * house.num();
  return a > 0 && (a % b == 0 || b % a == 0);
}

}  // namespace

void RecordConfigKeysRead(std::set<std::string>* keys) { keys_read = keys; }

StudioConfig DefaultStudioConfig() {
  StudioConfig c;
  c.world.house.rate = FrameRate::Parse("30").value();
  c.rigs = {DefaultRigConfig(0, false), DefaultRigConfig(1, false)};
  c.options.device_log.config_json = "{}";
  return c;
}

StudioConfig CalmStudioConfig() {
  StudioConfig c = DefaultStudioConfig();
  MakeCalm(&c);
  c.options.device_log.config_json = R"({"sim": {"calm": true}})";
  return c;
}

void MakeCalm(StudioConfig* c) {
  sim::Calm(&c->world);
  for (size_t i = 0; i < c->rigs.size(); ++i) {
    const sim::RigConfig calm = DefaultRigConfig(i, true);
    c->rigs[i].audio_drift_ppm = calm.audio_drift_ppm;
    sim::Calm(&c->rigs[i]);
  }
  sim::Calm(&c->mocap);
}

absl::Status ValidateStudioConfig(const StudioConfig& c) {
  const FrameRate& house = c.world.house.rate;
  if (c.rigs.empty()) return absl::InvalidArgumentError("no actors configured");
  // Every stream whose rate does not divide into house frames, named at once.
  std::vector<std::string> mismatched;
  for (const sim::RigConfig& r : c.rigs) {
    if (!RatioOk(r.color_rate, house)) mismatched.push_back(absl::StrCat(r.actor, " color ", r.color_rate.ToString()));
    if (!RatioOk(r.depth_rate, house)) mismatched.push_back(absl::StrCat(r.actor, " depth ", r.depth_rate.ToString()));
  }
  if (!RatioOk(c.mocap.rate, house)) mismatched.push_back(absl::StrCat("mocap ", c.mocap.rate.ToString()));
  if (!mismatched.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("stream rates must be a whole multiple or divisor of the house rate ",
                                                   house.ToString(), ": ", absl::StrJoin(mismatched, ", ")));
  }
  std::set<std::string> names;
  for (size_t i = 0; i < c.rigs.size(); ++i) {
    const sim::RigConfig& r = c.rigs[i];
    const bool sim_video = i >= c.rig_backends.size() || c.rig_backends[i] == "sim";
    if (absl::Status s = ValidateSlate(r.actor); !s.ok() || r.actor.find(' ') != std::string::npos) {
      return absl::InvalidArgumentError(absl::StrCat("bad actor name '", r.actor, "'"));
    }
    if (!names.insert(r.actor).second) return absl::InvalidArgumentError(absl::StrCat("actor ", r.actor, " twice"));

    // Audio is exempt: 48 kHz on a 29.97 house clock is 1601.6 samples a frame, and the audio
    // fit aligns it to the sample anyway.
    if (r.audio_rate < 8000 || r.audio_rate > 192000) {
      return absl::InvalidArgumentError(absl::StrCat(r.actor, ": audio_rate must be 8000-192000"));
    }
    // The simulated rig burns numbers into its pictures; a camera only needs a picture.
    if (sim_video && (r.color_width < 512 || r.color_height < 32 || r.depth_width < 2 || r.depth_height < 1)) {
      return absl::InvalidArgumentError(absl::StrCat(r.actor, ": color must be >= 512x32 (burnt-in numbers), depth >= 2x1"));
    }
    if (r.color_width < 2 || r.color_height < 2 || r.depth_width < 2 || r.depth_height < 1 || r.color_width > 8192 ||
        r.color_height > 8192 || r.depth_width > 8192 || r.depth_height > 8192) {
      return absl::InvalidArgumentError(absl::StrCat(r.actor, ": color and depth sizes must be 2x2 to 8192x8192"));
    }
    if (std::abs(r.audio_drift_ppm) > 1000) return absl::InvalidArgumentError("audio drift beyond 1000 ppm");
    DUET_RETURN_IF_ERROR(CheckRange(r.actor + ": audio_jitter_ms", r.audio_jitter_ms, 0, 50));
    DUET_RETURN_IF_ERROR(CheckRange(r.actor + ": frame_jitter_ms", r.frame_jitter_ms, 0, 50));
    DUET_RETURN_IF_ERROR(CheckRange(r.actor + ": frame_latency_ms", r.frame_latency_ms, 0, 50));
  }
  const sim::Hostility& h = c.world.hostility;
  DUET_RETURN_IF_ERROR(CheckRange("house.drift_ppm", c.world.house.drift_ppm, -1000, 1000));
  DUET_RETURN_IF_ERROR(CheckRange("house.jitter_ms", c.world.house.jitter_ms, 0, 50));
  DUET_RETURN_IF_ERROR(CheckRange("sim.outlier_rate", h.outlier_rate, 0, 0.5));
  DUET_RETURN_IF_ERROR(CheckRange("sim.early_rate", h.early_rate, 0, 0.5));
  DUET_RETURN_IF_ERROR(CheckRange("sim.counter_jump_s", h.counter_jump_s, 0, 1e6));
  if (h.counter_jump_s > 0 && h.counter_jump_s < 1) {
    return absl::InvalidArgumentError("sim.counter_jump_s must be 0 (never) or at least 1");
  }
  DUET_RETURN_IF_ERROR(CheckRange("mocap.latency_ms", c.mocap.latency_ms, 0, 50));
  DUET_RETURN_IF_ERROR(CheckRange("mocap.packet_jitter_ms", c.mocap.packet_jitter_ms, 0, 50));
  if (c.options.preroll_s < 1 || c.options.preroll_s > 60) return absl::InvalidArgumentError("preroll_s must be 1-60");
  DUET_RETURN_IF_ERROR(CheckRange("device_timeout_s", c.options.device_timeout_s, 0.1, 60));
  DUET_RETURN_IF_ERROR(CheckRange("default_lead_ms", c.options.default_lead_ms, 1, 60'000));
  DUET_RETURN_IF_ERROR(CheckRange("max_take_s", c.options.max_take_s, 1, kMaxMaxTakeS));
  // A start may lie up to preroll_s in the past: the longest take leaves room to stop it.
  if (c.options.max_take_s < c.options.preroll_s + 2) {
    return absl::InvalidArgumentError(absl::StrCat("max_take_s must be at least preroll_s + 2 (", Number(c.options.preroll_s + 2), ")"));
  }
  DUET_RETURN_IF_ERROR(CheckRange("reserve_bytes", static_cast<double>(c.options.reserve_bytes), 0, 16.0 * (1LL << 30)));
  DUET_RETURN_IF_ERROR(CheckRange("fault_write_budget_bytes", static_cast<double>(c.options.write_budget_bytes), -1, 1e15));
  DUET_RETURN_IF_ERROR(CheckRange("sim.clap_period_frames", c.world.clap_period_frames, 1, 1e6));
  DUET_RETURN_IF_ERROR(CheckRange("sim.clap_phase_frames", c.world.clap_phase_frames, 0, c.world.clap_period_frames - 1));
  DUET_RETURN_IF_ERROR(CheckRange("sim.turn_seconds", c.world.turn_seconds, 0.1, 3600));
  for (const sim::RigConfig& r : c.rigs) {
    DUET_RETURN_IF_ERROR(CheckRange(r.actor + ": voice_pitch_hz", r.voice_pitch_hz, 40, 2000));
  }
  if (c.mocap.rate.value() < 1 || c.mocap.rate.value() > 2000) {
    return absl::InvalidArgumentError(absl::StrCat("mocap.rate must be 1-2000 Hz (got ", c.mocap.rate.ToString(), ")"));
  }
  if (!(c.options.fit_window_s >= 2 && c.options.fit_window_s <= 600)) {
    return absl::InvalidArgumentError("fit_window_s must be 2-600");
  }
  return absl::OkStatus();
}

absl::StatusOr<StudioConfig> ParseStudioConfig(const std::string& text) {
  return ParseStudioConfig(text, StudioBackends());
}

absl::StatusOr<StudioConfig> ParseStudioConfig(const std::string& text, const BackendRegistry& backends) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat("config is not JSON: ", e.what()));
  }
  // `sim.calm` changes the defaults every other simulation key starts from.
  bool calm = false;
  if (j.is_object() && j.contains("sim") && j.at("sim").is_object() && j.at("sim").contains("calm")) {
    if (!j.at("sim").at("calm").is_boolean()) return absl::InvalidArgumentError("sim.calm must be true or false");
    calm = j.at("sim").at("calm").get<bool>();
  }
  StudioConfig c = calm ? CalmStudioConfig() : DefaultStudioConfig();
  Reader top(j, "config");
  top.Get("root", &c.root);
  top.Get("listen", &c.listen);
  top.Get("preroll_s", &c.options.preroll_s);
  top.Get("device_timeout_s", &c.options.device_timeout_s);
  top.Get("fit_window_s", &c.options.fit_window_s);
  top.Get("default_lead_ms", &c.options.default_lead_ms);
  top.Get("max_take_s", &c.options.max_take_s);
  top.Get("reserve_bytes", &c.options.reserve_bytes);
  top.Get("fault_write_budget_bytes", &c.options.write_budget_bytes);
  double fault_write_mb_s = 0;
  top.Get("fault_write_mb_s", &fault_write_mb_s);
  if (!(fault_write_mb_s >= 0 && fault_write_mb_s <= 1e5)) {
    return absl::InvalidArgumentError("fault_write_mb_s must be 0 (off) to 100000");
  }
  c.options.write_rate_bytes_s = fault_write_mb_s * 1e6;
  if (const json* z = top.Child("compression")) {
    Reader r(*z, "compression");
    BundleCompression& bc = c.options.compression;
    std::pair<const char*, mcap::Compression*> kinds[] = {
        {"color", &bc.color}, {"depth", &bc.depth}, {"face", &bc.face}, {"mocap", &bc.mocap}};
    for (auto& [key, out] : kinds) {
      std::string name = mcap::CompressionConfigName(*out);
      r.Get(key, &name);
      auto codec = mcap::ParseCompression(name);
      if (!codec.ok()) return absl::InvalidArgumentError(absl::StrCat("compression.", key, ": ", codec.status().message()));
      *out = *codec;
    }
    r.Get("zstd_level", &bc.zstd_level);
    DUET_RETURN_IF_ERROR(r.Finish());
    if (bc.zstd_level < 1 || bc.zstd_level > 19) return absl::InvalidArgumentError("compression.zstd_level must be 1-19");
  }
  // Device logs: `true`, or an object with `enabled` and how much pre-roll to keep.
  DeviceLogOptions& dl = c.options.device_log;
  dl.preroll_s = std::max(c.options.preroll_s, c.options.fit_window_s);  // enough for the clock fits
  if (const json* d = top.Child("device_log")) {
    if (d->is_boolean()) {
      dl.always = d->get<bool>();
    } else if (d->is_object()) {
      Reader r(*d, "device_log");
      r.Get("enabled", &dl.always);
      r.Get("preroll_s", &dl.preroll_s);
      int64_t mb = dl.max_preroll_bytes >> 20;
      r.Get("max_preroll_mb", &mb);
      std::string codec = mcap::CompressionConfigName(dl.compression);
      r.Get("compression", &codec);
      DUET_RETURN_IF_ERROR(r.Finish());
      if (!(dl.preroll_s >= 0 && dl.preroll_s <= 600)) return absl::InvalidArgumentError("device_log.preroll_s must be 0-600");
      if (mb < 1 || mb > 65536) return absl::InvalidArgumentError("device_log.max_preroll_mb must be 1-65536");
      dl.max_preroll_bytes = mb << 20;
      auto parsed = mcap::ParseCompression(codec);
      if (!parsed.ok()) return absl::InvalidArgumentError(absl::StrCat("device_log.compression: ", parsed.status().message()));
      dl.compression = *parsed;
    } else {
      return absl::InvalidArgumentError("device_log must be true, false or an object");
    }
  }
  dl.zstd_level = c.options.compression.zstd_level;
  if (const json* h = top.Child("house")) {
    if (!h->is_object()) return absl::InvalidArgumentError("house must be an object");
    std::string rate = c.world.house.rate.ToString();
    try {
      // "30", "29.97df" or a plain number of frames per second.
      if (h->contains("rate") && h->at("rate").is_number()) rate = h->at("rate").dump();
      else rate = h->value("rate", rate);
      c.house_backend = h->value("backend", c.house_backend);
      // The simulated studio's world reads these; the registry refuses them for hardware.
      c.world.house.drift_ppm = h->value("drift_ppm", c.world.house.drift_ppm);
      c.world.house.jitter_ms = h->value("jitter_ms", c.world.house.jitter_ms);
    } catch (const json::exception& e) {
      return absl::InvalidArgumentError(absl::StrCat("house: ", e.what()));
    }
    DUET_RETURN_IF_ERROR(backends.Validate(BackendRole::kHouse, c.house_backend, *h, "house", {"backend", "rate"}));
    c.house_block = *h;
    auto parsed = FrameRate::Parse(rate);
    if (!parsed.ok()) return absl::InvalidArgumentError(absl::StrCat("house.rate: ", parsed.status().message()));
    c.world.house.rate = *parsed;
  }
  // Stream rates the config leaves out follow the house rate (the mocap block may set its own).
  for (sim::RigConfig& rig : c.rigs) DefaultRatesFromHouse(c.world.house.rate, &rig);
  c.mocap.rate = HouseMultiple(c.world.house.rate, 4);
  if (const json* s = top.Child("sim")) {
    Reader r(*s, "sim");
    int64_t seed = c.world.seed;
    r.Get("seed", &seed);
    c.world.seed = static_cast<uint32_t>(seed);
    r.Get("clap_period_frames", &c.world.clap_period_frames);
    r.Get("clap_phase_frames", &c.world.clap_phase_frames);
    r.Get("turn_seconds", &c.world.turn_seconds);
    r.Get("start_timecode", &c.world.start_timecode);
    if (!c.world.start_timecode.empty()) {
      if (auto tc = Timecode::Parse(c.world.start_timecode, c.world.house.rate); !tc.ok()) {
        return absl::InvalidArgumentError(absl::StrCat("sim.start_timecode: ", tc.status().message()));
      }
    }
    bool calm_key = false;
    r.Get("calm", &calm_key);  // read above
    r.Get("two_sided_jitter", &c.world.hostility.two_sided);
    r.Get("outlier_rate", &c.world.hostility.outlier_rate);
    r.Get("early_rate", &c.world.hostility.early_rate);
    r.Get("counter_jump_s", &c.world.hostility.counter_jump_s);
    r.Get("random_counters", &c.world.hostility.random_counters);
    DUET_RETURN_IF_ERROR(r.Finish());
  }
  if (const json* a = top.Child("actors")) {
    if (!a->is_array()) return absl::InvalidArgumentError("actors must be an array");
    c.rigs.clear();
    for (size_t i = 0; i < a->size(); ++i) {
      sim::RigConfig rig = DefaultRigConfig(i, calm);
      DefaultRatesFromHouse(c.world.house.rate, &rig);
      Reader r((*a)[i], absl::StrCat("actors[", i, "]"));
      r.Get("name", &rig.actor);
      r.Get("color_width", &rig.color_width);
      r.Get("color_height", &rig.color_height);
      r.GetRate("color_rate", &rig.color_rate);
      r.Get("depth_width", &rig.depth_width);
      r.Get("depth_height", &rig.depth_height);
      r.GetRate("depth_rate", &rig.depth_rate);
      r.Get("audio_rate", &rig.audio_rate);
      r.Get("audio_drift_ppm", &rig.audio_drift_ppm);
      r.Get("audio_jitter_ms", &rig.audio_jitter_ms);
      r.Get("frame_jitter_ms", &rig.frame_jitter_ms);
      r.Get("frame_latency_ms", &rig.frame_latency_ms);
      r.Get("voice_pitch_hz", &rig.voice_pitch_hz);
      std::string skeleton_bvh;
      r.Get("skeleton_bvh", &skeleton_bvh);
      std::string rig_usb;
      r.Get("rig_usb", &rig_usb);
      if (!rig_usb.empty()) {
        if (auto u = ParseRigUsb(rig_usb); !u.ok()) {
          return absl::InvalidArgumentError(absl::StrCat("actors[", i, "].rig_usb: ", u.status().message()));
        }
      }
      json mics = json::object();
      if (const json* m = r.Child("mics")) mics = *m;
      json video = json::object();
      if (const json* v = r.Child("video")) video = *v;
      std::string phone_backend;
      json phone = json::object();
      if (const json* p = r.Child("phone")) {
        phone = *p;
        const std::string pwhere = absl::StrCat("actors[", i, "].phone");
        DUET_ASSIGN_OR_RETURN(phone_backend, BackendOf(phone, pwhere, "livelink"));
        DUET_RETURN_IF_ERROR(backends.Validate(BackendRole::kPhone, phone_backend, phone, pwhere, {"backend"}));
      }
      DUET_RETURN_IF_ERROR(r.Finish());
      DUET_ASSIGN_OR_RETURN(const std::string mics_backend, BackendOf(mics, absl::StrCat("actors[", i, "].mics"), "sim"));
      // mics.rate defaults to the actor's audio_rate.
      if (!mics.contains("rate")) mics["rate"] = rig.audio_rate;
      DUET_RETURN_IF_ERROR(backends.Validate(BackendRole::kMics, mics_backend, mics,
                                             absl::StrCat("actors[", i, "].mics"), {"backend", "rate"}));
      if (mics.at("rate").is_number_integer()) rig.audio_rate = mics.at("rate").get<int>();
      c.mics_backends.push_back(mics_backend);
      c.mics_blocks.push_back(mics);
      const std::string where = absl::StrCat("actors[", i, "].video");
      DUET_ASSIGN_OR_RETURN(const std::string video_backend, BackendOf(video, where, "sim"));
      // A rig backend that names its camera by `device` takes the rig_usb serial as its default.
      if (!rig_usb.empty() && !video.contains("device")) {
        if (auto rb = backends.Find(BackendRole::kRig, video_backend); rb.ok() &&
            std::find((*rb)->keys.begin(), (*rb)->keys.end(), "device") != (*rb)->keys.end()) {
          video["device"] = ParseRigUsb(rig_usb)->serial;
        }
      }
      DUET_RETURN_IF_ERROR(backends.Validate(BackendRole::kRig, video_backend, video, where, {"backend"}));
      c.rig_backends.push_back(video_backend);
      c.rig_blocks.push_back(video);
      c.rig_usbs.push_back(rig_usb);
      c.phone_backends.push_back(phone_backend);
      c.phone_blocks.push_back(phone);
      if (!skeleton_bvh.empty()) {
        auto bvh = motion::ReadBvhFile(skeleton_bvh);
        if (!bvh.ok()) return absl::InvalidArgumentError(absl::StrCat("actors[", i, "].skeleton_bvh: ", bvh.status().message()));
        if (bvh->skeleton.joints.empty() || bvh->skeleton.joints[0].rotation_count != 3 ||
            bvh->skeleton.joints[0].position_channel[0] < 0) {
          return absl::InvalidArgumentError(absl::StrCat("actors[", i, "].skeleton_bvh: the root needs position and rotation channels"));
        }
        c.options.skeletons[rig.actor] = bvh->skeleton;
      }
      c.rigs.push_back(rig);
    }
  }
  if (const json* m = top.Child("mocap")) {
    DUET_ASSIGN_OR_RETURN(c.mocap_backend, BackendOf(*m, "mocap", c.mocap_backend));
    DUET_RETURN_IF_ERROR(backends.Validate(BackendRole::kMocap, c.mocap_backend, *m, "mocap", {"backend", "rate"}));
    Reader r(*m, "mocap");
    r.GetRate("rate", &c.mocap.rate);
    // The sim backend's own keys (the registry refuses them for vicon).
    r.Get("latency_ms", &c.mocap.latency_ms);
    r.Get("packet_jitter_ms", &c.mocap.packet_jitter_ms);
    for (const char* k : {"backend", "host", "port", "source"}) r.Child(k);  // the registry checked these
    DUET_RETURN_IF_ERROR(r.Finish());
    c.mocap_block = *m;
  }
  if (const json* t = top.Child("triggers")) {
    if (!t->is_object()) return absl::InvalidArgumentError("triggers must be an object");
    for (auto it = t->begin(); it != t->end(); ++it) {
      if (it.key() != "vicon") return absl::InvalidArgumentError(absl::StrCat("unknown config key triggers.", it.key()));
    }
    if (t->contains("vicon")) {
      const json& v = t->at("vicon");
      if (!v.is_object()) return absl::InvalidArgumentError("triggers.vicon must be an object");
      for (auto it = v.begin(); it != v.end(); ++it) {
        const std::string& k = it.key();
        if (k == "send") {
          if (!it->is_array()) return absl::InvalidArgumentError("triggers.vicon.send must be a list of \"host:port\"");
          for (size_t n = 0; n < it->size(); ++n) {
            const json& peer = (*it)[n];
            if (!peer.is_string() || !ParseHostPort(peer.get<std::string>(), false).ok()) {
              return absl::InvalidArgumentError(absl::StrCat("triggers.vicon.send[", n, "]: must be \"host:port\" (Vicon's default port is 30)"));
            }
            c.vicon_triggers.send.push_back(peer.get<std::string>());
          }
        } else if (k == "listen") {
          if (!it->is_string() || !ParseHostPort(it->get<std::string>(), true).ok()) {
            return absl::InvalidArgumentError("triggers.vicon.listen: must be \"host:port\", e.g. \"0.0.0.0:30\"");
          }
          c.vicon_triggers.listen = it->get<std::string>();
        } else if (k == "database_path") {
          if (!it->is_string()) return absl::InvalidArgumentError("triggers.vicon.database_path: must be a string");
          c.vicon_triggers.database_path = it->get<std::string>();
        } else {
          return absl::InvalidArgumentError(absl::StrCat("unknown config key triggers.vicon.", k));
        }
      }
    }
  }
  if (const json* t = top.Child("tls")) {
    Reader r(*t, "tls");
    r.Get("cert", &c.access.tls_cert);
    r.Get("key", &c.access.tls_key);
    r.Get("client_ca", &c.access.tls_client_ca);
    DUET_RETURN_IF_ERROR(r.Finish());
    if (c.access.tls_cert.empty() != c.access.tls_key.empty()) {
      return absl::InvalidArgumentError("tls.cert and tls.key: give both (PEM files) or neither");
    }
    if (!c.access.tls_client_ca.empty() && c.access.tls_cert.empty()) {
      return absl::InvalidArgumentError("tls.client_ca: needs tls.cert and tls.key (client certificates only over TLS)");
    }
  }
  if (const json* a = top.Child("auth")) {
    Reader r(*a, "auth");
    r.Get("tokens", &c.access.tokens);
    DUET_RETURN_IF_ERROR(r.Finish());
    if (a->contains("tokens") && c.access.tokens.empty()) {
      return absl::InvalidArgumentError("auth.tokens: must name the token file (duetctl token new --file FILE writes it)");
    }
  }
  if (const json* o = top.Child("ltc_out")) {
    DUET_ASSIGN_OR_RETURN(c.ltc_out_backend, BackendOf(*o, "ltc_out", "alsa"));
    DUET_RETURN_IF_ERROR(backends.Validate(BackendRole::kLtcOut, c.ltc_out_backend, *o, "ltc_out", {"backend"}));
    c.ltc_out_block = *o;
  }
  DUET_RETURN_IF_ERROR(top.Finish());
  DUET_RETURN_IF_ERROR(ValidateStudioConfig(c));
  c.options.device_log.config_json = text;
  return c;
}

}  // namespace duet
