#include "daemon/config.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "duet/base/file.h"
#include "duet/drivers/alsa_mics.h"
#include "sim/sim_backends.h"

namespace duet {
namespace {

TEST(ConfigTest, TheShippedExampleParses) {
  auto text = ReadFileToString(std::string(DUET_SOURCE_DIR) + "/deploy/duetd.example.json");
  ASSERT_TRUE(text.ok());
  auto c = ParseStudioConfig(*text);
  ASSERT_TRUE(c.ok()) << c.status();
  ASSERT_EQ(c->actors.size(), 2u);
  const sim::SimSettings& sim = sim::SettingsIn(c->families);
  ASSERT_EQ(sim.actors.size(), 2u);
  EXPECT_EQ(sim.actors[1].audio_drift_ppm, -70);
  EXPECT_EQ(sim.actors[0].frame_latency_ms, 3);
  EXPECT_EQ(sim.world.hostility.counter_jump_s, 6);
  EXPECT_EQ(c->mocap_rate, (Rational{120, 1}));
  EXPECT_EQ(c->house_rate, FrameRate::Parse("30").value());
}

TEST(ConfigTest, UnknownKeysAndBadValuesAreErrors) {
  EXPECT_EQ(ParseStudioConfig(R"({"rooot": "/x"})").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseStudioConfig(R"({"house": {"rate": "31"}})").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseStudioConfig(R"({"actors": [{"name": "A", "colour_rate": 60}]})").status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseStudioConfig("not json").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseStudioConfig(R"({"actors": [{"name": "../A"}]})").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParseStudioConfig(R"({"actors": [{"name": "A"}, {"name": "A"}]})").status().code(),
            absl::StatusCode::kInvalidArgument);
}

// Found by the config fuzzer: a zero denominator divided by zero (SIGFPE) instead of an error.
TEST(ConfigTest, ARateMustBePositiveWithAPositiveDenominator) {
  for (const char* bad : {R"({"mocap": {"rate": "60/0"}})", R"({"mocap": {"rate": "01/0"}})", R"({"mocap": {"rate": 0}})",
                          R"({"mocap": {"rate": "-120"}})", R"({"mocap": {"rate": "120x"}})", R"({"mocap": {"rate": "/"}})",
                          R"({"mocap": {"rate": "99999999999"}})"}) {
    auto c = ParseStudioConfig(bad);
    ASSERT_FALSE(c.ok()) << bad;
    EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_NE(std::string(c.status().message()).find("rate"), std::string::npos) << c.status();
  }
  EXPECT_TRUE(ParseStudioConfig(R"({"mocap": {"rate": "120/1"}})").ok());
}

// Every numeric key is range-checked, its error naming it (issue: a bad config must end duetd
// with one line, never a crash or a studio that misbehaves later).
TEST(ConfigTest, EveryNumberOutOfRangeIsAnErrorNamingItsKey) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {R"({"preroll_s": 0})", "preroll_s"},
      {R"({"device_timeout_s": -1})", "device_timeout_s"},
      {R"({"default_lead_ms": 0})", "default_lead_ms"},
      {R"({"reserve_bytes": -5})", "reserve_bytes"},
      {R"({"reserve_bytes": 1099511627776})", "reserve_bytes"},
      {R"({"fit_window_s": 1})", "fit_window_s"},
      {R"({"house": {"jitter_ms": -0.1}})", "house.jitter_ms"},
      {R"({"house": {"drift_ppm": 5000}})", "house.drift_ppm"},
      {R"({"sim": {"turn_seconds": 0}})", "sim.turn_seconds"},
      {R"({"sim": {"clap_period_frames": 0}})", "sim.clap_period_frames"},
      {R"({"sim": {"clap_period_frames": 10, "clap_phase_frames": 10}})", "sim.clap_phase_frames"},
      {R"({"sim": {"outlier_rate": 2}})", "sim.outlier_rate"},
      {R"({"actors": [{"name": "A", "audio_jitter_ms": -1}]})", "audio_jitter_ms"},
      {R"({"actors": [{"name": "A", "frame_latency_ms": 1000}]})", "frame_latency_ms"},
      {R"({"actors": [{"name": "A", "voice_pitch_hz": 0}]})", "voice_pitch_hz"},
      {R"({"actors": [{"name": "A", "color_width": 100000}]})", "color"},
      {R"({"actors": [{"name": "A", "audio_rate": 1}]})", "audio_rate"},
      {R"({"mocap": {"rate": 100000}})", "mocap"},
      {R"({"mocap": {"latency_ms": -3}})", "mocap.latency_ms"},
      {R"({"compression": {"zstd_level": 99}})", "zstd_level"},
      {R"({"device_log": {"preroll_s": -1}})", "device_log.preroll_s"},
      {R"({"device_log": {"max_preroll_mb": 0}})", "device_log.max_preroll_mb"},
      {R"({"fault_write_mb_s": -1})", "fault_write_mb_s"},
      {R"({"tls": {"cert": "/x.pem"}})", "tls.key"},
      {R"({"tls": {"client_ca": "/x.pem"}})", "tls.client_ca"},
      {R"({"tls": {"certificate": "/x.pem"}})", "tls.certificate"},
      {R"({"auth": {"tokens": ""}})", "auth.tokens"},
      {R"({"auth": {"token": "/x"}})", "auth.token"},
  };
  for (const auto& [json, key] : cases) {
    auto c = ParseStudioConfig(json);
    ASSERT_FALSE(c.ok()) << json;
    EXPECT_EQ(c.status().code(), absl::StatusCode::kInvalidArgument) << json;
    EXPECT_NE(std::string(c.status().message()).find(key), std::string::npos) << json << ": " << c.status();
  }
  auto tls = ParseStudioConfig(R"({"tls": {"cert": "/c.pem", "key": "/k.pem", "client_ca": "/ca.pem"}, "auth": {"tokens": "/t"}})");
  ASSERT_TRUE(tls.ok()) << tls.status();
  EXPECT_EQ(tls->access.tls_cert, "/c.pem");
  EXPECT_EQ(tls->access.tls_client_ca, "/ca.pem");
  EXPECT_EQ(tls->access.tokens, "/t");
}

// Found by the config fuzzer: a float too large for an integer key was converted with undefined
// behaviour; an integer key takes integers in its type's range only.
TEST(ConfigTest, AnIntegerKeyTakesOnlyIntegersThatFit) {
  for (const char* bad : {R"({"default_lead_ms": 4.7e83})", R"({"default_lead_ms": 1.5})", R"({"default_lead_ms": 99999999999})",
                          R"({"actors": [{"name": "A", "color_width": 1e300}]})",
                          R"({"house": {"backend": "ltc", "pcm": "hw:1", "sample_rate": 9.5e114}})"}) {
    auto c = ParseStudioConfig(bad);
    ASSERT_FALSE(c.ok()) << bad;
    EXPECT_NE(std::string(c.status().message()).find("must be an integer"), std::string::npos) << c.status();
  }
  EXPECT_TRUE(ParseStudioConfig(R"({"default_lead_ms": 700})").ok());
}

TEST(ConfigTest, TheSimulatedStudioIsHostileUnlessToldToBeCalm) {
  const StudioConfig hostile_config = ParseStudioConfig("{}").value();
  const StudioConfig calm_config = ParseStudioConfig(R"({"sim": {"calm": true}})").value();
  const sim::SimSettings& hostile = sim::SettingsIn(hostile_config.families);
  const sim::SimSettings& calm = sim::SettingsIn(calm_config.families);
  // Each lie, hostile then calm.
  EXPECT_TRUE(hostile.world.hostility.two_sided && !calm.world.hostility.two_sided);
  EXPECT_GT(hostile.world.hostility.outlier_rate, 0);
  EXPECT_EQ(calm.world.hostility.outlier_rate, 0);
  EXPECT_TRUE(hostile.world.hostility.counter_jump_s > 0 && calm.world.hostility.counter_jump_s == 0);
  EXPECT_TRUE(hostile.world.house.drift_ppm != 0 && calm.world.house.drift_ppm == 0);
  EXPECT_EQ(std::make_pair(hostile.actors[0].audio_drift_ppm, hostile.actors[1].audio_drift_ppm), std::make_pair(85.0, -70.0));
  EXPECT_EQ(std::make_pair(calm.actors[0].frame_latency_ms, calm.actors[1].audio_drift_ppm), std::make_pair(0.0, -30.0));
  // Keys still override the calm defaults, wherever they stand in the file.
  const StudioConfig mixed = ParseStudioConfig(
      R"({"house": {"drift_ppm": 12}, "actors": [{"name": "A", "frame_latency_ms": 1.5}], "sim": {"calm": true}})").value();
  EXPECT_EQ(sim::SettingsIn(mixed.families).world.house.drift_ppm, 12);
  EXPECT_EQ(sim::SettingsIn(mixed.families).actors[0].frame_latency_ms, 1.5);
  EXPECT_EQ(sim::SettingsIn(mixed.families).actors[0].frame_jitter_ms, 2.0);
  // Bad values name their key.
  auto bad = ParseStudioConfig(R"({"sim": {"outlier_rate": 2}})");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("sim.outlier_rate"), std::string::npos) << bad.status();
  bad = ParseStudioConfig(R"({"sim": {"calm": "yes"}})");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("sim.calm"), std::string::npos) << bad.status();
  bad = ParseStudioConfig(R"({"actors": [{"name": "A", "frame_latency_ms": -1}]})");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("frame_latency_ms"), std::string::npos) << bad.status();
}

TEST(ConfigTest, LtcOutIsAnAlsaPlaybackBlock) {
  const StudioConfig off = ParseStudioConfig("{}").value();
  EXPECT_TRUE(off.ltc_out.backend.empty());
  const StudioConfig on = ParseStudioConfig(R"({"ltc_out": {"pcm": "hw:CARD=UR22,DEV=0", "channel": 1}})").value();
  EXPECT_EQ(on.ltc_out.backend, "alsa");
  EXPECT_EQ(on.ltc_out.block.at("channel"), 1);
  for (const char* bad : {R"({"ltc_out": {"channel": 0}})", R"({"ltc_out": {"pcm": "x", "chanel": 0}})",
                          R"({"ltc_out": {"pcm": "x", "channel": 2, "channels": 2}})",
                          R"({"ltc_out": {"pcm": "x", "volume_dbfs": 6}})", R"({"ltc_out": "hw:0"})"}) {
    auto c = ParseStudioConfig(bad);
    ASSERT_FALSE(c.ok()) << bad;
    EXPECT_NE(c.status().message().find("ltc_out"), std::string::npos) << c.status();
  }
}

TEST(ConfigTest, AnActorsSkeletonComesFromABvhFile) {
  const std::string bvh = std::string(DUET_SOURCE_DIR) + "/../shared/data/mocap/bandai1_walk_normal_001.bvh";
  if (!std::filesystem::exists(bvh)) GTEST_SKIP() << bvh << " is not beside the clone";
  auto c = ParseStudioConfig(R"({"actors": [{"name": "A", "skeleton_bvh": ")" + bvh + R"("}, {"name": "B"}]})");
  ASSERT_TRUE(c.ok()) << c.status();
  ASSERT_EQ(c->options.skeletons.count("A"), 1u);
  EXPECT_EQ(c->options.skeletons.count("B"), 0u);
  EXPECT_GT(c->options.skeletons.at("A").joints.size(), 10u);
  auto missing = ParseStudioConfig(R"({"actors": [{"name": "A", "skeleton_bvh": "/nonexistent.bvh"}]})");
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(missing.status().message().find("skeleton_bvh"), std::string::npos);
}

TEST(ConfigTest, DeviceRatesMustDivideOrMultiplyTheHouseRate) {
  // 120 Hz mocap on a 29.97 house clock breaks the Vicon/QTM rule; 119.88 would not. Every
  // mismatched stream is named in the one error.
  auto bad = ParseStudioConfig(R"({"house": {"rate": "29.97ndf"}, "actors": [{"name": "A", "color_rate": 60}],
      "mocap": {"rate": 120}})");
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(bad.status().message().find("house rate"), std::string::npos);
  EXPECT_NE(bad.status().message().find("A color 60"), std::string::npos) << bad.status();
  EXPECT_NE(bad.status().message().find("mocap 120"), std::string::npos) << bad.status();
  auto good = ParseStudioConfig(R"({"house": {"rate": "29.97ndf"},
      "actors": [{"name": "A", "color_rate": "60000/1001", "depth_rate": "30000/1001"}],
      "mocap": {"rate": "120000/1001"}})");
  // Audio is exempt from the rule (48 kHz is 1601.6 samples per 29.97 frame).
  EXPECT_TRUE(good.ok()) << good.status();
  auto fine = ParseStudioConfig(R"({"house": {"rate": "25"}, "actors": [{"name": "A", "color_rate": 50,
      "depth_rate": 25}], "mocap": {"rate": 100}})");
  EXPECT_TRUE(fine.ok()) << fine.status();
  EXPECT_FALSE(ParseStudioConfig(R"({"actors": [{"name": "A", "color_rate": 45}]})").ok());
}

// Finding 10 of the commands issue: a house rate alone sets every stream's default rate in its
// 1000/1001 family (color 2x, depth 1x, mocap 4x), and every rate key takes house.rate's spellings.
TEST(ConfigTest, Finding10StreamRatesDefaultFromTheHouseRateAndTakeItsSpellings) {
  for (const char* house : {R"("29.97df")", R"("29.97")", R"(25)", R"("59.94")", R"("24")"}) {
    auto c = ParseStudioConfig(absl::StrCat(R"({"house": {"rate": )", house, "}}"));
    ASSERT_TRUE(c.ok()) << house << ": " << c.status();
    const FrameRate& r = c->house_rate;
    for (const ActorConfig& a : c->actors) {
      EXPECT_EQ(a.color.rate.num * r.den(), 2 * r.num() * a.color.rate.den) << house;
      EXPECT_EQ(a.depth.rate.num * r.den(), r.num() * a.depth.rate.den) << house;
    }
    EXPECT_EQ(c->mocap_rate.num * r.den(), 4 * r.num() * c->mocap_rate.den) << house;
  }
  auto spelled = ParseStudioConfig(R"({"house": {"rate": "29.97df"},
      "actors": [{"name": "A", "color_rate": 59.94, "depth_rate": "29.97"}, {"name": "B", "color_rate": "60000/1001"}],
      "mocap": {"rate": "119.88"}})");
  ASSERT_TRUE(spelled.ok()) << spelled.status();
  EXPECT_EQ(spelled->actors[0].color.rate.num, 60000);
  EXPECT_EQ(spelled->actors[0].color.rate.den, 1001);
  EXPECT_EQ(spelled->actors[0].depth.rate.num, 30000);
  EXPECT_EQ(spelled->mocap_rate.num, 120000);
  EXPECT_EQ(spelled->mocap_rate.den, 1001);
  auto numeric = ParseStudioConfig(R"({"house": {"rate": 25}, "mocap": {"rate": 100.0}, "actors": [{"name": "A", "color_rate": "50"}]})");
  EXPECT_TRUE(numeric.ok()) << numeric.status();
  for (const char* bad : {R"("sixty")", R"(-60)", R"(0)", R"("60/0")", R"(59.9)"}) {
    auto c = ParseStudioConfig(absl::StrCat(R"({"actors": [{"name": "A", "color_rate": )", bad, "}]}"));
    EXPECT_FALSE(c.ok()) << bad;
  }
}

// Finding 15: a range error prints its bounds as numbers, not 1.71799e+10.
TEST(ConfigTest, Finding15RangeErrorsPrintWholeNumbers) {
  auto c = ParseStudioConfig(R"({"reserve_bytes": -5})");
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("0-17179869184 (got -5)"), std::string::npos) << c.status();
  auto t = ParseStudioConfig(R"({"max_take_s": 0})");
  ASSERT_FALSE(t.ok());
  EXPECT_NE(t.status().message().find("max_take_s must be 1-43200"), std::string::npos) << t.status();
  EXPECT_FALSE(ParseStudioConfig(R"({"max_take_s": 4})").ok());  // under the 3 s pre-roll + 2
  EXPECT_TRUE(ParseStudioConfig(R"({"max_take_s": 5})").ok());
}

TEST(ConfigTest, TheSeedStudioConfigNamesItsHardwareBackends) {
  auto text = ReadFileToString(std::string(DUET_SOURCE_DIR) + "/deploy/interact-studio.json");
  ASSERT_TRUE(text.ok());
  auto c = ParseStudioConfig(*text);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->house.backend, "ltc");
  EXPECT_EQ(c->house.block.at("pcm"), "hw:CARD=USB,DEV=0");
  ASSERT_EQ(c->actors.size(), 2u);
  EXPECT_EQ(c->actors[0].mics.backend, "alsa");
  EXPECT_EQ(c->actors[1].mics.block.at("pcm"), "hw:CARD=RigB,DEV=0");
  EXPECT_EQ(c->mocap.backend, "vicon");
  EXPECT_EQ(c->mocap.block.at("source"), "192.168.10.2");
  EXPECT_EQ(c->actors[1].video.backend, "v4l2");
  EXPECT_EQ(c->actors[0].video.block.at("device"), "RIG-A-SERIAL");
  EXPECT_EQ(c->actors[0].video_device, "RIG-A-SERIAL");
  EXPECT_EQ(c->actors[0].phone.backend, "livelink");
  EXPECT_EQ(c->actors[1].phone.block.at("osc"), "192.168.20.12:8000");
  EXPECT_EQ(c->vicon_triggers.send, std::vector<std::string>{"192.168.10.2:30"});
  EXPECT_EQ(c->vicon_triggers.listen, "0.0.0.0:30");
}

TEST(ConfigTest, BackendKeysAreCheckedByTheNamedBackend) {
  auto msg = [](const std::string& json) { return std::string(ParseStudioConfig(json).status().message()); };
  EXPECT_NE(msg(R"({"house": {"backend": "smpte"}})").find("house.backend"), std::string::npos);
  // A sim key on a hardware backend, and a hardware key on the sim.
  EXPECT_NE(msg(R"({"house": {"backend": "ltc", "pcm": "hw:1", "drift_ppm": 2}})").find("house.drift_ppm"), std::string::npos);
  EXPECT_NE(msg(R"({"house": {"pcm": "hw:1"}})").find("house.pcm"), std::string::npos);
  EXPECT_NE(msg(R"({"house": {"backend": "ltc"}})").find("house.pcm"), std::string::npos);
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "mics": {"backend": "alsa", "pcm": "hw:2", "format": "U8"}}]})")
                .find("actors[0].mics.format"), std::string::npos);
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "mics": {"backend": "sim", "pcm": "hw:2"}}]})")
                .find("actors[0].mics.pcm"), std::string::npos);
  // An LTC input beside the microphones: a channel of its own.
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "mics": {"backend": "alsa", "pcm": "hw:2", "channels": {"main": 0, "backup": 1, "ltc": 1}}}]})")
                .find("actors[0].mics.channels.ltc"), std::string::npos);
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "mics": {"backend": "alsa", "pcm": "hw:2", "channels": {"ltc": 64}}}]})")
                .find("actors[0].mics.channels.ltc"), std::string::npos);
  EXPECT_NE(msg(R"({"actors": [{"name": "A", "mics": {"backend": "alsa", "pcm": "hw:2", "channels": {"timecode": 2}}}]})")
                .find("actors[0].mics.channels.timecode"), std::string::npos);
  EXPECT_TRUE(ParseStudioConfig(R"({"actors": [{"name": "A", "mics": {"backend": "alsa", "pcm": "hw:2", "channels": {"main": 0, "backup": 1, "ltc": 2}}}]})").ok());
  // mics.rate defaults to, and sets, the actor's audio rate.
  auto c = ParseStudioConfig(R"({"actors": [{"name": "A", "audio_rate": 44100, "mics": {"backend": "alsa", "pcm": "hw:2"}}]})");
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->actors[0].mics.block.at("rate"), 44100);
}

// Item 3 of the one-path issue: each backend parses its block once, when the config is read, into
// its own type; the device is made from that, and a backend given another's config refuses.
TEST(ConfigTest, EachBackendsBlockIsParsedOnceIntoItsOwnType) {
  auto c = ParseStudioConfig(R"({"actors": [{"name": "A", "audio_rate": 44100,
      "mics": {"backend": "alsa", "pcm": "hw:2", "format": "S32_LE", "channels": {"main": 2, "backup": 0, "ltc": 3}}}]})");
  ASSERT_TRUE(c.ok()) << c.status();
  ASSERT_EQ(c->actors.size(), 1u);
  const auto* mics = dynamic_cast<const TypedConfig<AlsaMicsConfig>*>(c->actors[0].mics.config.get());
  ASSERT_NE(mics, nullptr);
  EXPECT_EQ(mics->value.pcm.pcm, "hw:2");
  EXPECT_EQ(mics->value.pcm.rate, 44100);
  EXPECT_EQ(mics->value.pcm.format, SampleFormat::kS32Le);
  EXPECT_EQ(mics->value.main_channel, 2);
  EXPECT_EQ(mics->value.backup_channel, 0);
  EXPECT_EQ(mics->value.ltc_channel, 3);
  EXPECT_EQ(mics->value.pcm.channels, 4);
  // The sim's settings are the sim family's, one copy per config: a copy can be scripted alone.
  StudioConfig copy = *c;
  sim::SettingsIn(copy.families).world.seed = 99;
  EXPECT_NE(sim::SettingsIn(c->families).world.seed, 99u);
  // A context holding another backend's config is refused, not misread.
  BackendContext wrong;
  wrong.config = c->actors[0].mics.config;
  wrong.where = "actors[0].mics";
  EXPECT_EQ(ConfigOf<PcmConfig>(wrong).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(ConfigOf<AlsaMicsConfig>(wrong).ok());
}

}  // namespace
}  // namespace duet

namespace duet {
namespace {

TEST(ConfigTest, ProbeShowsEachConfiguredRigByActor) {
  auto c = ParseStudioConfig(R"({"actors": [
      {"name": "A", "rig_usb": "8086:0b07:RS-A", "video": {"backend": "v4l2"}},
      {"name": "B", "video": {"backend": "v4l2", "device": "RS-B"}},
      {"name": "C"}]})");
  ASSERT_TRUE(c.ok()) << c.status();
  const std::vector<ProbeEntry> found = {
      {"usb", "8086:0b07", "path 1-2 serial RS-A", ""},
      {"v4l2", "/dev/video0", "Intel RealSense (USB 1-2 8086:0b07 serial RS-A) video Z16", ""},
      {"usb", "046d:0825", "path 3-1 serial RS-A", ""}};  // another maker's device with that serial
  const std::vector<ProbeEntry> rigs = ConfiguredRigs(*c, found);
  ASSERT_EQ(rigs.size(), 2u);  // C's rig is simulated
  EXPECT_EQ(rigs[0].kind, "rig");
  EXPECT_EQ(rigs[0].name, "A");
  EXPECT_EQ(rigs[0].description, "A's rig_usb 8086:0b07:RS-A: usb 8086:0b07, v4l2 /dev/video0");
  EXPECT_EQ(rigs[1].description, "B's video device RS-B: not found");
}

}  // namespace
}  // namespace duet
