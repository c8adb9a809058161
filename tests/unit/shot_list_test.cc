#include "daemon/shoot/shot_list.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"

namespace duet {
namespace {

using ::testing::HasSubstr;

constexpr const char* kHeader = "id,relationship,emotion,character_setup,scenario,planned_s,location\n";

// The seed paper's Table 2 rows (quotes and commas inside fields), then `n` more generated ones.
std::string PaperShotList(int n) {
  std::string csv = kHeader;
  csv += "s001,Siblings,Joy,\"An older brother, 20 years of age, and his teenage sister, who is 16 years old.\","
         "They both unexpectedly receive an acceptance letter from their respective dream institutions.,75,home\n";
  csv += "s002,Co-worker,Romance,\"Two co-workers, a project manager in her 30s and a software engineer in his 40s "
         "who have known each other for several years.\",\"During a late-night working session at the empty office, "
         "they confess their feelings for each other; she says \"\"finally\"\".\",,office\n";
  const char* relationships[] = {"siblings", "parent-child", "doctor-patient", "teacher-student", "waiter-customer"};
  const char* emotions[] = {"anger", "sadness", "joy", "disgust", "fear", "boredom", "interest"};
  for (int i = 3; i <= n; ++i) {
    absl::StrAppend(&csv, "s", i < 10 ? "00" : i < 100 ? "0" : "", i, ",", relationships[i % 5], ",", emotions[i % 7],
                    ",Setup ", i, ".,\"Scenario ", i, ",\nacross two lines.\",", 60 + i % 30, ",\n");
  }
  return csv;
}

TEST(ShotListTest, The241ShotsOfThePaperImportWithEveryColumn) {
  auto shots = ParseShotCsv(PaperShotList(241), "shots.csv");
  ASSERT_TRUE(shots.ok()) << shots.status();
  ASSERT_EQ(shots->size(), 241u);
  const Shot& first = (*shots)[0];
  EXPECT_EQ(first.id, "s001");
  EXPECT_EQ(first.relationship, "Siblings");
  EXPECT_EQ(first.character_setup, "An older brother, 20 years of age, and his teenage sister, who is 16 years old.");
  ASSERT_TRUE(first.planned_s.has_value());
  EXPECT_DOUBLE_EQ(*first.planned_s, 75);
  EXPECT_EQ(first.extra.at("location"), "home");
  const Shot& second = (*shots)[1];
  EXPECT_THAT(second.scenario, HasSubstr("she says \"finally\"."));
  EXPECT_FALSE(second.planned_s.has_value());
  EXPECT_EQ((*shots)[240].scenario, "Scenario 241,\nacross two lines.");
  EXPECT_EQ((*shots)[240].extra.count("location"), 0u);  // empty: no key
  // Every key a take armed on the shot records.
  auto keys = first.ScenarioKeys();
  EXPECT_EQ(keys.at("relationship"), "Siblings");
  EXPECT_EQ(keys.at("emotion"), "Joy");
  EXPECT_EQ(keys.at("character_setup"), first.character_setup);
  EXPECT_EQ(keys.at("scenario"), first.scenario);
  EXPECT_EQ(keys.at("location"), "home");
}

TEST(ShotListTest, ABadRowIsNamedByItsLineAndColumn) {
  // Row 4 of the file (after a row whose quoted field spans two lines, so line 5).
  const std::string good = absl::StrCat(kHeader, "a1,r,e,c,\"two\nlines\",,\n");
  struct Case {
    std::string row;
    std::string want;
  } cases[] = {
      {"a/b,r,e,c,s,,", "shots.csv line 4, column 1 (id): shot id 'a/b' holds '/'"},
      {"a1,r,e,c,s,,", "shots.csv line 4, column 1 (id): duplicate shot id 'a1'"},
      {"..x,r,e,c,s,,", "shots.csv line 4, column 1 (id): shot id '..x' starts with '.'"},
      {"a2,r,,c,s,,", "shots.csv line 4, column 3 (emotion): empty (it is required)"},
      {"a2,r,e,c,s,-3,", "shots.csv line 4, column 6 (planned_s): planned_s '-3' is no number of seconds"},
      {"a2,r,e,c,s", "shots.csv line 4: 5 fields, the header has 7"},
      {"a2,r,e,c,\"s,,", "shots.csv line 4, column 5: a quoted field is never closed"},
      {"a2,r,e,c,s\"x,,", "shots.csv line 4, column 5: a quote inside an unquoted field"},
  };
  ASSERT_TRUE(ParseShotCsv(good + "a2,r,e,c,s,,\n", "shots.csv").ok());
  for (const Case& c : cases) {
    auto r = ParseShotCsv(absl::StrCat(good, c.row, "\n"), "shots.csv");
    ASSERT_FALSE(r.ok()) << c.row;
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(c.want)) << c.row;
  }
}

TEST(ShotListTest, AMissingColumnIsNamedWithTheHeader) {
  auto r = ParseShotCsv("id,relationship,character_setup,scenario\nx,r,c,s\n", "list.csv");
  ASSERT_FALSE(r.ok());
  EXPECT_THAT(std::string(r.status().message()),
              HasSubstr("list.csv line 1: no 'emotion' column (the header has id, relationship, character_setup, scenario)"));
  auto twice = ParseShotCsv("id,ID,relationship,emotion,character_setup,scenario\n", "list.csv");
  ASSERT_FALSE(twice.ok());
  EXPECT_THAT(std::string(twice.status().message()), HasSubstr("line 1, column 2: column 'id' is given twice"));
  auto bad_key = ParseShotCsv("id,relationship,emotion,character_setup,scenario,Where?\n", "list.csv");
  ASSERT_FALSE(bad_key.ok());
  EXPECT_THAT(std::string(bad_key.status().message()), HasSubstr("column 6: column 'where?'"));
}

TEST(ShotListTest, JsonShotsWithActorsAndExtraKeys) {
  auto shots = ParseShotList(R"({"shots": [
      {"id": "s1", "relationship": "siblings", "emotion": "joy", "character_setup": "c", "scenario": "s",
       "actors": ["001", "002"], "planned_s": 90, "take_of_day": 3},
      {"id": "s2", "relationship": "doctor-patient", "emotion": "fear", "character_setup": "c", "scenario": "s",
       "actors": "003; 004"}]})");
  ASSERT_TRUE(shots.ok()) << shots.status();
  ASSERT_EQ(shots->size(), 2u);
  EXPECT_EQ((*shots)[0].actors, (std::vector<std::string>{"001", "002"}));
  EXPECT_EQ((*shots)[0].extra.at("take_of_day"), "3");
  EXPECT_EQ((*shots)[0].ScenarioKeys().at("actors"), "001;002");
  EXPECT_EQ((*shots)[1].actors, (std::vector<std::string>{"003", "004"}));
  auto dup = ParseShotList(R"([{"id": "s1", "relationship": "r", "emotion": "e", "character_setup": "c", "scenario": "s"},
                               {"id": "s1", "relationship": "r", "emotion": "e", "character_setup": "c", "scenario": "s"}])",
                           "shots.json");
  ASSERT_FALSE(dup.ok());
  EXPECT_THAT(std::string(dup.status().message()), HasSubstr("shots.json entry 2 (id): duplicate shot id 's1'"));
  auto bad = ParseShotList(R"([{"id": "s1", "relationship": "r", "emotion": "e", "character_setup": "c", "scenario": "s",
                                "planned_s": "long"}])", "shots.json");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("entry 1 (planned_s)"));
}

TEST(ShotListTest, CrLfAndAByteOrderMark) {
  auto shots = ParseShotCsv("\xEF\xBB\xBFid,relationship,emotion,character_setup,scenario\r\nx,r,e,c,s\r\n\r\n");
  ASSERT_TRUE(shots.ok()) << shots.status();
  ASSERT_EQ(shots->size(), 1u);
  EXPECT_EQ((*shots)[0].scenario, "s");
}

}  // namespace
}  // namespace duet
