#include "daemon/core/offload.h"

#include <fcntl.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <tuple>
#include <filesystem>
#include <set>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "daemon/core/manifest.h"
#include "daemon/core/verify.h"
#include "duet/base/checksum.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "duet/base/unique_fd.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// The idle I/O class (linux/ioprio.h, which glibc does not wrap): the disk serves the copy
// only when nothing else asks for it, under the schedulers that implement classes (BFQ).
constexpr int kIoprioWhoProcess = 1;
constexpr int kIoprioClassIdle = 3;
constexpr int kIoprioClassShift = 13;

void EnterIdlePriority() {
  const pid_t tid = static_cast<pid_t>(::syscall(SYS_gettid));
  if (::syscall(SYS_ioprio_set, kIoprioWhoProcess, tid, kIoprioClassIdle << kIoprioClassShift) != 0) {
    spdlog::warn("offload: the idle I/O class was refused ({}); copying at the default I/O priority", std::strerror(errno));
  }
  if (::setpriority(PRIO_PROCESS, static_cast<id_t>(tid), 19) != 0) {
    spdlog::warn("offload: nice 19 was refused ({})", std::strerror(errno));
  }
}

int64_t MtimeNs(const struct stat& st) { return int64_t{st.st_mtim.tv_sec} * 1'000'000'000 + st.st_mtim.tv_nsec; }

bool Cancelled(const std::atomic<bool>* cancel) { return cancel != nullptr && cancel->load(); }

// Files a take folder holds that are on their way in and not part of it yet.
bool Transient(const std::string& rel) {
  return absl::StartsWith(rel, "preview.partial/") || absl::EndsWith(rel, ".tmp") ||
         absl::EndsWith(rel, kOffloadPartSuffix);
}

// Every file of the take folder, relative, sorted, take.json left out (it goes last).
absl::StatusOr<std::vector<std::string>> SourceFiles(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  for (fs::recursive_directory_iterator it(dir, fs::directory_options::none, ec), end; !ec && it != end; it.increment(ec)) {
    if (!it->is_regular_file(ec)) continue;
    const std::string rel = fs::relative(it->path(), dir, ec).string();
    if (rel == "take.json" || rel == kReleasedFile || Transient(rel)) continue;
    out.push_back(rel);
  }
  if (ec) return absl::InternalError(absl::StrCat(dir, ": ", ec.message()));
  std::sort(out.begin(), out.end());
  return out;
}

json RecordJson(const OffloadRecord& r) {
  json files = json::array();
  for (const auto& f : r.files) {
    files.push_back({{"path", f.path}, {"bytes", f.bytes}, {"sha256", f.sha256}, {"source_mtime_ns", f.source_mtime_ns}});
  }
  return {{"take", r.take_id},          {"files", files},
          {"verified", r.verified},     {"manifest_sha256", r.manifest_sha256},
          {"verified_utc", r.verified_utc}, {"problem", r.problem}};
}

// A target that is not there is a disk not mounted (or pulled): duetd makes folders under a
// target, never the target itself.
absl::Status TargetThere(const std::string& target) {
  std::error_code ec;
  if (!fs::is_directory(target, ec)) return absl::UnavailableError(absl::StrCat("target ", target, " is not there (not mounted?)"));
  return absl::OkStatus();
}

absl::Status WriteRecord(const std::string& target, const OffloadRecord& r) {
  DUET_RETURN_IF_ERROR(TargetThere(target));
  const std::string path = OffloadRecordPath(target, r.take_id);
  std::error_code ec;
  fs::create_directories(fs::path(path).parent_path(), ec);
  if (ec) return absl::UnavailableError(absl::StrCat(fs::path(path).parent_path().string(), ": ", ec.message()));
  return WriteFileAtomically(path, RecordJson(r).dump(1) + "\n");
}

absl::Status FsyncDir(const std::string& dir) {
  UniqueFd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid()) return FileError(errno, "open", dir);
  if (::fsync(fd.get()) != 0) return FileError(errno, "fsync", dir);
  return absl::OkStatus();
}

// Reads `fd` from `offset` to its end through the throttle, hashing from 0; `sink` (may be empty)
// sees each chunk with its offset. The pages read are dropped from the cache behind.
absl::Status Stream(int fd, const std::string& path, const CopyTakeOptions& o, Sha256* sha,
                    const std::function<absl::Status(int64_t, const char*, size_t)>& sink, int64_t* total) {
  std::vector<char> buf(o.chunk_bytes);
  int64_t off = 0;
  ::posix_fadvise(fd, 0, 0, POSIX_FADV_SEQUENTIAL);
  for (;;) {
    if (Cancelled(o.cancel)) return absl::CancelledError("offload stopped");
    const ssize_t n = ::pread(fd, buf.data(), buf.size(), off);
    if (n < 0) {
      if (errno == EINTR) continue;
      return FileError(errno, "read", path);
    }
    if (n == 0) break;
    if (o.throttle != nullptr && !o.throttle->Take(n, o.cancel)) return absl::CancelledError("offload stopped");
    sha->Update(buf.data(), static_cast<size_t>(n));
    if (sink) DUET_RETURN_IF_ERROR(sink(off, buf.data(), static_cast<size_t>(n)));
    ::posix_fadvise(fd, off, n, POSIX_FADV_DONTNEED);
    off += n;
  }
  *total = off;
  return absl::OkStatus();
}

absl::StatusOr<std::string> ReadBackSha(const std::string& path, const CopyTakeOptions& o) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return FileError(errno, "open", path);
  Sha256 sha;
  int64_t n = 0;
  DUET_RETURN_IF_ERROR(Stream(fd.get(), path, o, &sha, nullptr, &n));
  return sha.FinishHex();
}

// Copies `src` to `dst` through `dst`.duet-part (appending to a part an earlier try left), then
// reads the part back; renamed into place only when both hashes agree. The source's whole-file
// SHA-256 and size in `*file`.
absl::Status CopyFile(const std::string& src, const std::string& dst, const CopyTakeOptions& o,
                      const std::function<void(int64_t)>& moved, OffloadRecord::File* file, bool* resumed) {
  UniqueFd in(::open(src.c_str(), O_RDONLY | O_CLOEXEC));
  if (!in.valid()) return FileError(errno, "open", src);
  struct stat st {};
  if (::fstat(in.get(), &st) != 0) return FileError(errno, "fstat", src);
  std::error_code ec;
  fs::create_directories(fs::path(dst).parent_path(), ec);
  if (ec) return absl::UnavailableError(absl::StrCat(fs::path(dst).parent_path().string(), ": ", ec.message()));
  const std::string part = dst + kOffloadPartSuffix;
  UniqueFd out(::open(part.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644));
  if (!out.valid()) return FileError(errno, "open", part);
  struct stat pst {};
  if (::fstat(out.get(), &pst) != 0) return FileError(errno, "fstat", part);
  // What an earlier try wrote is kept when it is no longer than the source; the read-back
  // below is what vouches for it.
  int64_t have = pst.st_size <= st.st_size ? pst.st_size : 0;
  if (pst.st_size > st.st_size && ::ftruncate(out.get(), 0) != 0) return FileError(errno, "ftruncate", part);
  *resumed = have > 0;
  Sha256 sha;
  int64_t total = 0;
  DUET_RETURN_IF_ERROR(Stream(in.get(), src, o, &sha,
                              [&](int64_t off, const char* data, size_t n) -> absl::Status {
                                const int64_t end = off + static_cast<int64_t>(n);
                                if (end > have) {
                                  const int64_t skip = std::max<int64_t>(0, have - off);
                                  size_t done = static_cast<size_t>(skip);
                                  while (done < n) {
                                    const ssize_t w = ::pwrite(out.get(), data + done, n - done, off + static_cast<int64_t>(done));
                                    if (w < 0) {
                                      if (errno == EINTR) continue;
                                      return FileError(errno, "write", part);
                                    }
                                    done += static_cast<size_t>(w);
                                  }
                                }
                                moved(static_cast<int64_t>(n));
                                return absl::OkStatus();
                              },
                              &total));
  if (::ftruncate(out.get(), total) != 0) return FileError(errno, "ftruncate", part);
  if (::fsync(out.get()) != 0) return FileError(errno, "fsync", part);
  ::posix_fadvise(out.get(), 0, 0, POSIX_FADV_DONTNEED);
  out.reset();
  const std::string source_sha = sha.FinishHex();
  DUET_ASSIGN_OR_RETURN(std::string back, ReadBackSha(part, o));
  if (back != source_sha) {
    ::unlink(part.c_str());
    return absl::DataLossError(absl::StrCat(dst, ": read back from the target it differs from the source (copied again next try)"));
  }
  const struct timespec times[2] = {st.st_atim, st.st_mtim};
  ::utimensat(AT_FDCWD, part.c_str(), times, 0);
  if (::rename(part.c_str(), dst.c_str()) != 0) return FileError(errno, "rename", part);
  DUET_RETURN_IF_ERROR(FsyncDir(fs::path(dst).parent_path().string()));
  file->bytes = total;
  file->sha256 = source_sha;
  file->source_mtime_ns = MtimeNs(st);
  return absl::OkStatus();
}

}  // namespace

std::string OffloadCopyDir(const std::string& target, const std::string& take_id) {
  return (fs::path(target) / take_id).string();
}

std::string OffloadRecordPath(const std::string& target, const std::string& take_id) {
  return (fs::path(target) / kOffloadRecordDir / (take_id + ".json")).string();
}

absl::StatusOr<std::optional<OffloadRecord>> ReadOffloadRecord(const std::string& target, const std::string& take_id) {
  const std::string path = OffloadRecordPath(target, take_id);
  std::error_code ec;
  if (!fs::exists(path, ec)) return std::optional<OffloadRecord>();
  DUET_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  const json j = json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return absl::DataLossError(absl::StrCat(path, ": not an offload record"));
  OffloadRecord r;
  try {
    r.take_id = j.at("take").get<std::string>();
    for (const json& f : j.at("files")) {
      r.files.push_back({f.at("path").get<std::string>(), f.at("bytes").get<int64_t>(), f.at("sha256").get<std::string>(),
                         f.at("source_mtime_ns").get<int64_t>()});
    }
    r.verified = j.at("verified").get<bool>();
    r.manifest_sha256 = j.at("manifest_sha256").get<std::string>();
    r.verified_utc = j.at("verified_utc").get<std::string>();
    r.problem = j.at("problem").get<std::string>();
  } catch (const json::exception& e) {
    return absl::DataLossError(absl::StrCat(path, ": ", e.what()));
  }
  if (r.take_id != take_id) return absl::DataLossError(absl::StrCat(path, ": the record of take ", r.take_id));
  return std::optional<OffloadRecord>(std::move(r));
}

bool OffloadCurrent(const std::optional<OffloadRecord>& record, const std::string& manifest_sha256) {
  return record.has_value() && record->verified && record->manifest_sha256 == manifest_sha256;
}

bool ByteThrottle::Take(int64_t bytes, const std::atomic<bool>* cancel) {
  if (rate_ <= 0) return !Cancelled(cancel);
  MonoNs until;
  {
    std::lock_guard<std::mutex> lock(mu_);
    const MonoNs now = clock_->Now();
    // Up to a tenth of a second of unused rate carries over, no more.
    next_ = std::max(next_, now - 100 * kNsPerMs);
    next_ += static_cast<int64_t>(static_cast<double>(bytes) / rate_ * 1e9);
    until = next_;
  }
  while (clock_->Now() < until) {
    if (Cancelled(cancel)) return false;
    SleepUntil(*clock_, std::min(until, clock_->Now() + 50 * kNsPerMs));
  }
  return !Cancelled(cancel);
}

absl::StatusOr<OffloadRecord> CopyTakeTo(const std::string& bundle_dir, const std::string& take_id,
                                         const std::string& target, const CopyTakeOptions& o,
                                         std::vector<std::string>* findings) {
  std::error_code ec;
  DUET_RETURN_IF_ERROR(TargetThere(target));
  // take.json as it is now: the copy is held to this one, whatever a mark writes meanwhile.
  DUET_ASSIGN_OR_RETURN(std::string manifest_text, ReadFileToString(bundle_dir + "/take.json"));
  Sha256 msha;
  msha.Update(manifest_text.data(), manifest_text.size());
  const std::string manifest_sha = msha.FinishHex();
  DUET_ASSIGN_OR_RETURN(TakeManifest manifest, ManifestFromJson(manifest_text));
  if (manifest.id != take_id) return absl::FailedPreconditionError(absl::StrCat(bundle_dir, " holds take ", manifest.id));
  DUET_ASSIGN_OR_RETURN(std::vector<std::string> files, SourceFiles(bundle_dir));

  auto old = ReadOffloadRecord(target, take_id);
  OffloadRecord record;
  record.take_id = take_id;
  std::map<std::string, OffloadRecord::File> had;
  if (old.ok() && old->has_value()) {
    for (const auto& f : (*old)->files) had[f.path] = f;
  } else if (!old.ok() && findings != nullptr) {
    findings->push_back(absl::StrCat(old.status().message(), " (made again)"));
  }
  const std::string copy = OffloadCopyDir(target, take_id);
  bool wrote = false;  // anything written to the target by this pass
  int64_t total = static_cast<int64_t>(manifest_text.size()), done = 0;
  for (const std::string& rel : files) total += static_cast<int64_t>(fs::file_size(fs::path(bundle_dir) / rel, ec));
  const auto moved = [&](int64_t n) {
    done += n;
    if (o.progress) o.progress(std::min(done, total), total);
  };
  // A take whose local copy was freed has only its take.json to bring: the files are the ones
  // the record lists, checked where they are.
  if (fs::exists(fs::path(bundle_dir) / kReleasedFile, ec)) {
    std::set<std::string> here(files.begin(), files.end());
    for (const auto& [rel, f] : had) {
      if (here.count(rel)) continue;
      const std::string dst = (fs::path(copy) / rel).string();
      struct stat dstst {};
      if (::stat(dst.c_str(), &dstst) != 0 || dstst.st_size != f.bytes) {
        return absl::DataLossError(absl::StrCat("the local copy was freed and ", dst, " is gone or changed"));
      }
      if (o.check) {
        DUET_ASSIGN_OR_RETURN(std::string sha, ReadBackSha(dst, o));
        if (sha != f.sha256) return absl::DataLossError(absl::StrCat("the local copy was freed and ", dst, " changed on the target"));
      }
      record.files.push_back(f);
    }
  }
  for (const std::string& rel : files) {
    if (Cancelled(o.cancel)) return absl::CancelledError("offload stopped");
    const std::string src = (fs::path(bundle_dir) / rel).string(), dst = (fs::path(copy) / rel).string();
    struct stat sst {}, dstst {};
    if (::stat(src.c_str(), &sst) != 0) return FileError(errno, "stat", src);
    auto it = had.find(rel);
    const bool on_target = ::stat(dst.c_str(), &dstst) == 0;
    if (it != had.end() && on_target && it->second.bytes == sst.st_size && it->second.source_mtime_ns == MtimeNs(sst)) {
      bool same = dstst.st_size == sst.st_size && MtimeNs(dstst) == MtimeNs(sst);
      if (same && o.check) {
        DUET_ASSIGN_OR_RETURN(std::string sha, ReadBackSha(dst, o));
        same = sha == it->second.sha256;
      } else {
        moved(sst.st_size);
      }
      if (same) {
        record.files.push_back(it->second);
        continue;
      }
      if (findings != nullptr) findings->push_back(absl::StrCat("changed on the target: ", rel, " (copied again)"));
      ::unlink(dst.c_str());
    } else if (on_target && findings != nullptr && it == had.end()) {
      findings->push_back(absl::StrCat("on the target but not in its record: ", rel, " (copied again)"));
    }
    bool resumed = false;
    OffloadRecord::File f;
    f.path = rel;
    absl::Status s = TargetThere(target);
    if (s.ok()) s = CopyFile(src, dst, o, moved, &f, &resumed);
    if (resumed && findings != nullptr) findings->push_back(absl::StrCat("resumed ", rel));
    if (!s.ok()) {
      record.problem = std::string(s.message());
      (void)WriteRecord(target, record);
      return s;
    }
    record.files.push_back(std::move(f));
    wrote = true;
    DUET_RETURN_IF_ERROR(WriteRecord(target, record));
  }
  // take.json last, from the bytes read at the start.
  {
    const std::string dst = copy + "/take.json";
    std::string on_target;
    if (auto t = ReadFileToString(dst); t.ok()) on_target = std::move(*t);
    if (on_target != manifest_text) {
      if (!on_target.empty() && OffloadCurrent(old.ok() ? *old : std::nullopt, manifest_sha) && findings != nullptr) {
        findings->push_back("changed on the target: take.json (copied again)");
      }
      DUET_RETURN_IF_ERROR(TargetThere(target));
      fs::create_directories(copy, ec);
      DUET_RETURN_IF_ERROR(WriteFileAtomically(dst, manifest_text));
      wrote = true;
    }
    moved(static_cast<int64_t>(manifest_text.size()));
  }
  // Nothing written, every file as the record has it, the record verified against this very
  // take.json: the copy was verified already; reading it all again is what --check is for.
  if (!wrote && !o.check && old.ok() && OffloadCurrent(*old, manifest_sha) && (*old)->files == record.files) return **old;
  DUET_ASSIGN_OR_RETURN(VerifyReport report, VerifyBundle(copy));
  record.manifest_sha256 = manifest_sha;
  record.verified = report.ok;
  record.problem = report.ok ? "" : (report.problems.empty() ? report.state : report.problems.front());
  if (report.ok) record.verified_utc = UtcAt((o.clock != nullptr ? o.clock : SystemClock::Get())->UtcNs());
  DUET_RETURN_IF_ERROR(WriteRecord(target, record));
  return record;
}

Offloader::Offloader(OffloadOptions options, const Clock* clock, Listener listener, std::function<void()> when_idle)
    : options_(std::move(options)),
      clock_(clock),
      listener_(std::move(listener)),
      when_idle_(std::move(when_idle)),
      throttle_(clock, options_.max_bytes_per_s) {
  worker_ = StartClockThread(clock_, [this] { Run(); });
}

Offloader::~Offloader() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
  }
  clock_->NotifyAll(cv_);
  if (worker_.joinable()) worker_.join();
}

void Offloader::Queue(const std::string& take_id, const std::string& bundle_dir, bool check) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const std::string& target : options_.targets) {
      if (queued_.count({take_id, target})) {
        auto it = std::find_if(jobs_.begin(), jobs_.end(),
                               [&](const Job& j) { return j.take_id == take_id && j.target == target; });
        it->check = it->check || check;
        it->bundle_dir = bundle_dir;
        it->not_before = 0;  // asked for now: no more waiting out a retry
        continue;
      }
      queued_.insert({take_id, target});
      jobs_.push_back({take_id, bundle_dir, target, check, 0, 0});
      OffloadStatus& st = status_[take_id][target];
      st.target = target;
      if (st.state != "copying") {
        st.state = "pending";
        st.updated_utc = UtcAt(clock_->UtcNs());
      }
    }
  }
  clock_->NotifyAll(cv_);
}

std::vector<OffloadStatus> Offloader::StatusOf(const std::string& take_id) const {
  std::lock_guard<std::mutex> lock(mu_);
  std::vector<OffloadStatus> out;
  auto it = status_.find(take_id);
  if (it == status_.end()) return out;
  for (const std::string& target : options_.targets) {
    if (auto s = it->second.find(target); s != it->second.end()) out.push_back(s->second);
  }
  return out;
}

size_t Offloader::Pending() const {
  std::lock_guard<std::mutex> lock(mu_);
  return jobs_.size() + (busy_ ? 1 : 0);
}

bool Offloader::WaitIdle(int timeout_ms) const {
  const MonoNs deadline = clock_->Now() + int64_t{timeout_ms} * kNsPerMs;
  std::unique_lock<std::mutex> lock(mu_);
  return WaitUntilOr(*clock_, lock, cv_, deadline, [&] { return jobs_.empty() && !busy_; });
}

void Offloader::Set(const std::string& take_id, OffloadStatus status) {
  status.updated_utc = UtcAt(clock_->UtcNs());
  bool changed;
  {
    std::lock_guard<std::mutex> lock(mu_);
    OffloadStatus& st = status_[take_id][status.target];
    // Progress alone is not news for the listener (the catalog, the events).
    changed = st.state != status.state || st.detail != status.detail;
    st = status;
  }
  if (changed && listener_) listener_(take_id, status);
}

void Offloader::Run() {
  if (options_.idle_io) EnterIdlePriority();
  for (;;) {
    Job job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      for (;;) {
        if (stop_) return;
        const MonoNs now = clock_->Now();
        auto ready = std::find_if(jobs_.begin(), jobs_.end(), [&](const Job& j) { return j.not_before <= now; });
        if (ready != jobs_.end()) {
          job = *ready;
          jobs_.erase(ready);
          queued_.erase({job.take_id, job.target});
          busy_ = true;
          break;
        }
        // Also once a minute while nothing comes (the disk fills with takes, not copies).
        if (when_idle_ && now - last_idle_ >= 60 * kNsPerSecond) idle_due_ = true;
        if (idle_due_ && when_idle_) {
          idle_due_ = false;
          last_idle_ = now;
          busy_ = true;
          lock.unlock();
          when_idle_();
          lock.lock();
          busy_ = false;
          continue;
        }
        MonoNs wake = now + 60 * kNsPerSecond;
        for (const Job& j : jobs_) wake = std::min(wake, j.not_before);
        clock_->NotifyAll(cv_);  // WaitIdle's waiters: nothing is copying now
        clock_->WaitUntil(lock, cv_, wake);
      }
    }
    OffloadStatus st;
    st.target = job.target;
    st.state = "copying";
    Set(job.take_id, st);
    CopyTakeOptions co;
    co.check = job.check;
    co.throttle = &throttle_;
    co.chunk_bytes = options_.chunk_bytes;
    co.cancel = &stop_;
    co.clock = clock_;
    co.progress = [&](int64_t done, int64_t total) {
      std::lock_guard<std::mutex> lock(mu_);
      OffloadStatus& s = status_[job.take_id][job.target];
      s.bytes_done = done;
      s.bytes_total = total;
    };
    std::vector<std::string> findings;
    auto r = CopyTakeTo(job.bundle_dir, job.take_id, job.target, co, &findings);
    for (const std::string& f : findings) spdlog::warn("offload: take {} on {}: {}", job.take_id, job.target, f);
    {
      std::lock_guard<std::mutex> lock(mu_);
      st.bytes_done = status_[job.take_id][job.target].bytes_done;
      st.bytes_total = status_[job.take_id][job.target].bytes_total;
    }
    st.detail = findings.empty() ? "" : findings.back();
    const bool stopping = stop_.load();
    if (r.ok() && r->verified) {
      st.state = "verified";
      spdlog::info("offload: take {} verified on {} ({} files)", job.take_id, job.target, r->files.size() + 1);
    } else if (!stopping) {
      st.state = "failed";
      st.detail = r.ok() ? absl::StrCat("the copy does not verify: ", r->problem) : std::string(r.status().message());
      const double delay_s = std::min(options_.retry_max_s, options_.retry_min_s * std::pow(2.0, job.attempts));
      spdlog::warn("offload: take {} on {}: {}; tried again in {:.0f} s", job.take_id, job.target, st.detail, delay_s);
      std::lock_guard<std::mutex> lock(mu_);
      job.attempts++;
      job.not_before = clock_->Now() + static_cast<int64_t>(delay_s * 1e9);
      // A Queue() for the same take meanwhile already stands for it.
      if (queued_.insert({job.take_id, job.target}).second) jobs_.push_back(job);
    } else {
      st.state = "pending";  // the daemon stops: the next start resumes it
    }
    Set(job.take_id, st);
    {
      std::lock_guard<std::mutex> lock(mu_);
      busy_ = false;
      idle_due_ = true;
    }
    clock_->NotifyAll(cv_);
  }
}

std::vector<std::string> FreeableTakes(std::vector<FreeCandidate> candidates, int64_t free_bytes,
                                       int64_t free_below_bytes, const std::string& current_session) {
  std::vector<std::string> out;
  if (free_bytes >= free_below_bytes) return out;
  std::sort(candidates.begin(), candidates.end(), [](const FreeCandidate& a, const FreeCandidate& b) {
    return std::tie(a.list_order, a.take_id) < std::tie(b.list_order, b.take_id);
  });
  for (const FreeCandidate& c : candidates) {
    if (free_bytes >= free_below_bytes) break;
    if (!c.verified_everywhere || c.session == current_session) continue;
    out.push_back(c.take_id);
    free_bytes += c.bytes;
  }
  return out;
}

}  // namespace duet
