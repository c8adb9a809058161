// take.json as verify and recovery read it back.

#include <gtest/gtest.h>

#include "daemon/core/manifest.h"

namespace duet {
namespace {

TEST(ManifestTest, WhatIsWrittenReadsBackTheSame) {
  TakeManifest m;
  m.id = "2026-12-16/scene_001";
  m.slate = "scene";
  m.take_number = 1;
  m.state = "complete";
  m.start_frame = 1080000;
  StreamRecord s;
  s.name = "A/color";
  s.kind = "color";
  s.file = "A/color.mcap";
  s.count = 148;
  s.expected_count = 150;
  s.gaps.push_back({10, 2, "missing"});
  m.streams.push_back(s);
  auto back = ManifestFromJson(ManifestToJson(m));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->id, m.id);
  EXPECT_EQ(back->start_frame, m.start_frame);
  ASSERT_EQ(back->streams.size(), 1u);
  EXPECT_EQ(back->streams[0].gaps.size(), 1u);
  EXPECT_EQ(back->streams[0].count, 148);
}

// Found by the manifest fuzzer: a float too large for an integer field was converted with
// undefined behaviour.
TEST(ManifestTest, ANumberOutOfRangeIsDamageNotUndefinedBehaviour) {
  TakeManifest m;
  m.id = "2026-12-16/scene_001";
  std::string json = ManifestToJson(m);
  const size_t at = json.find("\"take_number\": 0");
  ASSERT_NE(at, std::string::npos) << json;
  json.replace(at, 16, "\"take_number\": 3333333333333333333333333");
  auto r = ManifestFromJson(json);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDataLoss) << r.status();
  EXPECT_EQ(ManifestFromJson("{\"streams\": [}").status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace duet
