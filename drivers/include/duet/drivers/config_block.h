#pragma once
// Reading a backend's config block, for the backends' own files (drivers/*/backend.cc,
// sim/sim_backends.cc): every error names the key as `where.key`.

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "nlohmann/json.hpp"

namespace duet::config_block {

inline absl::Status KeyError(const std::string& where, const std::string& key, const std::string& why) {
  return absl::InvalidArgumentError(absl::StrCat(where, ".", key, ": ", why));
}

// `key` as T, or `fallback` when absent; the JSON library's reason when it is not a T.
// An integral value must be a JSON integer within T's range: nlohmann converts a float to an
// integer with undefined behaviour when it does not fit (found by the config fuzzer).
template <typename T>
bool FitsIntegral(const nlohmann::json& v) {
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (v.is_number_unsigned()) return v.get<uint64_t>() <= static_cast<uint64_t>(std::numeric_limits<T>::max());
    if (!v.is_number_integer()) return false;
    const int64_t i = v.get<int64_t>();
    return i >= static_cast<int64_t>(std::numeric_limits<T>::min()) &&
           (i < 0 || static_cast<uint64_t>(i) <= static_cast<uint64_t>(std::numeric_limits<T>::max()));
  }
  return true;
}

template <typename T>
absl::StatusOr<T> Get(const nlohmann::json& block, const std::string& where, const std::string& key, T fallback) {
  if (!block.contains(key)) return fallback;
  if (!FitsIntegral<T>(block.at(key))) {
    return KeyError(where, key, absl::StrCat("must be an integer from ", std::numeric_limits<T>::min(), " to ",
                                             std::numeric_limits<T>::max()));
  }
  try {
    return block.at(key).get<T>();
  } catch (const nlohmann::json::exception& e) {
    return KeyError(where, key, e.what());
  }
}

// An integer in [lo, hi], or `fallback` when absent.
inline absl::StatusOr<int> IntIn(const nlohmann::json& b, const std::string& w, const char* key, int fallback, int lo,
                                 int hi) {
  if (!b.contains(key)) return fallback;
  if (!b.at(key).is_number_integer()) return KeyError(w, key, "must be an integer");
  const int64_t v = b.at(key).get<int64_t>();
  if (v < lo || v > hi) return KeyError(w, key, absl::StrCat("must be ", lo, "-", hi));
  return static_cast<int>(v);
}

// A string, or `fallback` when absent.
inline absl::StatusOr<std::string> StringOf(const nlohmann::json& b, const std::string& w, const char* key,
                                            const char* fallback) {
  if (!b.contains(key)) return std::string(fallback);
  if (!b.at(key).is_string()) return KeyError(w, key, "must be a string");
  return b.at(key).get<std::string>();
}

// A number as a config file would spell it: 17179869184, not 1.71799e+10; 0.5 as 0.5.
inline std::string Number(double v) {
  if (std::isfinite(v) && v == std::floor(v) && std::fabs(v) < 9e15) return absl::StrCat(static_cast<int64_t>(v));
  return absl::StrFormat("%.10g", v);
}

// INVALID_ARGUMENT "`key` must be lo-hi (got v)" unless lo <= v <= hi.
inline absl::Status CheckRange(const std::string& key, double v, double lo, double hi) {
  if (!(v >= lo && v <= hi)) {
    return absl::InvalidArgumentError(absl::StrCat(key, " must be ", Number(lo), "-", Number(hi), " (got ", Number(v), ")"));
  }
  return absl::OkStatus();
}

}  // namespace duet::config_block
