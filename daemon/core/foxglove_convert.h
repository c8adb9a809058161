#pragma once
// What the recorded MCAPs and the live Foxglove server share: Foxglove's schemas filled the
// same way, so a studio opens both with one layout.

#include <cstdint>
#include <string>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/timestamp.pb.h>

#include "duet/drivers/mocap.h"
#include "foxglove/FrameTransforms.pb.h"

namespace duet {

// A serialized FileDescriptorSet holding `d`'s file and everything it imports: the "protobuf"
// schema encoding of MCAP and of the Foxglove WebSocket protocol.
std::string DescriptorSet(const google::protobuf::Descriptor* d);

void SetTimestamp(google::protobuf::Timestamp* ts, uint64_t ns);

// Appends the key and length of a length-delimited protobuf field (wire type 2), so its bytes
// can follow straight from their own buffer: protobuf readers take fields in any order.
void AppendBytesFieldHeader(int field_number, size_t size, std::string* out);

// Euler XYZ (Vicon Tracker: rotate about x, then y, then z; R = Rz * Ry * Rx) to a quaternion.
void EulerXyzToQuaternion(const double e[3], foxglove::Quaternion* q);

// Every object as a transform from "world", in metres, stamped `time_ns`.
void FillFrameTransforms(const std::vector<MocapObject>& objects, uint64_t time_ns, foxglove::FrameTransforms* out);

}  // namespace duet
