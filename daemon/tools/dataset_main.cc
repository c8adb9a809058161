// duet_dataset: `./duet dataset build`, a release of a take root's chosen takes in the InterAct
// layout with splits by shot and a datasheet (daemon/dataset/dataset.h).

#include <cstdio>
#include <string>

#include "CLI/CLI.hpp"
#include "daemon/dataset/dataset.h"
#include "nlohmann/json.hpp"

int main(int argc, char** argv) {
  CLI::App app{"duet_dataset: a dataset release of a take root (the InterAct layout, splits by shot, a datasheet)"};
  app.require_subcommand(1);
  auto* build = app.add_subcommand("build", "write the release of the chosen takes to a new folder");
  duet::DatasetOptions o;
  std::string split = "0.8/0.1/0.1";
  bool json_out = false;
  build->add_option("--root", o.root, "the take root")->required()->check(CLI::ExistingDirectory);
  build->add_option("--out", o.out, "the release folder (new, or empty)")->required();
  build->add_option("--select", o.select, "the takes marked so (good, hold, ng), or any: every complete take")
      ->check(CLI::IsMember({"good", "hold", "ng", "any"}));
  build->add_option("--split", split, "train/val/test fractions of the minutes");
  build->add_option("--seed", o.seed, "the split's seed: the same seed, the same release");
  build->add_flag("--json", json_out, "print the release's takes and splits as JSON");
  CLI11_PARSE(app, argc, argv);
  if (absl::Status s = duet::ParseSplit(split, o.split); !s.ok()) {
    std::fprintf(stderr, "duet dataset: %s\n", std::string(s.message()).c_str());
    return 2;
  }
  auto r = duet::BuildDataset(o);
  if (!r.ok()) {
    std::fprintf(stderr, "duet dataset: %s\n", std::string(r.status().message()).c_str());
    return 1;
  }
  if (json_out) {
    nlohmann::json takes = nlohmann::json::array();
    for (const auto& t : r->takes) takes.push_back({{"take", t.id}, {"stem", t.stem}, {"split", t.split}, {"group", t.group}});
    std::printf("%s\n", nlohmann::json{{"out", o.out}, {"hours", r->hours}, {"takes", takes}, {"skipped", r->skipped}}.dump(2).c_str());
  } else {
    std::printf("%zu takes, %.2f hours -> %s (datasheet.md)\n", r->takes.size(), r->hours, o.out.c_str());
    for (const std::string& s : r->skipped) std::printf("  left out: %s\n", s.c_str());
  }
  return 0;
}
