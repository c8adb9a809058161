#include "duet/base/timecode.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace duet {
namespace {

bool ParseInt(std::string_view s, int64_t* out) {
  if (s.empty()) return false;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

}  // namespace

absl::StatusOr<FrameRate> FrameRate::Make(int64_t num, int64_t den, bool drop_frame) {
  if (num <= 0 || den <= 0) return absl::InvalidArgumentError("frame rate must be positive");
  const int64_t g = std::gcd(num, den);
  num /= g;
  den /= g;
  struct Known { int64_t num, den; bool df_allowed; };
  static constexpr Known kKnown[] = {{24000, 1001, false}, {24, 1, false}, {25, 1, false},
                                     {30000, 1001, true},  {30, 1, false}, {50, 1, false},
                                     {60000, 1001, true},  {60, 1, false}};
  for (const Known& k : kKnown) {
    if (k.num == num && k.den == den) {
      if (drop_frame && !k.df_allowed) {
        return absl::InvalidArgumentError(
            absl::StrCat("drop-frame is not defined at ", num, "/", den));
      }
      return FrameRate(num, den, drop_frame);
    }
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "unsupported timecode rate ", num, "/", den,
      " (use 23.976, 24, 25, 29.97, 30, 50, 59.94 or 60)"));
}

absl::StatusOr<FrameRate> FrameRate::Parse(std::string_view text) {
  std::string t(text);
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  bool df = false;
  if (t.size() > 3 && t.ends_with("ndf")) {
    t.resize(t.size() - 3);
  } else if (t.size() > 2 && t.ends_with("df")) {
    df = true;
    t.resize(t.size() - 2);
  }
  if (const size_t slash = t.find('/'); slash != std::string::npos) {
    int64_t n = 0, d = 0;
    if (!ParseInt(std::string_view(t).substr(0, slash), &n) ||
        !ParseInt(std::string_view(t).substr(slash + 1), &d)) {
      return absl::InvalidArgumentError(absl::StrCat("bad frame rate '", std::string(text), "'"));
    }
    return Make(n, d, df);
  }
  static const std::pair<const char*, std::pair<int64_t, int64_t>> kNames[] = {
      {"23.976", {24000, 1001}}, {"23.98", {24000, 1001}}, {"24", {24, 1}},
      {"25", {25, 1}},           {"29.97", {30000, 1001}}, {"30", {30, 1}},
      {"50", {50, 1}},           {"59.94", {60000, 1001}}, {"60", {60, 1}}};
  for (const auto& [name, rate] : kNames) {
    if (t == name) return Make(rate.first, rate.second, df);
  }
  return absl::InvalidArgumentError(absl::StrCat("bad frame rate '", std::string(text), "'"));
}

int64_t FrameRate::frames_per_day() const {
  const int64_t labels = int64_t{24} * 3600 * nominal();
  return labels - int64_t{24} * 54 * dropped_per_minute();  // 54 non-tenth minutes per hour
}

std::string FrameRate::ToString() const {
  std::string base;
  if (den_ == 1) {
    base = absl::StrCat(num_);
  } else if (den_ == 1001) {
    base = num_ == 24000 ? "23.976" : num_ == 30000 ? "29.97" : "59.94";
  } else {
    base = absl::StrCat(num_, "/", den_);
  }
  if (den_ == 1001 && num_ != 24000) base += drop_frame_ ? "df" : "ndf";
  return base;
}

int64_t FrameRate::FramesToNs(int64_t frames) const {
  const __int128 scaled = static_cast<__int128>(frames) * den_ * 1'000'000'000;
  const __int128 half = num_ / 2;
  return static_cast<int64_t>(scaled >= 0 ? (scaled + half) / num_ : (scaled - half) / num_);
}

double FrameRate::NsToFrames(double ns) const {
  return ns * static_cast<double>(num_) / (static_cast<double>(den_) * 1e9);
}

Timecode Timecode::OfFrameCount(int64_t frames, FrameRate rate) {
  const int64_t day = rate.frames_per_day();
  return Timecode(((frames % day) + day) % day, rate);
}

int64_t Timecode::NearestFrameCount(int64_t label, double near, FrameRate rate) {
  const int64_t day = rate.frames_per_day();
  const double k = std::round((near - static_cast<double>(label)) / static_cast<double>(day));
  return label + static_cast<int64_t>(k) * day;
}

absl::StatusOr<Timecode> Timecode::FromFrames(int64_t frames, FrameRate rate) {
  if (frames < 0 || frames >= rate.frames_per_day()) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame ", frames, " is outside one day at ", rate.ToString()));
  }
  return Timecode(frames, rate);
}

absl::StatusOr<Timecode> Timecode::Parse(std::string_view label, FrameRate rate) {
  // hh:mm:ss:ff with ':' or, before the frames, ';' / '.' (drop-frame) or ','.
  if (label.size() != 11 || label[2] != ':' || label[5] != ':' ||
      (label[8] != ':' && label[8] != ';' && label[8] != '.' && label[8] != ',')) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad timecode '", std::string(label), "': expected hh:mm:ss:ff"));
  }
  int64_t f[4];
  for (int i = 0; i < 4; ++i) {
    if (!ParseInt(label.substr(static_cast<size_t>(i) * 3, 2), &f[i])) {
      return absl::InvalidArgumentError(absl::StrCat("bad timecode '", std::string(label), "': not digits"));
    }
  }
  absl::StatusOr<Timecode> tc = FromFields(static_cast<int>(f[0]), static_cast<int>(f[1]),
                                           static_cast<int>(f[2]), static_cast<int>(f[3]), rate);
  if (!tc.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad timecode '", std::string(label), "': ", tc.status().message()));
  }
  return tc;
}

absl::StatusOr<Timecode> Timecode::FromFields(int hh, int mm, int ss, int ff, FrameRate rate) {
  if (hh < 0 || mm < 0 || ss < 0 || ff < 0 || hh > 23 || mm > 59 || ss > 59 || ff >= rate.nominal()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("field out of range at %s fps (%02d:%02d:%02d:%02d)", rate.ToString(), hh,
                        mm, ss, ff));
  }
  const int drop = rate.dropped_per_minute();
  if (drop > 0 && ss == 0 && mm % 10 != 0 && ff < drop) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "drop-frame counting skips the label %02d:%02d:%02d;%02d", hh, mm, ss, ff));
  }
  const int64_t minutes = int64_t{hh} * 60 + mm;
  const int64_t frames = int64_t{rate.nominal()} * (int64_t{hh} * 3600 + mm * 60 + ss) + ff -
                         drop * (minutes - minutes / 10);
  return Timecode(frames, rate);
}

std::string Timecode::ToString() const {
  const int nominal = rate_.nominal();
  const int drop = rate_.dropped_per_minute();
  int64_t label = frames_;
  if (drop > 0) {
    const int64_t per_ten = int64_t{600} * nominal - 9 * drop;
    const int64_t per_minute = int64_t{60} * nominal - drop;
    const int64_t tens = frames_ / per_ten;
    const int64_t rest = frames_ % per_ten;
    label += 9 * drop * tens;
    if (rest >= drop) label += drop * ((rest - drop) / per_minute);
  }
  const int64_t ff = label % nominal;
  const int64_t total_s = label / nominal;
  return absl::StrFormat("%02d:%02d:%02d%c%02d", total_s / 3600, (total_s / 60) % 60,
                         total_s % 60, drop > 0 ? ';' : ':', ff);
}

int64_t Timecode::SamplesSinceMidnight(int64_t sample_rate) const {
  const __int128 scaled = static_cast<__int128>(frames_) * rate_.den() * sample_rate;
  return static_cast<int64_t>(scaled / rate_.num());
}

Timecode Timecode::AddFrames(int64_t delta) const {
  const int64_t day = rate_.frames_per_day();
  int64_t f = (frames_ + delta) % day;
  if (f < 0) f += day;
  return Timecode(f, rate_);
}

}  // namespace duet
