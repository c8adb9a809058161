// Retention's choice of the local copies that may be freed (daemon/core/offload.h).

#include "daemon/core/offload.h"

#include <gtest/gtest.h>

namespace duet {
namespace {

FreeCandidate Take(const std::string& id, const std::string& order, int64_t bytes, bool verified) {
  return {id, id.substr(0, id.find('/')), order, bytes, verified};
}

TEST(FreeableTakesTest, OldestVerifiedFirstUntilThereIsRoomNeverToday) {
  const std::vector<FreeCandidate> c = {
      Take("2026-12-22/b_001", "2026-12-22T10:00:00.000Z", 40, true),
      Take("2026-12-22/a_001", "2026-12-22T09:00:00.000Z", 30, false),  // not on every target
      Take("2026-12-23/c_001", "2026-12-23T09:00:00.000Z", 50, true),
      Take("2026-12-24/d_001", "2026-12-24T09:00:00.000Z", 500, true),  // today's
      Take("2026-12-23/e_001", "2026-12-23T11:00:00.000Z", 20, true),
  };
  // Free 100 while 120 are wanted: b (40) is enough.
  EXPECT_EQ(FreeableTakes(c, 100, 120, "2026-12-24"), (std::vector<std::string>{"2026-12-22/b_001"}));
  // 10 free of 120: b, then c, then e; never a (unverified) nor d (today), however short.
  EXPECT_EQ(FreeableTakes(c, 10, 1000, "2026-12-24"),
            (std::vector<std::string>{"2026-12-22/b_001", "2026-12-23/c_001", "2026-12-23/e_001"}));
  EXPECT_TRUE(FreeableTakes(c, 120, 120, "2026-12-24").empty());  // room enough: nothing goes
  EXPECT_TRUE(FreeableTakes({}, 0, 120, "2026-12-24").empty());
}

TEST(OffloadRecordTest, OnlyAVerifiedRecordOfThisTakeJsonVouches) {
  OffloadRecord r;
  r.take_id = "2026-12-24/a_001";
  r.manifest_sha256 = "abc";
  EXPECT_FALSE(OffloadCurrent(r, "abc"));  // not verified
  r.verified = true;
  EXPECT_TRUE(OffloadCurrent(r, "abc"));
  EXPECT_FALSE(OffloadCurrent(r, "abd"));  // take.json changed since (a mark)
  EXPECT_FALSE(OffloadCurrent(std::nullopt, "abc"));
  EXPECT_EQ(OffloadRecordPath("/mnt/nas", r.take_id), "/mnt/nas/.duet-offload/2026-12-24/a_001.json");
  EXPECT_EQ(OffloadCopyDir("/mnt/nas", r.take_id), "/mnt/nas/2026-12-24/a_001");
}

}  // namespace
}  // namespace duet
