// The phone backend "livelink": an iPhone running Live Link Face (OSC control, Live Link face
// datagrams, the take's files over the network or USB).

#include <tuple>

#include "absl/strings/str_cat.h"
#include "duet/drivers/config_block.h"
#include "duet/drivers/registry.h"
#include "duet/drivers/livelink.h"
#include "duet/drivers/vicon_trigger.h"  // ParseHostPort

namespace duet {

using nlohmann::json;

using config_block::Get;
using config_block::KeyError;

void RegisterLiveLinkBackend(BackendRegistry* registry) {
  Backend phone{.name = "livelink",
                .role = BackendRole::kPhone,
                .keys = {"osc", "reply_port", "livelink_port", "udid", "app_id", "battery_floor", "confirm_timeout_ms",
                         "retries"},
                .replays = true};
  phone.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto p = PhoneConfigFrom(in.block, in.where);
    if (!p.ok()) return p.status();
    return MakeBackendConfig(*std::move(p));
  };
  phone.make_device = [](const BackendContext& c) -> absl::StatusOr<std::unique_ptr<Device>> {
    auto parsed = ConfigOf<PhoneConfig>(c);
    if (!parsed.ok()) return parsed.status();
    PhoneConfig p = **parsed;
    p.actor = c.actor;
    p.livelink_log = SeamOf(c.log, c.device_id, "livelink", kDatagramSchema);
    p.osc_log = SeamOf(c.log, c.device_id, "osc", kDatagramSchema);
    p.replay = c.replay != nullptr ? c.replay->For(c.device_id) : nullptr;
    return std::unique_ptr<Device>(MakeLiveLinkPhone(p, c.clock));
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

}  // namespace duet
