#pragma once
// duet.v1.Generator over the preview worker.

#include <grpcpp/grpcpp.h>

#include <memory>

#include "daemon/core/access.h"
#include "daemon/preview/preview_worker.h"
#include "duet/v1/generator.grpc.pb.h"

namespace duet {

class GeneratorService final : public duet::v1::Generator::Service {
 public:
  // Both borrowed; they must outlive the service. `access`: null is anyone.
  GeneratorService(Studio* studio, PreviewWorker* worker, std::shared_ptr<const AccessPolicy> access = nullptr)
      : studio_(studio),
        worker_(worker),
        access_(access != nullptr ? std::move(access) : std::make_shared<const AccessPolicy>()) {}

  grpc::Status Generate(grpc::ServerContext*, const v1::GenerateRequest*, v1::PreviewJob*) override;
  grpc::Status WatchJob(grpc::ServerContext*, const v1::WatchJobRequest*, grpc::ServerWriter<v1::PreviewJob>*) override;
  grpc::Status CancelJob(grpc::ServerContext*, const v1::CancelJobRequest*, v1::PreviewJob*) override;
  grpc::Status GetPreview(grpc::ServerContext*, const v1::GetPreviewRequest*, v1::Preview*) override;

 private:
  Studio* studio_;
  PreviewWorker* worker_;
  const std::shared_ptr<const AccessPolicy> access_;
};

}  // namespace duet
