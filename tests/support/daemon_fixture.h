#pragma once
// A test that runs the real duetd binary on the simulated studio and talks to it with the real
// duetctl.

#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "duet/base/file.h"
#include "nlohmann/json.hpp"
#include "tests/support/process.h"
#include "tests/support/temp_dir.h"

namespace duet::testing {

inline const std::string kDuetd = std::string(DUET_BINARY_DIR) + "/daemon/duetd";
inline const std::string kDuetctl = std::string(DUET_BINARY_DIR) + "/daemon/duetctl";

class DaemonFixture : public ::testing::Test {
 protected:
  void SetUp() override {
    port_ = FreePort();
    root_ = dir_.File("takes");
  }

  // duetd with `extra` flags, once it answers with house lock.
  std::unique_ptr<Child> StartDaemon(const std::vector<std::string>& extra = {}) {
    std::vector<std::string> argv = {kDuetd, "--listen", Addr(), "--root", root_};
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto d = std::make_unique<Child>(argv, dir_.File("duetd.log"));
    for (int i = 0; i < 150; ++i) {
      if (Ctl("--json status").output.find("LOCK_STATE_LOCKED") != std::string::npos) return d;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ADD_FAILURE() << "duetd did not lock: " << Log();
    return d;
  }
  // A config file in the test's folder.
  std::string Config(const std::string& json) const {
    const std::string path = dir_.File("config.json");
    EXPECT_TRUE(WriteFileAtomically(path, json).ok());
    return path;
  }
  std::string Addr() const { return "127.0.0.1:" + std::to_string(port_); }
  std::string CtlCommand(const std::string& args) const { return kDuetctl + " --server " + Addr() + " " + args; }
  RunResult Ctl(const std::string& args) const { return duet::testing::Run(CtlCommand(args)); }
  SplitResult CtlSplit(const std::string& args) const { return duet::testing::RunSplit(CtlCommand(args)); }
  // `duetctl --json ARGS`, expected to succeed, parsed.
  nlohmann::json Json(const std::string& args) const {
    auto r = CtlSplit("--json " + args);
    EXPECT_EQ(r.exit_code, 0) << args << ": " << r.out << r.err;
    auto j = nlohmann::json::parse(r.out, nullptr, false);
    EXPECT_FALSE(j.is_discarded()) << args << ": " << r.out;
    return j;
  }
  std::string Log() const { return ReadFileToString(dir_.File("duetd.log")).value_or(""); }
  std::string OnlyTakeDir() const {
    std::error_code ec;
    for (const auto& day : std::filesystem::directory_iterator(root_, ec)) {
      for (const auto& t : std::filesystem::directory_iterator(day.path())) return t.path().string();
    }
    return "";
  }

  TempDir dir_;
  int port_ = 0;
  std::string root_;
};

}  // namespace duet::testing
