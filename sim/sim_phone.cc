#include "sim/sim_phone.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "duet/base/arkit.h"
#include "duet/drivers/livelink.h"
#include "sim/lies.h"

namespace duet::sim {
namespace {

// Wi-Fi between the phone and the control station, on top of the tracker's own latency.
constexpr double kNetworkMs = 6.0;

// The face's values (the CSV's order, arkit.h) in the order a Live Link packet carries them.
std::vector<float> InPacketOrder(const std::vector<float>& csv) {
  std::vector<float> out(csv.size(), 0.f);
  for (size_t i = 0; i < out.size(); ++i) {
    const int at = ArkitIndex(LiveLinkValueName(i));
    out[i] = csv[at >= 0 ? static_cast<size_t>(at) : i];  // head and eyes: the same places in both
  }
  return out;
}

DeviceInfo SimPhoneInfo(const std::string& actor) {
  DeviceInfo info;
  info.id = actor + "/phone-sim";
  info.kind = "phone_app";
  info.backend = "sim";
  return info;
}

class SimPhoneAppImpl final : public SimPhoneApp {
 public:
  SimPhoneAppImpl(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index, std::function<uint16_t()> target_port)
      : SimPhoneApp(world->clock(), SimPhoneInfo(config.actor), std::move(target_port)), world_(std::move(world)),
        config_(std::move(config)), actor_index_(actor_index) {}
  ~SimPhoneAppImpl() override { Stop(); }
  int osc_port() const override { return app_.port(); }

 private:
  void Run() override {
    const Rational rate = config_.color_rate;
    const double r = RatioToHouse(rate, world_->house_rate());
    const double now = static_cast<double>(world_->clock()->Now());
    int64_t k = static_cast<int64_t>(std::ceil(world_->HouseFrameAtTrueTime(now) * r));
    const uint32_t seed = world_->config().seed * 131 + static_cast<uint32_t>(actor_index_) * 11;
    Noise noise(seed, config_.frame_latency_ms * 1.3 + kNetworkMs, config_.frame_jitter_ms, world_->config().hostility);
    LiveLinkPacket p;
    p.device_id = absl::StrCat("SIM-IPHONE-", config_.actor);
    p.subject = config_.actor;
    p.rate_num = static_cast<uint32_t>(rate.num);
    p.rate_den = static_cast<uint32_t>(rate.den);
    for (;; ++k) {
      const double t_true = world_->TrueTimeOfHouseFrame(static_cast<double>(k) / r);
      // Nothing is sent before the frame exists.
      if (!SleepUntil(static_cast<MonoNs>(t_true) + std::max<int64_t>(0, noise.Next()))) return;
      p.frame = static_cast<uint32_t>(k);
      p.values = InPacketOrder(FaceWeights(*world_, actor_index_, config_.voice_pitch_hz, t_true));
      app_.Frame(k, rate, p.values);
      Send(EncodeLiveLinkPacket(p));
    }
  }

  std::shared_ptr<const SimWorld> world_;
  RigConfig config_;
  int actor_index_;
  LiveLinkFaceApp app_;
};

}  // namespace

std::unique_ptr<SimPhoneApp> MakeSimPhoneApp(std::shared_ptr<const SimWorld> world, RigConfig config, int actor_index,
                                             std::function<uint16_t()> target_port) {
  return std::make_unique<SimPhoneAppImpl>(std::move(world), std::move(config), actor_index, std::move(target_port));
}

}  // namespace duet::sim
