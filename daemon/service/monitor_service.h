#pragma once
// duet.v1.Monitor over the studio's LiveMonitor, on gRPC's callback API: each watcher is a
// reactor fed by its own bounded FanOut queue; nothing a client does reaches capture.

#include <grpcpp/grpcpp.h>

#include <memory>

#include "daemon/core/access.h"
#include "daemon/core/studio.h"
#include "duet/v1/monitor.grpc.pb.h"

namespace duet {

class MonitorService final : public v1::Monitor::CallbackService {
 public:
  // `studio` is borrowed, started, and outlives the service. `queue`: messages a watcher may
  // have waiting before the oldest is dropped. Every watch is an observer's (`access`: null is
  // anyone).
  explicit MonitorService(Studio* studio, std::shared_ptr<const AccessPolicy> access = nullptr, size_t queue = 64)
      : studio_(studio),
        access_(access != nullptr ? std::move(access) : std::make_shared<const AccessPolicy>()),
        queue_(queue) {}

  grpc::ServerWriteReactor<v1::Meters>* WatchMeters(grpc::CallbackServerContext* ctx,
                                                    const v1::WatchMetersRequest* req) override;
  grpc::ServerWriteReactor<v1::AudioChunk>* WatchAudio(grpc::CallbackServerContext* ctx,
                                                      const v1::WatchAudioRequest* req) override;
  grpc::ServerWriteReactor<v1::TimecodeStatus>* WatchTimecode(grpc::CallbackServerContext* ctx,
                                                             const v1::WatchTimecodeRequest* req) override;
  grpc::ServerWriteReactor<v1::FaceUpdate>* WatchFace(grpc::CallbackServerContext* ctx,
                                                      const v1::WatchFaceRequest* req) override;
  grpc::ServerWriteReactor<v1::MocapStatus>* WatchMocap(grpc::CallbackServerContext* ctx,
                                                       const v1::WatchMocapRequest* req) override;

 private:
  Studio* studio_;
  const std::shared_ptr<const AccessPolicy> access_;
  const size_t queue_;
};

}  // namespace duet
