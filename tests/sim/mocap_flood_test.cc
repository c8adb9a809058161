// A flood of random and mutated datagrams on the mocap receiver's port, beside the simulated
// Tracker: nothing crashes, and the mocap stream is either still on a sane clock fit or shown
// DEGRADED with the reason.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "daemon/config.h"
#include "daemon/core/health.h"
#include "duet/drivers/mocap.h"
#include "tests/support/sim_studio.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

uint16_t FreeUdpPort() {
  asio::io_context io;
  asio::ip::udp::socket s(io, asio::ip::udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  return s.local_endpoint().port();
}

TEST(MocapFloodTest, RandomDatagramsLeaveTheFitSaneOrTheStreamDegraded) {
  testing::TempDir dir;
  const uint16_t port = FreeUdpPort();
  StudioConfig config = testing::SmallStudioConfig(dir.path(), absl::StrCat(R"({"mocap": {"port": )", port, "}}"));
  std::unique_ptr<Studio> studio = testing::StartLockedStudio(config, 2.0);
  ASSERT_NE(studio, nullptr);

  asio::io_context io;
  asio::ip::udp::socket tx(io, asio::ip::udp::v4());
  const asio::ip::udp::endpoint to(asio::ip::make_address("127.0.0.1"), port);
  std::mt19937 rng(42);
  std::vector<MocapObject> objects(3);
  for (size_t i = 0; i < objects.size(); ++i) objects[i].name = "A_Seg" + std::to_string(i);
  int sent = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(3);
  while (std::chrono::steady_clock::now() < until) {
    std::string d;
    switch (rng() % 3) {
      case 0:  // a well-formed datagram with a random frame number
        d = EncodeViconObjectStream(static_cast<uint32_t>(rng()), objects).value()[0];
        break;
      case 1: {  // a well-formed one with bytes flipped
        d = EncodeViconObjectStream(static_cast<uint32_t>(rng()), objects).value()[0];
        for (int k = 0; k < 4; ++k) d[rng() % d.size()] = static_cast<char>(rng());
        break;
      }
      default:  // noise
        d.resize(rng() % 600);
        for (char& c : d) c = static_cast<char>(rng());
    }
    asio::error_code ec;
    tx.send_to(asio::buffer(d), to, 0, ec);
    if (++sent % 64 == 0) std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const StudioSnapshot snap = studio->Snapshot();
  studio->Shutdown();
  const DeviceStatus* mocap = nullptr;
  for (const DeviceStatus& d : snap.devices) {
    if (d.info.id == "mocap") mocap = &d;
  }
  ASSERT_NE(mocap, nullptr);
  ASSERT_EQ(mocap->streams.size(), 1u);
  const StreamStatus& s = mocap->streams[0];
  const double off = std::abs(s.fit.fitted_rate_hz / 120.0 - 1);
  const bool bad = !(off <= kRateTolerance) || !(s.fit.residual_rms_ns <= JitterBoundNs(s.descriptor));
  std::cout << sent << " datagrams; mocap fit " << s.fit.fitted_rate_hz << " Hz, jitter " << s.fit.residual_rms_ns / 1e6
            << " ms; device " << (mocap->lost ? "lost" : mocap->degraded ? "degraded" : "ok") << ": " << mocap->detail << "\n";
  EXPECT_GT(sent, 20000);
  if (bad) {
    EXPECT_TRUE(mocap->degraded || mocap->lost);
    EXPECT_NE(mocap->detail.find("mocap"), std::string::npos);
  } else {
    EXPECT_FALSE(mocap->degraded) << mocap->detail;
  }
}

}  // namespace
}  // namespace duet
