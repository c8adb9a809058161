#include "daemon/dataset/dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "daemon/core/manifest.h"
#include "daemon/core/offload.h"
#include "daemon/core/take_list.h"
#include "daemon/shoot/sqlite.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "nlohmann/json.hpp"

namespace duet {

namespace fs = std::filesystem;
using nlohmann::ordered_json;

namespace {

constexpr const char* kSplitNames[3] = {"train", "val", "test"};

// SplitMix64 (Steele, Lea and Flood 2014): a fixed stream for a seed on every platform, which
// std::shuffle and the standard distributions do not promise.
class SplitMix {
 public:
  explicit SplitMix(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n) without modulo bias.
  uint64_t Below(uint64_t n) {
    const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
    for (;;) {
      const uint64_t x = Next();
      if (x < limit) return x % n;
    }
  }

 private:
  uint64_t state_;
};

// An id as one field of a stem: '_' separates the fields.
std::string Field(const std::string& id) { return absl::StrReplaceAll(id, {{"_", "-"}}); }

struct Source {
  DatasetTake take;
  std::string dir;  // where its files are (the take folder, or a copy when the local one was freed)
  TakeManifest m;
  std::vector<std::string> actor_ids;  // per m.actors
  std::string date;                    // "2026-12-24"
};

// The folder holding a take's files: its own, or, when retention freed it, the first copy that is there.
std::string FilesOf(const std::string& dir) {
  std::error_code ec;
  const fs::path released = fs::path(dir) / kReleasedFile;
  if (!fs::exists(released, ec)) return dir;
  auto text = ReadFileToString(released.string());
  if (!text.ok()) return "";
  const auto j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded()) return "";
  for (const auto& c : j.value("copies", nlohmann::json::array())) {
    const std::string p = c.value("path", "");
    if (!p.empty() && fs::exists(fs::path(p) / "take.json", ec)) return p;
  }
  return "";
}

const ExportRecord* FindExport(const TakeManifest& m, const std::string& kind, const std::string& actor) {
  for (const ExportRecord& e : m.exports) {
    if (e.kind == kind && e.actor == actor) return &e;
  }
  return nullptr;
}

// Copies a bundle file after checking it against take.json.
absl::Status CopyChecked(const Source& s, const ExportRecord& e, const fs::path& to) {
  const std::string from = (fs::path(s.dir) / e.file).string();
  if (!e.sha256.empty()) {
    DUET_ASSIGN_OR_RETURN(std::string sha, BundleFileSha256(from, s.m.schema_version));
    if (sha != e.sha256) {
      return absl::DataLossError(absl::StrCat(s.take.id, ": ", e.file, " does not match take.json's SHA-256 (take verify ", s.take.id, ")"));
    }
  }
  std::error_code ec;
  fs::create_directories(to.parent_path(), ec);
  fs::copy_file(from, to, fs::copy_options::overwrite_existing, ec);
  if (ec) return absl::InternalError(absl::StrCat(from, " -> ", to.string(), ": ", ec.message()));
  return absl::OkStatus();
}

std::string Minutes(double m) { return absl::StrFormat("%.2f", m); }

absl::Status WriteDatabases(const std::vector<Source>& sources, const fs::path& out) {
  // Relationships and emotions numbered in name order, as ids that do not depend on take order.
  std::set<std::string> relationships, emotions;
  std::map<std::string, const Source*> scenarios;  // scenario id -> its first take
  std::set<std::string> actors;
  std::set<std::tuple<std::string, std::string, std::string>> sessions;
  for (const Source& s : sources) {
    relationships.insert(s.m.scenario.count("relationship") ? s.m.scenario.at("relationship") : "");
    emotions.insert(s.m.scenario.count("emotion") ? s.m.scenario.at("emotion") : "");
    const std::string scen = s.m.shot.empty() ? s.m.slate : s.m.shot;
    scenarios.emplace(scen, &s);
    for (const std::string& a : s.actor_ids) actors.insert(a);
    sessions.insert({s.date, s.actor_ids.size() > 0 ? s.actor_ids[0] : "", s.actor_ids.size() > 1 ? s.actor_ids[1] : ""});
  }
  auto index = [](const std::set<std::string>& names, const std::string& name) {
    return static_cast<int64_t>(std::distance(names.begin(), names.find(name)) + 1);
  };
  {
    DUET_ASSIGN_OR_RETURN(sql::Database db, sql::Database::Open((out / "scenarios.db").string()));
    DUET_RETURN_IF_ERROR(db.Exec(
        "CREATE TABLE relationships (id INTEGER PRIMARY KEY, name TEXT NOT NULL);"
        "CREATE TABLE emotions (id INTEGER PRIMARY KEY, name TEXT NOT NULL);"
        "CREATE TABLE scenarios (id TEXT PRIMARY KEY, relationship_id INTEGER REFERENCES relationships(id), "
        "primary_emotion_id INTEGER REFERENCES emotions(id), character_setup TEXT NOT NULL, scenario TEXT NOT NULL);"));
    DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db));
    for (const auto& [table, names] : {std::pair{"relationships", &relationships}, std::pair{"emotions", &emotions}}) {
      DUET_ASSIGN_OR_RETURN(sql::Statement st, db.Prepare(absl::StrCat("INSERT INTO ", table, " (id, name) VALUES (?, ?)")));
      for (const std::string& n : *names) {
        DUET_RETURN_IF_ERROR(st.Bind(1, index(*names, n)).Bind(2, n).Run());
        DUET_RETURN_IF_ERROR(st.Reset());
      }
    }
    DUET_ASSIGN_OR_RETURN(sql::Statement st, db.Prepare("INSERT INTO scenarios VALUES (?, ?, ?, ?, ?)"));
    for (const auto& [id, s] : scenarios) {
      auto key = [&](const char* k) { return s->m.scenario.count(k) ? s->m.scenario.at(k) : std::string(); };
      DUET_RETURN_IF_ERROR(st.Bind(1, id)
                               .Bind(2, index(relationships, key("relationship")))
                               .Bind(3, index(emotions, key("emotion")))
                               .Bind(4, key("character_setup"))
                               .Bind(5, key("scenario"))
                               .Run());
      DUET_RETURN_IF_ERROR(st.Reset());
    }
    DUET_RETURN_IF_ERROR(tx.Commit());
  }
  DUET_ASSIGN_OR_RETURN(sql::Database db, sql::Database::Open((out / "actors.db").string()));
  // InterAct's sessions name a male and a female actor; Duet knows only who stood as A and B.
  DUET_RETURN_IF_ERROR(db.Exec(
      "CREATE TABLE actors (actor_id TEXT PRIMARY KEY, gender TEXT);"
      "CREATE TABLE sessions (date TEXT NOT NULL, actor_a_id TEXT NOT NULL, actor_b_id TEXT NOT NULL, "
      "PRIMARY KEY (date, actor_a_id, actor_b_id));"));
  DUET_ASSIGN_OR_RETURN(sql::Transaction tx, sql::Transaction::Begin(db));
  DUET_ASSIGN_OR_RETURN(sql::Statement a, db.Prepare("INSERT INTO actors (actor_id, gender) VALUES (?, NULL)"));
  for (const std::string& id : actors) {
    DUET_RETURN_IF_ERROR(a.Bind(1, id).Run());
    DUET_RETURN_IF_ERROR(a.Reset());
  }
  DUET_ASSIGN_OR_RETURN(sql::Statement se, db.Prepare("INSERT INTO sessions VALUES (?, ?, ?)"));
  for (const auto& [date, x, y] : sessions) {
    DUET_RETURN_IF_ERROR(se.Bind(1, absl::StrReplaceAll(date, {{"-", ""}})).Bind(2, x).Bind(3, y).Run());
    DUET_RETURN_IF_ERROR(se.Reset());
  }
  return tx.Commit();
}

}  // namespace

absl::Status ParseSplit(const std::string& text, double out[3]) {
  std::vector<std::string> parts = absl::StrSplit(text, '/');
  if (parts.size() != 3) return absl::InvalidArgumentError(absl::StrCat("--split '", text, "': give train/val/test, e.g. 0.8/0.1/0.1"));
  double sum = 0;
  for (size_t i = 0; i < 3; ++i) {
    if (!absl::SimpleAtod(parts[i], &out[i]) || !(out[i] >= 0 && out[i] <= 1)) {
      return absl::InvalidArgumentError(absl::StrCat("--split '", text, "': '", parts[i], "' is no fraction 0-1"));
    }
    sum += out[i];
  }
  if (std::fabs(sum - 1) > 1e-6) return absl::InvalidArgumentError(absl::StrCat("--split '", text, "' sums to ", sum, ", not 1"));
  return absl::OkStatus();
}

void AssignSplits(std::vector<DatasetTake>* takes, const double split[3], uint64_t seed) {
  std::map<std::string, double> minutes;  // group -> minutes (a sorted map: a fixed start order)
  double total = 0;
  for (const DatasetTake& t : *takes) {
    minutes[t.group] += t.minutes;
    total += t.minutes;
  }
  std::vector<std::string> order;
  for (const auto& [g, m] : minutes) order.push_back(g);
  SplitMix rng(seed);
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng.Below(i)]);
  // Each group into the first split still short of its share; the last takes whatever is left.
  double have[3] = {0, 0, 0};
  std::map<std::string, int> of;
  for (const std::string& g : order) {
    int k = 0;
    while (k < 2 && have[k] >= split[k] * total - 1e-9) ++k;
    of[g] = k;
    have[k] += minutes[g];
  }
  for (DatasetTake& t : *takes) t.split = kSplitNames[of[t.group]];
}

absl::StatusOr<DatasetReport> BuildDataset(const DatasetOptions& o) {
  std::error_code ec;
  if (fs::exists(o.out, ec) && !fs::is_empty(o.out, ec)) {
    return absl::FailedPreconditionError(absl::StrCat(o.out, " is not empty: a release goes to a new folder"));
  }
  std::vector<TakeFolderProblem> problems;
  DatasetReport report;
  std::vector<Source> sources;
  for (TakeFolder& f : ScanTakeFolders(o.root, &problems)) {
    const TakeManifest& m = f.manifest;
    if (m.state != "complete" && m.state != "recovered") continue;
    if (o.select != "any" && m.select != o.select) continue;
    Source s;
    s.take.id = m.id;
    s.dir = FilesOf(f.dir);
    if (s.dir.empty()) {
      report.skipped.push_back(absl::StrCat(m.id, ": its local copy was freed and no offload copy is there"));
      continue;
    }
    auto here = ReadManifest(s.dir);
    if (!here.ok()) {
      report.skipped.push_back(absl::StrCat(m.id, ": ", here.status().message()));
      continue;
    }
    s.m = m;  // the take.json under the root: marks since a copy was made are in it
    s.m.exports = here->exports;
    s.m.schema_version = here->schema_version;
    std::string missing;
    for (const std::string& a : m.actors) {
      if (!FindExport(m, "audio", a) || !FindExport(m, "bvh", a)) missing = a;
    }
    if (m.actors.empty() || !missing.empty()) {
      report.skipped.push_back(absl::StrCat(m.id, ": no export/ audio and BVH of ", missing.empty() ? "any actor" : missing));
      continue;
    }
    s.date = m.id.substr(0, m.id.find('/'));
    std::vector<std::string> named;
    if (auto it = m.scenario.find("actors"); it != m.scenario.end()) named = absl::StrSplit(it->second, ';', absl::SkipEmpty());
    for (size_t i = 0; i < m.actors.size(); ++i) s.actor_ids.push_back(Field(i < named.size() && named.size() == m.actors.size() ? named[i] : m.actors[i]));
    const std::string scen = m.shot.empty() ? m.slate : m.shot;
    s.take.group = m.shot.empty() ? "slate " + m.slate : "shot " + m.shot;
    s.take.stem = absl::StrCat(absl::StrReplaceAll(s.date, {{"-", ""}}), "_", Field(scen));
    const double rate = static_cast<double>(m.house_rate_num) / static_cast<double>(m.house_rate_den);
    s.take.minutes = m.stop_frame > m.start_frame ? static_cast<double>(m.stop_frame - m.start_frame) / rate / 60 : 0;
    sources.push_back(std::move(s));
  }
  if (sources.empty()) {
    return absl::FailedPreconditionError(absl::StrCat("no take under ", o.root, " is complete and selected '", o.select, "'",
                                                      report.skipped.empty() ? "" : " (skipped: ", absl::StrJoin(report.skipped, "; "),
                                                      report.skipped.empty() ? "" : ")"));
  }
  std::sort(sources.begin(), sources.end(), [](const Source& a, const Source& b) { return a.take.id < b.take.id; });
  // A stem shared by several takes (one shot twice in a day): each gets its take number.
  std::map<std::string, int> uses;
  for (const Source& s : sources) ++uses[s.take.stem];
  for (Source& s : sources) {
    if (uses[s.take.stem] > 1) absl::StrAppend(&s.take.stem, absl::StrFormat("-%03d", s.m.take_number));
  }
  std::vector<DatasetTake> takes;
  for (const Source& s : sources) takes.push_back(s.take);
  AssignSplits(&takes, o.split, o.seed);
  for (size_t i = 0; i < sources.size(); ++i) sources[i].take.split = takes[i].split;

  // Written beside, then renamed: a failure leaves no half release.
  const fs::path out = fs::absolute(o.out).lexically_normal();
  const fs::path partial = out.string() + ".partial";
  fs::remove_all(partial, ec);
  fs::create_directories(partial, ec);
  if (ec) return absl::InternalError(absl::StrCat(partial.string(), ": ", ec.message()));
  struct Cleanup {
    fs::path p;
    bool keep = false;
    ~Cleanup() {
      std::error_code e;
      if (!keep) fs::remove_all(p, e);
    }
  } cleanup{partial};

  ordered_json per_take = ordered_json::array();
  std::map<std::string, std::pair<int64_t, double>> by_relationship, by_emotion, by_actor, by_split;
  std::map<std::string, std::set<std::string>> groups_of_split;
  std::set<std::string> house_rates, sample_rates, software;
  std::map<std::string, std::vector<std::string>> split_lines;
  double total_minutes = 0;
  for (const Source& s : sources) {
    const TakeManifest& m = s.m;
    ordered_json files = ordered_json::array();
    for (size_t i = 0; i < m.actors.size(); ++i) {
      const std::string& a = m.actors[i];
      const std::string stem = absl::StrCat(s.take.stem.substr(0, 8), "_", s.actor_ids[i], s.take.stem.substr(8));
      const struct {
        const char* kind;
        const char* folder;
        const char* ext;
      } kinds[] = {{"audio", "wav", ".wav"}, {"bvh", "bvhs", ".bvh"}, {"face", "face_arkit", ".csv"}, {"text", "text", ".csv"}};
      for (const auto& k : kinds) {
        const ExportRecord* e = FindExport(m, k.kind, a);
        if (e == nullptr) continue;
        const std::string rel = absl::StrCat(k.folder, "/", stem, k.ext);
        DUET_RETURN_IF_ERROR(CopyChecked(s, *e, partial / rel));
        files.push_back(rel);
        if (std::string(k.kind) == "audio") sample_rates.insert(absl::StrCat(e->sample_rate));
      }
      by_actor[s.actor_ids[i]].first++;
      by_actor[s.actor_ids[i]].second += s.take.minutes;
    }
    if (const ExportRecord* e = FindExport(m, "actions", "")) {
      const std::string rel = absl::StrCat("actions/", s.take.stem, ".csv");
      DUET_RETURN_IF_ERROR(CopyChecked(s, *e, partial / rel));
      files.push_back(rel);
    }
    const std::string rel_name = m.scenario.count("relationship") ? m.scenario.at("relationship") : "(none)";
    const std::string emo_name = m.scenario.count("emotion") ? m.scenario.at("emotion") : "(none)";
    for (const auto& [table, key] : {std::pair{&by_relationship, &rel_name}, std::pair{&by_emotion, &emo_name},
                                     std::pair{&by_split, &s.take.split}}) {
      (*table)[*key].first++;
      (*table)[*key].second += s.take.minutes;
    }
    groups_of_split[s.take.split].insert(s.take.group);
    house_rates.insert(m.house_rate);
    software.insert(m.software);
    total_minutes += s.take.minutes;
    split_lines[s.take.split].push_back(s.take.stem);
    DUET_ASSIGN_OR_RETURN(std::string manifest_text, ReadFileToString((fs::path(o.root) / m.id / "take.json").string()));
    ordered_json t = {{"take", m.id},          {"stem", s.take.stem},     {"split", s.take.split},
                      {"shot", m.shot},        {"slate", m.slate},        {"take_number", m.take_number},
                      {"actors", s.actor_ids}, {"relationship", rel_name}, {"emotion", emo_name},
                      {"minutes", std::round(s.take.minutes * 1e4) / 1e4}, {"start_timecode", m.start_timecode},
                      {"files", files}};
    Sha256 sha;
    sha.Update(manifest_text.data(), manifest_text.size());
    t["take_json_sha256"] = sha.FinishHex();
    per_take.push_back(std::move(t));
    report.takes.push_back(s.take);
  }
  DUET_RETURN_IF_ERROR(WriteDatabases(sources, partial));
  fs::create_directories(partial / "splits", ec);
  for (const char* name : kSplitNames) {
    std::string text;
    for (const std::string& stem : split_lines[name]) absl::StrAppend(&text, stem, "\n");
    DUET_RETURN_IF_ERROR(WriteFileAtomically((partial / "splits" / (std::string(name) + ".txt")).string(), text));
  }

  // The datasheet: what is in the release, counted from the takes that went in.
  auto table = [](const std::map<std::string, std::pair<int64_t, double>>& t) {
    ordered_json j = ordered_json::object();
    for (const auto& [k, v] : t) j[k] = {{"takes", v.first}, {"minutes", std::round(v.second * 100) / 100}};
    return j;
  };
  ordered_json splits = ordered_json::object();
  for (size_t k = 0; k < 3; ++k) {
    const std::string name = kSplitNames[k];
    const auto it = by_split.find(name);
    splits[name] = {{"fraction_asked", o.split[k]},
                    {"takes", it == by_split.end() ? 0 : it->second.first},
                    {"groups", groups_of_split[name].size()},
                    {"minutes", it == by_split.end() ? 0.0 : std::round(it->second.second * 100) / 100}};
  }
  report.hours = total_minutes / 60;
  ordered_json sheet = {
      {"name", "duet release of " + fs::path(o.root).lexically_normal().filename().string()},
      {"built_by", TakeManifest{}.software},
      {"recorded_by", software},
      {"selection", o.select == "any" ? "every complete take" : "takes marked " + o.select},
      {"seed", o.seed},
      {"split_rule", "by shot (a take without a shot: by slate); a shot's takes never straddle splits"},
      {"takes", sources.size()},
      {"hours", std::round(report.hours * 1e4) / 1e4},
      {"splits", splits},
      {"per_relationship", table(by_relationship)},
      {"per_emotion", table(by_emotion)},
      {"actors", table(by_actor)},
      {"rates", {{"house_fps", house_rates}, {"audio_hz", sample_rates}, {"bvh_fps", house_rates}, {"face_fps", house_rates}}},
      {"skipped", report.skipped},
      {"takes_in_release", per_take}};
  DUET_RETURN_IF_ERROR(WriteFileAtomically((partial / "datasheet.json").string(), sheet.dump(2) + "\n"));

  std::string md = absl::StrCat("# Datasheet: ", sheet["name"].get<std::string>(), "\n\n",
                                "Built by ", TakeManifest{}.software, " (`./duet dataset build`) from the take root `",
                                fs::path(o.root).lexically_normal().string(), "`: ", sheet["selection"].get<std::string>(),
                                ", split ", absl::StrFormat("%g/%g/%g", o.split[0], o.split[1], o.split[2]),
                                " of the minutes with seed ", o.seed, ", ", sheet["split_rule"].get<std::string>(), ".\n\n",
                                absl::StrFormat("%zu takes, %.2f hours (%.1f minutes).\n\n", sources.size(), report.hours, total_minutes),
                                "Recorded by ", absl::StrJoin(software, ", "), ". Rates: house (BVH, face) ",
                                absl::StrJoin(house_rates, ", "), " fps, audio ", absl::StrJoin(sample_rates, ", "), " Hz.\n\n",
                                "| split | takes | shots | minutes |\n|---|---|---|---|\n");
  for (const char* name : kSplitNames) {
    absl::StrAppend(&md, "| ", name, " | ", splits[name]["takes"].dump(), " | ", splits[name]["groups"].dump(), " | ",
                    Minutes(splits[name]["minutes"].get<double>()), " |\n");
  }
  for (const auto& [title, t] : {std::pair{"relationship", &by_relationship}, std::pair{"emotion", &by_emotion},
                                 std::pair{"actor", &by_actor}}) {
    absl::StrAppend(&md, "\n| ", title, " | takes | minutes |\n|---|---|---|\n");
    for (const auto& [k, v] : *t) absl::StrAppend(&md, "| ", k, " | ", v.first, " | ", Minutes(v.second), " |\n");
  }
  absl::StrAppend(&md, "\nLayout: `wav/`, `bvhs/`, `face_arkit/` (Live Link Face CSV, not InterAct's (N, 51) arrays), "
                       "`text/` when the takes had text features, `actions/` (SIT / WALK / STAND per frame), "
                       "`scenarios.db`, `actors.db` (sessions name actors A and B, not InterAct's male and female), "
                       "`splits/`. Names are `<YYYYMMDD>_<actor>_<scenario>` as InterAct's; a shot taken twice "
                       "in a day adds `-<take number>`. `datasheet.json` lists every take with its files and "
                       "its take.json's SHA-256.\n");
  if (!report.skipped.empty()) {
    absl::StrAppend(&md, "\nSelected but left out:\n\n");
    for (const std::string& s : report.skipped) absl::StrAppend(&md, "- ", s, "\n");
  }
  DUET_RETURN_IF_ERROR(WriteFileAtomically((partial / "datasheet.md").string(), md));

  fs::remove(out, ec);  // an empty folder given as the destination
  fs::rename(partial, out, ec);
  if (ec) return absl::InternalError(absl::StrCat(partial.string(), " -> ", out.string(), ": ", ec.message()));
  cleanup.keep = true;
  return report;
}

}  // namespace duet
