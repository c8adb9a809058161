#pragma once
// duetctl's shoot commands: `shots import|list|show|next`, `take mark`, `take offload`,
// `coverage`, `session wrap|reopen`, and the filters of `takes`. Each returns the process exit code.

#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "duetctl_context.h"

namespace duet::ctl {

struct ShootCommands {
  CLI::App* shots_import = nullptr;
  CLI::App* shots_list = nullptr;
  CLI::App* shots_show = nullptr;
  CLI::App* shots_next = nullptr;
  CLI::App* mark = nullptr;
  CLI::App* coverage = nullptr;
  CLI::App* wrap = nullptr;
  CLI::App* reopen = nullptr;
  CLI::App* offload = nullptr;
  bool check = false;
  std::string date;
  std::string file, id, select, note;
  bool open_only = false, set_note = false, csv = false;
  // `takes` filters.
  std::vector<std::string> where;
  std::string state, take_select, shot, notes, from, to;
};

// Adds the commands to `app` (shots, coverage), `take` (mark) and `takes` (its filters).
void AddShootCommands(CLI::App& app, CLI::App* take, CLI::App* takes, ShootCommands* s);
// Runs the one parsed; -1 when none of them was.
int RunShootCommand(Context& c, const ShootCommands& s);
// A take's offload in a few words ("2/2 verified", "copying 41%", "failed"), and one line per
// target.
std::string OffloadSummary(const v1::Take& t);
void PrintOffload(const v1::Take& t);
// The filters of `takes` on a ListTakes request.
void ApplyTakeFilters(const ShootCommands& s, v1::ListTakesRequest* req);

}  // namespace duet::ctl
