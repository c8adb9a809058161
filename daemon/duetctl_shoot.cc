#include "duetctl_shoot.h"

#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>

namespace duet::ctl {
namespace {

void PrintShot(const v1::Shot& s) {
  std::printf("%-12s %-18s %-12s captured %-3lld good %-3lld%s\n", s.id().c_str(), s.relationship().c_str(),
              s.emotion().c_str(), static_cast<long long>(s.captured()), static_cast<long long>(s.good()),
              s.open() ? "" : "  done");
}

// A CSV field, quoted when it needs to be.
std::string CsvField(const std::string& v) {
  if (v.find_first_of(",\"\n") == std::string::npos) return v;
  std::string out = "\"";
  for (char ch : v) {
    if (ch == '"') out += '"';
    out += ch;
  }
  return out + "\"";
}

int ImportShots(Context& c, const std::string& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "duetctl: cannot read %s\n", file.c_str());
    return 2;
  }
  std::ostringstream text;
  text << in.rdbuf();
  v1::ImportShotsRequest req;
  req.set_text(text.str());
  const size_t slash = file.find_last_of('/');
  req.set_name(slash == std::string::npos ? file : file.substr(slash + 1));
  v1::ImportShotsResponse r;
  auto ctx = Call(60);
  if (auto s = c.stub->ImportShots(ctx.get(), req, &r); !s.ok()) return Fail(s, c);
  if (c.json) PrintJson(r);
  else std::printf("imported %u shots; the list has %u\n", r.imported(), r.total());
  return 0;
}

int ShowShot(Context& c, const std::string& id, bool next) {
  v1::GetShotRequest req;
  req.set_id(id);
  req.set_next(next);
  v1::ShotDetail r;
  auto ctx = Call();
  if (auto s = c.stub->GetShot(ctx.get(), req, &r); !s.ok()) return Fail(s, c);
  if (c.json) {
    PrintJson(r);
    return 0;
  }
  const v1::Shot& s = r.shot();
  PrintShot(s);
  std::printf("  character setup  %s\n  scenario         %s\n", s.character_setup().c_str(), s.scenario().c_str());
  if (s.actors_size() > 0) {
    std::string actors;
    for (const std::string& a : s.actors()) actors += (actors.empty() ? "" : ", ") + a;
    std::printf("  actors           %s\n", actors.c_str());
  }
  if (s.planned_s() > 0) std::printf("  planned          %.0f s\n", s.planned_s());
  for (const auto& [k, v] : std::map<std::string, std::string>(s.extra().begin(), s.extra().end())) {
    std::printf("  %-16s %s\n", k.c_str(), v.c_str());
  }
  for (const v1::Take& t : r.takes()) {
    std::printf("  take %s  %s%s%s\n", t.id().c_str(), v1::TakeState_Name(t.state()).c_str(),
                t.select().empty() ? "" : "  ", t.select().c_str());
  }
  return 0;
}

int Coverage(Context& c, bool csv) {
  v1::Coverage r;
  auto ctx = Call();
  if (auto s = c.stub->GetCoverage(ctx.get(), {}, &r); !s.ok()) return Fail(s, c);
  if (c.json) {
    PrintJson(r);
    return 0;
  }
  if (csv) {
    std::printf("relationship,emotion,shots,captured,good\n");
    for (const v1::CoverageCell& cell : r.cells()) {
      std::printf("%s,%s,%lld,%lld,%lld\n", CsvField(cell.relationship()).c_str(), CsvField(cell.emotion()).c_str(),
                  static_cast<long long>(cell.shots()), static_cast<long long>(cell.captured()),
                  static_cast<long long>(cell.good()));
    }
    return 0;
  }
  // The matrix: a row per relationship, a column per emotion, "good/captured" in each cell of
  // the list ("." for a pair the list does not have).
  std::map<std::pair<std::string, std::string>, const v1::CoverageCell*> at;
  for (const v1::CoverageCell& cell : r.cells()) at[{cell.relationship(), cell.emotion()}] = &cell;
  std::printf("%-18s", "");
  for (const std::string& e : r.emotions()) std::printf(" %8.8s", e.c_str());
  std::printf("\n");
  for (const std::string& rel : r.relationships()) {
    std::printf("%-18.18s", rel.c_str());
    for (const std::string& e : r.emotions()) {
      auto it = at.find({rel, e});
      if (it == at.end()) {
        std::printf(" %8s", ".");
      } else {
        const std::string v = std::to_string(it->second->good()) + "/" + std::to_string(it->second->captured());
        std::printf(" %8s", v.c_str());
      }
    }
    std::printf("\n");
  }
  std::printf("cells: good/captured takes. %lld shots, %lld captured, %lld with a good take\n",
              static_cast<long long>(r.shots()), static_cast<long long>(r.shots_captured()),
              static_cast<long long>(r.shots_good()));
  if (r.not_captured_size() > 0) {
    std::string ids;
    for (const std::string& id : r.not_captured()) ids += (ids.empty() ? "" : " ") + id;
    std::printf("not captured yet: %s\n", ids.c_str());
  }
  return 0;
}

}  // namespace

void AddShootCommands(CLI::App& app, CLI::App* take, CLI::App* takes, ShootCommands* s) {
  auto* shots = app.add_subcommand("shots", "the shot list: import, list, show, next");
  shots->require_subcommand(1);
  s->shots_import = shots->add_subcommand("import", "import a shot list (CSV with a header, or JSON): all of it or nothing");
  s->shots_import->add_option("file", s->file, "the file")->required();
  s->shots_list = shots->add_subcommand("list", "every shot with its takes captured and marked good");
  s->shots_list->add_flag("--open", s->open_only, "only shots with no take marked good");
  s->shots_show = shots->add_subcommand("show", "a shot and its takes");
  s->shots_show->add_option("id", s->id, "shot id")->required();
  s->shots_next = shots->add_subcommand("next", "the next shot to shoot (none captured yet, else none good)");
  s->mark = take->add_subcommand("mark", "mark a take that has ended good, ng or hold");
  s->mark->add_option("id", s->id, "take id (YYYY-MM-DD/slate_NNN)")->required();
  s->mark->add_option("select", s->select, "good, ng or hold")->required()->check(CLI::IsMember({"good", "ng", "hold"}));
  s->mark->add_option("--note", s->note, "replaces the take's notes");
  s->offload = take->add_subcommand("offload", "copy a finished take to the offload targets now (it shows each target's state)");
  s->offload->add_option("id", s->id, "take id (YYYY-MM-DD/slate_NNN)")->required();
  s->offload->add_flag("--check", s->check, "read every file already on a target again, whole, against its record");
  s->coverage = app.add_subcommand("coverage", "relationship x emotion: takes captured and good per cell, shots not captured");
  s->coverage->add_flag("--csv", s->csv, "one line per cell, as CSV");
  auto* session = app.add_subcommand("session", "a shoot day: wrap it (no more arms, overwrites or marks), reopen it");
  session->require_subcommand(1);
  s->wrap = session->add_subcommand("wrap", "lock the day and write its session.json (every take, its select, its take.json's SHA-256)");
  s->wrap->add_option("date", s->date, "YYYY-MM-DD (default: today)");
  s->reopen = session->add_subcommand("reopen", "lift a day's wrap (admin role)");
  s->reopen->add_option("date", s->date, "YYYY-MM-DD")->required();
  takes->add_option("--where", s->where, "scenario key=value (emotion=anger); every one must hold");
  takes->add_option("--state", s->state, "complete, aborted, failed, recovered, ...");
  takes->add_option("--select", s->take_select, "good, ng or hold")->check(CLI::IsMember({"good", "ng", "hold"}));
  takes->add_option("--shot", s->shot, "takes of this shot");
  takes->add_option("--notes", s->notes, "notes containing this text");
  takes->add_option("--from", s->from, "started at or after (ISO 8601 UTC, a prefix such as 2026-12-24T10)");
  takes->add_option("--to", s->to, "started before");
}

std::string OffloadSummary(const v1::Take& t) {
  int verified = 0;
  std::string worst;
  for (const v1::TakeOffload& o : t.offload()) {
    if (o.state() == "verified") {
      ++verified;
    } else if (o.state() == "failed") {
      worst = "failed";
    } else if (o.state() == "copying" && worst != "failed") {
      const int pct = o.bytes_total() > 0 ? static_cast<int>(100.0 * static_cast<double>(o.bytes_done()) / static_cast<double>(o.bytes_total())) : 0;
      worst = "copying " + std::to_string(pct) + "%";
    } else if (worst.empty()) {
      worst = o.state();
    }
  }
  const std::string count = std::to_string(verified) + "/" + std::to_string(t.offload_size()) + " verified";
  return worst.empty() ? count : count + ", " + worst;
}

void PrintOffload(const v1::Take& t) {
  for (const v1::TakeOffload& o : t.offload()) {
    std::string what = o.state();
    if (o.state() == "copying" && o.bytes_total() > 0) {
      what += " " + std::to_string(o.bytes_done() / 1'000'000) + " of " + std::to_string(o.bytes_total() / 1'000'000) + " MB";
    }
    std::printf("  offload %-28s %s%s%s\n", o.target().c_str(), what.c_str(), o.detail().empty() ? "" : ": ", o.detail().c_str());
  }
  if (t.released()) std::printf("  local copy freed by retention (released.json lists the copies)\n");
}

void ApplyTakeFilters(const ShootCommands& s, v1::ListTakesRequest* req) {
  for (const std::string& w : s.where) req->add_where(w);
  req->set_state(s.state);
  req->set_select(s.take_select);
  req->set_shot(s.shot);
  req->set_notes_contains(s.notes);
  req->set_from_utc(s.from);
  req->set_to_utc(s.to);
}

int RunShootCommand(Context& c, const ShootCommands& s) {
  if (s.shots_import->parsed()) return ImportShots(c, s.file);
  if (s.shots_list->parsed()) {
    v1::ListShotsRequest req;
    req.set_open_only(s.open_only);
    v1::ListShotsResponse r;
    auto ctx = Call();
    if (auto st = c.stub->ListShots(ctx.get(), req, &r); !st.ok()) return Fail(st, c);
    if (c.json) {
      PrintJson(r);
    } else {
      for (const v1::Shot& shot : r.shots()) PrintShot(shot);
    }
    return 0;
  }
  if (s.shots_show->parsed()) return ShowShot(c, s.id, false);
  if (s.shots_next->parsed()) return ShowShot(c, "", true);
  if (s.mark->parsed()) {
    v1::MarkTakeRequest req;
    req.set_id(s.id);
    req.set_select(s.select);
    if (s.mark->count("--note") > 0) {
      req.set_set_note(true);
      req.set_note(s.note);
    }
    v1::Take t;
    auto ctx = Call();
    if (auto st = c.stub->MarkTake(ctx.get(), req, &t); !st.ok()) return Fail(st, c);
    if (c.json) PrintJson(t);
    else std::printf("%s  %s\n", t.id().c_str(), t.select().c_str());
    return 0;
  }
  if (s.offload->parsed()) {
    v1::OffloadTakeRequest req;
    req.set_id(s.id);
    req.set_check(s.check);
    v1::Take t;
    auto ctx = Call();
    if (auto st = c.stub->OffloadTake(ctx.get(), req, &t); !st.ok()) return Fail(st, c);
    if (c.json) {
      PrintJson(t);
    } else {
      std::printf("%s  queued for %d target(s)\n", t.id().c_str(), t.offload_size());
      PrintOffload(t);
    }
    return 0;
  }
  if (s.wrap->parsed() || s.reopen->parsed()) {
    v1::Session r;
    auto ctx = Call(60);
    grpc::Status st;
    if (s.wrap->parsed()) {
      v1::WrapSessionRequest req;
      req.set_date(s.date);
      st = c.stub->WrapSession(ctx.get(), req, &r);
    } else {
      v1::ReopenSessionRequest req;
      req.set_date(s.date);
      st = c.stub->ReopenSession(ctx.get(), req, &r);
    }
    if (!st.ok()) return Fail(st, c);
    if (c.json) {
      PrintJson(r);
    } else {
      std::printf("session %s %s (%s)\n", r.date().c_str(), r.wrapped() ? "wrapped" : "reopened", r.path().c_str());
      for (const v1::SessionTake& t : r.takes()) {
        std::printf("  %-32s %-10s %-5s %s\n", t.id().c_str(), t.state().c_str(), t.select().c_str(), t.manifest_sha256().c_str());
      }
    }
    return 0;
  }
  if (s.coverage->parsed()) {
    if (c.json && s.csv) {
      std::fprintf(stderr, "duetctl: coverage: --json or --csv, not both\n");
      return 2;
    }
    return Coverage(c, s.csv);
  }
  return -1;
}

}  // namespace duet::ctl
