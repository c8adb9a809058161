#pragma once
// duetd's preview jobs: when a take finalizes, its bundle's export/ (both actors' audio, the
// recorded placement, actions) goes to the generator on one worker thread, and the take gains
// preview/ (generator/render/preview.h). Capture never waits for it: the worker runs at a
// lower CPU priority with one LibTorch thread, jobs queue behind the running one (bounded;
// the oldest queued job is dropped and counted when full), and any job can be cancelled.
// The job id is the take id.

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "daemon/core/studio.h"
#include "generator/generator.h"

namespace duet {

struct PreviewOptions {
  uint64_t seed = 1;
  int body_steps = 20;
  int face_steps = 20;
  size_t max_queued = 8;
  bool automatic = true;  // a job for every take that completes
  int nice = 10;          // added to the worker thread's nice value
};

enum class JobState { kQueued = 1, kRunning, kDone, kFailed, kCancelled };

struct PreviewJob {
  std::string take_id;
  std::string take_dir;
  JobState state = JobState::kQueued;
  double progress = 0;
  std::string stage = "queued";
  std::string error;
  std::vector<std::string> files;
  uint64_t seed = 1;
  int body_steps = 20, face_steps = 20;
  double elapsed_seconds = 0;
  uint32_t queue_position = 0;
  uint64_t version = 0;  // bumps on every change
  bool terminal() const { return state == JobState::kDone || state == JobState::kFailed || state == JobState::kCancelled; }
};

class PreviewWorker {
 public:
  // `generator` may be null: jobs then fail with the reason in `unavailable`.
  PreviewWorker(Studio* studio, std::unique_ptr<gen::Generator> generator, PreviewOptions options,
                std::string unavailable = "");
  ~PreviewWorker();
  PreviewWorker(const PreviewWorker&) = delete;
  PreviewWorker& operator=(const PreviewWorker&) = delete;

  // Queues a job for a finished take. ALREADY_EXISTS when it has a preview (unless
  // `regenerate`) or a job queued or running; FAILED_PRECONDITION when no generator.
  // Whether the take already has a preview (regenerating over it deletes it).
  bool HasPreviewOf(const std::string& take_id) const;
  absl::StatusOr<PreviewJob> Enqueue(const std::string& take_id, bool regenerate, uint64_t seed = 0,
                                     int body_steps = 0, int face_steps = 0);
  absl::StatusOr<PreviewJob> Cancel(const std::string& take_id);
  std::optional<PreviewJob> Job(const std::string& take_id) const;
  // Waits until the job's version exceeds `after_version` or `timeout_ms` passes; nullopt for
  // an unknown job or once shutting down with nothing new.
  std::optional<PreviewJob> WaitForChange(const std::string& take_id, uint64_t after_version, int timeout_ms) const;
  // Waits for the job to end (tests, tools).
  std::optional<PreviewJob> WaitForJob(const std::string& take_id, int timeout_ms) const;
  uint64_t dropped() const { return dropped_.load(); }
  bool available() const { return generator_ != nullptr; }
  const std::string& unavailable_reason() const { return unavailable_; }
  // Cancels the running job, drops the queue and joins the threads.
  void Shutdown();

 private:
  void Run();
  void Watch();
  void Update(const std::string& take_id, const std::function<void(PreviewJob&)>& change);
  absl::Status Execute(PreviewJob job);

  Studio* studio_;
  std::unique_ptr<gen::Generator> generator_;
  const PreviewOptions options_;
  const std::string unavailable_;
  std::shared_ptr<EventBus::Subscription> events_;

  mutable std::mutex mu_;
  mutable std::condition_variable cv_;
  std::map<std::string, PreviewJob> jobs_;
  std::deque<std::string> queue_;
  std::atomic<bool> cancel_running_{false};
  std::string running_;
  bool stopping_ = false;
  std::atomic<uint64_t> dropped_{0};
  std::thread worker_, watcher_;
};

}  // namespace duet
