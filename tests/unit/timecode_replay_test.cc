// MTC and HID timecode on replay: the logged reads (devicelog MidiRead / HidReport records) go
// through the devices' own parsing at their logged arrival times, on a virtual clock, and give
// exactly what that parsing gives the same bytes live: the house frames and their times.
// A malformed report on the log is refused as live, and a device with nothing logged is silent.

#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "duet/base/clock.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "duet/drivers/timecode_devices.h"
#include "duet/drivers/replay.h"
#include "duet/drivers/timecode_parsers.h"

namespace duet {
namespace {

// A device's logged reads, built in memory as DeviceLogSet reads them from a file.
class LoggedReads {
 public:
  // `message` serialized is the record (its payload inside, as the log keeps it).
  void Add(const std::string& seam, MonoNs arrival, const google::protobuf::MessageLite& message) {
    auto data = std::make_shared<const std::string>(message.SerializeAsString());
    ReplayRecord r;
    r.seam = seam;
    r.arrival_ns = arrival;
    r.sequence = records_.size();
    r.data = *data;
    r.pin = std::move(data);
    records_.push_back(std::move(r));
  }
  std::vector<ReplayRecord> Take() { return std::move(records_); }

 private:
  std::vector<ReplayRecord> records_;
};

class Collect final : public TimecodeOutput {
 public:
  void PushTimecode(int64_t house_frame, MonoNs timestamp_ns) override {
    std::lock_guard<std::mutex> lock(mu_);
    got_.emplace_back(house_frame, timestamp_ns);
  }
  // Waits (real time, at most 10 s) for `n` frames.
  std::vector<std::pair<int64_t, MonoNs>> WaitFor(size_t n) {
    for (int i = 0; i < 1000; ++i) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        if (got_.size() >= n) return got_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::lock_guard<std::mutex> lock(mu_);
    return got_;
  }

 private:
  std::mutex mu_;
  std::vector<std::pair<int64_t, MonoNs>> got_;
};

const FrameRate kHouse = FrameRate::Parse("30").value();
constexpr MonoNs kStart = 5'000'000'000;

TEST(TimecodeReplayTest, MtcReadsReplayThroughTheParserAtTheirArrivals) {
  LoggedReads reads;
  std::vector<std::pair<int64_t, MonoNs>> want;
  MtcParser parser;  // the reference: the same bytes through the parser directly
  // Two seconds of 30 fps MTC from 01:00:00:00, one rawmidi read per quarter frame (two bytes),
  // arriving 1/120 s apart with a little latency.
  for (int set = 0; set < 30; ++set) {
    const int f = (set * 2) % 30, s = (set * 2) / 30;
    const int nib[8] = {f & 0xF, f >> 4, s & 0xF, s >> 4, 0, 0, 1, 3 << 1};
    for (int p = 0; p < 8; ++p) {
      const uint8_t bytes[2] = {0xF1, static_cast<uint8_t>((p << 4) | nib[p])};
      const MonoNs arrival = kStart + (set * 8 + p) * 8'333'333 + (p % 3) * 150'000;
      devicelog::v1::MidiRead read;
      read.set_port("hw:2,0,0");
      read.set_payload(std::string(reinterpret_cast<const char*>(bytes), 2));
      reads.Add("rawmidi", arrival, read);
      for (const MtcReading& r : parser.Feed(bytes, 2, arrival)) {
        if (!r.reverse) want.emplace_back(HouseFrameOf(r.fields, kHouse).value(), r.arrival_ns);
      }
    }
  }
  ASSERT_GE(want.size(), 25u);
  MemoryReplay log("house-tc", reads.Take());
  VirtualClock clock(kStart - kNsPerSecond);
  auto dev = MakeMtcTimecodeDevice("house-tc", "hw:2,0,0", kHouse, nullptr, {&log, &clock});
  Collect out;
  ASSERT_TRUE(dev->Start(&out).ok());  // no rawmidi port is opened: the log stands in for it
  EXPECT_EQ(out.WaitFor(want.size()), want);
  EXPECT_GE(clock.Now(), log.last_arrival_ns());  // handed over at their arrivals
  dev->Stop();
}

TEST(TimecodeReplayTest, HidReportsReplayThroughTheParserAtTheirArrivals) {
  LoggedReads reads;
  HidReportLayout layout;
  layout.report_id = 1;
  std::vector<std::pair<int64_t, MonoNs>> want;
  for (int i = 0; i < 60; ++i) {
    uint8_t rep[6] = {1, 10, 20, static_cast<uint8_t>(i / 30), static_cast<uint8_t>(i % 30), 2};
    if (i == 17) rep[2] = 61;  // a malformed report: refused on replay as it is live
    const MonoNs arrival = kStart + i * 33'333'333 + (i % 4) * 400'000;
    devicelog::v1::HidReport r;
    r.set_path("1d6b:0104");
    r.set_payload(std::string(reinterpret_cast<const char*>(rep), sizeof rep));
    reads.Add("hid", arrival, r);
    HidStats stats;
    if (auto p = ParseHidTimecodeReport(layout, rep, sizeof rep, &stats); p.ok()) {
      want.emplace_back(HouseFrameOf(p->fields, kHouse).value(), arrival);
    }
  }
  ASSERT_EQ(want.size(), 59u);
  MemoryReplay log("house-tc", reads.Take());
  VirtualClock clock(kStart - kNsPerSecond);
  auto dev = MakeHidTimecodeDevice("house-tc", ParseHidDeviceId("1d6b:0104").value(), layout, kHouse, nullptr,
                                   {&log, &clock});
  Collect out;
  ASSERT_TRUE(dev->Start(&out).ok());  // no hidraw device is opened
  EXPECT_EQ(out.WaitFor(want.size()), want);
  dev->Stop();
}

TEST(TimecodeReplayTest, ADeviceWithNothingLoggedIsSilent) {
  MemoryReplay log("house-tc", {});
  VirtualClock clock(kStart);
  auto dev = MakeMtcTimecodeDevice("house-tc", "hw:9,0,0", kHouse, nullptr, {&log, &clock});
  Collect out;
  ASSERT_TRUE(dev->Start(&out).ok());
  EXPECT_TRUE(out.WaitFor(0).empty());
  dev->Stop();
}

}  // namespace
}  // namespace duet
