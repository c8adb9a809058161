#include "osc_reply.h"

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
    if (types[i] == 's') {
      r.strings.emplace_back(&argv[i]->s);
    } else if (types[i] == 'f') {
      r.number = argv[i]->f;
    } else if (types[i] == 'd') {
      r.number = static_cast<float>(argv[i]->d);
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
