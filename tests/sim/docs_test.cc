// The operator guide as a new user reads it: every duetctl, duetd and ./duet command and flag it
// names exists, its sample session runs as written against a running duetd, and every --json of
// ./duet is JSON alone on stdout with the build step run first (the commands issue).

#include <gtest/gtest.h>

#include <regex>
#include <set>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "nlohmann/json.hpp"
#include "tests/support/daemon_fixture.h"

namespace duet {
namespace {

using testing::kDuetctl;
using testing::kDuetd;

const std::string kGuide = std::string(DUET_SOURCE_DIR) + "/docs/operator-guide.md";
const std::string kDuet = std::string(DUET_SOURCE_DIR) + "/duet";

// The lines of the fenced block that starts with a line beginning `first`.
std::vector<std::string> Block(const std::string& text, const std::string& first) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string line;
  bool inside = false;
  while (std::getline(in, line)) {
    if (!inside && line.rfind(first, 0) == 0) inside = true;
    if (inside && line.rfind("```", 0) == 0) break;
    if (inside) out.push_back(line);
  }
  return out;
}

std::set<std::string> Flags(const std::string& text) {
  std::set<std::string> out;
  static const std::regex kFlag(R"((^|[\s\[|(])(--[a-z][a-z0-9-]*))");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), kFlag); it != std::sregex_iterator(); ++it) {
    out.insert((*it)[2]);
  }
  return out;
}

std::string Help(const std::string& command) { return testing::Run(command + " --help").output; }

TEST(DocsTest, EveryDuetctlCommandAndFlagInTheGuideExists) {
  const std::string guide = ReadFileToString(kGuide).value();
  const std::vector<std::string> block = Block(guide, "duetctl [--server ADDR]");
  ASSERT_GT(block.size(), 10u);
  const std::string top_help = Help(kDuetctl);
  for (const std::string& f : Flags(block[0])) EXPECT_NE(top_help.find(f), std::string::npos) << f;
  // "  take arm --slate S ..." (a command line); "           [--request-id ID]" continues it.
  std::string command;
  int commands = 0;
  for (size_t i = 1; i < block.size(); ++i) {
    const std::string& line = block[i];
    const size_t text = line.find_first_not_of(' ');
    if (text == std::string::npos) continue;
    std::string flags_part = line;
    if (text <= 2) {
      std::istringstream words(line);
      std::string w;
      command.clear();
      while (words >> w && std::regex_match(w, std::regex("[a-z][a-z-]*"))) command += (command.empty() ? "" : " ") + w;
      ++commands;
      // The description after two spaces is not the synopsis (it quotes other programs).
      const size_t gap = line.find("  ", text);
      flags_part = gap == std::string::npos ? line : line.substr(0, gap);
      const std::string help = testing::Run(kDuetctl + " " + command + " --help").output;
      EXPECT_EQ(help.find("unknown command"), std::string::npos) << command;
      EXPECT_EQ(help.find("was not expected"), std::string::npos) << command << ": " << help;
    }
    const std::string help = Help(kDuetctl + " " + command);
    for (const std::string& f : Flags(flags_part)) {
      EXPECT_TRUE(help.find(f) != std::string::npos || top_help.find(f) != std::string::npos)
          << "duetctl " << command << " " << f << " is in the guide but not in --help";
    }
  }
  EXPECT_GE(commands, 15);
  // Commands the prose names ("`duetctl take show ID`") exist too.
  static const std::regex kNamed(R"(duetctl ((?:take )?[a-z][a-z-]+))");
  for (auto it = std::sregex_iterator(guide.begin(), guide.end(), kNamed); it != std::sregex_iterator(); ++it) {
    const std::string named = (*it)[1];
    auto r = testing::Run(kDuetctl + " " + named + " --help");
    EXPECT_EQ(r.exit_code, 0) << "duetctl " << named << ": " << r.output;
  }
}

TEST(DocsTest, EveryDuetdFlagAndDuetCommandInTheDocsExists) {
  const std::string guide = ReadFileToString(kGuide).value();
  const std::vector<std::string> block = Block(guide, "duetd [--config FILE]");
  ASSERT_FALSE(block.empty());
  const std::string help = Help(kDuetd);
  std::string synopsis;
  for (const std::string& l : block) synopsis += l + "\n";
  for (const std::string& f : Flags(synopsis)) EXPECT_NE(help.find(f), std::string::npos) << "duetd " << f;
  // `./duet X` anywhere in the README and docs/ is a command ./duet lists (its usage builds nothing).
  auto usage = testing::Run(kDuet);
  EXPECT_EQ(usage.exit_code, 2);
  std::string docs = ReadFileToString(std::string(DUET_SOURCE_DIR) + "/README.md").value();
  for (const char* page : {"operator-guide.md", "replay.md", "generator.md", "sync-accuracy.md", "packaging.md"}) {
    docs += ReadFileToString(std::string(DUET_SOURCE_DIR) + "/docs/" + page).value_or("");
  }
  static const std::regex kCommand(R"(\./duet ([a-z][a-z-]+))");
  std::set<std::string> named;
  for (auto it = std::sregex_iterator(docs.begin(), docs.end(), kCommand); it != std::sregex_iterator(); ++it) named.insert((*it)[1]);
  EXPECT_GE(named.size(), 8u);
  for (const std::string& c : named) {
    EXPECT_NE(usage.output.find("./duet " + c), std::string::npos) << "./duet " << c << " is in the docs, not in ./duet's usage";
  }
}

class DocsSessionTest : public testing::DaemonFixture {};

// The guide's "A session:" block, run as written (the take id is this run's).
TEST_F(DocsSessionTest, TheGuidesSampleSessionRunsAsWritten) {
  const std::string guide = ReadFileToString(kGuide).value();
  const size_t at = guide.find("A session:");
  ASSERT_NE(at, std::string::npos);
  const std::vector<std::string> block = Block(guide.substr(at), "$ duetctl");
  auto daemon = StartDaemon();
  std::string example_id, id;
  int ran = 0;
  for (size_t i = 0; i < block.size(); ++i) {
    if (block[i].rfind("$ duetctl ", 0) != 0) continue;
    std::string args = block[i].substr(std::string("$ duetctl ").size());
    if (!id.empty()) args = absl::StrReplaceAll(args, {{example_id, id}});
    auto r = Ctl(args);
    ++ran;
    ASSERT_EQ(r.exit_code, 0) << args << ": " << r.output;
    if (id.empty()) {
      // The guide's next line is what arm printed: "<id>  armed".
      ASSERT_LT(i + 1, block.size());
      example_id = block[i + 1].substr(0, block[i + 1].find(' '));
      id = r.output.substr(0, r.output.find(' '));
      EXPECT_NE(r.output.find("  armed"), std::string::npos) << r.output;
      continue;
    }
    // Each printed line the guide shows in full (not "...") has its shape here.
    const std::string shown = block[i + 1];
    if (shown.find("complete") != std::string::npos) {
      EXPECT_NE(r.output.find(id + "  complete"), std::string::npos) << r.output;
    }
    if (shown.find("recording") != std::string::npos) {
      EXPECT_NE(r.output.find(id + "  recording"), std::string::npos) << r.output;
    }
  }
  EXPECT_GE(ran, 5);
}

// ./duet's --json commands, the build step first: stdout parses as JSON.
TEST(DocsTest, Finding11DuetJsonCommandsPrintJsonAloneAfterTheBuild) {
  testing::TempDir dir;
  const std::string env = absl::StrCat("DUET_BUILD_DIR=", DUET_BINARY_DIR, " ");
  ASSERT_EQ(testing::Run(absl::StrCat(DUET_BINARY_DIR, "/daemon/duet_sim_takes --takes 1 --seconds 2 --out ", dir.File("takes"),
                                      " --seed 3")).exit_code, 0);
  for (const std::string& cmd : {env + kDuet + " inspect " + dir.File("takes") + " --json",
                                 env + kDuet + " bench throughput --json --seconds 2 --max-step 1 --root " + dir.File("bench")}) {
    auto r = testing::RunSplit(cmd);
    EXPECT_EQ(r.exit_code, 0) << cmd << ": " << r.err;
    const auto j = nlohmann::json::parse(r.out, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << cmd << " printed on stdout:\n" << r.out.substr(0, 400);
  }
}

}  // namespace
}  // namespace duet
