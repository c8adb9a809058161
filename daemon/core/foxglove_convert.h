#pragma once
// What the recorded MCAPs and the live Foxglove server share: Foxglove's schemas filled the
// same way, so a studio opens both with one layout.

#include <cstdint>
#include <string>
#include <vector>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/timestamp.pb.h>

#include "duet/drivers/mocap.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawImage.pb.h"

namespace duet {

// A serialized FileDescriptorSet holding `d`'s file and everything it imports: the "protobuf"
// schema encoding of MCAP and of the Foxglove WebSocket protocol.
std::string DescriptorSet(const google::protobuf::Descriptor* d);

void SetTimestamp(google::protobuf::Timestamp* ts, uint64_t ns);

// Appends the key and length of a length-delimited protobuf field (wire type 2), so its bytes
// can follow straight from their own buffer: protobuf readers take fields in any order.
void AppendBytesFieldHeader(int field_number, size_t size, std::string* out);

// An image message's header as the MCAPs and the live channels both fill it: the time, the
// frame id ("A/color", "A/depth"), the format; a depth image's size, encoding and row step
// (16-bit samples). The caller adds the data and Duet's timing fields.
void FillImageHeader(uint64_t time_ns, const std::string& frame_id, const std::string& format,
                     foxglove::CompressedImage* out);
void FillDepthHeader(uint64_t time_ns, const std::string& frame_id, int width, int height, const std::string& encoding,
                     foxglove::RawImage* out);

// Euler XYZ (Vicon Tracker: rotate about x, then y, then z; R = Rz * Ry * Rx) to a quaternion.
void EulerXyzToQuaternion(const double e[3], foxglove::Quaternion* q);

// Every object as a transform from "world", in metres, stamped `time_ns`.
void FillFrameTransforms(const std::vector<MocapObject>& objects, uint64_t time_ns, foxglove::FrameTransforms* out);

}  // namespace duet
