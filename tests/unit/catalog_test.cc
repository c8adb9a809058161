#include "daemon/shoot/catalog.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace duet {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

class CatalogTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() / absl::StrCat("duet-catalog-", ::testing::UnitTest::GetInstance()->current_test_info()->name(),
                                                      "-", getpid());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  static CatalogTake Take(int i) {
    CatalogTake t;
    t.id = absl::StrFormat("2026-12-24/s%03d_%03d", i % 7, i);
    t.shot = absl::StrFormat("s%03d", i % 7);
    t.slate = t.shot;
    t.take_number = i;
    t.state = i % 5 == 0 ? "aborted" : "complete";
    t.start_frame = 1000 * i;
    t.stop_frame = 1000 * i + 300;
    t.length_s = 10;
    t.bytes = 1000 + i;
    t.select = i % 3 == 0 ? "good" : i % 3 == 1 ? "ng" : "";
    t.notes = i % 4 == 0 ? "boom in shot, 50% usable" : "";
    t.path = (fs::path("/takes") / t.id).string();
    t.list_order = absl::StrFormat("2026-12-24T10:%02d:%02d.000Z", i / 60, i % 60);
    t.scenario = {{"emotion", i % 2 == 0 ? "anger" : "joy"}, {"relationship", "siblings"}};
    t.manifest_mtime_ns = 1'700'000'000'000'000'000 + i;
    return t;
  }

  fs::path root_;
};

TEST_F(CatalogTest, FiltersAndPagesOverARealFile) {
  auto cat = Catalog::Open(root_.string());
  ASSERT_TRUE(cat.ok()) << cat.status();
  for (int i = 1; i <= 60; ++i) ASSERT_TRUE((*cat)->PutTake(Take(i)).ok());
  EXPECT_TRUE(fs::exists(root_ / "catalog.sqlite"));
  EXPECT_EQ((*cat)->CountTakes().value(), 60);

  TakeQuery q;
  q.keys = {{"emotion", "anger"}};
  q.select = "good";
  auto page = (*cat)->ListTakes(q);
  ASSERT_TRUE(page.ok()) << page.status();
  std::vector<int> numbers;
  for (const CatalogTake& t : page->takes) {
    EXPECT_EQ(t.scenario.at("emotion"), "anger");
    EXPECT_EQ(t.select, "good");
    numbers.push_back(t.take_number);
  }
  EXPECT_THAT(numbers, ElementsAre(6, 12, 18, 24, 30, 36, 42, 48, 54, 60));

  TakeQuery notes;
  notes.notes_contains = "50%";  // a LIKE wildcard taken literally
  EXPECT_EQ((*cat)->ListTakes(notes)->takes.size(), 15u);
  notes.notes_contains = "5_%";
  EXPECT_EQ((*cat)->ListTakes(notes)->takes.size(), 0u);

  TakeQuery state;
  state.state = "aborted";
  state.shot = "s000";
  auto aborted = (*cat)->ListTakes(state).value().takes;
  ASSERT_EQ(aborted.size(), 1u);  // the one i <= 60 with i % 5 == 0 and i % 7 == 0
  EXPECT_EQ(aborted[0].take_number, 35);

  TakeQuery range;
  range.from_utc = "2026-12-24T10:00:10";
  range.to_utc = "2026-12-24T10:00:20";
  EXPECT_EQ((*cat)->ListTakes(range)->takes.size(), 10u);

  // Pages of 7 cover every take once, in list order, and a row added meanwhile later in the
  // order shows up on a later page.
  TakeQuery paged;
  paged.page_size = 7;
  std::vector<std::string> seen;
  for (bool first = true; first || !paged.after.empty(); first = false) {
    auto p = (*cat)->ListTakes(paged).value();
    for (const CatalogTake& t : p.takes) seen.push_back(t.id);
    if (seen.size() == 14) {
      ASSERT_TRUE((*cat)->PutTake(Take(61)).ok());
    }
    paged.after = p.next;
  }
  ASSERT_EQ(seen.size(), 61u);
  EXPECT_EQ(seen.front(), Take(1).id);
  EXPECT_EQ(seen.back(), Take(61).id);
  TakeQuery bad;
  bad.after = "no-bar";
  EXPECT_EQ((*cat)->ListTakes(bad).status().code(), absl::StatusCode::kInvalidArgument);

  // A row round-trips whole.
  auto got = (*cat)->GetTake(Take(12).id).value();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(*got, Take(12));
}

TEST_F(CatalogTest, ACorruptFileIsMovedAsideAndTheCatalogStartsAfresh) {
  {
    std::ofstream f(root_ / "catalog.sqlite", std::ios::binary);
    f << "this is not an SQLite database, it is what a bad sector left behind";
  }
  CatalogOpenReport report;
  auto cat = Catalog::Open(root_.string(), &report);
  ASSERT_TRUE(cat.ok()) << cat.status();
  EXPECT_TRUE(report.created);
  ASSERT_FALSE(report.moved_aside.empty());
  EXPECT_THAT(report.moved_aside, HasSubstr("catalog.sqlite.corrupt-"));
  EXPECT_TRUE(fs::exists(report.moved_aside));
  EXPECT_FALSE(report.why_moved.empty());
  ASSERT_TRUE((*cat)->PutTake(Take(1)).ok());
  EXPECT_EQ((*cat)->SchemaVersion().value(), kCatalogSchemaVersion);
}

TEST_F(CatalogTest, AVersion1FileIsMigratedKeepingItsRows) {
  {
    auto db = sql::Database::Open((root_ / "catalog.sqlite").string());
    ASSERT_TRUE(db.ok());
    ASSERT_TRUE(MigrateCatalog(*db, 1).ok());
    ASSERT_TRUE(db->Exec("INSERT INTO takes (id, slate, take_number, state, list_order, select_mark) "
                         "VALUES ('2026-12-01/a_001', 'a', 1, 'complete', '2026-12-01T09:00:00.000Z', 'good');"
                         "INSERT INTO take_keys VALUES ('2026-12-01/a_001', 'emotion', 'fear');")
                    .ok());
    EXPECT_EQ(db->QueryInt("PRAGMA user_version").value(), 1);
  }
  CatalogOpenReport report;
  auto cat = Catalog::Open(root_.string(), &report);
  ASSERT_TRUE(cat.ok()) << cat.status();
  EXPECT_FALSE(report.created);
  EXPECT_EQ(report.migrated_from, 1);
  EXPECT_EQ((*cat)->SchemaVersion().value(), 2);
  auto t = (*cat)->GetTake("2026-12-01/a_001").value();
  ASSERT_TRUE(t.has_value());
  EXPECT_EQ(t->select, "good");
  EXPECT_EQ(t->stop_reason, "");  // the column version 2 added
  EXPECT_EQ(t->scenario.at("emotion"), "fear");
  // A file from a newer duetd is refused, not rewritten.
  {
    auto db = sql::Database::Open((root_ / "catalog.sqlite").string());
    ASSERT_TRUE(db->Exec("PRAGMA user_version = 9").ok());
  }
  cat->reset();
  auto newer = Catalog::Open(root_.string());
  ASSERT_FALSE(newer.ok());
  EXPECT_THAT(std::string(newer.status().message()), HasSubstr("newer than this duetd"));
}

TEST_F(CatalogTest, ReplaceTakesReportsWhatItFixed) {
  auto cat = Catalog::Open(root_.string()).value();
  for (int i = 1; i <= 5; ++i) ASSERT_TRUE(cat->PutTake(Take(i)).ok());
  std::vector<CatalogTake> truth = {Take(1), Take(2), Take(3), Take(6)};
  truth[1].state = "recovered";  // the folder says otherwise than the row
  ReindexReport report;
  ASSERT_TRUE(cat->ReplaceTakes(truth, &report).ok());
  EXPECT_THAT(report.added, ElementsAre(Take(6).id));
  EXPECT_THAT(report.updated, ElementsAre(Take(2).id));
  EXPECT_THAT(report.removed, ElementsAre(Take(4).id, Take(5).id));
  EXPECT_EQ(report.unchanged, 2);
  auto all = cat->ListTakes({}).value().takes;
  ASSERT_EQ(all.size(), 4u);
  EXPECT_EQ(all[1], truth[1]);
  // Again: nothing to fix.
  ASSERT_TRUE(cat->ReplaceTakes(truth, &report).ok());
  EXPECT_TRUE(report.added.empty() && report.updated.empty() && report.removed.empty());
  EXPECT_EQ(report.unchanged, 4);
}

TEST_F(CatalogTest, ShotsKeepTheirFirstImportOrderAndCountTakes) {
  auto cat = Catalog::Open(root_.string()).value();
  Shot a{"s000", "siblings", "joy", "c", "s", {"001", "002"}, 60.0, {{"location", "home"}}};
  Shot b{"s001", "doctor-patient", "fear", "c", "s", {}, std::nullopt, {}};
  ASSERT_TRUE(cat->PutShots({a, b}).ok());
  a.emotion = "anger";  // a revised list: same id, new values, same place
  Shot c{"s002", "teacher-student", "boredom", "c", "s", {}, std::nullopt, {}};
  ASSERT_TRUE(cat->PutShots({c, a}).ok());
  auto shots = cat->Shots().value();
  ASSERT_EQ(shots.size(), 3u);
  EXPECT_EQ(shots[0], a);
  EXPECT_EQ(shots[1], b);
  EXPECT_EQ(shots[2], c);
  EXPECT_FALSE(cat->GetShot("nope").value().has_value());
  for (int i = 1; i <= 14; ++i) ASSERT_TRUE(cat->PutTake(Take(i)).ok());
  auto counts = cat->CountByShot().value();
  // s000: takes 7 (complete, ng) and 14 (complete, "") ; s001: 1 (ng), 8 (""); ...
  EXPECT_EQ(counts["s000"].captured, 2);
  EXPECT_EQ(counts["s000"].good, 0);
  EXPECT_EQ(counts["s003"].captured, 1);  // 3 (complete, good); 10 was aborted: not captured
  EXPECT_EQ(counts["s003"].good, 1);
}

}  // namespace
}  // namespace duet
