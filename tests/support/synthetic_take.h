#pragma once
// Small two-actor takes written to disk in both layouts the generator reads (a Duet bundle's
// export/ and the InterAct dataset folders), with motion that depends on the audio: the
// speaker (A and B alternate every two seconds) lifts an arm with the voice's envelope and
// opens the jaw; the listener nods. For generator tests that must not need the sim studio.

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "daemon/bundle/bwf.h"
#include "duet/base/arkit.h"
#include "duet/base/file.h"
#include "generator/data/dataset.h"
#include "duet/motion/studio_skeleton.h"

namespace duet::testing {

struct SyntheticTake {
  int frames = 300;
  int sample_rate = 16000;
  // Per actor per frame, what was written.
  std::array<std::vector<std::vector<double>>, 2> bvh;
  std::array<std::vector<std::vector<float>>, 2> face;
  std::array<std::vector<int32_t>, 2> audio;
  std::array<std::vector<std::string>, 2> actions;
};

inline double SyntheticEnvelope(double t) { return 0.5 + 0.5 * std::sin(2 * std::numbers::pi * 3 * t); }
inline int SyntheticSpeaker(double t) { return static_cast<int>(t / 2) % 2; }

inline SyntheticTake MakeSyntheticTake(int frames, double phase = 0) {
  SyntheticTake s;
  s.frames = frames;
  const motion::Skeleton& sk = motion::StudioSkeleton();
  for (int a = 0; a < 2; ++a) {
    for (int f = 0; f < frames; ++f) {
      const double t = f / 30.0 + phase;
      const bool speaking = SyntheticSpeaker(t) == a;
      const double env = speaking ? SyntheticEnvelope(t) : 0;
      motion::Pose p;
      p.rotation.assign(sk.joints.size(), motion::Mat3::Identity());
      p.translation.resize(sk.joints.size());
      for (size_t j = 0; j < sk.joints.size(); ++j) p.translation[j] = sk.joints[j].offset;
      p.translation[0] = {a == 0 ? -100.0 : 100.0, 93, 0};
      p.rotation[0] = motion::EulerToMatrix({2, 0, 1}, {0, 0, a == 0 ? 90.0 : -90.0});
      p.rotation[static_cast<size_t>(sk.Find("LeftArm"))] = motion::EulerToMatrix({2, 0, 1}, {20 + 40 * env, 0, 0});
      const double nod = speaking ? 0 : 8 * std::sin(2 * std::numbers::pi * 1.5 * t);
      p.rotation[static_cast<size_t>(sk.Find("Head"))] = motion::EulerToMatrix({2, 0, 1}, {0, nod, 0});
      s.bvh[static_cast<size_t>(a)].push_back(motion::FrameFromPose(sk, p));
      std::vector<float> w(gen::kFaceDims, 0.0f);
      w[static_cast<size_t>(ArkitIndex("JawOpen"))] = static_cast<float>(0.8 * env);
      w[static_cast<size_t>(ArkitIndex("EyeBlinkLeft"))] = std::fmod(t, 3.0) < 0.15 ? 1.0f : 0.0f;
      s.face[static_cast<size_t>(a)].push_back(w);
      s.actions[static_cast<size_t>(a)].push_back("STAND");
    }
    const int n = frames * s.sample_rate / 30;
    for (int i = 0; i < n; ++i) {
      const double t = static_cast<double>(i) / s.sample_rate + phase;
      const double env = SyntheticSpeaker(t) == a ? SyntheticEnvelope(t) : 0;
      const double v = 0.5 * env * std::sin(2 * std::numbers::pi * (a == 0 ? 180 : 240) * t);
      s.audio[static_cast<size_t>(a)].push_back(static_cast<int32_t>(v * 2147483647.0));
    }
  }
  return s;
}

inline void WriteText(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

inline std::string BvhText(const std::vector<std::vector<double>>& frames) {
  motion::Bvh b;
  b.skeleton = motion::StudioSkeleton();
  b.frames = frames;
  return motion::WriteBvh(b);
}

// A take bundle folder: take.json and the export/ files the generator reads.
inline void WriteSyntheticBundle(const std::string& dir, const SyntheticTake& s) {
  WriteText(dir + "/take.json", "{\"state\": \"complete\"}\n");
  WriteText(dir + "/export/scenario.json",
            "{\"actors\": [\"A\", \"B\"], \"frames\": " + std::to_string(s.frames) +
                ", \"house_rate\": \"30\", \"start_timecode\": \"01:00:00:00\"}\n");
  std::string actions = "frame,timecode,A,B\n";
  for (int f = 0; f < s.frames; ++f) {
    actions += std::to_string(f) + ",00:00:00:00," + s.actions[0][static_cast<size_t>(f)] + "," + s.actions[1][static_cast<size_t>(f)] + "\n";
  }
  WriteText(dir + "/export/actions.csv", actions);
  for (size_t a = 0; a < 2; ++a) {
    const std::string name = a == 0 ? "A" : "B";
    WriteText(dir + "/export/" + name + ".bvh", BvhText(s.bvh[a]));
    (void)WriteWav(dir + "/export/" + name + ".wav", s.sample_rate, 1, s.audio[a], nullptr);
    (void)gen::WriteLiveLinkCsv(dir + "/export/" + name + "_face.csv", s.face[a], {}, 108000, FrameRate());
  }
}

// The InterAct layout: bvhs/, wav/, face_arkit/ (51-column .npy, float32) and actions/.
inline void WriteSyntheticInteract(const std::string& root, const SyntheticTake& s, const std::string& scenario) {
  for (size_t a = 0; a < 2; ++a) {
    const std::string stem = "20231119_00" + std::to_string(a + 1) + "_" + scenario;
    WriteText(root + "/bvhs/" + stem + ".bvh", BvhText(s.bvh[a]));
    std::filesystem::create_directories(root + "/wav");
    (void)WriteWav(root + "/wav/" + stem + ".wav", s.sample_rate, 1, s.audio[a], nullptr);
    std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + std::to_string(s.frames) + ", 51), }";
    while ((header.size() + 11) % 64 != 0) header += ' ';
    header += '\n';
    std::string npy = "\x93NUMPY";
    npy += '\x01';
    npy += '\x00';
    npy += static_cast<char>(header.size() & 0xff);
    npy += static_cast<char>(header.size() >> 8);
    npy += header;
    for (const auto& row : s.face[a]) {
      for (int k = 0; k < 51; ++k) {
        char b[4];
        std::memcpy(b, &row[static_cast<size_t>(k)], 4);
        npy.append(b, 4);
      }
    }
    WriteText(root + "/face_arkit/" + stem + ".npy", npy);
    std::string actions = "action\n";
    for (const std::string& l : s.actions[a]) actions += l + "\n";
    WriteText(root + "/actions/" + stem + ".csv", actions);
  }
}

}  // namespace duet::testing
