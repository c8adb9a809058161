#include "duet/time/sample_index.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace duet {
namespace {

constexpr double kNs = 1e9 / 48000;  // ns per sample at 48 kHz
constexpr int64_t kPeriod = 480;
constexpr MonoNs kT0 = 5'000'000'000;

// A period of `kPeriod` samples with raw count `raw`, stamped as true sample `truth` plus
// `late_ns` (reading only ever delays a stamp).
std::shared_ptr<const CapturedAudio> Period(int64_t raw, int64_t truth, double late_ns = 0, bool overrun = false,
                                            bool restarted = false) {
  auto a = std::make_shared<CapturedAudio>();
  a->first_sample = raw;
  a->timestamp_ns = kT0 + static_cast<MonoNs>(static_cast<double>(truth) * kNs + late_ns);
  a->channels = 1;
  a->format = SampleFormat::kS32Le;
  a->data.resize(static_cast<size_t>(kPeriod) * 4);
  a->overrun = overrun;
  a->counter_restarted = restarted;
  return a;
}

std::vector<int64_t> Firsts(const std::vector<std::shared_ptr<const CapturedAudio>>& v) {
  std::vector<int64_t> out;
  for (const auto& a : v) out.push_back(a->first_sample);
  return out;
}

TEST(SampleIndexerTest, AnUnbrokenCountIsTheIndex) {
  SampleIndexer ix(kNs);
  for (int64_t k = 0; k < 10; ++k) {
    auto p = Period(1000 + k * kPeriod, k * kPeriod);
    EXPECT_EQ(Firsts(ix.Add(p)), std::vector<int64_t>{1000 + k * kPeriod});
  }
  EXPECT_EQ(ix.stats().samples_lost, 0);
}

// An overrun that lost 20,000 samples: the raw count runs on as read; the first 32 periods after
// it are held, then placed 20,000 samples on, decided by the earliest stamps on either side, so
// read delays of up to 3 ms on every period but one on each side move nothing.
TEST(SampleIndexerTest, AnOverrunsGapIsTimedOnTheEarliestStampsOnEitherSide) {
  SampleIndexer ix(kNs);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> late(0.2e6, 3e6);
  int64_t raw = 0, truth = 0;
  for (int k = 0; k < 100; ++k, raw += kPeriod, truth += kPeriod) {
    ASSERT_EQ(ix.Add(Period(raw, truth, k == 40 ? 0 : late(rng))).size(), 1u);
  }
  const int64_t lost = 20'000;
  truth += lost;
  std::vector<int64_t> placed;
  for (size_t k = 0; k < SampleIndexer::kAfterPeriods; ++k, raw += kPeriod, truth += kPeriod) {
    const auto out = ix.Add(Period(raw, truth, k == 7 ? 0 : late(rng), /*overrun=*/k == 0));
    if (k + 1 < SampleIndexer::kAfterPeriods) {
      EXPECT_TRUE(out.empty()) << "held until the 32nd";
    }
    for (int64_t f : Firsts(out)) placed.push_back(f);
  }
  ASSERT_EQ(placed.size(), SampleIndexer::kAfterPeriods);
  for (size_t k = 0; k < placed.size(); ++k) {
    EXPECT_EQ(placed[k], 100 * kPeriod + lost + static_cast<int64_t>(k) * kPeriod);
  }
  EXPECT_EQ(ix.stats().overruns, 1);
  EXPECT_EQ(ix.stats().samples_lost, lost);
  EXPECT_EQ(ix.last_lost(), lost);
  // And the count runs on from there.
  EXPECT_EQ(Firsts(ix.Add(Period(raw, truth))), std::vector<int64_t>{truth});
}

// A re-opened PCM counts from 0 again: it is placed by its time the same way, the time away a
// gap (a first stamp 4 ms late moves nothing); an LTC line it carries moves with it.
TEST(SampleIndexerTest, AReopenedCountIsPlacedByItsTimeAndItsLineMovesWithIt) {
  SampleIndexer ix(kNs);
  for (int64_t k = 0; k < 10; ++k) ix.Add(Period(k * kPeriod, k * kPeriod));
  auto first = std::make_shared<CapturedAudio>(*Period(0, 40 * kPeriod, 4e6, false, /*restarted=*/true));
  first->timecode_line = AudioTimecodeLine{900, 12.5, 1600};
  std::vector<std::shared_ptr<const CapturedAudio>> out = ix.Add(first);
  for (int64_t k = 1; k < static_cast<int64_t>(SampleIndexer::kAfterPeriods); ++k) {
    for (auto& p : ix.Add(Period(k * kPeriod, (40 + k) * kPeriod))) out.push_back(p);
  }
  ASSERT_EQ(out.size(), SampleIndexer::kAfterPeriods);
  EXPECT_EQ(out[0]->first_sample, 40 * kPeriod);
  EXPECT_DOUBLE_EQ(out[0]->timecode_line->sample, 40 * kPeriod + 12.5);
  EXPECT_EQ(out.back()->first_sample, (40 + 31) * kPeriod);
  EXPECT_EQ(ix.stats().restarts, 1);
  EXPECT_EQ(ix.stats().samples_lost, 30 * kPeriod);
}

// What an overrun holds is placed on what it has when the device goes away, and when a second
// overrun comes first, the first is decided on its periods so far; nothing is dropped.
TEST(SampleIndexerTest, HeldPeriodsArePlacedOnWhatCameWhenTheRunEndsEarly) {
  SampleIndexer ix(kNs);
  int64_t raw = 0, truth = 0;
  for (int k = 0; k < 20; ++k, raw += kPeriod, truth += kPeriod) ix.Add(Period(raw, truth));
  truth += 4800;
  EXPECT_TRUE(ix.Add(Period(raw, truth, 0, /*overrun=*/true)).empty());
  raw += kPeriod, truth += kPeriod;
  EXPECT_TRUE(ix.Add(Period(raw, truth)).empty());
  raw += kPeriod, truth += kPeriod;
  truth += 9600;
  const auto first_decided = ix.Add(Period(raw, truth, 0, /*overrun=*/true));
  EXPECT_EQ(Firsts(first_decided), (std::vector<int64_t>{20 * kPeriod + 4800, 21 * kPeriod + 4800}));
  const auto flushed = ix.Flush();
  EXPECT_EQ(Firsts(flushed), std::vector<int64_t>{22 * kPeriod + 4800 + 9600});
  EXPECT_EQ(ix.stats().overruns, 2);
  EXPECT_EQ(ix.stats().samples_lost, 4800 + 9600);
  EXPECT_TRUE(ix.Flush().empty());
}

// An overrun marked before any period has nothing to be timed against: no gap.
TEST(SampleIndexerTest, AnOverrunBeforeAnyPeriodIsNoGap) {
  SampleIndexer ix(kNs);
  EXPECT_EQ(Firsts(ix.Add(Period(0, 0, 0, /*overrun=*/true))), std::vector<int64_t>{0});
  EXPECT_EQ(ix.stats().overruns, 0);
}

}  // namespace
}  // namespace duet
