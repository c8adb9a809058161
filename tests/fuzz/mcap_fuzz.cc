// The MCAP reader over any bytes, and the rebuilder over the same bytes as a file cut short by
// a crash: what it rebuilds, the reader reads.
#include <cstdlib>

#include "daemon/bundle/mcap.h"
#include "duet/base/file.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  (void)duet::mcap::Scan(bytes);
  const std::string path = duet::fuzz::WriteScratch("take/stream.mcap", bytes);
  if (duet::mcap::RebuildMcap(path).ok()) {
    auto rebuilt = duet::ReadFileToString(path);
    if (!rebuilt.ok() || !duet::mcap::Scan(*rebuilt).ok()) std::abort();
  }
  return 0;
}
