#include "osc_reply.h"

#include <cstring>
#include <memory>

#include "absl/strings/str_cat.h"

namespace duet {

OscReply ReadOscReply(const char* path, const char* types, lo_arg** argv, int argc) {
  OscReply r;
  r.path = path != nullptr ? path : "";
  for (int i = 0; i < argc; ++i) {
    if (types == nullptr || argv == nullptr || types[i] == '\0') {
      r.malformed = true;
      break;
    }
    // liblo's arguments sit in the message buffer on 4-byte boundaries, where its lo_arg union
    // (8-byte aligned) must not be accessed: read them as the bytes they are (UBSan found it).
    const char* raw = reinterpret_cast<const char*>(argv[i]);
    if (types[i] == 's') {
      r.strings.emplace_back(raw);
    } else if (types[i] == 'f') {
      float f = 0;
      std::memcpy(&f, raw, sizeof f);
      r.number = f;
    } else if (types[i] == 'd') {
      double d = 0;
      std::memcpy(&d, raw, sizeof d);
      r.number = static_cast<float>(d);
    } else if (types[i] != 'i') {
      r.malformed = true;
    }
  }
  return r;
}

absl::StatusOr<OscReply> DecodeOscReply(const void* data, size_t n) {
  int result = 0;
  struct Free {
    void operator()(lo_message m) const { lo_message_free(m); }
  };
  std::unique_ptr<std::remove_pointer_t<lo_message>, Free> m(lo_message_deserialise(const_cast<void*>(data), n, &result));
  if (m == nullptr) return absl::InvalidArgumentError(absl::StrCat("not an OSC message (liblo error ", result, ")"));
  const char* path = lo_get_path(const_cast<void*>(data), static_cast<ssize_t>(n));
  return ReadOscReply(path, lo_message_get_types(m.get()), lo_message_get_argv(m.get()), lo_message_get_argc(m.get()));
}

}  // namespace duet
