// WAV/BWF files: the summary and sample readers (libsndfile plus Duet's bext and iXML reading),
// and the header repair recovery runs on a file a crash cut short.
#include "daemon/bundle/bwf.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      duet::fuzz::WriteScratch("take/A/main.wav", std::string_view(reinterpret_cast<const char*>(data), size));
  (void)duet::ReadWavSummary(path);
  duet::WavSummary summary;
  (void)duet::ReadWavSamples(path, &summary);
  if (duet::RepairWavHeader(path).ok()) (void)duet::ReadWavSummary(path);
  return 0;
}
