// The config schema (daemon/config_schema.h) against everything it speaks for: the parser's
// readers, each backend's key list, the committed example configs and the operator guide's key
// table. A key added to the parser or a backend without the schema, or a default changed in the
// code without the guide, fails here (finding 13 of the commands issue).

#include "daemon/config_schema.h"

#include <gtest/gtest.h>

#include <set>

#include "daemon/backends.h"
#include "daemon/config.h"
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
  EXPECT_EQ(hw->house_backend, "ltc");
  EXPECT_EQ(hw->mocap_backend, "vicon");
  EXPECT_EQ(hw->ltc_out_backend, "alsa");
  EXPECT_EQ(hw->phone_backends[1], "livelink");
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
  EXPECT_EQ(sim->world.house.rate, d.world.house.rate);
  EXPECT_EQ(sim->world.house.drift_ppm, d.world.house.drift_ppm);
  EXPECT_EQ(sim->world.hostility.outlier_rate, d.world.hostility.outlier_rate);
  EXPECT_EQ(sim->world.hostility.counter_jump_s, d.world.hostility.counter_jump_s);
  ASSERT_EQ(sim->rigs.size(), d.rigs.size());
  for (size_t i = 0; i < d.rigs.size(); ++i) {
    EXPECT_EQ(sim->rigs[i].actor, d.rigs[i].actor);
    EXPECT_EQ(sim->rigs[i].audio_drift_ppm, d.rigs[i].audio_drift_ppm) << i;
    EXPECT_EQ(sim->rigs[i].color_rate.ToString(), d.rigs[i].color_rate.ToString()) << i;
    EXPECT_EQ(sim->rigs[i].frame_latency_ms, d.rigs[i].frame_latency_ms) << i;
    EXPECT_EQ(sim->rigs[i].voice_pitch_hz, d.rigs[i].voice_pitch_hz) << i;
  }
  EXPECT_EQ(sim->mocap.rate.ToString(), d.mocap.rate.ToString());
  EXPECT_EQ(sim->mocap.packet_jitter_ms, d.mocap.packet_jitter_ms);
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
