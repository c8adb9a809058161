#include "duet/drivers/pcm_block.h"

#include "duet/drivers/config_block.h"

namespace duet {

using nlohmann::json;

using config_block::Get;
using config_block::KeyError;

absl::StatusOr<PcmConfig> PcmFrom(const json& block, const std::string& where, int default_rate,
                                   const char* default_format) {
  PcmConfig c;
  auto pcm = Get<std::string>(block, where, "pcm", "");
  if (!pcm.ok()) return pcm.status();
  if (pcm->empty()) return KeyError(where, "pcm", "required (an ALSA PCM name such as hw:CARD=UR22,DEV=0)");
  c.pcm = *pcm;
  auto rate = Get<int>(block, where, "rate", default_rate);
  if (!rate.ok()) return rate.status();
  if (*rate < 8000 || *rate > 192000) return KeyError(where, "rate", "must be 8000-192000");
  c.rate = *rate;
  auto format = Get<std::string>(block, where, "format", default_format);
  if (!format.ok()) return format.status();
  auto f = ParseSampleFormat(*format);
  if (!f.ok()) return KeyError(where, "format", std::string(f.status().message()));
  c.format = *f;
  return c;
}

absl::StatusOr<int> ChannelFrom(const json& block, const std::string& where, const std::string& key, int fallback) {
  auto ch = Get<int>(block, where, key, fallback);
  if (!ch.ok()) return ch.status();
  if (*ch < 0 || *ch > 63) return KeyError(where, key, "must be 0-63");
  return *ch;
}

}  // namespace duet
