#pragma once
// duetctl's one JSON style: protobuf's JSON mapping of the answer (field names as in the .proto,
// enums by name, 64-bit integers as strings, fields at their defaults printed).

#include <google/protobuf/message.h>
#include <google/protobuf/util/json_util.h>

#include <string>

namespace duet::ctl {

inline std::string ToJson(const google::protobuf::Message& m, bool one_line = false) {
  std::string out;
  google::protobuf::util::JsonPrintOptions opts;
  opts.add_whitespace = !one_line;
  opts.preserve_proto_field_names = true;
  opts.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, opts);
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

}  // namespace duet::ctl
