#include "daemon/service/generator_service.h"

#include <filesystem>

#include "absl/strings/str_cat.h"
#include "daemon/core/manifest.h"
#include "daemon/service/access_check.h"
#include "daemon/service/studio_service.h"
#include "duet/base/file.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

void ToProto(const PreviewJob& j, v1::PreviewJob* p) {
  p->set_take_id(j.take_id);
  p->set_state(static_cast<v1::JobState>(static_cast<int>(j.state)));
  p->set_progress(j.progress);
  p->set_stage(j.stage);
  p->set_error(j.error);
  p->set_queue_position(j.queue_position);
  p->set_elapsed_seconds(j.elapsed_seconds);
  p->set_folder(j.take_dir.empty() ? "" : j.take_dir + "/preview");
  for (const std::string& f : j.files) p->add_files(f);
}

}  // namespace

grpc::Status GeneratorService::Generate(grpc::ServerContext* ctx, const v1::GenerateRequest* req, v1::PreviewJob* resp) {
  // Regenerating deletes the preview there is: an admin's call.
  const bool replaces = req->regenerate() && worker_->HasPreviewOf(req->take_id());
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, replaces ? Role::kAdmin : Role::kOperator,
                                   replaces ? "Generate over an existing preview" : "Generate", &caller);
      !a.ok()) {
    return a;
  }
  auto job = worker_->Enqueue(req->take_id(), req->regenerate(), req->seed(), req->body_steps(), req->face_steps());
  if (!job.ok()) {
    spdlog::info("{}: preview of {} refused: {}", Describe(caller, ctx), req->take_id(), std::string(job.status().message()));
    return ToGrpcStatus(job.status());
  }
  spdlog::info("{}: preview of {}{}", Describe(caller, ctx), req->take_id(), replaces ? " (replacing the one there)" : "");
  // The take's own history says who asked for its preview.
  const CommandRecord entry{UtcAt(studio_->clock()->UtcNs()), caller.who, "preview",
                            absl::StrCat(replaces ? "regenerate over the existing one" : req->regenerate() ? "regenerate" : "new",
                                         req->seed() != 0 ? absl::StrCat(", seed ", req->seed()) : "")};
  if (!job->take_dir.empty()) {
    if (absl::Status s = AppendTakeHistory(job->take_dir, entry); !s.ok()) {
      spdlog::warn("take {}: history: {}", req->take_id(), std::string(s.message()));
    }
  }
  ToProto(*job, resp);
  return grpc::Status::OK;
}

grpc::Status GeneratorService::WatchJob(grpc::ServerContext* ctx, const v1::WatchJobRequest* req,
                                        grpc::ServerWriter<v1::PreviewJob>* writer) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "WatchJob", &caller); !a.ok()) return a;
  std::optional<PreviewJob> j = worker_->Job(req->take_id());
  if (!j) return ToGrpcStatus(absl::NotFoundError(absl::StrCat("no preview job for ", req->take_id())));
  uint64_t version = 0;
  while (!ctx->IsCancelled() && j) {
    if (j->version > version) {
      version = j->version;
      v1::PreviewJob p;
      ToProto(*j, &p);
      if (!writer->Write(p)) break;
      if (j->terminal()) break;
    }
    j = worker_->WaitForChange(req->take_id(), version, 250);
  }
  return grpc::Status::OK;
}

grpc::Status GeneratorService::CancelJob(grpc::ServerContext* ctx, const v1::CancelJobRequest* req, v1::PreviewJob* resp) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kOperator, "CancelJob", &caller); !a.ok()) return a;
  auto job = worker_->Cancel(req->take_id());
  spdlog::info("{}: cancel preview of {}{}", Describe(caller, ctx), req->take_id(),
               job.ok() ? "" : absl::StrCat(" refused: ", job.status().message()));
  if (!job.ok()) return ToGrpcStatus(job.status());
  ToProto(*job, resp);
  return grpc::Status::OK;
}

grpc::Status GeneratorService::GetPreview(grpc::ServerContext* ctx, const v1::GetPreviewRequest* req, v1::Preview* resp) {
  Caller caller;
  if (grpc::Status a = CheckAccess(*access_, ctx, Role::kObserver, "GetPreview", &caller); !a.ok()) return a;
  auto take = studio_->GetTake(req->take_id());
  if (!take.ok()) return ToGrpcStatus(take.status());
  const std::string folder = take->first.path + "/preview";
  auto text = ReadFileToString(folder + "/generation.json");
  if (!text.ok()) return ToGrpcStatus(absl::NotFoundError(absl::StrCat(req->take_id(), " has no preview yet")));
  const nlohmann::json g = nlohmann::json::parse(*text, nullptr, false);
  resp->set_take_id(req->take_id());
  resp->set_folder(folder);
  if (!g.is_discarded() && g.contains("files")) {
    for (const auto& f : g["files"]) resp->add_files(f.get<std::string>());
  }
  resp->set_generation_json(*text);
  return grpc::Status::OK;
}

}  // namespace duet
