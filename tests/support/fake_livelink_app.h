#pragma once
// Live Link Face as the tests meet it: the simulated app (an OSC server on loopback that answers
// the way the app does, confirms late or never, hands files over /Transport, also cut short),
// the Live Link packets it streams, and the blendshape CSV it records.

#include <string>

#include "absl/strings/str_format.h"
#include "duet/base/arkit.h"
#include "duet/drivers/livelink.h"
#include "sim/livelink_app.h"

namespace duet::testing {

// The app: the simulated studio's Live Link Face (sim/livelink_app.h), with its faults.
using FakeLiveLinkApp = sim::LiveLinkFaceApp;
using sim::kAppDocuments;

inline LiveLinkPacket Packet(uint32_t frame) {
  LiveLinkPacket p;
  p.device_id = "4F2D0C1A-5B6E-4E7F-8A9B-0C1D2E3F4A5B";
  p.subject = "A";
  p.frame = frame;
  p.values.assign(kFaceValues, 0.f);
  for (size_t i = 0; i < kFaceValues; ++i) p.values[i] = static_cast<float>(i) / 100.f;
  return p;
}

// A blendshape CSV as the app records it, covering house frames [from, to) of a 30 fps house
// clock at 60 rows a second, every weight `value`.
inline std::string PhoneCsv(int64_t from, int64_t to, const char* value = "0.1") {
  std::string csv = "Timecode,BlendShapeCount";
  for (const char* n : kArkitBlendshapes) csv += std::string(",") + n;
  for (const char* n : kLiveLinkHeadColumns) csv += std::string(",") + n;
  csv += "\n";
  for (int64_t f = from * 2; f < to * 2; ++f) {
    const int64_t s = f / 60;
    csv += absl::StrFormat("%02d:%02d:%02d:%02d.000,61", s / 3600 % 24, s / 60 % 60, s % 60, f % 60);
    for (size_t i = 0; i < kFaceValues; ++i) csv += std::string(",") + value;
    csv += "\n";
  }
  return csv;
}

}  // namespace duet::testing
