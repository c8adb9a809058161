#include "daemon/preview/preview_worker.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "daemon/core/verify.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "generator/render/preview.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

bool HasPreview(const std::string& dir) {
  std::error_code ec;
  return fs::exists(dir + "/preview/generation.json", ec);
}

}  // namespace

PreviewWorker::PreviewWorker(Studio* studio, std::unique_ptr<gen::Generator> generator, PreviewOptions options,
                             std::string unavailable)
    : studio_(studio), generator_(std::move(generator)), options_(options), unavailable_(std::move(unavailable)) {
  if (options_.automatic && generator_ != nullptr) events_ = studio_->events().Subscribe(64);
  worker_ = std::thread([this] { Run(); });
  if (events_) watcher_ = std::thread([this] { Watch(); });
}

PreviewWorker::~PreviewWorker() { Shutdown(); }

void PreviewWorker::Shutdown() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_ && !worker_.joinable()) return;
    stopping_ = true;
    cancel_running_ = true;
    for (const std::string& id : queue_) {
      PreviewJob& j = jobs_[id];
      j.state = JobState::kCancelled;
      j.stage = "cancelled";
      j.error = "daemon shutting down";
      ++j.version;
    }
    queue_.clear();
  }
  cv_.notify_all();
  if (worker_.joinable()) worker_.join();
  if (watcher_.joinable()) watcher_.join();
}

void PreviewWorker::Watch() {
  while (true) {
    uint64_t dropped = 0;
    std::optional<StudioEvent> e = events_->Next(500, &dropped);
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stopping_) return;
    }
    if (!e) {
      if (events_->closed()) return;
      continue;
    }
    if (e->type != StudioEvent::Type::kTakeChanged || e->take.state != TakeState::kComplete) continue;
    auto job = Enqueue(e->take.id, false);
    if (job.ok()) spdlog::info("preview of {} queued", e->take.id);
    else if (job.status().code() != absl::StatusCode::kAlreadyExists) spdlog::warn("preview of {}: {}", e->take.id, std::string(job.status().message()));
  }
}

bool PreviewWorker::HasPreviewOf(const std::string& take_id) const {
  auto take = studio_->GetTake(take_id);
  return take.ok() && HasPreview(take->first.path);
}

absl::StatusOr<PreviewJob> PreviewWorker::Enqueue(const std::string& take_id, bool regenerate, uint64_t seed,
                                                  int body_steps, int face_steps) {
  if (generator_ == nullptr) return absl::FailedPreconditionError(absl::StrCat("no preview generator: ", unavailable_));
  DUET_ASSIGN_OR_RETURN(auto take, studio_->GetTake(take_id));
  const TakeState st = take.first.state;
  if (st != TakeState::kComplete && st != TakeState::kRecovered) {
    return absl::FailedPreconditionError(absl::StrCat(take_id, " is ", TakeStateName(st), "; previews are made of finished takes"));
  }
  const std::string dir = take.first.path;
  std::error_code ec;
  if (!fs::exists(dir + "/export/scenario.json", ec)) return absl::FailedPreconditionError(absl::StrCat(take_id, " has no export/ to generate from"));
  std::lock_guard<std::mutex> lock(mu_);
  if (stopping_) return absl::UnavailableError("daemon shutting down");
  auto it = jobs_.find(take_id);
  if (it != jobs_.end() && !it->second.terminal()) return absl::AlreadyExistsError(absl::StrCat(take_id, ": a preview job is already ", it->second.stage));
  if (!regenerate && HasPreview(dir)) return absl::AlreadyExistsError(absl::StrCat(take_id, " already has a preview (regenerate to replace it)"));
  if (queue_.size() >= options_.max_queued) {
    PreviewJob& oldest = jobs_[queue_.front()];
    oldest.state = JobState::kCancelled;
    oldest.stage = "cancelled";
    oldest.error = "dropped: preview queue full";
    ++oldest.version;
    queue_.pop_front();
    ++dropped_;
  }
  PreviewJob j;
  j.take_id = take_id;
  j.take_dir = dir;
  j.seed = seed != 0 ? seed : options_.seed;
  j.body_steps = body_steps > 0 ? body_steps : options_.body_steps;
  j.face_steps = face_steps > 0 ? face_steps : options_.face_steps;
  j.version = it != jobs_.end() ? it->second.version + 1 : 1;
  j.queue_position = static_cast<uint32_t>(queue_.size() + (running_.empty() ? 0 : 1));
  jobs_[take_id] = j;
  queue_.push_back(take_id);
  cv_.notify_all();
  return j;
}

absl::StatusOr<PreviewJob> PreviewWorker::Cancel(const std::string& take_id) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = jobs_.find(take_id);
  if (it == jobs_.end()) return absl::NotFoundError(absl::StrCat("no preview job for ", take_id));
  PreviewJob& j = it->second;
  if (j.terminal()) return j;
  if (running_ == take_id) {
    cancel_running_ = true;  // the worker marks it cancelled when the sampler stops
    return j;
  }
  std::erase(queue_, take_id);
  j.state = JobState::kCancelled;
  j.stage = "cancelled";
  ++j.version;
  cv_.notify_all();
  return j;
}

std::optional<PreviewJob> PreviewWorker::Job(const std::string& take_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = jobs_.find(take_id);
  if (it == jobs_.end()) return std::nullopt;
  PreviewJob j = it->second;
  if (j.state == JobState::kQueued) {
    j.queue_position = static_cast<uint32_t>(std::find(queue_.begin(), queue_.end(), take_id) - queue_.begin() + (running_.empty() ? 0 : 1));
  }
  return j;
}

std::optional<PreviewJob> PreviewWorker::WaitForChange(const std::string& take_id, uint64_t after, int timeout_ms) const {
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] {
    auto it = jobs_.find(take_id);
    return stopping_ || (it != jobs_.end() && it->second.version > after);
  });
  auto it = jobs_.find(take_id);
  if (it == jobs_.end() || (stopping_ && it->second.version <= after)) return std::nullopt;
  return it->second;
}

std::optional<PreviewJob> PreviewWorker::WaitForJob(const std::string& take_id, int timeout_ms) const {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  std::unique_lock<std::mutex> lock(mu_);
  cv_.wait_until(lock, deadline, [&] {
    auto it = jobs_.find(take_id);
    return it != jobs_.end() && it->second.terminal();
  });
  auto it = jobs_.find(take_id);
  if (it == jobs_.end()) return std::nullopt;
  return it->second;
}

void PreviewWorker::Update(const std::string& take_id, const std::function<void(PreviewJob&)>& change) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    PreviewJob& j = jobs_[take_id];
    change(j);
    ++j.version;
  }
  cv_.notify_all();
}

void PreviewWorker::Run() {
  // Below capture: a higher nice value for this thread, and one LibTorch thread.
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), options_.nice);
  if (generator_ != nullptr) generator_->SetThreads(1);
  while (true) {
    PreviewJob job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      cv_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      job = jobs_[queue_.front()];
      queue_.pop_front();
      running_ = job.take_id;
      cancel_running_ = false;
      PreviewJob& j = jobs_[job.take_id];
      j.state = JobState::kRunning;
      j.stage = "loading";
      j.queue_position = 0;
      ++j.version;
    }
    cv_.notify_all();
    const auto start = std::chrono::steady_clock::now();
    absl::Status s = Execute(job);
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    Update(job.take_id, [&](PreviewJob& j) {
      j.elapsed_seconds = elapsed;
      if (s.ok()) {
        j.state = JobState::kDone;
        j.stage = "done";
        j.progress = 1;
      } else if (s.code() == absl::StatusCode::kCancelled) {
        j.state = JobState::kCancelled;
        j.stage = "cancelled";
      } else {
        j.state = JobState::kFailed;
        j.stage = "failed";
        j.error = std::string(s.message());
      }
    });
    if (s.ok()) spdlog::info("preview of {} written in {:.1f} s", job.take_id, elapsed);
    else spdlog::warn("preview of {}: {}", job.take_id, std::string(s.message()));
    std::lock_guard<std::mutex> lock(mu_);
    running_.clear();
  }
}

absl::Status PreviewWorker::Execute(PreviewJob job) {
  gen::LoadOptions lo;
  DUET_ASSIGN_OR_RETURN(gen::Example input, gen::LoadBundle(job.take_dir, lo));
  DUET_ASSIGN_OR_RETURN(std::string scen_text, ReadFileToString(job.take_dir + "/export/scenario.json"));
  const nlohmann::json scen = nlohmann::json::parse(scen_text, nullptr, false);
  if (scen.is_discarded()) return absl::DataLossError(job.take_dir + "/export/scenario.json is not JSON");
  DUET_ASSIGN_OR_RETURN(FrameRate rate, FrameRate::Parse(scen.value("house_rate", "30")));
  DUET_ASSIGN_OR_RETURN(Timecode start, Timecode::Parse(scen.value("start_timecode", "00:00:00:00"), rate));
  std::array<gen::Placement, 2> placement = gen::DefaultPlacement();
  for (size_t i = 0; i < 2; ++i) {
    if (!input.actors[i].bvh.empty()) placement[i] = gen::PlacementFromFrame(input.skeleton, input.actors[i].bvh[0]);
  }
  gen::GenerateOptions o;
  o.seed = job.seed;
  o.body_steps = job.body_steps;
  o.face_steps = job.face_steps;
  o.cancel = &cancel_running_;
  auto last = std::chrono::steady_clock::now();
  o.progress = [&](double f, const std::string& stage) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::milliseconds(100) && f < 1) return;
    last = now;
    Update(job.take_id, [&](PreviewJob& j) {
      j.progress = f * 0.97;
      j.stage = stage;
    });
  };
  DUET_ASSIGN_OR_RETURN(gen::GenerateResult result, generator_->Generate(input, placement, o));
  Update(job.take_id, [](PreviewJob& j) { j.stage = "writing"; });
  const gen::ModelInfo info = generator_->Info();
  nlohmann::json generation = {{"take", job.take_id}, {"body_model", info.body_path}, {"face_model", info.face_path},
                               {"body", info.body_summary}, {"face", info.face_summary}, {"seed", job.seed},
                               {"body_steps", job.body_steps}, {"face_steps", job.face_steps}, {"eta", 0.0},
                               {"window", o.window}, {"overlap", o.overlap}, {"placement", "recorded frame 0"}};
  // Written beside, then swapped in, so a cancelled or failed job leaves the old preview.
  const std::string partial = job.take_dir + "/preview.partial", final_dir = job.take_dir + "/preview";
  std::error_code ec;
  fs::remove_all(partial, ec);
  DUET_ASSIGN_OR_RETURN(std::vector<std::string> files, gen::WritePreview(partial, result, input, start.frames(), rate, generation,
                                                                                  scen.value("frames", int64_t{0})));
  // What `take verify` checks the preview against (bundle-format.md): written inside the folder
  // before the swap, so the preview and its digests appear together.
  nlohmann::json digests = {{"take", job.take_id}, {"files", nlohmann::json::array()}};
  for (const std::string& f : files) {
    DUET_ASSIGN_OR_RETURN(std::string sha, Sha256File(partial + "/" + f));
    digests["files"].push_back({{"file", f}, {"bytes", fs::file_size(partial + "/" + f)}, {"sha256", sha}});
  }
  DUET_RETURN_IF_ERROR(WriteFileAtomically(partial + "/" + std::string(kPreviewDigestsFile), digests.dump(2) + "\n"));
  fs::remove_all(final_dir, ec);
  fs::rename(partial, final_dir, ec);
  if (ec) return absl::InternalError(absl::StrCat(final_dir, ": ", ec.message()));
  Update(job.take_id, [&](PreviewJob& j) { j.files = files; });
  studio_->QueueOffload(job.take_id);  // the copies on the offload targets get the preview too
  return absl::OkStatus();
}

}  // namespace duet
