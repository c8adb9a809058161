#pragma once
// An ALSA PCM's keys in a backend's config block (`pcm`, `rate`, `format`) and channel numbers,
// for the backends that capture through alsa-lib (the LTC reader, the microphones). Every error
// names the key as `where.key`.

#include <string>

#include "absl/status/statusor.h"
#include "duet/drivers/alsa_pcm.h"
#include "nlohmann/json.hpp"

namespace duet {

absl::StatusOr<PcmConfig> PcmFrom(const nlohmann::json& block, const std::string& where, int default_rate,
                                   const char* default_format);
// `key` as a channel number 0-63, `fallback` when absent.
absl::StatusOr<int> ChannelFrom(const nlohmann::json& block, const std::string& where, const std::string& key,
                                int fallback);

}  // namespace duet
