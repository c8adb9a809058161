#include "duet/drivers/device_log.h"

#include <google/protobuf/message_lite.h>

namespace duet {
namespace {

class NullSeam final : public SeamLog {
 public:
  bool enabled() const override { return false; }
  void Record(SeamRecord) override {}
};

}  // namespace

SeamLog* NullSeamLog() {
  static NullSeam* const seam = new NullSeam();
  return seam;
}

SeamLog* SeamOf(DeviceLogSink* sink, const std::string& device_id, const std::string& seam, const std::string& schema) {
  return sink == nullptr ? NullSeamLog() : sink->Seam(device_id, seam, schema);
}

void RecordSeam(SeamLog* log, MonoNs arrival_ns, MonoNs device_ns, const google::protobuf::MessageLite& header,
                std::shared_ptr<const std::string> payload) {
  if (log == nullptr || !log->enabled()) return;
  SeamRecord r;
  r.arrival_ns = arrival_ns;
  r.device_ns = device_ns;
  header.SerializeToString(&r.header);
  r.payload = std::move(payload);
  log->Record(std::move(r));
}

}  // namespace duet
