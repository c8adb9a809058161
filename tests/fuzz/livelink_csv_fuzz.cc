// Live Link Face CSV files: as the phone hands them over (the driver's summary) and as the
// generator's dataset loader reads them.
#include "duet/drivers/livelink.h"
#include "generator/data/dataset.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      duet::fuzz::WriteScratch("A_face.csv", std::string_view(reinterpret_cast<const char*>(data), size));
  (void)duet::ReadPhoneCsv(path);
  (void)duet::gen::ReadLiveLinkCsv(path);
  return 0;
}
