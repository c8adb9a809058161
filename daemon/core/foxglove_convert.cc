#include "daemon/core/foxglove_convert.h"

#include <google/protobuf/descriptor.pb.h>

#include <cmath>
#include <functional>
#include <set>

namespace duet {

std::string DescriptorSet(const google::protobuf::Descriptor* d) {
  google::protobuf::FileDescriptorSet set;
  std::set<std::string> seen;
  std::function<void(const google::protobuf::FileDescriptor*)> add = [&](const google::protobuf::FileDescriptor* f) {
    if (!seen.insert(f->name()).second) return;
    for (int i = 0; i < f->dependency_count(); ++i) add(f->dependency(i));
    f->CopyTo(set.add_file());
  };
  add(d->file());
  return set.SerializeAsString();
}

void AppendBytesFieldHeader(int field_number, size_t size, std::string* out) {
  auto varint = [out](uint64_t v) {
    while (v >= 0x80) {
      out->push_back(static_cast<char>((v & 0x7f) | 0x80));
      v >>= 7;
    }
    out->push_back(static_cast<char>(v));
  };
  varint((static_cast<uint64_t>(field_number) << 3) | 2);
  varint(size);
}

void SetTimestamp(google::protobuf::Timestamp* ts, uint64_t ns) {
  ts->set_seconds(static_cast<int64_t>(ns / 1'000'000'000));
  ts->set_nanos(static_cast<int32_t>(ns % 1'000'000'000));
}

void EulerXyzToQuaternion(const double e[3], foxglove::Quaternion* q) {
  const double cx = std::cos(e[0] / 2), sx = std::sin(e[0] / 2);
  const double cy = std::cos(e[1] / 2), sy = std::sin(e[1] / 2);
  const double cz = std::cos(e[2] / 2), sz = std::sin(e[2] / 2);
  q->set_w(cz * cy * cx + sz * sy * sx);
  q->set_x(cz * cy * sx - sz * sy * cx);
  q->set_y(cz * sy * cx + sz * cy * sx);
  q->set_z(sz * cy * cx - cz * sy * sx);
}

void FillFrameTransforms(const std::vector<MocapObject>& objects, uint64_t time_ns, foxglove::FrameTransforms* out) {
  for (const MocapObject& o : objects) {
    foxglove::FrameTransform* tf = out->add_transforms();
    SetTimestamp(tf->mutable_timestamp(), time_ns);
    tf->set_parent_frame_id("world");
    tf->set_child_frame_id(o.name);
    tf->mutable_translation()->set_x(o.translation_mm[0] / 1000);
    tf->mutable_translation()->set_y(o.translation_mm[1] / 1000);
    tf->mutable_translation()->set_z(o.translation_mm[2] / 1000);
    EulerXyzToQuaternion(o.rotation_rad, tf->mutable_rotation());
  }
}

void FillImageHeader(uint64_t time_ns, const std::string& frame_id, const std::string& format,
                     foxglove::CompressedImage* out) {
  SetTimestamp(out->mutable_timestamp(), time_ns);
  out->set_frame_id(frame_id);
  out->set_format(format);
}

void FillDepthHeader(uint64_t time_ns, const std::string& frame_id, int width, int height, const std::string& encoding,
                     foxglove::RawImage* out) {
  SetTimestamp(out->mutable_timestamp(), time_ns);
  out->set_frame_id(frame_id);
  out->set_width(static_cast<uint32_t>(width));
  out->set_height(static_cast<uint32_t>(height));
  out->set_encoding(encoding);
  out->set_step(static_cast<uint32_t>(width * 2));
}

}  // namespace duet
