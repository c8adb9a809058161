// Offload on the real duetd and duetctl with the simulated studio: finished takes copied to
// second folders in the background, a kill mid-copy resumed, a target pulled mid-copy retried, a
// file changed on a target found and copied again, and retention freeing the local copy of a
// take verified everywhere, never one of today's session. Every copy is checked file by file
// against the take folder it came from, not against what duetd says of it.

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "daemon/core/manifest.h"
#include "daemon/core/offload.h"
#include "duet/base/checksum.h"
#include "nlohmann/json.hpp"
#include "tests/support/daemon_fixture.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

// Every file under `dir`, relative -> SHA-256.
std::map<std::string, std::string> Digests(const std::string& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    out[fs::relative(e.path(), dir).string()] = Sha256File(e.path().string()).value_or("?");
  }
  return out;
}

class OffloadTest : public testing::DaemonFixture {
 protected:
  void SetUp() override {
    DaemonFixture::SetUp();
    nas_ = dir_.File("nas");
    disk2_ = dir_.File("disk2");
    fs::create_directories(nas_);
    fs::create_directories(disk2_);
  }
  void TearDown() override { ::unsetenv("TZ"); }
  std::string OffloadConfig(double max_mb_per_s, double free_below_gb = 0) {
    return Config(absl::StrCat(R"({"offload": {"targets": [")", nas_, R"(", ")", disk2_, R"("], "max_mb_per_s": )",
                               max_mb_per_s, R"(, "retry_max_s": 1, "free_below_gb": )", free_below_gb, "}}"));
  }
  std::string Record(const std::string& slate, double seconds = 2) {
    const auto armed = Json("take arm --slate " + slate);
    EXPECT_EQ(CtlSplit("take start --lead-ms 300").exit_code, 0);
    auto stop = CtlSplit(absl::StrCat("take stop --after ", seconds));
    EXPECT_EQ(stop.exit_code, 0) << stop.err;
    return armed.value("id", "");
  }
  // The take as the list shows it.
  nlohmann::json Listed(const std::string& id) {
    const nlohmann::json list = Json("takes");  // (a range-for over Json(...)["takes"] would dangle)
    for (const auto& t : list["takes"]) {
      if (t["id"] == id) return t;
    }
    ADD_FAILURE() << id << " not listed: " << CtlSplit("--json takes").out;
    return {};
  }
  std::string StateOn(const nlohmann::json& take, const std::string& target) {
    for (const auto& o : take.value("offload", nlohmann::json::array())) {
      if (o["target"] == target) return o.value("state", "");
    }
    return "";
  }
  // Polls the list until `pred(take)` holds; false after `seconds`.
  template <typename Pred>
  bool WaitFor(const std::string& id, double seconds, Pred pred) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(static_cast<int>(seconds * 1000));
    while (std::chrono::steady_clock::now() < until) {
      auto r = CtlSplit("--json takes");
      auto j = nlohmann::json::parse(r.out, nullptr, false);
      if (!j.is_discarded()) {
        for (const auto& t : j.value("takes", nlohmann::json::array())) {
          if (t["id"] == id && pred(t)) return true;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return false;
  }
  bool WaitVerified(const std::string& id, double seconds) {
    return WaitFor(id, seconds, [&](const nlohmann::json& t) {
      return StateOn(t, nas_) == "verified" && StateOn(t, disk2_) == "verified";
    });
  }
  // The copy on `target` holds exactly the take folder's files, byte for byte.
  void ExpectSameFiles(const std::string& id, const std::string& target) {
    const auto source = Digests(root_ + "/" + id);
    const auto copy = Digests(OffloadCopyDir(target, id));
    EXPECT_EQ(copy, source) << target;
    auto record = ReadOffloadRecord(target, id);
    ASSERT_TRUE(record.ok()) << record.status();
    ASSERT_TRUE(record->has_value());
    EXPECT_TRUE((*record)->verified);
    EXPECT_EQ((*record)->manifest_sha256, source.at("take.json"));
    EXPECT_EQ((*record)->files.size() + 1, source.size());  // take.json is not a record entry
  }
  std::string nas_, disk2_;
};

TEST_F(OffloadTest, ACopyKilledMidwayResumesAndAChangedFileIsFound) {
  std::string id;
  {
    // 1 MB/s: the copy of a 2 s take (about 50 MB) lasts long enough to be killed in the middle of.
    auto daemon = StartDaemon({"--config", OffloadConfig(1)});
    id = Record("nas", 2);
    ASSERT_FALSE(id.empty());
    ASSERT_TRUE(WaitFor(id, 20, [&](const nlohmann::json& t) {
      const auto& o = t.value("offload", nlohmann::json::array());
      return !o.empty() && o[0].value("state", "") == "copying" && std::stoll(o[0].value("bytes_done", "0")) > 500'000;
    })) << Log();
    daemon->Signal(SIGKILL);
    daemon->Wait();
  }
  // Killed mid-copy: part of the take is on the first target, not verified, nothing yet on the second.
  // (its record, written after each whole file, may not be there yet)
  auto record = ReadOffloadRecord(nas_, id);
  ASSERT_TRUE(record.ok()) << record.status();
  EXPECT_FALSE(record->has_value() && (*record)->verified);
  EXPECT_FALSE(fs::exists(OffloadCopyDir(nas_, id) + "/take.json"));  // take.json goes last
  bool part = false;
  for (const auto& e : fs::recursive_directory_iterator(nas_)) part = part || e.path().string().ends_with(kOffloadPartSuffix);
  EXPECT_TRUE(part) << "no " << kOffloadPartSuffix << " left by the kill";

  auto daemon = StartDaemon({"--config", OffloadConfig(0)});
  ASSERT_TRUE(WaitVerified(id, 60)) << Log();
  EXPECT_NE(Log().find("offload: take " + id + " on " + nas_ + ": resumed "), std::string::npos) << Log();
  ExpectSameFiles(id, nas_);
  ExpectSameFiles(id, disk2_);
  for (const auto& e : fs::recursive_directory_iterator(nas_)) EXPECT_FALSE(e.path().string().ends_with(kOffloadPartSuffix)) << e.path();
  // Asked again with nothing changed: the copies are seen to be whole (sizes and times against
  // their records) and not read again, so their records stay as they were.
  const std::string record_before = ReadFileToString(OffloadRecordPath(nas_, id)).value();
  ASSERT_EQ(CtlSplit("take offload " + id).exit_code, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  ASSERT_TRUE(WaitVerified(id, 30)) << Log();
  EXPECT_EQ(ReadFileToString(OffloadRecordPath(nas_, id)).value(), record_before);
  // take show says it per target.
  const std::string shown = Ctl("take show " + id).output;
  EXPECT_NE(shown.find("offload " + nas_), std::string::npos) << shown;
  EXPECT_NE(shown.find("verified"), std::string::npos) << shown;

  // One byte changed on the first target, its size and time kept: a plain pass does not see it,
  // a check does, says so and copies the file again.
  std::string victim;
  for (const auto& [rel, sha] : Digests(root_ + "/" + id)) {
    if (rel.ends_with(".mcap")) victim = rel;
  }
  ASSERT_FALSE(victim.empty());
  const std::string on_nas = OffloadCopyDir(nas_, id) + "/" + victim;
  struct stat before {};
  ASSERT_EQ(::stat(on_nas.c_str(), &before), 0);
  {
    std::fstream f(on_nas, std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(100);
    char c = 0;
    f.read(&c, 1);
    f.seekp(100);
    c = static_cast<char>(c ^ 0x5a);
    f.write(&c, 1);
  }
  const struct timespec times[2] = {before.st_atim, before.st_mtim};
  ASSERT_EQ(::utimensat(AT_FDCWD, on_nas.c_str(), times, 0), 0);
  ASSERT_NE(Sha256File(on_nas).value(), Sha256File(root_ + "/" + id + "/" + victim).value());
  auto checked = CtlSplit("take offload " + id + " --check");
  ASSERT_EQ(checked.exit_code, 0) << checked.err;
  ASSERT_TRUE(WaitFor(id, 30, [&](const nlohmann::json& t) {
    for (const auto& o : t["offload"]) {
      if (o["target"] == nas_) return o.value("state", "") == "verified" && o.value("detail", "").find(victim) != std::string::npos;
    }
    return false;
  })) << Log();
  EXPECT_NE(Log().find("changed on the target: " + victim), std::string::npos) << Log();
  ExpectSameFiles(id, nas_);
  // A finished take only; an unknown id is refused.
  EXPECT_EQ(CtlSplit("take offload 2020-01-01/nope_001").exit_code, 1);
}

TEST_F(OffloadTest, ATargetPulledMidCopyIsRetried) {
  // 20 MB/s: each copy of the 2 s take (about 50 MB, read and read back) lasts about 5 s.
  auto daemon = StartDaemon({"--config", OffloadConfig(20)});
  const std::string id = Record("pulled", 2);
  ASSERT_TRUE(WaitFor(id, 20, [&](const nlohmann::json& t) { return StateOn(t, nas_) == "copying"; })) << Log();
  std::this_thread::sleep_for(std::chrono::milliseconds(800));
  const std::string away = nas_ + ".away";
  fs::rename(nas_, away);  // the NAS unmounted under the copy
  ASSERT_TRUE(WaitFor(id, 20, [&](const nlohmann::json& t) { return StateOn(t, nas_) == "failed"; })) << Log();
  EXPECT_FALSE(fs::exists(nas_)) << "duetd made the target again";
  // The event says which take and target.
  EXPECT_NE(Log().find("offload: take " + id + " on " + nas_), std::string::npos);
  fs::rename(away, nas_);
  ASSERT_TRUE(WaitVerified(id, 90)) << Log();
  ExpectSameFiles(id, nas_);
  ExpectSameFiles(id, disk2_);
}

TEST_F(OffloadTest, RetentionFreesOnlyTakesVerifiedEverywhereAndNeverTodays) {
  // Recorded at UTC+14, freed at UTC-12: its day is not the one the second run shoots.
  ::setenv("TZ", "Pacific/Kiritimati", 1);
  std::string old_take;
  std::map<std::string, std::string> old_files;
  {
    auto daemon = StartDaemon({"--config", OffloadConfig(0)});
    old_take = Record("yesterday");
    ASSERT_TRUE(WaitVerified(old_take, 60)) << Log();
    old_files = Digests(root_ + "/" + old_take);
    daemon->Signal(SIGTERM);
    daemon->Wait();
  }
  ::setenv("TZ", "Etc/GMT+12", 1);
  // Free space is always under a million GB: everything that may go, goes.
  auto daemon = StartDaemon({"--config", OffloadConfig(0, 1e6)});
  const std::string local = root_ + "/" + old_take;
  ASSERT_TRUE(WaitFor(old_take, 60, [](const nlohmann::json& t) { return t.value("released", false); })) << Log();
  std::set<std::string> left;
  for (const auto& e : fs::recursive_directory_iterator(local)) left.insert(fs::relative(e.path(), local).string());
  EXPECT_EQ(left, (std::set<std::string>{"take.json", kReleasedFile})) << Log();
  const auto released = nlohmann::json::parse(ReadFileToString(local + "/" + kReleasedFile).value());
  EXPECT_EQ(released["copies"].size(), 2u);
  EXPECT_EQ(Digests(OffloadCopyDir(nas_, old_take)), old_files);  // the copies stay whole
  // A freed take is verified where its files are.
  auto verify = CtlSplit("take verify " + old_take);
  EXPECT_EQ(verify.exit_code, 0) << verify.out << verify.err;
  EXPECT_NE(verify.out.find("the local copy was freed"), std::string::npos) << verify.out;
  // Today's take is copied and verified everywhere but kept.
  const std::string today = Record("today");
  ASSERT_TRUE(WaitVerified(today, 60)) << Log();
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_FALSE(Listed(today).value("released", false));
  EXPECT_TRUE(fs::exists(root_ + "/" + today + "/export"));
  // A mark on the freed take reaches the copies' take.json.
  ASSERT_EQ(CtlSplit("take mark " + old_take + " good").exit_code, 0);
  ASSERT_TRUE(WaitFor(old_take, 30, [&](const nlohmann::json&) {
    auto m = ReadManifest(OffloadCopyDir(nas_, old_take));
    return m.ok() && m->select == "good";
  })) << Log();
}

}  // namespace
}  // namespace duet
