// `./duet dataset build` on takes recorded by the real duetd with the simulated studio: the same
// seed gives the same folder byte for byte, no shot straddles two splits, the datasheet's counts
// are those of the takes (counted here from their take.json), and a file that no longer matches
// take.json stops the release before anything is left behind.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "absl/strings/str_cat.h"
#include "daemon/core/manifest.h"
#include "daemon/dataset/dataset.h"
#include "duet/base/checksum.h"
#include "nlohmann/json.hpp"
#include "tests/support/daemon_fixture.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

const std::string kDatasetTool = std::string(DUET_BINARY_DIR) + "/daemon/duet_dataset";

std::map<std::string, std::string> Digests(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file()) out[fs::relative(e.path(), dir).string()] = Sha256File(e.path().string()).value_or("?");
  }
  return out;
}

TEST(AssignSplitsTest, GroupsStayWholeAndTheSeedDecides) {
  std::vector<DatasetTake> takes;
  for (int g = 0; g < 40; ++g) {
    for (int k = 0; k <= g % 3; ++k) takes.push_back({absl::StrCat("t", g, "_", k), absl::StrCat("shot ", g), "", 1.0 + g % 5, ""});
  }
  const double split[3] = {0.8, 0.1, 0.1};
  auto a = takes, b = takes, c = takes;
  AssignSplits(&a, split, 7);
  AssignSplits(&b, split, 7);
  AssignSplits(&c, split, 8);
  double minutes[3] = {0, 0, 0}, total = 0;
  std::map<std::string, std::set<std::string>> of_group;
  bool differs = false;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].split, b[i].split);
    differs = differs || a[i].split != c[i].split;
    of_group[a[i].group].insert(a[i].split);
    minutes[a[i].split == "train" ? 0 : a[i].split == "val" ? 1 : 2] += a[i].minutes;
    total += a[i].minutes;
  }
  EXPECT_TRUE(differs) << "another seed, another split";
  for (const auto& [g, splits] : of_group) EXPECT_EQ(splits.size(), 1u) << g;
  // Whole groups of at most 3 x 5 minutes: each split within one group's worth of its share.
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(minutes[k], split[k] * total, 15.0) << k;
  double parsed[3];
  EXPECT_TRUE(ParseSplit("0.7/0.2/0.1", parsed).ok());
  EXPECT_DOUBLE_EQ(parsed[1], 0.2);
  EXPECT_FALSE(ParseSplit("0.7/0.2", parsed).ok());
  EXPECT_FALSE(ParseSplit("0.7/0.2/0.2", parsed).ok());
  EXPECT_FALSE(ParseSplit("a/b/c", parsed).ok());
}

class DatasetTest : public testing::DaemonFixture {
 protected:
  std::string Record(const std::string& arm_args) {
    auto armed = CtlSplit("--json take arm " + arm_args);
    EXPECT_EQ(armed.exit_code, 0) << armed.err;
    EXPECT_EQ(CtlSplit("take start --lead-ms 300").exit_code, 0);
    EXPECT_EQ(CtlSplit("take stop --after 2").exit_code, 0);
    return nlohmann::json::parse(armed.out).value("id", "");
  }
  testing::SplitResult Build(const std::string& out, const std::string& more = "") {
    return testing::RunSplit(absl::StrCat(kDatasetTool, " build --root ", root_, " --out ", out, " ", more));
  }
};

TEST_F(DatasetTest, TheSameSeedGivesTheSameReleaseAndNoShotStraddlesSplits) {
  std::map<std::string, std::string> select;  // take id -> its select
  {
    auto daemon = StartDaemon();
    const std::string shots = dir_.File("shots.csv");
    std::ofstream(shots) << "id,relationship,emotion,character_setup,scenario,actors\n"
                            "s1,siblings,joy,Two siblings.,Dream schools.,001;002\n"
                            "s2,co-workers,anger,Two co-workers.,A deadline slips.,003;004\n"
                            "s3,siblings,anger,Twins.,A torn jacket.,001;002\n"
                            "s_4,friends,sadness,Old friends.,A goodbye.,005;006\n";
    ASSERT_EQ(CtlSplit("shots import " + shots).exit_code, 0);
    for (const auto& [args, mark] : std::vector<std::pair<std::string, std::string>>{
             {"--shot s1", "good"}, {"--shot s1", "good"}, {"--shot s2", "good"}, {"--shot s3", "good"},
             {"--shot s_4", "good"}, {"--shot s2", "ng"}, {"--slate free", "good"}, {"--shot s3", ""}}) {
      const std::string id = Record(args);
      ASSERT_FALSE(id.empty());
      if (!mark.empty()) ASSERT_EQ(CtlSplit("take mark " + id + " " + mark).exit_code, 0);
      select[id] = mark;
    }
  }
  const std::string out1 = dir_.File("release1"), out2 = dir_.File("release2"), out3 = dir_.File("release3");
  auto r1 = Build(out1, "--seed 7 --split 0.5/0.25/0.25");
  ASSERT_EQ(r1.exit_code, 0) << r1.err;
  auto r2 = Build(out2, "--seed 7 --split 0.5/0.25/0.25 --json");
  ASSERT_EQ(r2.exit_code, 0) << r2.err;
  EXPECT_FALSE(nlohmann::json::parse(r2.out, nullptr, false).is_discarded()) << r2.out;
  const auto d1 = Digests(out1);
  EXPECT_EQ(d1, Digests(out2));
  EXPECT_FALSE(fs::exists(out1 + ".partial"));

  // The datasheet against the takes themselves.
  const auto sheet = nlohmann::json::parse(ReadFileToString(out1 + "/datasheet.json").value());
  std::map<std::string, int> per_emotion;
  std::map<std::string, double> minutes_per_relationship;
  int good = 0;
  std::set<std::string> stems;
  for (const auto& [id, mark] : select) {
    if (mark != "good") continue;
    auto m = ReadManifest(root_ + "/" + id);
    ASSERT_TRUE(m.ok());
    ++good;
    per_emotion[m->scenario.count("emotion") ? m->scenario.at("emotion") : "(none)"]++;
    minutes_per_relationship[m->scenario.count("relationship") ? m->scenario.at("relationship") : "(none)"] +=
        static_cast<double>(m->stop_frame - m->start_frame) / 30.0 / 60.0;
  }
  ASSERT_EQ(sheet["takes"], good);
  EXPECT_EQ(sheet["takes_in_release"].size(), static_cast<size_t>(good));
  for (const auto& [emotion, n] : per_emotion) EXPECT_EQ(sheet["per_emotion"][emotion]["takes"], n) << emotion;
  for (const auto& [rel, m] : minutes_per_relationship) EXPECT_NEAR(sheet["per_relationship"][rel]["minutes"].get<double>(), m, 0.006) << rel;
  EXPECT_EQ(sheet["rates"]["house_fps"], nlohmann::json::array({"30"}));
  EXPECT_EQ(sheet["rates"]["audio_hz"], nlohmann::json::array({"48000"}));

  // No shot straddles splits; the split files list every take once; the names are InterAct's.
  std::map<std::string, std::set<std::string>> splits_of_shot;
  std::set<std::string> listed;
  for (const auto& t : sheet["takes_in_release"]) {
    const std::string shot = t["shot"].get<std::string>().empty() ? "slate " + t["slate"].get<std::string>() : t["shot"].get<std::string>();
    splits_of_shot[shot].insert(t["split"].get<std::string>());
    stems.insert(t["stem"].get<std::string>());
    EXPECT_NE(select.at(t["take"].get<std::string>()), "ng");
  }
  for (const auto& [shot, s] : splits_of_shot) EXPECT_EQ(s.size(), 1u) << shot;
  for (const char* split : {"train", "val", "test"}) {
    std::ifstream f(out1 + "/splits/" + split + ".txt");
    for (std::string line; std::getline(f, line);) EXPECT_TRUE(listed.insert(line).second) << line;
  }
  EXPECT_EQ(listed, stems);
  const std::string date = select.begin()->first.substr(0, 10);
  const std::string day = date.substr(0, 4) + date.substr(5, 2) + date.substr(8, 2);
  // s1 twice that day: each its take number; s_4's underscore kept out of the fields; actors by id.
  EXPECT_TRUE(stems.count(day + "_s1-001") && stems.count(day + "_s1-002")) << sheet["takes_in_release"].dump();
  EXPECT_TRUE(fs::exists(out1 + "/wav/" + day + "_001_s1-001.wav"));
  EXPECT_TRUE(fs::exists(out1 + "/bvhs/" + day + "_006_s-4.bvh"));
  EXPECT_TRUE(fs::exists(out1 + "/face_arkit/" + day + "_003_s2.csv"));
  EXPECT_TRUE(fs::exists(out1 + "/wav/" + day + "_A_free.wav"));  // no shot, no actor ids: the roles
  EXPECT_TRUE(fs::exists(out1 + "/actions/" + day + "_s3.csv"));
  EXPECT_NE(ReadFileToString(out1 + "/datasheet.md").value().find("| anger | 2 |"), std::string::npos);

  // Refused: a folder that is not empty; a file changed since take.json, with nothing left behind.
  EXPECT_EQ(Build(out1).exit_code, 1);
  std::string victim;
  for (const auto& [id, mark] : select) {
    if (mark == "good") victim = root_ + "/" + id + "/export/B.wav";
  }
  {
    std::fstream f(victim, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(-10, std::ios::end);
    f.put('\x7f');
  }
  auto bad = Build(out3);
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("does not match take.json's SHA-256"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(out3));
  EXPECT_FALSE(fs::exists(out3 + ".partial"));
}

}  // namespace
}  // namespace duet
