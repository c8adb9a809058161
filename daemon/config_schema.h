#pragma once
// Every key of duetd's config file, once: its default (read off the code's own defaults), an
// example value, which backend reads it, and what it means. The key table of
// docs/operator-guide.md and the example configs in deploy/ are generated from it
// (`duetd --config-schema markdown|example|hardware-example`), and tests hold the parser, the
// backends' key lists, the committed files and the guide to it.

#include <string>
#include <vector>

#include "nlohmann/json.hpp"

namespace duet {

struct ConfigKey {
  // "preroll_s", "house.rate", "actors[].mics.pcm".
  std::string path;
  // The block's backend that reads the key ("" when every backend does, or the key is not in a
  // backend block).
  std::string backend;
  // In deploy/duetd.example.json (the simulated studio, runnable): the value there; null when
  // the key is not in it. For `actors[]` keys, one value per actor (an array of two).
  nlohmann::json example;
  // In deploy/duetd.hardware.example.json (a studio on hardware: parses, needs the devices).
  nlohmann::json hardware;
  std::string default_text;  // the guide's default column
  std::string meaning;
  // Why the key is in neither example (another backend of a block that has one, a file it reads).
  std::string not_in_examples;
};

std::vector<ConfigKey> ConfigSchema();
// The examples as generated from the schema.
nlohmann::ordered_json ExampleConfig();
nlohmann::ordered_json HardwareExampleConfig();
// The guide's key table (markdown, header included).
std::string ConfigTableMarkdown();
// A config file's text as deploy/ keeps it: two-space JSON and a final newline.
std::string ConfigFileText(const nlohmann::ordered_json& config);

}  // namespace duet
