#include <atomic>
#include <mutex>

#include "absl/strings/str_cat.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "duet/drivers/device.h"
#include "duet/drivers/replay.h"
#include "duet/drivers/vicon.h"

namespace duet {
namespace {

// The mocap system as a device: its one stream carries every object of every actor.
class ViconDeviceImpl final : public ViconDevice {
 public:
  ViconDeviceImpl(DeviceInfo info, std::string host, uint16_t port, size_t objects_per_frame,
              const Clock* clock, std::string source, SeamLog* log, const DeviceReplay* replay)
      : info_(std::move(info)), host_(std::move(host)), port_(port),
        objects_per_frame_(objects_per_frame), clock_(clock), source_(std::move(source)), log_(log),
        replay_(replay) {}
  ~ViconDeviceImpl() override { Stop(); }
  uint16_t port() const override { return receiver_ ? receiver_->port() : 0; }
  MocapReceiverStats stats() const override { return receiver_ ? receiver_->stats() : MocapReceiverStats{}; }

  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs& outputs) override {
    auto bound = outputs.For(info_.streams[0].name);
    if (!bound.ok()) return bound.status();
    StreamOutput* out = *bound;
    auto deliver = [out](MocapFrame f) {
      auto frame = std::make_shared<MocapObjectsFrame>();
      frame->sequence = f.frame_number;
      frame->timestamp_ns = f.arrival_ns;
      frame->objects = std::move(f.objects);
      out->PushMocap(std::move(frame));
    };
    if (replay_ != nullptr) {
      auto rx = ViconObjectStreamReceiver::Replay(absl::StrCat(host_, ":", port_), objects_per_frame_, clock_,
                                                  deliver, source_, log_);
      if (!rx.ok()) return rx.status();
      receiver_ = std::move(*rx);
      ViconObjectStreamReceiver* r = receiver_.get();
      feeder_.Start(clock_, replay_, [r](const ReplayRecord& rec) {
        devicelog::v1::Datagram d;
        if (rec.seam != "udp" || !ParseRecord(rec, &d)) return;
        r->Feed(d.payload(), d.source(), rec.arrival_ns);
      });
      return absl::OkStatus();
    }
    auto rx = ViconObjectStreamReceiver::Start(host_, port_, objects_per_frame_, clock_, deliver, source_, log_);
    if (!rx.ok()) return rx.status();
    receiver_ = std::move(*rx);
    return absl::OkStatus();
  }

  void Stop() override {
    feeder_.Stop();
    receiver_.reset();
  }

 private:
  DeviceInfo info_;
  std::string host_;
  uint16_t port_;
  size_t objects_per_frame_;
  const Clock* clock_;
  const std::string source_;
  SeamLog* const log_;
  const DeviceReplay* const replay_;
  std::unique_ptr<ViconObjectStreamReceiver> receiver_;
  ReplayFeeder feeder_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<ViconDevice>> MakeViconDevice(const std::string& id,
                                                        const std::string& host, uint16_t port,
                                                        Rational rate, size_t objects_per_frame,
                                                        const Clock* clock, const std::string& source,
                                                        SeamLog* log, const DeviceReplay* replay) {
  DeviceInfo info;
  info.id = id;
  info.kind = "mocap";
  info.backend = "vicon-udp";
  StreamDescriptor s;
  s.name = "mocap";
  s.kind = StreamKind::kMocap;
  s.device_id = id;
  s.rate = rate;
  s.format = "vicon-objects";
  info.streams.push_back(s);
  return std::unique_ptr<ViconDevice>(
      new ViconDeviceImpl(std::move(info), host, port, objects_per_frame, clock, source, log, replay));
}

}  // namespace duet
