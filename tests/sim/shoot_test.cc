// A shoot day on the real duetd and duetctl with the simulated studio: the shot list, arming on
// a shot, selects, filtered lists and coverage, and the take catalog's repair after a kill, a
// corrupt file and a hand-copied folder. The catalog is read back from its SQLite file; take.json
// is the truth it is checked against.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "daemon/core/manifest.h"
#include "daemon/core/take_catalog.h"
#include "daemon/shoot/catalog.h"
#include "duet/base/checksum.h"
#include "duet/v1/studio.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "tests/support/daemon_fixture.h"

namespace duet {
namespace {

namespace fs = std::filesystem;
using testing::kDuetd;

constexpr const char* kShots =
    "id,relationship,emotion,character_setup,scenario,planned_s,location\n"
    "s1,siblings,joy,\"An older brother, 20, and his sister, 16.\",They both get into their dream schools.,60,home\n"
    "s2,co-workers,anger,Two co-workers.,\"A deadline slips; one says \"\"again\"\".\",45,office\n"
    "s3,siblings,anger,Twins.,A borrowed jacket comes back torn.,,home\n";

class ShootTest : public testing::DaemonFixture {
 protected:
  std::string WriteFile(const std::string& name, const std::string& text) {
    const std::string path = dir_.File(name);
    std::ofstream(path) << text;
    return path;
  }
  // A short complete take of the armed take; its id.
  std::string Record(const std::string& arm_args) {
    const auto armed = Json("take arm " + arm_args);
    EXPECT_EQ(CtlSplit("take start --lead-ms 300").exit_code, 0);
    auto stop = CtlSplit("take stop --after 2");
    EXPECT_EQ(stop.exit_code, 0) << stop.err;
    return armed.value("id", "");
  }
  std::map<std::string, CatalogTake> CatalogRows(const std::string& root) {
    auto cat = Catalog::Open(root);
    EXPECT_TRUE(cat.ok()) << cat.status();
    std::map<std::string, CatalogTake> rows;
    if (!cat.ok()) return rows;
    TakePage all = (*cat)->ListTakes({}).value();
    for (CatalogTake& t : all.takes) rows[t.id] = std::move(t);
    return rows;
  }
};

TEST_F(ShootTest, FromTheShotListToSelectsAndCoverage) {
  auto daemon = StartDaemon();
  auto imported = Json("shots import " + WriteFile("shots.csv", kShots));
  EXPECT_EQ(imported["imported"], 3);
  EXPECT_EQ(Json("shots next")["shot"]["id"], "s1");

  // Armed on a shot: the slate is the shot and every key of the shot is in take.json.
  const std::string id = Record("--shot s2");
  ASSERT_FALSE(id.empty());
  auto m = ReadManifest(root_ + "/" + id);
  ASSERT_TRUE(m.ok()) << m.status();
  EXPECT_EQ(m->shot, "s2");
  EXPECT_EQ(m->slate, "s2");
  EXPECT_EQ(m->state, "complete");
  EXPECT_EQ(m->scenario.at("relationship"), "co-workers");
  EXPECT_EQ(m->scenario.at("emotion"), "anger");
  EXPECT_EQ(m->scenario.at("character_setup"), "Two co-workers.");
  EXPECT_EQ(m->scenario.at("scenario"), "A deadline slips; one says \"again\".");
  EXPECT_EQ(m->scenario.at("location"), "office");

  // The select in take.json (with its history) and in the catalog, shown by takes and take show.
  auto marked = Json("take mark " + id + " good --note \"the keeper\"");
  EXPECT_EQ(marked["select"], "good");
  m = ReadManifest(root_ + "/" + id);
  EXPECT_EQ(m->select, "good");
  EXPECT_EQ(m->notes, "the keeper");
  ASSERT_FALSE(m->history.empty());
  EXPECT_EQ(m->history.back().command, "mark");
  EXPECT_EQ(m->history.back().detail, "good: the keeper");
  EXPECT_EQ(CatalogRows(root_)[id].select, "good");
  EXPECT_NE(Ctl("takes").output.find(id + "  complete"), std::string::npos);
  EXPECT_NE(Ctl("takes").output.find("  good  shot s2"), std::string::npos) << Ctl("takes").output;

  // An armed take cannot be marked; a select that is none is refused before it is sent.
  const auto other = Json("take arm --shot s1 --scenario location=garden");
  EXPECT_EQ(other["scenario"]["location"], "garden");  // what the operator typed wins
  auto early = CtlSplit("take mark " + other["id"].get<std::string>() + " good");
  EXPECT_EQ(early.exit_code, 1) << early.err;
  EXPECT_NE(early.err.find("mark it once it has ended"), std::string::npos) << early.err;
  EXPECT_EQ(CtlSplit("take mark " + id + " great").exit_code, 2);
  ASSERT_EQ(CtlSplit("take abort").exit_code, 0);

  // Filters: scenario keys, select, shot, state, notes.
  const std::string id3 = Record("--next-shot");  // s1: no take of it completed yet
  EXPECT_EQ(ReadManifest(root_ + "/" + id3)->shot, "s1");
  auto anger_good = Json("takes --where emotion=anger --select good");
  ASSERT_EQ(anger_good["takes"].size(), 1u) << anger_good.dump();
  EXPECT_EQ(anger_good["takes"][0]["id"], id);
  EXPECT_EQ(anger_good["takes"][0]["shot"], "s2");
  EXPECT_GT(std::stoll(anger_good["takes"][0]["bytes"].get<std::string>()), 10000);
  EXPECT_NEAR(anger_good["takes"][0]["length_s"].get<double>(), 2.0, 1e-9);  // 60 frames at 30
  EXPECT_EQ(Json("takes --where emotion=anger --where location=home")["takes"].size(), 0u);
  EXPECT_EQ(Json("takes --shot s1 --state aborted")["takes"].size(), 1u);
  EXPECT_EQ(Json("takes --notes keeper")["takes"].size(), 1u);
  EXPECT_EQ(Json("takes")["takes"].size(), 3u);

  // Shots with their counts, the open ones, and the next one to shoot.
  auto shots = Json("shots list");
  ASSERT_EQ(shots["shots"].size(), 3u);
  EXPECT_EQ(shots["shots"][1]["good"], "1");
  EXPECT_EQ(shots["shots"][1]["open"], false);
  EXPECT_EQ(Json("shots list --open")["shots"].size(), 2u);
  EXPECT_EQ(Json("shots next")["shot"]["id"], "s3");
  auto show = Json("shots show s1");
  EXPECT_EQ(show["takes"].size(), 2u);  // the aborted one and the complete one

  // Coverage: the relationship x emotion matrix.
  auto cov = Json("coverage");
  EXPECT_EQ(cov["relationships"], nlohmann::json({"siblings", "co-workers"}));
  EXPECT_EQ(cov["emotions"], nlohmann::json({"joy", "anger"}));
  ASSERT_EQ(cov["cells"].size(), 3u);
  EXPECT_EQ(cov["cells"][0]["relationship"], "siblings");
  EXPECT_EQ(cov["cells"][0]["emotion"], "joy");
  EXPECT_EQ(cov["cells"][0]["captured"], "1");
  EXPECT_EQ(cov["cells"][2]["relationship"], "co-workers");
  EXPECT_EQ(cov["cells"][2]["good"], "1");
  EXPECT_EQ(cov["not_captured"], nlohmann::json({"s3"}));
  auto csv = CtlSplit("coverage --csv");
  EXPECT_NE(csv.out.find("relationship,emotion,shots,captured,good\nsiblings,joy,1,1,0\n"), std::string::npos) << csv.out;
}

TEST_F(ShootTest, AShotListWithABadRowImportsNothing) {
  auto daemon = StartDaemon();
  ASSERT_EQ(CtlSplit("shots import " + WriteFile("good.csv", kShots)).exit_code, 0);
  const std::string bad = std::string(kShots) + "s4,siblings,fear,Setup.,Scenario.,,home\ns1,x,y,z,w,,\n";
  auto r = CtlSplit("shots import " + WriteFile("revised.csv", bad));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("revised.csv line 6, column 1 (id): duplicate shot id 's1'"), std::string::npos) << r.err;
  EXPECT_EQ(Json("shots list")["shots"].size(), 3u);  // s4 was not imported either
  auto unsafe = CtlSplit("shots import " + WriteFile("unsafe.csv", "id,relationship,emotion,character_setup,scenario\n../x,a,b,c,d\n"));
  EXPECT_EQ(unsafe.exit_code, 1);
  EXPECT_NE(unsafe.err.find("line 2, column 1 (id)"), std::string::npos) << unsafe.err;
  auto no_shot = CtlSplit("take arm --shot nope");
  EXPECT_EQ(no_shot.exit_code, 1);
  EXPECT_NE(no_shot.err.find("no shot 'nope'"), std::string::npos) << no_shot.err;
}

TEST_F(ShootTest, TheTakeNameTemplateNamesFoldersFromTheShot) {
  auto daemon = StartDaemon({"--config", Config(R"({"take_name": "{shot}_{emotion}_{take:03}"})")});
  ASSERT_EQ(CtlSplit("shots import " + WriteFile("shots.csv", std::string(kShots) +
                                                   "s4,doctor/patient,fear,A doctor.,Bad news.,,clinic\n")).exit_code, 0);
  const std::string first = Record("--shot s2");
  EXPECT_EQ(fs::path(first).filename(), "s2_anger_001");
  const std::string second = Record("--shot s2");
  EXPECT_EQ(fs::path(second).filename(), "s2_anger_002");
  auto shown = CtlSplit("take show " + second);
  EXPECT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_EQ(Json("takes --shot s2")["takes"].size(), 2u);
  // A take armed without a shot has no {shot} to name it by; an unsafe value is refused.
  auto no_shot = CtlSplit("take arm --slate plain");
  EXPECT_EQ(no_shot.exit_code, 1);
  EXPECT_NE(no_shot.err.find("needs {shot}"), std::string::npos) << no_shot.err;
  EXPECT_EQ(CtlSplit("take arm --shot s4").exit_code, 0);  // its emotion is safe: s4_fear_001
  EXPECT_EQ(CtlSplit("take abort").exit_code, 0);
  auto bad = CtlSplit("take arm --shot s1 --scenario emotion=joy/relief");
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("field {emotion} is 'joy/relief'"), std::string::npos) << bad.err;
  // A template that cannot name takes apart is refused at start.
  auto r = testing::RunSplit(absl::StrCat(kDuetd, " --config ", Config(R"({"take_name": "{shot}"})"), " --root ", root_,
                                          " --listen 127.0.0.1:1 --no-preview"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("needs {take}"), std::string::npos) << r.err;
}

// The disk guard on a small real filesystem (a tmpfs of about 20 s of the studio; root only):
// a start that does not fit is refused naming the numbers, the warnings arrive, and a take that
// runs into the reserve is stopped cleanly on a frame and verifies.
TEST_F(ShootTest, TheDiskGuardRefusesWhatDoesNotFitAndStopsATakeBeforeTheReserve) {
  fs::create_directories(root_);
  if (::geteuid() != 0 || ::mount("tmpfs", root_.c_str(), "tmpfs", 0, "size=600m") != 0) {
    GTEST_SKIP() << "cannot mount a tmpfs here (not root?)";
  }
  {
    auto daemon = StartDaemon({"--config", Config(R"({"disk": {"reserve_mb": 64, "min_take_s": 5}})")});
    auto status = Json("status");
    const double left = status["disk"]["seconds_left"].get<double>();
    EXPECT_GT(left, 5.0) << status["disk"].dump();
    EXPECT_LT(left, 60.0) << status["disk"].dump();
    EXPECT_EQ(status["disk"]["reserve_bytes"], std::to_string(64 << 20));
    EXPECT_NE(Ctl("status").output.find("disk: "), std::string::npos);

    // A shot planned for a minute does not fit: the arm warns, the start is refused.
    ASSERT_EQ(CtlSplit("shots import " + WriteFile("shots.csv", kShots)).exit_code, 0);
    auto armed = Json("take arm --shot s1");
    bool warned = false;
    for (const auto& r : armed["not_ready"]) warned |= r["device_id"] == "disk";
    EXPECT_TRUE(warned) << armed.dump();
    auto refused = CtlSplit("take start --lead-ms 300");
    EXPECT_EQ(refused.exit_code, 1);
    EXPECT_NE(refused.err.find("disk: "), std::string::npos) << refused.err;
    EXPECT_NE(refused.err.find("shot s1's planned take needs 1 min 0 s"), std::string::npos) << refused.err;
    ASSERT_EQ(CtlSplit("take abort").exit_code, 0);

    // A take of min_take_s fits; asked to run a minute, it is stopped before the reserve.
    testing::Child events({testing::kDuetctl, "--server", Addr(), "events"}, dir_.File("events.log"));
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const auto fill = Json("take arm --slate fill");
    ASSERT_EQ(CtlSplit("take start --lead-ms 300").exit_code, 0);
    auto stop = CtlSplit("take stop --after 60");
    EXPECT_EQ(stop.exit_code, 0) << stop.err;
    const std::string id = fill["id"];
    auto m = ReadManifest(root_ + "/" + id);
    ASSERT_TRUE(m.ok()) << m.status();
    EXPECT_EQ(m->state, "complete");
    EXPECT_EQ(m->stop_reason, "low_disk");
    EXPECT_LT(m->stop_frame - m->start_frame, 60 * 30);
    auto verify = CtlSplit("take verify " + id);
    EXPECT_EQ(verify.exit_code, 0) << verify.out;
    EXPECT_EQ(Json("takes --state complete")["takes"][0]["stop_reason"], "low_disk");
    const auto after = Json("status");
    EXPECT_GE(std::stoll(after["disk"]["free_bytes"].get<std::string>()), int64_t{64} << 20);  // the reserve held
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    const std::string ev = ReadFileToString(dir_.File("events.log")).value_or("");
    EXPECT_NE(ev.find("low disk: "), std::string::npos) << ev;
    EXPECT_NE(ev.find("stopped with"), std::string::npos) << ev;
  }
  ::umount2(root_.c_str(), MNT_DETACH);
}

// Wrap: the day locked against arms, overwrites and marks, its session.json listing every take
// with its select and its take.json's digest; reopening needs the admin role.
TEST_F(ShootTest, AWrappedSessionTakesNoArmOverwriteOrMarkUntilAnAdminReopensIt) {
  const std::string tokens = dir_.File("tokens");
  auto token = [&](const char* role, const char* name) {
    auto r = testing::RunSplit(absl::StrCat(testing::kDuetctl, " --json token new --role ", role, " --file ", tokens, " --name ", name));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(r.out)["token"].get<std::string>();
  };
  const std::string op_token = token("operator", "op");
  ASSERT_TRUE(WriteFileAtomically(dir_.File("admin.token"), token("admin", "boss") + "\n").ok());
  // Every command below as the operator (DUET_TOKEN), the reopen as the admin (--token-file).
  ::setenv("DUET_TOKEN", op_token.c_str(), 1);
  auto daemon = StartDaemon({"--config", Config(absl::StrCat(R"({"auth": {"tokens": ")", tokens, R"("}})"))});
  const std::string op = "";
  const std::string admin = "--token-file " + dir_.File("admin.token") + " ";
  const std::string id = Record(op + "--slate wrapme");
  ASSERT_FALSE(id.empty());
  ASSERT_EQ(CtlSplit(op + "take mark " + id + " good").exit_code, 0);
  auto wrapped = Json(op + "session wrap");
  EXPECT_EQ(wrapped["wrapped"], true);
  ASSERT_EQ(wrapped["takes"].size(), 1u);
  EXPECT_EQ(wrapped["takes"][0]["id"], id);
  EXPECT_EQ(wrapped["takes"][0]["select"], "good");
  EXPECT_EQ(wrapped["takes"][0]["manifest_sha256"], Sha256File(root_ + "/" + id + "/take.json").value());
  const std::string date = id.substr(0, 10);
  auto file = nlohmann::json::parse(ReadFileToString(root_ + "/" + date + "/session.json").value());
  EXPECT_EQ(file["wrapped"], true);
  EXPECT_EQ(file["history"][0]["command"], "wrap");
  EXPECT_EQ(file["history"][0]["who"], "op");

  for (const std::string& refused : std::vector<std::string>{"take arm --slate more", "take arm --slate wrapme --take 1", "take mark " + id + " ng"}) {
    auto r = CtlSplit(refused);
    EXPECT_EQ(r.exit_code, 1) << refused;
    EXPECT_NE(r.err.find("is wrapped"), std::string::npos) << refused << ": " << r.err;
  }
  EXPECT_EQ(CtlSplit(op + "session wrap").exit_code, 1);  // wrapped already
  auto denied = CtlSplit(op + "session reopen " + date);
  EXPECT_EQ(denied.exit_code, 1);
  EXPECT_NE(denied.err.find("admin"), std::string::npos) << denied.err;
  auto reopened = Json(admin + "session reopen " + date);
  EXPECT_EQ(reopened["wrapped"], false);
  EXPECT_EQ(CtlSplit(op + "take mark " + id + " ng").exit_code, 0);
  EXPECT_EQ(CtlSplit(op + "take arm --slate more").exit_code, 0);
  ASSERT_EQ(CtlSplit(op + "take abort").exit_code, 0);
  EXPECT_EQ(CtlSplit(op + "session wrap 2026-13-01").exit_code, 1);  // no such date
  ::unsetenv("DUET_TOKEN");
}

// SIGKILL right after take.json says "complete", before the catalog heard of it: the next start
// finds the row older than the file and rebuilds it.
TEST_F(ShootTest, AKillBetweenTakeJsonAndTheCatalogIsRepairedAtStart) {
  {
    auto daemon = StartDaemon({"--config", Config(R"({"fault_kill_before_catalog": "complete"})")});
    const auto armed = Json("take arm --slate killed");
    ASSERT_EQ(CtlSplit("take start --lead-ms 300").exit_code, 0);
    (void)CtlSplit("take stop --after 2");  // the daemon dies under it
    EXPECT_EQ(daemon->Wait(), 128 + SIGKILL) << Log();
    const std::string id = armed["id"];
    EXPECT_EQ(ReadManifest(root_ + "/" + id)->state, "complete");
    const auto rows = CatalogRows(root_);
    ASSERT_EQ(rows.count(id), 1u);
    EXPECT_NE(rows.at(id).state, "complete");  // the catalog is behind the file
  }
  auto daemon = StartDaemon();
  EXPECT_NE(Log().find("catalog: reindexed"), std::string::npos) << Log();
  auto takes = Json("takes --state complete");
  ASSERT_EQ(takes["takes"].size(), 1u);
  EXPECT_EQ(takes["takes"][0]["slate"], "killed");
}

// The catalog built live over 200 takes equals the one a reindex builds from the folders; a
// corrupt file is moved aside and rebuilt; a folder copied in by hand appears after a reindex.
TEST_F(ShootTest, AReindexEqualsTheLiveCatalogAndRepairsWhatWentWrong) {
  {
    auto daemon = StartDaemon();
    ASSERT_EQ(CtlSplit("shots import " + WriteFile("shots.csv", kShots)).exit_code, 0);
    auto stub = v1::Studio::NewStub(grpc::CreateChannel(Addr(), grpc::InsecureChannelCredentials()));
    for (int i = 0; i < 200; ++i) {
      grpc::ClientContext arm_ctx, abort_ctx;
      v1::ArmTakeRequest arm;
      arm.set_slate(absl::StrCat("bulk", i % 4));
      if (i % 3 == 0) arm.set_shot(i % 2 == 0 ? "s1" : "s3");
      (*arm.mutable_scenario())["pass"] = std::to_string(i);
      v1::Take t;
      ASSERT_TRUE(stub->ArmTake(&arm_ctx, arm, &t).ok()) << i;
      ASSERT_TRUE(stub->AbortTake(&abort_ctx, {}, &t).ok()) << i;
      if (i % 50 == 0) {
        grpc::ClientContext mark_ctx;
        v1::MarkTakeRequest mark;
        mark.set_id(t.id());
        mark.set_select("hold");
        ASSERT_TRUE(stub->MarkTake(&mark_ctx, mark, &t).ok()) << i;
      }
    }
    Record("--shot s2");
    daemon->Signal(SIGTERM);
    daemon->Wait();
  }
  const auto live = CatalogRows(root_);
  ASSERT_EQ(live.size(), 201u);
  fs::rename(fs::path(root_) / "catalog.sqlite", dir_.File("live.sqlite"));
  auto r = testing::RunSplit(absl::StrCat(kDuetd, " --reindex --json --root ", root_));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto report = nlohmann::json::parse(r.out);
  EXPECT_EQ(report["added"].size(), 201u);
  const auto rebuilt = CatalogRows(root_);
  ASSERT_EQ(rebuilt.size(), live.size());
  for (const auto& [id, row] : live) {
    ASSERT_EQ(rebuilt.count(id), 1u) << id;
    EXPECT_EQ(rebuilt.at(id), row) << id;
  }

  // A corrupt catalog at start: moved aside, rebuilt, every take listed.
  { std::ofstream(fs::path(root_) / "catalog.sqlite", std::ios::trunc) << "garbage where the header was"; }
  // A take folder copied in by hand under another day: listed once reindexed.
  const std::string one = live.begin()->first;
  fs::create_directories(fs::path(root_) / "2026-01-02");
  fs::copy(fs::path(root_) / one, fs::path(root_) / "2026-01-02" / fs::path(one).filename(), fs::copy_options::recursive);
  {
    auto m = ReadManifest((fs::path(root_) / "2026-01-02" / fs::path(one).filename()).string());
    ASSERT_TRUE(m.ok());
    m->id = "2026-01-02/" + fs::path(one).filename().string();
    ASSERT_TRUE(WriteFileAtomically((fs::path(root_) / m->id / "take.json").string(), ManifestToJson(*m)).ok());
  }
  auto daemon = StartDaemon();
  EXPECT_NE(Log().find("was unreadable"), std::string::npos) << Log();
  bool aside = false;
  for (const auto& e : fs::directory_iterator(root_)) aside |= e.path().filename().string().rfind("catalog.sqlite.corrupt-", 0) == 0;
  EXPECT_TRUE(aside);
  auto all = Json("takes");
  EXPECT_EQ(all["takes"].size(), 202u);
  EXPECT_EQ(all["problems"].size(), 0u) << all["problems"].dump();
  // Passes 0, 50, 100, 150 were marked hold, and the copy is of pass 0's take (bulk0_001).
  ASSERT_EQ(fs::path(one).filename(), "bulk0_001");
  EXPECT_EQ(Json("takes --select hold")["takes"].size(), 5u);
}

}  // namespace
}  // namespace duet
