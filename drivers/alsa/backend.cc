// The ALSA backends: microphones "alsa" (an actor's main and backup, and an LTC input of its
// own, from one capture PCM) and the LTC output "alsa" (house time on a playback PCM).

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "duet/drivers/config_block.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/alsa_mics.h"
#include "duet/drivers/timecode_devices.h"
#include "duet/drivers/pcm_block.h"
#include "duet/drivers/usb.h"

namespace duet {

using nlohmann::json;

using config_block::Get;
using config_block::KeyError;

void RegisterAlsaBackends(BackendRegistry* registry) {
  Backend alsa{.name = "alsa", .role = BackendRole::kMics, .keys = {"pcm", "channels", "rate", "format"}, .replays = true};
  auto mics = [](const json& b, const std::string& w, int default_rate) -> absl::StatusOr<AlsaMicsConfig> {
    AlsaMicsConfig m;
    auto p = PcmFrom(b, w, default_rate, "S24_3LE");
    if (!p.ok()) return p.status();
    m.pcm = *p;
    if (b.contains("channels")) {
      const json& ch = b.at("channels");
      if (!ch.is_object()) return KeyError(w, "channels", "must be an object like {\"main\": 0, \"backup\": 1}");
      for (auto it = ch.begin(); it != ch.end(); ++it) {
        if (it.key() != "main" && it.key() != "backup" && it.key() != "ltc") {
          return absl::InvalidArgumentError(absl::StrCat("unknown config key ", w, ".channels.", it.key()));
        }
      }
      auto main = ChannelFrom(ch, w + ".channels", "main", 0);
      if (!main.ok()) return main.status();
      auto backup = ChannelFrom(ch, w + ".channels", "backup", 1);
      if (!backup.ok()) return backup.status();
      m.main_channel = *main;
      m.backup_channel = *backup;
      if (ch.contains("ltc")) {
        auto ltc_in = ChannelFrom(ch, w + ".channels", "ltc", -1);
        if (!ltc_in.ok()) return ltc_in.status();
        if (*ltc_in == m.main_channel || *ltc_in == m.backup_channel) {
          return KeyError(w + ".channels", "ltc", "must be an input of its own, not a microphone's");
        }
        m.ltc_channel = *ltc_in;
      }
    }
    m.pcm.channels = std::max({m.main_channel, m.backup_channel, m.ltc_channel}) + 1;
    return m;
  };
  // The config gives `rate` (the actor's audio_rate when the block has none).
  alsa.parse = [mics](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto m = mics(in.block, in.where, 48000);
    if (!m.ok()) return m.status();
    return MakeBackendConfig(*std::move(m));
  };
  alsa.make_device = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<Device>> {
    auto parsed = ConfigOf<AlsaMicsConfig>(c);
    if (!parsed.ok()) return parsed.status();
    AlsaMicsConfig m = **parsed;
    m.actor = c.actor;
    m.house = c.house_rate;
    m.pcm.log = SeamOf(c.log, c.device_id, "pcm", kPcmReadSchema);
    if (c.replay != nullptr) {
      m.pcm.replay = c.replay->For(c.device_id);
      m.pcm.clock = c.clock;
    } else if (m.pcm.pcm == "rig") {
      // The sound card on the rig's own USB device: by the rig_usb serial, else the camera's name.
      if (auto u = ParseRigUsb(c.rig_usb); u.ok() && !u->serial.empty()) m.rig_device = u->serial;
      if (m.rig_device.empty()) m.rig_device = c.rig_device;
      if (m.rig_device.empty()) {
        return KeyError(c.where, "pcm", "\"rig\" needs the actor's rig_usb (with a serial) or video.device to find the card");
      }
    }
    return std::unique_ptr<Device>(MakeAlsaMicsDevice(m));
  };
  (void)registry->Register(std::move(alsa));

  Backend out{.name = "alsa", .role = BackendRole::kLtcOut,
              .keys = {"pcm", "channel", "channels", "rate", "volume_dbfs"}};
  auto out_config = [](const json& b, const std::string& w) -> absl::StatusOr<LtcOutputConfig> {
    LtcOutputConfig o;
    auto pcm = Get<std::string>(b, w, "pcm", "");
    if (!pcm.ok()) return pcm.status();
    if (pcm->empty()) return KeyError(w, "pcm", "required (an ALSA playback PCM such as hw:CARD=UR22,DEV=0)");
    o.pcm = *pcm;
    auto ch = ChannelFrom(b, w, "channel", 0);
    if (!ch.ok()) return ch.status();
    o.channel = *ch;
    auto chs = Get<int>(b, w, "channels", o.channel + 1);
    if (!chs.ok()) return chs.status();
    if (*chs <= o.channel || *chs > 64) return KeyError(w, "channels", "must be more than channel and at most 64");
    o.channels = *chs;
    auto rate = Get<int>(b, w, "rate", 48000);
    if (!rate.ok()) return rate.status();
    if (*rate < 8000 || *rate > 192000) return KeyError(w, "rate", "must be 8000-192000");
    o.rate = *rate;
    auto vol = Get<double>(b, w, "volume_dbfs", -18.0);
    if (!vol.ok()) return vol.status();
    if (*vol > 0 || *vol < -60) return KeyError(w, "volume_dbfs", "must be -60 to 0");
    o.volume_dbfs = *vol;
    return o;
  };
  out.parse = [out_config](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto o = out_config(in.block, in.where);
    if (!o.ok()) return o.status();
    return MakeBackendConfig(*std::move(o));
  };
  out.make_follower = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<HouseFollower>> {
    auto parsed = ConfigOf<LtcOutputConfig>(c);
    if (!parsed.ok()) return parsed.status();
    LtcOutputConfig o = **parsed;
    o.id = c.device_id;
    o.house = c.house_rate;
    return std::unique_ptr<HouseFollower>(MakeLtcOutputDevice(o));
  };
  (void)registry->Register(std::move(out));
}

}  // namespace duet
