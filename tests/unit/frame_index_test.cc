#include "duet/time/frame_index.h"

#include <gtest/gtest.h>

#include <vector>

namespace duet {
namespace {

constexpr double kPeriod = 1e9 / 60;  // a 60 fps camera
constexpr MonoNs kT0 = 7'000'000'000;

std::shared_ptr<const CapturedFrame> Frame(uint64_t sequence, double t_ns) {
  auto f = std::make_shared<ImageFrame>();
  f->sequence = sequence;
  f->timestamp_ns = static_cast<MonoNs>(t_ns);
  return f;
}

// The stream's fit as the core has it: index k at kT0 + k * period.
std::optional<LinearMap> Fit() { return LinearMap{0, static_cast<double>(kT0), kPeriod}; }

// Feeds frame k (true index) with counter `seq` at its true time plus `late_ns`.
std::vector<int64_t> Feed(FrameIndexer* ix, int64_t k, uint64_t seq, double late_ns = 0,
                          std::optional<LinearMap> fit = Fit()) {
  std::vector<int64_t> out;
  for (const IndexedFrame& f : ix->Add(Frame(seq, static_cast<double>(kT0) + static_cast<double>(k) * kPeriod + late_ns), fit)) {
    out.push_back(f.index);
  }
  return out;
}

TEST(FrameIndexerTest, ConsecutiveCountersAreConsecutiveIndexes) {
  FrameIndexer ix(32, kPeriod);
  for (int64_t k = 0; k < 10; ++k) EXPECT_EQ(Feed(&ix, k, 5000 + static_cast<uint64_t>(k)), std::vector<int64_t>{k});
  EXPECT_EQ(ix.stats().jumps, 0);
}

// A restart the device marks (a re-opened node counting from 0, a sequence that went back) is
// carried on the old counter by time, and its index is decided as a jump's is, by the votes of
// the first stamps on the new counter: a first stamp 25 ms late (an outlier, 1.5 frames) moves
// nothing, and the carried counter follows the decided index. Unmarked, the same step is a jump.
TEST(FrameIndexerTest, AMarkedRestartIsDecidedByTheVotesOfItsFirstStamps) {
  FrameIndexer ix(63, kPeriod);
  for (int64_t k = 0; k < 10; ++k) EXPECT_EQ(Feed(&ix, k, 700 + static_cast<uint64_t>(k)), std::vector<int64_t>{k});
  // Away for frames 10-39; frame 40 is the re-opened node's first, counted 0.
  auto f = std::make_shared<ImageFrame>();
  f->sequence = 0;
  f->counter_restarted = true;
  f->timestamp_ns = static_cast<MonoNs>(static_cast<double>(kT0) + 40 * kPeriod + 25e6);
  EXPECT_TRUE(ix.Add(f, Fit()).empty()) << "held for its votes";
  EXPECT_TRUE(Feed(&ix, 41, 1, 0.3e6).empty());
  std::vector<IndexedFrame> out;
  for (const IndexedFrame& i : ix.Add(Frame(2, static_cast<double>(kT0) + 42 * kPeriod - 0.2e6), Fit())) out.push_back(i);
  ASSERT_EQ(out.size(), 3u);
  for (size_t i = 0; i < out.size(); ++i) {
    EXPECT_EQ(out[i].index, 40 + static_cast<int64_t>(i));
    EXPECT_EQ(out[i].counter, 740u + i) << "the device's counter carried on where the votes put it";
  }
  for (int64_t k = 43; k < 45; ++k) EXPECT_EQ(Feed(&ix, k, static_cast<uint64_t>(k - 40)), std::vector<int64_t>{k});
  EXPECT_EQ(ix.stats().jumps, 0);
  EXPECT_EQ(ix.stats().restarts, 1);

  // Without a fit yet, the first stamp is all there is: placed at once.
  FrameIndexer early(63, kPeriod);
  for (int64_t k = 0; k < 10; ++k) Feed(&early, k, 700 + static_cast<uint64_t>(k), 0, std::nullopt);
  auto g = std::make_shared<ImageFrame>(*f);
  g->timestamp_ns = static_cast<MonoNs>(static_cast<double>(kT0) + 40 * kPeriod + 0.2e6);
  const std::vector<IndexedFrame> at_once = early.Add(g, std::nullopt);
  ASSERT_EQ(at_once.size(), 1u);
  EXPECT_EQ(at_once[0].index, 40);
  EXPECT_EQ(at_once[0].counter, 740u);

  FrameIndexer unmarked(63, kPeriod);
  for (int64_t k = 0; k < 10; ++k) Feed(&unmarked, k, 700 + static_cast<uint64_t>(k));
  EXPECT_TRUE(Feed(&unmarked, 40, 0).empty()) << "held for its votes";
  EXPECT_EQ(unmarked.stats().jumps, 1);
  EXPECT_EQ(unmarked.stats().restarts, 0);
}

TEST(FrameIndexerTest, AOneByteCounterWrapsWithoutAJump) {
  FrameIndexer ix(8, kPeriod);
  for (int64_t k = 0; k < 20; ++k) {
    EXPECT_EQ(Feed(&ix, k, static_cast<uint64_t>((250 + k) % 256)), std::vector<int64_t>{k});
  }
  EXPECT_EQ(ix.stats().wraps, 1);
  EXPECT_EQ(ix.stats().jumps, 0);
}

TEST(FrameIndexerTest, AThirtyTwoBitCounterWraps) {
  FrameIndexer ix(32, kPeriod);
  for (int64_t k = 0; k < 8; ++k) {
    EXPECT_EQ(Feed(&ix, k, (uint64_t{1} << 32) - 3 + static_cast<uint64_t>(k) & 0xFFFFFFFFu), std::vector<int64_t>{k});
  }
  EXPECT_EQ(ix.stats().wraps, 1);
}

TEST(FrameIndexerTest, ARestartFromZeroRenumbersAndLosesNothing) {
  FrameIndexer ix(32, kPeriod);
  for (int64_t k = 0; k < 50; ++k) Feed(&ix, k, 90'000 + static_cast<uint64_t>(k));
  // Re-plugged: the counter starts again from 0 on the very next frame. The frames wait for
  // three votes, then come out numbered on.
  EXPECT_TRUE(Feed(&ix, 50, 0).empty());
  EXPECT_TRUE(Feed(&ix, 51, 1).empty());
  EXPECT_EQ(Feed(&ix, 52, 2), (std::vector<int64_t>{50, 51, 52}));
  EXPECT_EQ(Feed(&ix, 53, 3), std::vector<int64_t>{53});
  EXPECT_EQ(ix.stats().jumps, 1);
}

TEST(FrameIndexerTest, AnOutlierTimestampAtTheJumpIsOutvoted) {
  FrameIndexer ix(32, kPeriod);
  for (int64_t k = 0; k < 50; ++k) Feed(&ix, k, 1234 + static_cast<uint64_t>(k));
  // The first frame on the new counter arrives 30 ms late (almost two frames): alone it would
  // say frame 52.
  EXPECT_TRUE(Feed(&ix, 50, 0, 30e6).empty());
  EXPECT_TRUE(Feed(&ix, 51, 1, -1e6).empty());
  EXPECT_EQ(Feed(&ix, 52, 2, 1.5e6), (std::vector<int64_t>{50, 51, 52}));
}

TEST(FrameIndexerTest, FramesReallyLostStayAGap) {
  FrameIndexer ix(16, kPeriod);
  for (int64_t k = 0; k < 10; ++k) Feed(&ix, k, 100 + static_cast<uint64_t>(k));
  // Five frames lost on the way: counter and time both moved on by six.
  EXPECT_EQ(Feed(&ix, 15, 115), std::vector<int64_t>{15});
  EXPECT_EQ(ix.stats().jumps, 0);
  // Unplugged for two seconds and back with a fresh counter: numbered by the time that passed.
  Feed(&ix, 135, 0);
  Feed(&ix, 136, 1);
  EXPECT_EQ(Feed(&ix, 137, 2), (std::vector<int64_t>{135, 136, 137}));
  EXPECT_EQ(ix.stats().jumps, 1);
}

TEST(FrameIndexerTest, ACounterFarAheadOfTheTimeIsAJump) {
  FrameIndexer ix(32, kPeriod);
  for (int64_t k = 0; k < 10; ++k) Feed(&ix, k, 100 + static_cast<uint64_t>(k));
  Feed(&ix, 10, 5'000'000);
  Feed(&ix, 11, 5'000'001);
  EXPECT_EQ(Feed(&ix, 12, 5'000'002), (std::vector<int64_t>{10, 11, 12}));
}

TEST(FrameIndexerTest, WithoutAFitTheTimeSinceTheLastFrameDecides) {
  FrameIndexer ix(32, kPeriod);
  Feed(&ix, 0, 40, 0, std::nullopt);
  Feed(&ix, 1, 41, 0, std::nullopt);
  EXPECT_EQ(Feed(&ix, 4, 0, 0, std::nullopt), std::vector<int64_t>{4});
  EXPECT_EQ(Feed(&ix, 5, 1, 0, std::nullopt), std::vector<int64_t>{5});
}

TEST(FrameIndexerTest, ArrivalTimesVoteByTheEarliest) {
  // A mocap server that stalled 30 ms just as it restarted its frame numbers: the first frames
  // on the new counter arrive in a late burst, then on time.
  FrameIndexer ix(32, kPeriod, TimestampKind::kArrival);
  for (int64_t k = 0; k < 50; ++k) Feed(&ix, k, 777 + static_cast<uint64_t>(k), 0.3e6);
  const double late[] = {30e6, 14e6, 0.2e6, 0.5e6, 0.1e6, 0.4e6, 0.3e6};
  for (int i = 0; i < 7; ++i) EXPECT_TRUE(Feed(&ix, 50 + i, static_cast<uint64_t>(i), late[i]).empty()) << i;
  const auto out = Feed(&ix, 57, 7, 0.6e6);
  ASSERT_EQ(out.size(), 8u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(out[static_cast<size_t>(i)], 50 + i);
}

}  // namespace
}  // namespace duet

#include "daemon/core/health.h"
#include "daemon/core/manifest.h"

namespace duet {
namespace {

TEST(StreamHealthTest, ARateFarFromNominalOrJitterPastItsBoundIsDegraded) {
  StreamDescriptor mocap;
  mocap.name = "mocap";
  mocap.kind = StreamKind::kMocap;
  mocap.rate = Rational{120, 1};
  ClockFitRecord fit;
  fit.points = 500;
  fit.fitted_rate_hz = 120.01;
  fit.residual_rms_ns = 0.4e6;
  EXPECT_FALSE(JudgeStreamTiming(mocap, fit).degraded);
  fit.fitted_rate_hz = -1.6e10;
  auto v = JudgeStreamTiming(mocap, fit);
  EXPECT_TRUE(v.degraded);
  EXPECT_NE(v.reason.find("mocap: fitted rate -1.6e+10 Hz"), std::string::npos) << v.reason;
  fit.fitted_rate_hz = 120;
  fit.residual_rms_ns = 8.2e9;
  v = JudgeStreamTiming(mocap, fit);
  EXPECT_TRUE(v.degraded);
  EXPECT_NE(v.reason.find("jitter"), std::string::npos);
  fit.residual_rms_ns = std::nan("");
  EXPECT_TRUE(JudgeStreamTiming(mocap, fit).degraded);
  fit.points = 3;  // too few points to judge
  EXPECT_FALSE(JudgeStreamTiming(mocap, fit).degraded);
  StreamDescriptor audio;
  audio.name = "A/audio";
  audio.kind = StreamKind::kAudio;
  audio.rate = Rational{48000, 1};
  ClockFitRecord a;
  a.points = 100;
  a.fitted_rate_hz = 48000 * (1 + 85e-6);  // a drifting sound card is healthy
  a.residual_rms_ns = 1e6;
  EXPECT_FALSE(JudgeStreamTiming(audio, a).degraded);
  a.residual_rms_ns = 6e6;
  EXPECT_TRUE(JudgeStreamTiming(audio, a).degraded);
}

}  // namespace
}  // namespace duet
