// DeviceLogHub: the rolling pre-roll, logging on and off, bounded queues, and what a take's log
// file holds, on a ManualClock.

#include "daemon/core/device_log.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "daemon/bundle/mcap.h"
#include "duet/base/file.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "tests/support/temp_dir.h"

namespace duet {
namespace {

namespace dl = devicelog::v1;

void Hid(SeamLog* seam, MonoNs at, const std::string& bytes) {
  dl::HidReport r;
  r.set_path("16c0:05df");
  RecordSeam(seam, at, 0, r, std::make_shared<const std::string>(bytes));
}

struct Read {
  std::vector<std::pair<uint64_t, std::string>> records;  // log time, payload
  std::string topic, schema;
};

Read ReadLog(const std::string& path) {
  Read out;
  auto map = MappedFile::Open(path).value();
  auto scan = mcap::Scan(map.view()).value();
  EXPECT_TRUE(scan.has_footer);
  for (const auto& [id, ch] : scan.channels) out.topic = ch.topic;
  for (const auto& [id, s] : scan.schemas) out.schema = s.name;
  for (const mcap::Message& m : scan.messages) {
    dl::HidReport r;
    EXPECT_TRUE(r.ParseFromArray(m.data.data(), static_cast<int>(m.data.size())));
    EXPECT_EQ(r.path(), "16c0:05df");
    out.records.emplace_back(m.log_time, r.payload());
  }
  return out;
}

TEST(DeviceLogHubTest, OffUntilRetainedAndNothingKeptOnceReleased) {
  ManualClock clock(1'000 * kNsPerMs);
  DeviceLogHub hub(&clock, DeviceLogOptions{});
  SeamLog* seam = hub.Seam("house-tc", "hid", kHidReportSchema);
  EXPECT_EQ(seam, hub.Seam("house-tc", "hid", kHidReportSchema));
  EXPECT_FALSE(seam->enabled());
  Hid(seam, clock.Now(), "ignored");
  EXPECT_EQ(hub.stats().records, 0u);
  hub.Retain();
  EXPECT_TRUE(seam->enabled());
  Hid(seam, clock.Now(), "kept");
  EXPECT_EQ(hub.stats().records, 1u);
  hub.Release();
  EXPECT_FALSE(hub.logging());
  EXPECT_EQ(hub.stats().preroll_bytes, 0);
}

TEST(DeviceLogHubTest, ATakeGetsThePrerollThenEverythingUntilItsEnd) {
  testing::TempDir dir;
  ManualClock clock(10 * kNsPerSecond);
  DeviceLogOptions o;
  o.always = true;
  o.preroll_s = 1.0;
  DeviceLogHub hub(&clock, o);
  SeamLog* seam = hub.Seam("house-tc", "hid", kHidReportSchema);
  // 3 s of records, one each 100 ms: only the second before the newest stays in the window.
  for (int i = 0; i < 30; ++i) {
    Hid(seam, clock.Now(), "r" + std::to_string(i));
    clock.Advance(100 * kNsPerMs);
  }
  const MonoNs begin = clock.Now();
  auto take = hub.BeginTake(dir.path(), INT64_MIN).value();
  for (int i = 30; i < 40; ++i) {
    Hid(seam, clock.Now(), "r" + std::to_string(i));
    clock.Advance(100 * kNsPerMs);
  }
  const MonoNs until = clock.Now() - 450 * kNsPerMs;  // r35..r39 arrive after the end
  std::vector<DeviceLogRecord> logs;
  ASSERT_TRUE(take->Finish(until, &logs).ok());
  ASSERT_EQ(logs.size(), 1u);
  EXPECT_EQ(logs[0].device_id, "house-tc");
  EXPECT_EQ(logs[0].file, "devicelog/house-tc.mcap");
  const Read r = ReadLog(dir.path() + "/devicelog/house-tc.mcap");
  EXPECT_EQ(r.topic, "/hid");
  EXPECT_EQ(r.schema, kHidReportSchema);
  ASSERT_EQ(r.records.size(), 17u);  // r19 (1 s before r29) .. r35
  EXPECT_EQ(r.records.front().second, "r19");
  EXPECT_EQ(r.records.back().second, "r35");
  EXPECT_EQ(logs[0].messages, 17);
  EXPECT_EQ(logs[0].seams.at("hid"), 17);
  EXPECT_EQ(static_cast<MonoNs>(r.records.front().first), begin - 1100 * kNsPerMs);
  EXPECT_EQ(logs[0].first_ns, begin - 1100 * kNsPerMs);
  EXPECT_FALSE(logs[0].sha256.empty());
  // The hub goes on logging for the next take; this one takes nothing more.
  Hid(seam, clock.Now(), "after");
  EXPECT_EQ(hub.stats().takes_open, 0);
}

TEST(DeviceLogHubTest, AFullQueueCountsDropsPerSeamAndTheWindowHasACap) {
  testing::TempDir dir;
  ManualClock clock(kNsPerSecond);
  DeviceLogOptions o;
  o.always = true;
  o.preroll_s = 100;
  o.max_preroll_bytes = 10 * 1024;
  o.max_queue_bytes = 0;  // no room at all: every record of the take is dropped
  DeviceLogHub hub(&clock, o);
  SeamLog* seam = hub.Seam("A/rig", "color", kHidReportSchema);
  for (int i = 0; i < 20; ++i) Hid(seam, clock.Now(), std::string(1000, 'x'));
  EXPECT_GT(hub.stats().preroll_evicted, 0u);
  EXPECT_LE(hub.stats().preroll_bytes, o.max_preroll_bytes);
  auto take = hub.BeginTake(dir.path(), INT64_MIN).value();
  for (int i = 0; i < 5; ++i) Hid(seam, clock.Now(), "y");
  std::vector<DeviceLogRecord> logs;
  ASSERT_TRUE(take->Finish(INT64_MAX, &logs).ok());
  ASSERT_EQ(logs.size(), 1u);
  EXPECT_EQ(logs[0].messages, 0);
  EXPECT_GE(logs[0].dropped.at("color"), 5);
  EXPECT_TRUE(logs[0].file.empty());
  EXPECT_FALSE(std::filesystem::exists(dir.path() + "/devicelog/A/rig.mcap"));
}

TEST(DeviceLogHubTest, ATakeArmedWithTheFlagHandsItsRetainBack) {
  testing::TempDir dir;
  ManualClock clock(kNsPerSecond);
  DeviceLogHub hub(&clock, DeviceLogOptions{});
  hub.Retain();
  {
    auto take = hub.BeginTake(dir.path(), INT64_MIN, /*release=*/true).value();
    EXPECT_TRUE(hub.logging());
  }  // destroyed without Finish: closes, and releases
  EXPECT_FALSE(hub.logging());
}

}  // namespace
}  // namespace duet
