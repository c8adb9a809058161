// The studio's shoot days (studio.h): `session wrap` locks a day, writing its session.json (the
// day's takes with their selects and their take.json's digests); reopening lifts the lock.

#include <filesystem>
#include <regex>

#include "absl/strings/str_cat.h"
#include "daemon/core/studio.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(SessionTake, id, state, select, manifest_sha256)

namespace {

absl::Status ValidateDate(const std::string& date) {
  static const std::regex kDate(R"(^\d{4}-(0[1-9]|1[0-2])-(0[1-9]|[12]\d|3[01])$)");
  if (!std::regex_match(date, kDate)) return absl::InvalidArgumentError(absl::StrCat("session '", date, "': want YYYY-MM-DD"));
  return absl::OkStatus();
}

std::string SessionPath(const std::string& root, const std::string& date) {
  return (fs::path(root) / date / "session.json").string();
}

absl::StatusOr<SessionInfo> ReadSession(const std::string& root, const std::string& date) {
  SessionInfo s;
  s.date = date;
  s.path = SessionPath(root, date);
  if (!fs::exists(s.path)) return s;
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(s.path));
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    s.wrapped = j.value("wrapped", false);
    s.takes = j.value("takes", std::vector<SessionTake>{});
    for (const auto& h : j.value("history", nlohmann::json::array())) {
      s.history.push_back({h.value("utc", ""), h.value("who", ""), h.value("command", ""), h.value("detail", "")});
    }
  } catch (const nlohmann::json::exception& e) {
    return absl::DataLossError(absl::StrCat(s.path, ": ", e.what()));
  }
  return s;
}

absl::Status WriteSession(const SessionInfo& s) {
  nlohmann::ordered_json j;
  j["date"] = s.date;
  j["wrapped"] = s.wrapped;
  j["takes"] = nlohmann::json(s.takes);
  j["history"] = nlohmann::json::array();
  for (const CommandRecord& h : s.history) {
    j["history"].push_back({{"utc", h.utc}, {"who", h.who}, {"command", h.command}, {"detail", h.detail}});
  }
  return WriteFileAtomically(s.path, j.dump(2) + "\n");
}

}  // namespace

absl::Status Studio::CheckNotWrapped(const std::string& date, const std::string& what) const {
  auto s = ReadSession(options_.root, date);
  if (!s.ok()) return s.status();
  if (!s->wrapped) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrCat("session ", date, " is wrapped: ", what,
                                                    " is refused (duetctl session reopen ", date, " needs the admin role)"));
}

absl::StatusOr<SessionInfo> Studio::Session(const std::string& date) const {
  DUET_RETURN_IF_ERROR(ValidateDate(date));
  return ReadSession(options_.root, date);
}

absl::StatusOr<SessionInfo> Studio::WrapSession(const std::string& asked, const std::string& who) {
  const std::string date = asked.empty() ? SessionDate(clock_, device_log_->utc_minus_mono_ns()) : asked;
  DUET_RETURN_IF_ERROR(ValidateDate(date));
  // Under the command lock: no arm slips in between the check and the file.
  std::lock_guard<std::mutex> command(command_mu_);
  for (const auto& [path, take] : LiveTakes()) {
    if (!IsTerminal(take.state) && fs::path(path).parent_path().filename() == date) {
      return absl::FailedPreconditionError(absl::StrCat("take ", take.id, " is ", TakeStateName(take.state),
                                                        ": wrap the session once it has ended"));
    }
  }
  DUET_ASSIGN_OR_RETURN(SessionInfo s, ReadSession(options_.root, date));
  if (s.wrapped) return absl::FailedPreconditionError(absl::StrCat("session ", date, " is wrapped already"));
  s.takes.clear();
  std::error_code ec;
  for (const TakeFolder& f : ScanTakeFolders(options_.root, nullptr)) {
    if (f.manifest.id.compare(0, date.size() + 1, date + "/") != 0) continue;
    SessionTake t;
    t.id = f.manifest.id;
    t.state = f.manifest.state;
    t.select = f.manifest.select;
    DUET_ASSIGN_OR_RETURN(t.manifest_sha256, Sha256File(f.dir + "/take.json"));
    s.takes.push_back(std::move(t));
  }
  fs::create_directories(fs::path(s.path).parent_path(), ec);
  s.wrapped = true;
  s.history.push_back(Accepted(who, "wrap", absl::StrCat(s.takes.size(), " takes")));
  DUET_RETURN_IF_ERROR(WriteSession(s));
  spdlog::info("session {} wrapped by {}: {} takes", date, who.empty() ? "local" : who, s.takes.size());
  return s;
}

absl::StatusOr<SessionInfo> Studio::ReopenSession(const std::string& date, const std::string& who) {
  DUET_RETURN_IF_ERROR(ValidateDate(date));
  std::lock_guard<std::mutex> command(command_mu_);
  DUET_ASSIGN_OR_RETURN(SessionInfo s, ReadSession(options_.root, date));
  if (!s.wrapped) return absl::FailedPreconditionError(absl::StrCat("session ", date, " is not wrapped"));
  s.wrapped = false;
  s.history.push_back(Accepted(who, "reopen", ""));
  DUET_RETURN_IF_ERROR(WriteSession(s));
  spdlog::warn("session {} reopened by {}", date, who.empty() ? "local" : who);
  return s;
}

}  // namespace duet
