// The config schema (daemon/config_schema.h) against everything it speaks for: the parser's
// readers, each backend's key list, the committed example configs and the operator guide's key
// table. A key added to the parser or a backend without the schema, or a default changed in the
// code without the guide, fails here (finding 13 of the commands issue).

#include "daemon/config_schema.h"

#include <gtest/gtest.h>

#include <set>

#include "daemon/backends.h"
#include "daemon/config.h"
#include "sim/sim_backends.h"
#include "duet/base/file.h"

namespace duet {
namespace {

std::string Source(const std::string& path) {
  return ReadFileToString(std::string(DUET_SOURCE_DIR) + "/" + path).value_or("(missing " + path + ")");
}

TEST(ConfigSchemaTest, Finding13TheCommittedExamplesAreTheGeneratedOnes) {
  EXPECT_EQ(Source("deploy/duetd.example.json"), ConfigFileText(ExampleConfig()))
      << "regenerate: build/daemon/duetd --config-schema example > deploy/duetd.example.json";
  EXPECT_EQ(Source("deploy/duetd.hardware.example.json"), ConfigFileText(HardwareExampleConfig()))
      << "regenerate: build/daemon/duetd --config-schema hardware-example > deploy/duetd.hardware.example.json";
}

TEST(ConfigSchemaTest, Finding13TheGuidesTableIsTheGeneratedOne) {
  const std::string guide = Source("docs/operator-guide.md");
  const size_t begin = guide.find("<!-- config-table:");
  const size_t end = guide.find("<!-- end config-table -->");
  ASSERT_NE(begin, std::string::npos);
  ASSERT_NE(end, std::string::npos);
  const size_t table = guide.find('\n', begin) + 1;
  EXPECT_EQ(guide.substr(table, end - table), ConfigTableMarkdown())
      << "regenerate the table between the markers with build/daemon/duetd --config-schema markdown";
}

TEST(ConfigSchemaTest, BothExamplesParseAndTheSimulatedOneIsTheDefaults) {
  auto sim = ParseStudioConfig(ConfigFileText(ExampleConfig()));
  ASSERT_TRUE(sim.ok()) << sim.status();
  auto hw = ParseStudioConfig(ConfigFileText(HardwareExampleConfig()));
  ASSERT_TRUE(hw.ok()) << hw.status();
  EXPECT_EQ(hw->house.backend, "ltc");
  EXPECT_EQ(hw->mocap.backend, "vicon");
  EXPECT_EQ(hw->ltc_out.backend, "alsa");
  EXPECT_EQ(hw->actors[1].phone.backend, "livelink");
  // Every value the example spells out is the parser's default: parsing it changes nothing.
  const StudioConfig d = DefaultStudioConfig();
  const StudioOptions& a = sim->options;
  const StudioOptions& b = d.options;
  EXPECT_EQ(a.preroll_s, b.preroll_s);
  EXPECT_EQ(a.fit_window_s, b.fit_window_s);
  EXPECT_EQ(a.device_timeout_s, b.device_timeout_s);
  EXPECT_EQ(a.default_lead_ms, b.default_lead_ms);
  EXPECT_EQ(a.max_take_s, b.max_take_s);
  EXPECT_EQ(a.reserve_bytes, b.reserve_bytes);
  EXPECT_EQ(a.device_log.preroll_s, std::max(b.preroll_s, b.fit_window_s));
  EXPECT_EQ(sim->house_rate, d.house_rate);
  const sim::SimSettings& ss = sim::SettingsIn(sim->families);
  const sim::SimSettings& ds = sim::SettingsIn(d.families);
  EXPECT_EQ(ss.world.house.drift_ppm, ds.world.house.drift_ppm);
  EXPECT_EQ(ss.world.hostility.outlier_rate, ds.world.hostility.outlier_rate);
  EXPECT_EQ(ss.world.hostility.counter_jump_s, ds.world.hostility.counter_jump_s);
  ASSERT_EQ(sim->actors.size(), d.actors.size());
  ASSERT_EQ(ss.actors.size(), ds.actors.size());
  for (size_t i = 0; i < d.actors.size(); ++i) {
    EXPECT_EQ(sim->actors[i].name, d.actors[i].name);
    EXPECT_EQ(sim->actors[i].color.rate.ToString(), d.actors[i].color.rate.ToString()) << i;
    EXPECT_EQ(ss.actors[i].audio_drift_ppm, ds.actors[i].audio_drift_ppm) << i;
    EXPECT_EQ(ss.actors[i].frame_latency_ms, ds.actors[i].frame_latency_ms) << i;
    EXPECT_EQ(ss.actors[i].voice_pitch_hz, ds.actors[i].voice_pitch_hz) << i;
  }
  EXPECT_EQ(sim->mocap_rate.ToString(), d.mocap_rate.ToString());
  EXPECT_EQ(ss.mocap.packet_jitter_ms, ds.mocap.packet_jitter_ms);
}

// The block a role's backend reads, and the keys the core reads there itself.
struct RoleBlock {
  BackendRole role;
  std::string block;
  std::set<std::string> generic;
};

TEST(ConfigSchemaTest, EachBackendsKeysAreTheSchemasForItsBlock) {
  const std::vector<RoleBlock> roles = {{BackendRole::kHouse, "house", {"backend", "rate"}},
                                        {BackendRole::kMics, "actors[].mics", {"backend", "rate"}},
                                        {BackendRole::kRig, "actors[].video", {"backend"}},
                                        {BackendRole::kMocap, "mocap", {"backend", "rate"}},
                                        {BackendRole::kLtcOut, "ltc_out", {"backend"}},
                                        {BackendRole::kPhone, "actors[].phone", {"backend"}}};
  const std::vector<ConfigKey> schema = ConfigSchema();
  const BackendRegistry& registry = StudioBackends();
  for (const RoleBlock& r : roles) {
    const std::vector<std::string> names = registry.Names(r.role);
    ASSERT_FALSE(names.empty()) << r.block;
    for (const std::string& name : names) {
      auto b = registry.Find(r.role, name);
      ASSERT_TRUE(b.ok());
      std::set<std::string> keys;
      for (const std::string& key : (*b)->keys) {
        if (!r.generic.count(key)) keys.insert(key);
      }
      std::set<std::string> documented;
      for (const ConfigKey& k : schema) {
        if (!k.path.starts_with(r.block + ".")) continue;
        const std::string key = k.path.substr(r.block.size() + 1);
        if (r.generic.count(key)) continue;
        if (k.backend == name || k.backend.empty()) documented.insert(key);
      }
      EXPECT_EQ(keys, documented) << r.block << " backend " << name;
    }
  }
}

TEST(ConfigSchemaTest, EveryKeyTheParserReadsIsInTheSchema) {
  std::set<std::string> read;
  RecordConfigKeysRead(&read);
  ASSERT_TRUE(ParseStudioConfig(ConfigFileText(ExampleConfig())).ok());
  ASSERT_TRUE(ParseStudioConfig(ConfigFileText(HardwareExampleConfig())).ok());
  RecordConfigKeysRead(nullptr);
  ASSERT_GT(read.size(), 30u);
  std::set<std::string> paths, blocks;
  for (const ConfigKey& k : ConfigSchema()) {
    EXPECT_TRUE(paths.insert(k.path).second) << k.path << " twice";
    for (size_t dot = k.path.find('.'); dot != std::string::npos; dot = k.path.find('.', dot + 1)) {
      std::string block = k.path.substr(0, dot);
      blocks.insert(block);
      if (block.ends_with("[]")) blocks.insert(block.substr(0, block.size() - 2));  // the list itself
    }
    EXPECT_FALSE(k.meaning.empty()) << k.path;
    EXPECT_FALSE(k.default_text.empty()) << k.path;
    if (k.example.is_null() && k.hardware.is_null()) {
      EXPECT_FALSE(k.not_in_examples.empty()) << k.path;
    }
  }
  for (const std::string& key : read) {
    EXPECT_TRUE(paths.count(key) || blocks.count(key)) << key << " is read by the parser but not in the schema";
  }
}

}  // namespace
}  // namespace duet
