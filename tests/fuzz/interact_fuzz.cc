// The InterAct dataset loader over a folder built from the input: a list of files, each a path
// from a fixed set (the layout's folders, two actors' stems) and its bytes.
#include <filesystem>

#include "generator/data/dataset.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const char* kFiles[] = {
      "bvhs/20240101_A_talk.bvh",        "bvhs/20240101_B_talk.bvh",       "wav/20240101_A_talk.wav",
      "wav/20240101_B_talk.wav",         "face_arkit/20240101_A_talk.npy", "face_arkit/20240101_B_talk.csv",
      "actions/20240101_A_talk.csv",     "text/20240101_B_talk.csv",       "actions/20240101_B_talk.csv",
      "face_arkit/20240101_A_talk.csv",
  };
  const std::string root = duet::fuzz::ScratchDir() + "/interact";
  std::filesystem::remove_all(root);
  duet::fuzz::Reader r(data, size);
  while (r.left() > 0) {
    const char* name = kFiles[r.Byte() % (sizeof(kFiles) / sizeof(kFiles[0]))];
    duet::fuzz::WriteScratch(std::string("interact/") + name, r.Part());
  }
  std::filesystem::create_directories(root + "/bvhs");
  duet::gen::LoadOptions options;
  (void)duet::gen::LoadExamples({root}, options);
  return 0;
}
