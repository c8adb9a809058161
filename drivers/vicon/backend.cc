// The mocap backend "vicon": the receiver of a Vicon Tracker's UDP Object Stream.

#include "absl/strings/str_cat.h"
#include "duet/drivers/config_block.h"
#include "duet/drivers/registry.h"
#include "asio.hpp"
#include "duet/drivers/vicon.h"

namespace duet {

using nlohmann::json;

using config_block::Get;
using config_block::KeyError;

void RegisterViconBackend(BackendRegistry* registry) {
  Backend vicon{.name = "vicon", .role = BackendRole::kMocap, .keys = {"host", "port", "source"}, .replays = true};
  vicon.parse = [](const BackendParseInput& in) -> absl::StatusOr<std::shared_ptr<const BackendConfig>> {
    auto at = ViconEndpointFrom(in.block, in.where);
    if (!at.ok()) return at.status();
    auto source = Get<std::string>(in.block, in.where, "source", "");
    if (!source.ok()) return source.status();
    asio::error_code ec;
    if (!source->empty() && (asio::ip::make_address(*source, ec), ec)) {
      return KeyError(in.where, "source", "must be the Tracker's IP address (datagrams from any other are ignored)");
    }
    ViconEndpoint endpoint = *std::move(at);
    endpoint.source = *std::move(source);
    return MakeBackendConfig(std::move(endpoint));
  };
  vicon.make_devices = [](const BackendContext& c) -> absl::StatusOr<std::vector<std::unique_ptr<Device>>> {
    auto at = ConfigOf<ViconEndpoint>(c);
    if (!at.ok()) return at.status();
    auto rx = MakeViconDevice("mocap", (*at)->host, (*at)->port, c.rate, c.mocap_objects, c.clock, (*at)->source,
                              SeamOf(c.log, "mocap", "udp", kDatagramSchema),
                              c.replay != nullptr ? c.replay->For("mocap") : nullptr);
    if (!rx.ok()) return rx.status();
    std::vector<std::unique_ptr<Device>> devices;
    devices.push_back(std::move(*rx));
    return devices;
  };
  (void)registry->Register(std::move(vicon));
}

absl::StatusOr<ViconEndpoint> ViconEndpointFrom(const json& block, const std::string& where) {
  auto host = Get<std::string>(block, where, "host", "127.0.0.1");
  if (!host.ok()) return host.status();
  if (host->empty()) return KeyError(where, "host", "must name the address to listen on (0.0.0.0 for all)");
  auto port = Get<int>(block, where, "port", 0);
  if (!port.ok()) return port.status();
  if (*port < 0 || *port > 65535) return KeyError(where, "port", "must be 0-65535 (0: any free port)");
  return ViconEndpoint{*std::move(host), static_cast<uint16_t>(*port), ""};
}

}  // namespace duet
