// The house-timecode backends: "ltc" (LTC audio through an ALSA PCM), "mtc" (MIDI timecode on a
// rawmidi port), "hid" (a USB HID timecode reader). Each parses and checks its config block here
// and makes its device.

#include <set>

#include "absl/strings/str_cat.h"
#include "duet/drivers/config_block.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/timecode_devices.h"
#include "duet/drivers/pcm_block.h"

namespace duet {
namespace {

using nlohmann::json;

using config_block::Get;
using config_block::KeyError;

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

// The house block's PCM keys as PcmFrom reads them (its `sample_rate` is PcmFrom's `rate`), the
// values passed as they are so PcmFrom checks their types (json::value() would convert a float
// to int with undefined behaviour, or throw for a string: found by the config fuzzer).
json LtcPcmBlock(const json& b) {
  json out = json::object();
  if (b.contains("pcm")) out["pcm"] = b.at("pcm");
  if (b.contains("sample_rate")) out["rate"] = b.at("sample_rate");
  if (b.contains("format")) out["format"] = b.at("format");
  return out;
}
// Each house backend's parsed block.
struct LtcInput {
  PcmConfig pcm;    // channels is set from `channel` when the device is made
  int channel = 0;  // the LTC's channel in the PCM
};
struct MtcInput {
  std::string rawmidi;
};
struct HidInput {
  HidDeviceId id;
  HidReportLayout layout;
};

// A timecode device's log on replay (BackendContext::replay); empty live.
TimecodeReplay ReplayOf(const BackendContext& c) {
  if (c.replay == nullptr) return {};
  return {c.replay->For(c.device_id), c.clock};
}

}  // namespace

void RegisterTimecodeBackends(BackendRegistry* registry) {
  Backend ltc{.name = "ltc", .role = BackendRole::kHouse, .keys = {"pcm", "channel", "sample_rate", "format"}, .replays = true};
  ltc.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto p = PcmFrom(LtcPcmBlock(in.block), in.where, 48000, "S24_3LE");
    if (!p.ok()) return p.status();
    auto ch = ChannelFrom(in.block, in.where, "channel", 0);
    if (!ch.ok()) return ch.status();
    return MakeBackendConfig(LtcInput{*std::move(p), *ch});
  };
  ltc.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    auto in = ConfigOf<LtcInput>(c);
    if (!in.ok()) return in.status();
    PcmConfig p = (*in)->pcm;
    p.channels = (*in)->channel + 1;
    p.log = SeamOf(c.log, c.device_id, "pcm", kPcmReadSchema);
    if (c.replay != nullptr) {
      p.replay = c.replay->For(c.device_id);
      p.clock = c.clock;
    }
    return std::unique_ptr<TimecodeDevice>(MakeLtcTimecodeDevice(c.device_id, p, (*in)->channel, c.house_rate));
  };
  (void)registry->Register(std::move(ltc));

  Backend mtc{.name = "mtc", .role = BackendRole::kHouse, .keys = {"rawmidi"}, .replays = true};
  mtc.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto port = Get<std::string>(in.block, in.where, "rawmidi", "");
    if (!port.ok()) return port.status();
    if (port->empty()) return KeyError(in.where, "rawmidi", "required (an ALSA rawmidi port such as hw:2,0,0)");
    return MakeBackendConfig(MtcInput{*std::move(port)});
  };
  mtc.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    auto in = ConfigOf<MtcInput>(c);
    if (!in.ok()) return in.status();
    return MakeMtcTimecodeDevice(c.device_id, (*in)->rawmidi, c.house_rate,
                                 SeamOf(c.log, c.device_id, "rawmidi", kMidiReadSchema), ReplayOf(c));
  };
  (void)registry->Register(std::move(mtc));

  Backend hid{.name = "hid", .role = BackendRole::kHouse, .keys = {"hid", "hid_report"}, .replays = true};
  hid.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto id = Get<std::string>(in.block, in.where, "hid", "");
    if (!id.ok()) return id.status();
    auto parsed = ParseHidDeviceId(*id);
    if (!parsed.ok()) return KeyError(in.where, "hid", std::string(parsed.status().message()));
    auto layout = LayoutFrom(in.block, in.where);
    if (!layout.ok()) return layout.status();
    return MakeBackendConfig(HidInput{*std::move(parsed), *std::move(layout)});
  };
  hid.make_timecode = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<TimecodeDevice>> {
    auto in = ConfigOf<HidInput>(c);
    if (!in.ok()) return in.status();
    return MakeHidTimecodeDevice(c.device_id, (*in)->id, (*in)->layout, c.house_rate,
                                 SeamOf(c.log, c.device_id, "hid", kHidReportSchema), ReplayOf(c));
  };
  (void)registry->Register(std::move(hid));
}

}  // namespace duet
