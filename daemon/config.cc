#include "daemon/config.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <ctime>
#include <filesystem>
#include <limits>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "daemon/backends.h"
#include "duet/drivers/config_block.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/usb.h"
#include "duet/motion/bvh.h"
#include "nlohmann/json.hpp"

namespace duet {
namespace {

using config_block::CheckRange;
using config_block::Number;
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
void DefaultRatesFromHouse(const FrameRate& house, ActorConfig* actor) {
  actor->color.rate = HouseMultiple(house, 2);
  actor->depth.rate = HouseMultiple(house, 1);
}

std::set<std::string>* keys_read = nullptr;  // RecordConfigKeysRead

// Reads known keys from `obj` and refuses the others, so a typo is an error, not a default.
class Reader {
 public:
  Reader(const json& obj, std::string where) : obj_(obj), where_(std::move(where)) {}
  template <typename T>
  void Get(const std::string& key, T* out) {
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
  void GetRate(const std::string& key, Rational* out) {
    seen_.insert(key);
    if (!status_.ok() || !obj_.contains(key)) return;
    auto r = ParseRate(obj_.at(key));
    if (!r.ok()) status_ = absl::InvalidArgumentError(absl::StrCat(where_, ".", key, ": ", r.status().message()));
    else *out = *r;
  }
  const json* Child(const std::string& key) {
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

namespace {

// Actor `index`'s name when the config gives none: "A", "B", then "P2", "P3"...
std::string DefaultActorName(size_t index) { return index == 0 ? "A" : index == 1 ? "B" : absl::StrCat("P", index); }

// A backend block's `backend` name, `fallback` when absent.
absl::StatusOr<std::string> BackendOf(const json& block, const std::string& where, const std::string& fallback) {
  if (!block.is_object()) return absl::InvalidArgumentError(where + " must be an object");
  if (!block.contains("backend")) return fallback;
  if (!block.at("backend").is_string()) return absl::InvalidArgumentError(where + ".backend must be a string");
  return block.at("backend").get<std::string>();
}

// The block's backend (`fallback` when it names none), its block parsed once by that backend.
absl::StatusOr<BackendChoice> Choose(const BackendRegistry& backends, BackendRole role, const json& block,
                                     const std::string& where, const std::string& fallback,
                                     const std::vector<std::string>& generic, const ActorConfig* actor = nullptr) {
  BackendChoice choice;
  DUET_ASSIGN_OR_RETURN(choice.backend, BackendOf(block, where, fallback));
  choice.block = block;
  BackendParseInput in{block, where};
  if (actor != nullptr) {
    in.color = &actor->color;
    in.depth = &actor->depth;
  }
  DUET_ASSIGN_OR_RETURN(choice.config, backends.Parse(role, choice.backend, in, generic));
  return choice;
}

// r / R = (r.num * R.den) / (r.den * R.num) is an integer or the inverse of one.
bool RatioOk(const Rational& r, const FrameRate& house) {
  const __int128 a = static_cast<__int128>(r.num) * house.den();
  const __int128 b = static_cast<__int128>(r.den) * house.num();
  return a > 0 && (a % b == 0 || b % a == 0);
}

}  // namespace

const ActorConfig* StudioConfig::Actor(const std::string& name) const {
  for (const ActorConfig& a : actors) {
    if (a.name == name) return &a;
  }
  return nullptr;
}

void RecordConfigKeysRead(std::set<std::string>* keys) { keys_read = keys; }

StudioConfig DefaultStudioConfig() { return ParseStudioConfig("{}").value(); }

StudioConfig CalmStudioConfig() { return ParseStudioConfig(R"({"sim": {"calm": true}})").value(); }

absl::Status ValidateStudioConfig(const StudioConfig& c) {
  const FrameRate& house = c.house_rate;
  if (c.actors.empty()) return absl::InvalidArgumentError("no actors configured");
  // Every stream whose rate does not divide into house frames, named at once.
  std::vector<std::string> mismatched;
  for (const ActorConfig& a : c.actors) {
    if (!RatioOk(a.color.rate, house)) mismatched.push_back(absl::StrCat(a.name, " color ", a.color.rate.ToString()));
    if (!RatioOk(a.depth.rate, house)) mismatched.push_back(absl::StrCat(a.name, " depth ", a.depth.rate.ToString()));
  }
  if (!RatioOk(c.mocap_rate, house)) mismatched.push_back(absl::StrCat("mocap ", c.mocap_rate.ToString()));
  if (!mismatched.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("stream rates must be a whole multiple or divisor of the house rate ",
                                                   house.ToString(), ": ", absl::StrJoin(mismatched, ", ")));
  }
  std::set<std::string> names;
  for (const ActorConfig& a : c.actors) {
    if (absl::Status s = ValidateSlate(a.name); !s.ok() || a.name.find(' ') != std::string::npos) {
      return absl::InvalidArgumentError(absl::StrCat("bad actor name '", a.name, "'"));
    }
    if (!names.insert(a.name).second) return absl::InvalidArgumentError(absl::StrCat("actor ", a.name, " twice"));
    // Audio is exempt: 48 kHz on a 29.97 house clock is 1601.6 samples a frame, and the audio
    // fit aligns it to the sample anyway.
    if (a.audio_rate < 8000 || a.audio_rate > 192000) {
      return absl::InvalidArgumentError(absl::StrCat(a.name, ": audio_rate must be 8000-192000"));
    }
    for (const ImageMode* m : {&a.color, &a.depth}) {
      if (m->width < 2 || m->height < 1 || m->width > 8192 || m->height > 8192 || (m == &a.color && m->height < 2)) {
        return absl::InvalidArgumentError(absl::StrCat(a.name, ": color and depth sizes must be 2x2 to 8192x8192"));
      }
    }
  }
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
  if (c.mocap_rate.value() < 1 || c.mocap_rate.value() > 2000) {
    return absl::InvalidArgumentError(absl::StrCat("mocap.rate must be 1-2000 Hz (got ", c.mocap_rate.ToString(), ")"));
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
  StudioConfig c;
  c.house_rate = FrameRate::Parse("30").value();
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
  if (const json* d = top.Child("disk")) {
    Reader r(*d, "disk");
    double reserve_mb = static_cast<double>(c.options.disk_reserve_bytes) / (1 << 20);
    r.Get("reserve_mb", &reserve_mb);
    r.Get("min_take_s", &c.options.min_take_s);
    r.Get("guard", &c.options.disk_guard);
    DUET_RETURN_IF_ERROR(r.Finish());
    if (!(reserve_mb >= 0 && reserve_mb <= 1e7)) return absl::InvalidArgumentError("disk.reserve_mb must be 0-10000000");
    if (!(c.options.min_take_s >= 0 && c.options.min_take_s <= kMaxMaxTakeS)) {
      return absl::InvalidArgumentError(absl::StrCat("disk.min_take_s must be 0-", Number(kMaxMaxTakeS)));
    }
    c.options.disk_reserve_bytes = static_cast<int64_t>(reserve_mb * (1 << 20));
  }
  if (const json* d = top.Child("offload")) {
    Reader r(*d, "offload");
    OffloadOptions& o = c.options.offload;
    double max_mb_s = o.max_bytes_per_s / 1e6, free_below_gb = 0;
    if (const json* t = r.Child("targets")) {
      if (!t->is_array()) return absl::InvalidArgumentError("offload.targets must be a list of folders");
      for (const json& one : *t) {
        if (!one.is_string()) return absl::InvalidArgumentError("offload.targets must be a list of folders");
        o.targets.push_back(one.get<std::string>());
      }
    }
    r.Get("max_mb_per_s", &max_mb_s);
    r.Get("free_below_gb", &free_below_gb);
    r.Get("retry_max_s", &o.retry_max_s);
    DUET_RETURN_IF_ERROR(r.Finish());
    std::set<std::string> seen;
    for (const std::string& t : o.targets) {
      if (t.empty() || t.front() != '/') return absl::InvalidArgumentError(absl::StrCat("offload.targets: '", t, "' is not an absolute path"));
      if (!seen.insert(std::filesystem::path(t).lexically_normal().string()).second) {
        return absl::InvalidArgumentError(absl::StrCat("offload.targets: '", t, "' is given twice"));
      }
      if (t == "/") return absl::InvalidArgumentError("offload.targets: '/' is no target");
    }
    if (!(max_mb_s >= 0 && max_mb_s <= 1e5)) return absl::InvalidArgumentError("offload.max_mb_per_s must be 0 (no cap) to 100000");
    if (!(free_below_gb >= 0 && free_below_gb <= 1e6)) return absl::InvalidArgumentError("offload.free_below_gb must be 0 (off) to 1000000");
    if (!(o.retry_max_s >= 1 && o.retry_max_s <= 3600)) return absl::InvalidArgumentError("offload.retry_max_s must be 1-3600");
    if (free_below_gb > 0 && o.targets.empty()) {
      return absl::InvalidArgumentError("offload.free_below_gb frees only takes copied to offload.targets: give the targets");
    }
    o.max_bytes_per_s = max_mb_s * 1e6;
    c.options.offload_free_below_bytes = static_cast<int64_t>(free_below_gb * 1e9);
  }
  std::string take_name = TakeNameTemplate::kDefault;
  top.Get("take_name", &take_name);
  DUET_ASSIGN_OR_RETURN(c.options.take_name, TakeNameTemplate::Parse(take_name));
  top.Get("fault_kill_before_catalog", &c.options.kill_before_catalog);
  if (!c.options.kill_before_catalog.empty() && !TakeStateFromName(c.options.kill_before_catalog)) {
    return absl::InvalidArgumentError(absl::StrCat("fault_kill_before_catalog '", c.options.kill_before_catalog,
                                                   "' is no take state (armed, recording, complete, ...)"));
  }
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
  json house = json::object();
  if (const json* h = top.Child("house")) {
    if (!h->is_object()) return absl::InvalidArgumentError("house must be an object");
    house = *h;
    std::string rate = c.house_rate.ToString();
    try {
      // "30", "29.97df" or a plain number of frames per second.
      if (h->contains("rate") && h->at("rate").is_number()) rate = h->at("rate").dump();
      else rate = h->value("rate", rate);
    } catch (const json::exception& e) {
      return absl::InvalidArgumentError(absl::StrCat("house: ", e.what()));
    }
    auto parsed = FrameRate::Parse(rate);
    if (!parsed.ok()) return absl::InvalidArgumentError(absl::StrCat("house.rate: ", parsed.status().message()));
    c.house_rate = *parsed;
  }
  DUET_ASSIGN_OR_RETURN(c.house, Choose(backends, BackendRole::kHouse, house, "house", "sim", {"backend", "rate"}));
  // Stream rates the config leaves out follow the house rate (the mocap block may set its own).
  c.mocap_rate = HouseMultiple(c.house_rate, 4);
  // A family's top-level block (the sim's `sim`) is its own to read.
  for (const BackendFamily& f : backends.families()) {
    top.Child(f.name);
    if (keys_read != nullptr) {
      for (const std::string& k : f.keys) keys_read->insert(f.name + "." + k);
    }
  }
  // Two actors, A and B, when the config names none.
  const json* listed = top.Child("actors");
  if (listed != nullptr && !listed->is_array()) return absl::InvalidArgumentError("actors must be an array");
  const json actors = listed != nullptr ? *listed : json::array({json::object(), json::object()});
  for (size_t i = 0; i < actors.size(); ++i) {
    const std::string where = absl::StrCat("actors[", i, "]");
    ActorConfig actor;
    actor.name = DefaultActorName(i);
    DefaultRatesFromHouse(c.house_rate, &actor);
    Reader r(actors[i], where);
    r.Get("name", &actor.name);
    for (auto [stream, mode] : {std::pair{"color", &actor.color}, std::pair{"depth", &actor.depth}}) {
      r.Get(absl::StrCat(stream, "_width"), &mode->width);
      r.Get(absl::StrCat(stream, "_height"), &mode->height);
      r.GetRate(absl::StrCat(stream, "_rate"), &mode->rate);
    }
    r.Get("audio_rate", &actor.audio_rate);
    // Flat keys a backend family reads on each actor (the sim's lies: audio_drift_ppm, ...).
    for (const BackendFamily& f : backends.families()) {
      for (const std::string& k : f.actor_keys) r.Child(k);
    }
    std::string skeleton_bvh;
    r.Get("skeleton_bvh", &skeleton_bvh);
    r.Get("rig_usb", &actor.rig_usb);
    if (!actor.rig_usb.empty()) {
      if (auto u = ParseRigUsb(actor.rig_usb); !u.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ".rig_usb: ", u.status().message()));
      }
    }
    json mics = json::object();
    if (const json* m = r.Child("mics")) mics = *m;
    json video = json::object();
    if (const json* v = r.Child("video")) video = *v;
    const json* phone = r.Child("phone");
    DUET_RETURN_IF_ERROR(r.Finish());
    if (phone != nullptr) {
      DUET_ASSIGN_OR_RETURN(actor.phone, Choose(backends, BackendRole::kPhone, *phone, where + ".phone", "livelink", {"backend"}, &actor));
    }
    // mics.rate defaults to the actor's audio_rate, and gives it.
    if (mics.is_object() && !mics.contains("rate")) mics["rate"] = actor.audio_rate;
    DUET_ASSIGN_OR_RETURN(actor.mics, Choose(backends, BackendRole::kMics, mics, where + ".mics", "sim", {"backend", "rate"}, &actor));
    if (mics.at("rate").is_number_integer()) actor.audio_rate = mics.at("rate").get<int>();
    // A rig backend that names its camera by `device` takes the rig_usb serial as its default.
    DUET_ASSIGN_OR_RETURN(const std::string video_backend, BackendOf(video, where + ".video", "sim"));
    if (!actor.rig_usb.empty() && !video.contains("device")) {
      if (auto rb = backends.Find(BackendRole::kRig, video_backend); rb.ok() &&
          std::find((*rb)->keys.begin(), (*rb)->keys.end(), "device") != (*rb)->keys.end()) {
        video["device"] = ParseRigUsb(actor.rig_usb)->serial;
      }
    }
    DUET_ASSIGN_OR_RETURN(actor.video, Choose(backends, BackendRole::kRig, video, where + ".video", "sim", {"backend"}, &actor));
    if (video.contains("device") && video.at("device").is_string()) actor.video_device = video.at("device").get<std::string>();
    if (!skeleton_bvh.empty()) {
      auto bvh = motion::ReadBvhFile(skeleton_bvh);
      if (!bvh.ok()) return absl::InvalidArgumentError(absl::StrCat(where, ".skeleton_bvh: ", bvh.status().message()));
      if (bvh->skeleton.joints.empty() || bvh->skeleton.joints[0].rotation_count != 3 ||
          bvh->skeleton.joints[0].position_channel[0] < 0) {
        return absl::InvalidArgumentError(absl::StrCat(where, ".skeleton_bvh: the root needs position and rotation channels"));
      }
      c.options.skeletons[actor.name] = bvh->skeleton;
    }
    c.actors.push_back(std::move(actor));
  }
  const json* mocap = top.Child("mocap");
  DUET_ASSIGN_OR_RETURN(c.mocap, Choose(backends, BackendRole::kMocap, mocap != nullptr ? *mocap : json::object(), "mocap",
                                        "sim", {"backend", "rate"}));
  if (mocap != nullptr) {
    Reader r(*mocap, "mocap");
    r.GetRate("rate", &c.mocap_rate);
    for (auto it = mocap->begin(); it != mocap->end(); ++it) r.Child(it.key());  // the backend parsed the rest
    DUET_RETURN_IF_ERROR(r.Finish());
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
    DUET_ASSIGN_OR_RETURN(c.ltc_out, Choose(backends, BackendRole::kLtcOut, *o, "ltc_out", "alsa", {"backend"}));
  }
  DUET_RETURN_IF_ERROR(top.Finish());
  // Each family's settings, from wherever they sit in the file, once everything else is known good.
  for (const BackendFamily& f : backends.families()) {
    if (!f.parse) continue;
    DUET_ASSIGN_OR_RETURN(std::unique_ptr<BackendConfig> settings, f.parse(j, c.house_rate));
    c.families.Set(f.name, std::move(settings));
  }
  DUET_RETURN_IF_ERROR(ValidateStudioConfig(c));
  c.options.device_log.config_json = text;
  return c;
}

}  // namespace duet
