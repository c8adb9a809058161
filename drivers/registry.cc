#include "duet/drivers/registry.h"

#include <algorithm>
#include <set>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "asio.hpp"
#include "config_block.h"
#include "duet/drivers/hardware.h"
#include "duet/drivers/livelink.h"
#include "duet/drivers/usb.h"
#include "duet/drivers/v4l2.h"
#include "duet/drivers/vicon_trigger.h"

namespace duet {
namespace {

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

absl::StatusOr<HidReportLayout> LayoutFrom(const json& block, const std::string& where) {
  HidReportLayout l;
  if (!block.contains("hid_report")) return l;
  const json& r = block.at("hid_report");
  if (!r.is_object()) return KeyError(where, "hid_report", "must be an object");
  const std::string w = where + ".hid_report";
  static const std::set<std::string> kKeys = {"id", "hours", "minutes", "seconds", "frames", "flags"};
  for (auto it = r.begin(); it != r.end(); ++it) {
    if (!kKeys.count(it.key())) return absl::InvalidArgumentError(absl::StrCat("unknown config key ", w, ".", it.key()));
  }
  int* fields[] = {&l.report_id, &l.hours, &l.minutes, &l.seconds, &l.frames, &l.flags};
  const char* names[] = {"id", "hours", "minutes", "seconds", "frames", "flags"};
  for (int i = 0; i < 6; ++i) {
    auto v = Get<int>(r, w, names[i], *fields[i]);
    if (!v.ok()) return v.status();
    if (*v < 0 || *v > 63) return KeyError(w, names[i], "must be 0-63");
    *fields[i] = *v;
  }
  return l;
}

}  // namespace

const char* BackendRoleName(BackendRole role) {
  switch (role) {
    case BackendRole::kHouse: return "house";
    case BackendRole::kMics: return "mics";
    case BackendRole::kLtcOut: return "ltc_out";
    case BackendRole::kRig: return "video";
    case BackendRole::kMocap: return "mocap";
    case BackendRole::kPhone: return "phone";
  }
  return "?";
}

absl::Status BackendRegistry::Register(Backend backend) {
  const auto key = std::make_pair(backend.role, backend.name);
  if (backends_.count(key)) {
    return absl::AlreadyExistsError(absl::StrCat(BackendRoleName(backend.role), " backend ", backend.name, " twice"));
  }
  backends_.emplace(key, std::move(backend));
  return absl::OkStatus();
}

absl::StatusOr<const Backend*> BackendRegistry::Find(BackendRole role, const std::string& name) const {
  auto it = backends_.find({role, name});
  if (it == backends_.end()) {
    return absl::NotFoundError(absl::StrCat("no ", BackendRoleName(role), " backend '", name, "' (registered: ",
                                            absl::StrJoin(Names(role), ", "), ")"));
  }
  return &it->second;
}

std::vector<std::string> BackendRegistry::Names(BackendRole role) const {
  std::vector<std::string> out;
  for (const auto& [key, b] : backends_) {
    if (key.first == role) out.push_back(key.second);
  }
  return out;
}

absl::Status BackendRegistry::Validate(BackendRole role, const std::string& name, const json& block,
                                       const std::string& where, const std::vector<std::string>& generic) const {
  auto b = Find(role, name);
  if (!b.ok()) return absl::InvalidArgumentError(absl::StrCat(where, ".backend: ", b.status().message()));
  if (!block.is_object()) return absl::InvalidArgumentError(absl::StrCat(where, " must be an object"));
  for (auto it = block.begin(); it != block.end(); ++it) {
    const std::string& k = it.key();
    if (std::find(generic.begin(), generic.end(), k) != generic.end()) continue;
    if (std::find((*b)->keys.begin(), (*b)->keys.end(), k) != (*b)->keys.end()) continue;
    return absl::InvalidArgumentError(absl::StrCat("unknown config key ", where, ".", k, " for backend ", name));
  }
  return (*b)->validate ? (*b)->validate(block, where) : absl::OkStatus();
}

// The house block's PCM keys as PcmFrom reads them (its `sample_rate` is PcmFrom's `rate`), the
// values passed as they are so PcmFrom checks their types (json::value() would convert a float
// to int with undefined behaviour, or throw for a string: found by the config fuzzer).
namespace {
json LtcPcmBlock(const json& b) {
  json out = json::object();
  if (b.contains("pcm")) out["pcm"] = b.at("pcm");
  if (b.contains("sample_rate")) out["rate"] = b.at("sample_rate");
  if (b.contains("format")) out["format"] = b.at("format");
  return out;
}
// A timecode device's log on replay (BackendContext::replay); empty live.
TimecodeReplay ReplayOf(const BackendContext& c) {
  if (c.replay == nullptr) return {};
  return {c.replay->For(c.device_id), c.clock};
}

}  // namespace

void RegisterHardwareBackends(BackendRegistry* registry) {
  Backend ltc;
  ltc.name = "ltc";
  ltc.role = BackendRole::kHouse;
  ltc.keys = {"pcm", "channel", "sample_rate", "format"};
  ltc.replays = true;
  ltc.validate = [](const json& b, const std::string& w) -> absl::Status {
    auto p = PcmFrom(LtcPcmBlock(b), w, 48000, "S24_3LE");
    if (!p.ok()) return p.status();
    return ChannelFrom(b, w, "channel", 0).status();
  };
  ltc.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    auto p = PcmFrom(LtcPcmBlock(c.block), c.where, 48000, "S24_3LE");
    if (!p.ok()) return p.status();
    auto ch = ChannelFrom(c.block, c.where, "channel", 0);
    if (!ch.ok()) return ch.status();
    p->channels = *ch + 1;
    p->log = SeamOf(c.log, c.device_id, "pcm", kPcmReadSchema);
    if (c.replay != nullptr) {
      p->replay = c.replay->For(c.device_id);
      p->clock = c.clock;
    }
    return std::unique_ptr<TimecodeDevice>(MakeLtcTimecodeDevice(c.device_id, *p, *ch, c.house_rate));
  };
  (void)registry->Register(std::move(ltc));

  Backend mtc;
  mtc.name = "mtc";
  mtc.role = BackendRole::kHouse;
  mtc.keys = {"rawmidi"};
  mtc.replays = true;
  mtc.validate = [](const json& b, const std::string& w) -> absl::Status {
    auto port = Get<std::string>(b, w, "rawmidi", "");
    if (!port.ok()) return port.status();
    if (port->empty()) return KeyError(w, "rawmidi", "required (an ALSA rawmidi port such as hw:2,0,0)");
    return absl::OkStatus();
  };
  mtc.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    return MakeMtcTimecodeDevice(c.device_id, c.block.value("rawmidi", ""), c.house_rate,
                                 SeamOf(c.log, c.device_id, "rawmidi", kMidiReadSchema), ReplayOf(c));
  };
  (void)registry->Register(std::move(mtc));

  Backend hid;
  hid.name = "hid";
  hid.role = BackendRole::kHouse;
  hid.keys = {"hid", "hid_report"};
  hid.replays = true;
  hid.validate = [](const json& b, const std::string& w) -> absl::Status {
    auto id = Get<std::string>(b, w, "hid", "");
    if (!id.ok()) return id.status();
    if (auto p = ParseHidDeviceId(*id); !p.ok()) return KeyError(w, "hid", std::string(p.status().message()));
    return LayoutFrom(b, w).status();
  };
  hid.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    auto id = ParseHidDeviceId(c.block.value("hid", ""));
    if (!id.ok()) return id.status();
    auto layout = LayoutFrom(c.block, c.where);
    if (!layout.ok()) return layout.status();
    return MakeHidTimecodeDevice(c.device_id, *id, *layout, c.house_rate,
                                 SeamOf(c.log, c.device_id, "hid", kHidReportSchema), ReplayOf(c));
  };
  (void)registry->Register(std::move(hid));

  Backend alsa;
  alsa.name = "alsa";
  alsa.role = BackendRole::kMics;
  alsa.keys = {"pcm", "channels", "rate", "format"};
  alsa.replays = true;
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
  alsa.validate = [mics](const json& b, const std::string& w) -> absl::Status { return mics(b, w, 48000).status(); };
  alsa.make_device = [mics](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<Device>> {
    auto m = mics(c.block, c.where, c.audio_rate);
    if (!m.ok()) return m.status();
    m->actor = c.actor;
    m->house = c.house_rate;
    m->pcm.log = SeamOf(c.log, c.device_id, "pcm", kPcmReadSchema);
    if (c.replay != nullptr) {
      m->pcm.replay = c.replay->For(c.device_id);
      m->pcm.clock = c.clock;
    } else if (m->pcm.pcm == "rig") {
      // The sound card on the rig's own USB device: by the rig_usb serial, else the camera's name.
      if (auto u = ParseRigUsb(c.rig_usb); u.ok() && !u->serial.empty()) m->rig_device = u->serial;
      if (m->rig_device.empty()) m->rig_device = c.rig_device;
      if (m->rig_device.empty()) {
        return KeyError(c.where, "pcm", "\"rig\" needs the actor's rig_usb (with a serial) or video.device to find the card");
      }
    }
    return std::unique_ptr<Device>(MakeAlsaMicsDevice(*m));
  };
  (void)registry->Register(std::move(alsa));

  Backend out;
  out.name = "alsa";
  out.role = BackendRole::kLtcOut;
  out.keys = {"pcm", "channel", "channels", "rate", "volume_dbfs"};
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
  out.validate = [out_config](const json& b, const std::string& w) -> absl::Status { return out_config(b, w).status(); };
  out.make_follower = [out_config](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<HouseFollower>> {
    auto o = out_config(c.block, c.where);
    if (!o.ok()) return o.status();
    o->id = c.device_id;
    o->house = c.house_rate;
    return std::unique_ptr<HouseFollower>(MakeLtcOutputDevice(*o));
  };
  (void)registry->Register(std::move(out));

  Backend vicon;
  vicon.name = "vicon";
  vicon.role = BackendRole::kMocap;
  vicon.keys = {"host", "port", "source"};
  vicon.validate = [](const json& b, const std::string& w) -> absl::Status {
    if (auto at = ViconEndpointFrom(b, w); !at.ok()) return at.status();
    auto source = Get<std::string>(b, w, "source", "");
    if (!source.ok()) return source.status();
    asio::error_code ec;
    if (!source->empty() && (asio::ip::make_address(*source, ec), ec)) {
      return KeyError(w, "source", "must be the Tracker's IP address (datagrams from any other are ignored)");
    }
    return absl::OkStatus();
  };
  vicon.replays = true;
  vicon.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    auto at = ViconEndpointFrom(c.block, c.where);
    if (!at.ok()) return at.status();
    auto rx = MakeViconDevice("mocap", at->first, at->second, c.rate, c.mocap_objects, c.clock, c.block.value("source", ""),
                              SeamOf(c.log, "mocap", "udp", kDatagramSchema),
                              c.replay != nullptr ? c.replay->For("mocap") : nullptr);
    if (!rx.ok()) return rx.status();
    std::vector<std::unique_ptr<Device>> devices;
    devices.push_back(std::move(*rx));
    return devices;
  };
  (void)registry->Register(std::move(vicon));

  RegisterV4l2Backend(registry, v4l2::SystemSyscalls());

  Backend phone;
  phone.name = "livelink";
  phone.role = BackendRole::kPhone;
  phone.keys = {"osc", "reply_port", "livelink_port", "udid", "app_id", "battery_floor", "confirm_timeout_ms", "retries"};
  phone.validate = [](const json& b, const std::string& w) -> absl::Status { return PhoneConfigFrom(b, w).status(); };
  phone.replays = true;
  phone.make_device = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<Device>> {
    auto p = PhoneConfigFrom(c.block, c.where);
    if (!p.ok()) return p.status();
    p->actor = c.actor;
    p->livelink_log = SeamOf(c.log, c.device_id, "livelink", kDatagramSchema);
    p->osc_log = SeamOf(c.log, c.device_id, "osc", kDatagramSchema);
    p->replay = c.replay != nullptr ? c.replay->For(c.device_id) : nullptr;
    return std::unique_ptr<Device>(MakeLiveLinkPhone(*p, c.clock));
  };
  (void)registry->Register(std::move(phone));
}

absl::StatusOr<PhoneConfig> PhoneConfigFrom(const json& b, const std::string& w) {
  PhoneConfig p;
  auto osc = Get<std::string>(b, w, "osc", "");
  if (!osc.ok()) return osc.status();
  auto hp = ParseHostPort(*osc, false);
  if (!hp.ok()) return KeyError(w, "osc", "required: the app's OSC listener as \"ip:port\" (Live Link Face, OSC settings)");
  p.osc_host = hp->first;
  p.osc_port = hp->second;
  for (const auto& [key, field, fallback] : {std::tuple{"reply_port", &p.reply_port, 0}, std::tuple{"livelink_port", &p.livelink_port, 11111}}) {
    auto v = Get<int>(b, w, key, fallback);
    if (!v.ok()) return v.status();
    if (*v < 0 || *v > 65535) return KeyError(w, key, "must be 0-65535");
    *field = static_cast<uint16_t>(*v);
  }
  auto udid = Get<std::string>(b, w, "udid", "");
  if (!udid.ok()) return udid.status();
  p.udid = *udid;
  auto app_id = Get<std::string>(b, w, "app_id", p.app_id);
  if (!app_id.ok()) return app_id.status();
  if (app_id->empty()) return KeyError(w, "app_id", "must name the app's bundle id");
  p.app_id = *app_id;
  auto floor = Get<double>(b, w, "battery_floor", 0.2);
  if (!floor.ok()) return floor.status();
  if (*floor < 0 || *floor > 1) return KeyError(w, "battery_floor", "must be 0-1 (a fraction of full charge)");
  p.battery_floor = *floor;
  auto timeout = Get<int>(b, w, "confirm_timeout_ms", 1000);
  if (!timeout.ok()) return timeout.status();
  if (*timeout < 50 || *timeout > 30000) return KeyError(w, "confirm_timeout_ms", "must be 50-30000");
  p.confirm_timeout_ms = *timeout;
  auto retries = Get<int>(b, w, "retries", 3);
  if (!retries.ok()) return retries.status();
  if (*retries < 1 || *retries > 20) return KeyError(w, "retries", "must be 1-20");
  p.retries = *retries;
  return p;
}

absl::StatusOr<std::pair<std::string, uint16_t>> ViconEndpointFrom(const json& block, const std::string& where) {
  auto host = Get<std::string>(block, where, "host", "127.0.0.1");
  if (!host.ok()) return host.status();
  if (host->empty()) return KeyError(where, "host", "must name the address to listen on (0.0.0.0 for all)");
  auto port = Get<int>(block, where, "port", 0);
  if (!port.ok()) return port.status();
  if (*port < 0 || *port > 65535) return KeyError(where, "port", "must be 0-65535 (0: any free port)");
  return std::make_pair(*host, static_cast<uint16_t>(*port));
}

}  // namespace duet
