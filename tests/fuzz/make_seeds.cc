// duet_fuzz_seeds OUT_DIR: writes the seed corpus of every fuzz target (tests/fuzz/corpus/) from
// Duet's own encoders and writers, so each seed is a well-formed input of its parser. Run once
// when a format changes; the fuzzers grow the corpus from here.

#include <lo/lo.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/manifest.h"
#include "duet/base/file.h"
#include "duet/drivers/livelink.h"
#include "duet/drivers/mocap.h"
#include "duet/drivers/vicon_trigger.h"
#include "generator/data/dataset.h"
#include "duet/motion/bvh.h"
#include "duet/motion/studio_skeleton.h"
#include "tests/support/ltc_signal.h"
#include "tests/support/synthetic_take.h"

namespace fs = std::filesystem;
using namespace duet;  // a tool, not a library

namespace {

std::string out_root;

void Seed(const std::string& target, const std::string& name, const std::string& bytes) {
  const fs::path dir = fs::path(out_root) / target;
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

std::string Le16(uint32_t v) { return {static_cast<char>(v & 0xff), static_cast<char>((v >> 8) & 0xff)}; }
std::string Le24(uint32_t v) { return Le16(v) + static_cast<char>((v >> 16) & 0xff); }

std::string File(const std::string& path) { return ReadFileToString(path).value(); }

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: duet_fuzz_seeds OUT_DIR\n");
    return 2;
  }
  out_root = argv[1];
  const std::string scratch = (fs::temp_directory_path() / "duet-fuzz-seeds").string();
  fs::remove_all(scratch);
  fs::create_directories(scratch);

  // Vicon Object Stream: a small frame, and a full two-actor frame split over datagrams.
  std::vector<MocapObject> objects;
  for (int i = 0; i < 38; ++i) {
    MocapObject o;
    o.name = std::string(i < 19 ? "A_" : "B_") + motion::StudioSkeleton().joints[static_cast<size_t>(i % 19)].name;
    o.translation_mm[0] = 1000.0 - 50 * i;
    o.translation_mm[2] = 930;
    o.rotation_rad[2] = 0.01 * i;
    objects.push_back(o);
  }
  int n = 0;
  const std::vector<std::string> datagrams = EncodeViconObjectStream(123456, objects).value();
  for (const std::string& d : datagrams) Seed("vicon_stream", "frame_" + std::to_string(n++), d);
  Seed("vicon_stream", "small", EncodeViconObjectStream(7, {objects[0], objects[1]}).value().front());

  // Vicon capture triggers.
  ViconTrigger t;
  t.name = "scene_012";
  t.notes = "second try";
  t.database_path = "D:/Studio/Session";
  t.packet_id = 42;
  Seed("vicon_trigger", "start", FormatViconTrigger(t).value());
  t.type = ViconTrigger::Type::kStop;
  t.delay_ms = 100;
  Seed("vicon_trigger", "stop", FormatViconTrigger(t).value());

  // Live Link packets.
  LiveLinkPacket p;
  p.device_id = "5F1C2B7E-0000-4000-8000-000000000001";
  p.subject = "iPhoneA";
  p.frame = 2160000;
  p.values.assign(61, 0.25f);
  Seed("livelink_packet", "sixty_one", EncodeLiveLinkPacket(p));
  p.values.resize(52);
  Seed("livelink_packet", "fifty_two", EncodeLiveLinkPacket(p));

  // OSC replies, serialized by liblo.
  auto osc = [](const char* path, auto add) {
    lo_message m = lo_message_new();
    add(m);
    size_t len = 0;
    void* data = lo_message_serialise(m, path, nullptr, &len);
    std::string bytes(static_cast<const char*>(data), len);
    free(data);
    lo_message_free(m);
    return bytes;
  };
  Seed("osc_reply", "battery", osc("/Battery", [](lo_message m) { lo_message_add_float(m, 0.5f); }));
  Seed("osc_reply", "confirm", osc("/RecordStartConfirm", [](lo_message m) {
         lo_message_add_string(m, "10:00:00:00");
         lo_message_add_int32(m, 3);
       }));
  Seed("osc_reply", "stop", osc("/RecordStopConfirm", [](lo_message m) {
         lo_message_add_string(m, "10:00:05:00");
         lo_message_add_string(m, "/var/mobile/take.mov");
         lo_message_add_string(m, "/var/mobile/take.csv");
       }));

  // MTC: a flag byte, then pieces [length][bytes]: quarter frames of two frames, and a full frame.
  std::string mtc(1, '\0');
  for (int f = 0; f < 2; ++f) {
    const int fields[4] = {10 + f, 0, 0, 1};  // frames, seconds, minutes, hours
    for (int piece = 0; piece < 8; ++piece) {
      const int value = fields[piece / 2];
      int nibble = piece % 2 == 0 ? value & 0xF : (value >> 4) & 0xF;
      if (piece == 7) nibble = (nibble & 1) | (3 << 1);  // 30 fps
      mtc += '\x02';
      mtc += '\xF1';
      mtc += static_cast<char>((piece << 4) | nibble);
    }
  }
  mtc += std::string("\x0A\xF0\x7F\x7F\x01\x01\x61\x00\x00\x0C\xF7", 11);
  Seed("mtc", "quarter_and_full", mtc);

  // HID report: layout (id 1 at offsets 1-5), then the report.
  Seed("hid_report", "locked", std::string("\x01\x01\x02\x03\x04\x05" "\x01\x0A\x00\x00\x0C\x02", 12));
  Seed("hid_report", "unnumbered", std::string("\x00\x00\x01\x02\x03\x04" "\x17\x3B\x3B\x1D\x01", 11));

  // LTC: 48 kHz, 30 fps, then 16-bit samples in blocks [count][samples].
  {
    const FrameRate rate = FrameRate::Parse("30").value();
    const std::vector<float> ltc = testing::SynthesizeLtc(rate, 10 * 3600 * 30, 8, 100.5, 1600);
    std::string bytes("\x01\x03", 2);
    for (size_t at = 0; at < ltc.size(); at += 1024) {
      const size_t k = std::min<size_t>(1024, ltc.size() - at);
      bytes += Le16(static_cast<uint32_t>(k - 1));
      for (size_t i = 0; i < k; ++i) bytes += Le16(static_cast<uint16_t>(static_cast<int16_t>(ltc[at + i] * 16000)));
    }
    Seed("ltc_audio", "thirty_fps", bytes);
  }

  // Configs: the shipped examples and small ones.
  for (const char* f : {"deploy/duetd.example.json", "deploy/interact-studio.json"}) {
    Seed("config", fs::path(f).filename().string(), File(std::string(DUET_SOURCE_DIR) + "/" + f));
  }
  Seed("config", "empty", "{}");
  Seed("config", "mocap_rate", R"({"house": {"rate": "25"}, "mocap": {"rate": "100/1"}})");

  // take.json.
  {
    TakeManifest m;
    m.id = "2026-12-16/scene_001";
    m.slate = "scene";
    m.take_number = 1;
    m.state = "complete";
    StreamRecord s;
    s.name = "A/color";
    s.kind = "color";
    s.file = "A/color.mcap";
    s.count = 150;
    s.expected_count = 150;
    s.gaps.push_back({10, 2, "missing"});
    m.streams.push_back(s);
    StreamRecord a;
    a.name = "A/mic/main";
    a.kind = "audio";
    a.file = "A/main.wav";
    a.count = 240000;
    m.streams.push_back(a);
    Seed("manifest", "take", ManifestToJson(m));
  }

  // MCAP: a closed file, and the same cut short as a crash leaves it.
  {
    const std::string path = scratch + "/seed.mcap";
    auto w = mcap::Writer::Open(WritableFile::Create(path).value(), {"duet", "duet-fuzz-seeds", 256}).value();
    const uint16_t sc = w->AddSchema("duet.v1.FaceWeights", "protobuf", "SCHEMA").value();
    const uint16_t ch = w->AddChannel(sc, "/A/face", "protobuf", {{"actor", "A"}}).value();
    for (int i = 0; i < 12; ++i) (void)w->Write(ch, static_cast<uint32_t>(i), 1000 + i, 2000 + i, "payload" + std::to_string(i));
    (void)w->Close();
    const std::string bytes = File(path);
    Seed("mcap", "closed", bytes);
    Seed("mcap", "cut_short", bytes.substr(0, bytes.size() * 2 / 3));
  }

  // BWF: a closed file, and one whose header a crash left at zero sizes.
  {
    const std::string path = scratch + "/seed.wav";
    BwfInfo info;
    info.time_reference = int64_t{36000} * 48000;
    info.timecode_rate = FrameRate::Parse("30").value();
    info.scene = "scene";
    info.take = "1";
    info.track_name = "A main";
    auto w = BwfWriter::Create(path, info).value();
    std::vector<int32_t> samples(2 * 480);
    for (size_t i = 0; i < samples.size(); ++i) samples[i] = static_cast<int32_t>(i * 100000);
    (void)w->Write(samples.data(), 480);
    (void)w->Close();
    const std::string bytes = File(path);
    Seed("wav", "closed", bytes);
    std::string cut = bytes;
    for (int k = 4; k < 8; ++k) cut[static_cast<size_t>(k)] = 0;
    Seed("wav", "zero_riff_size", cut);
  }

  // BVH: the studio skeleton, a few frames.
  {
    motion::Bvh bvh;
    bvh.skeleton = motion::StudioSkeleton();
    int channels = 0;
    for (const auto& j : bvh.skeleton.joints) channels += static_cast<int>(j.channels.size());
    for (int f = 0; f < 3; ++f) bvh.frames.push_back(std::vector<double>(static_cast<size_t>(channels), f * 1.5));
    Seed("bvh", "studio", motion::WriteBvh(bvh));
  }

  // Live Link Face CSV, and a whole InterAct folder packed as [file index][u24 size][bytes].
  {
    const std::string path = scratch + "/face.csv";
    std::vector<std::vector<float>> weights(5, std::vector<float>(52, 0.1f));
    std::vector<std::array<float, 3>> head(5, {0.0f, 0.1f, 0.0f});
    (void)gen::WriteLiveLinkCsv(path, weights, head, 10 * 3600 * 60, FrameRate::Parse("60").value());
    Seed("livelink_csv", "five_rows", File(path));
  }
  {
    const std::string root = scratch + "/interact";
    testing::WriteSyntheticInteract(root, testing::MakeSyntheticTake(40), "talk");
    // The fuzz target's file list: bvhs A, bvhs B, wav A, wav B, face_arkit A (.npy), ...
    const std::vector<std::pair<int, std::string>> files = {
        {0, "bvhs/20231119_001_talk.bvh"}, {1, "bvhs/20231119_002_talk.bvh"},
        {2, "wav/20231119_001_talk.wav"},  {3, "wav/20231119_002_talk.wav"},
        {4, "face_arkit/20231119_001_talk.npy"}};
    std::string packed;
    for (const auto& [index, rel] : files) {
      if (!fs::exists(root + "/" + rel)) continue;
      const std::string bytes = File(root + "/" + rel);
      packed += static_cast<char>(index);
      packed += Le24(static_cast<uint32_t>(bytes.size()));
      packed += bytes;
    }
    Seed("interact", "synthetic_take", packed);
  }
  fs::remove_all(scratch);
  std::printf("seeds written under %s\n", out_root.c_str());
  return 0;
}
