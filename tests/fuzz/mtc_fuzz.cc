// MIDI timecode bytes from a rawmidi port, read in pieces as a port returns them.
#include "duet/drivers/timecode_parsers.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  duet::fuzz::Reader r(data, size);
  const bool spread = r.Byte() & 1;
  duet::MtcParser parser;
  duet::MonoNs t = 1'000'000'000;
  while (r.left() > 0) {
    const size_t k = 1 + r.Byte() % 16;
    const std::string_view bytes = r.Take(k);
    (void)parser.Feed(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), t, spread);
    t += 1'000'000;
  }
  return 0;
}
