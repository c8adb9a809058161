#include "duet/base/file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <chrono>
#include <filesystem>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"

namespace duet {

namespace {
constexpr int64_t kSmallWrite = 64 << 10;

int64_t SteadyNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
}  // namespace

WriteProfile& ProcessWriteProfile() {
  static WriteProfile profile;
  return profile;
}

ProfileScope::ProfileScope(std::atomic<int64_t>* counter) : counter_(counter), start_ns_(SteadyNs()) {}
ProfileScope::~ProfileScope() { counter_->fetch_add(SteadyNs() - start_ns_, std::memory_order_relaxed); }

bool WriteBudget::Take(int64_t n) {
  const bool big = n >= kSmallWrite;
  const Clock& clock = clock_ != nullptr ? *clock_ : *SystemClock::Get();
  if (latency_ns_ > 0) SleepUntil(clock, clock.Now() + latency_ns_);
  if (bytes_per_s_ > 0) {
    // One queue for the whole "disk": reserve this write's slot, then wait for it.
    int64_t until = 0;
    {
      std::lock_guard<std::mutex> lock(rate_mu_);
      const int64_t now = clock.Now();
      const int64_t takes = static_cast<int64_t>(static_cast<double>(n) * 1e9 / bytes_per_s_);
      next_free_ns_ = std::max(next_free_ns_, now) + takes;
      until = next_free_ns_;
    }
    // Like the kernel's dirty-page throttling, the heavy writer waits: a small write takes its
    // share of the bandwidth without waiting for the big ones queued before it.
    if (big) SleepUntil(clock, until);
  }
  int64_t cur = remaining_.load();
  while (true) {
    if (cur < 0) return true;
    if (cur < n) {
      remaining_.store(0);
      return false;
    }
    if (remaining_.compare_exchange_weak(cur, cur - n)) return true;
  }
}

void WriteBudget::Grant(int64_t n) {
  int64_t cur = remaining_.load();
  while (cur >= 0 && !remaining_.compare_exchange_weak(cur, cur + n)) {
  }
}

absl::Status FileError(int error_number, std::string_view call, std::string_view path) {
  const std::string what = absl::StrCat(std::string(call), "(", std::string(path), ")");
  if (error_number == ENOSPC || error_number == EDQUOT) {
    return absl::ResourceExhaustedError(absl::StrCat(what, ": disk full (", strerror(error_number), ")"));
  }
  return absl::ErrnoToStatus(error_number, what);
}

// Direct mode's buffer: the file from `offset` (a whole block) on, `size` bytes of it.
struct WritableFile::Stage {
  static constexpr size_t kBlock = 4096;        // O_DIRECT's alignment of memory, offset, length
  static constexpr size_t kCapacity = 4 << 20;  // bytes staged before whole blocks go out
  UniqueFd fd;                                  // the same file opened with O_DIRECT
  std::unique_ptr<uint8_t, decltype(&std::free)> buffer{nullptr, &std::free};
  int64_t offset = 0;
  size_t size = 0;
};

WritableFile::WritableFile(UniqueFd fd, std::string path, std::shared_ptr<WriteBudget> budget, int64_t size,
                           bool hash)
    : fd_(std::move(fd)), path_(std::move(path)), budget_(std::move(budget)), size_(size),
      sha_(hash ? std::make_unique<Sha256>() : nullptr) {}

// Nothing to flush: every append that succeeded wrote all it staged.
WritableFile::~WritableFile() = default;

absl::StatusOr<std::unique_ptr<WritableFile>> WritableFile::Create(
    const std::string& path, std::shared_ptr<WriteBudget> budget, bool direct) {
  // O_NOFOLLOW: a symlink planted where a bundle file goes is an error, never a way out of it.
  UniqueFd fd(::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644));
  if (!fd.valid()) return FileError(errno, "open", path);
  std::unique_ptr<WritableFile> f(new WritableFile(std::move(fd), path, std::move(budget), 0, true));
  if (direct) {
    auto stage = std::make_unique<Stage>();
    stage->fd = UniqueFd(::open(path.c_str(), O_WRONLY | O_DIRECT | O_CLOEXEC | O_NOFOLLOW));
    void* buffer = nullptr;
    if (stage->fd.valid() && ::posix_memalign(&buffer, Stage::kBlock, Stage::kCapacity) == 0) {
      stage->buffer.reset(static_cast<uint8_t*>(buffer));
      f->stage_ = std::move(stage);
    }
  }
  return f;
}

absl::Status WritableFile::FlushStage() {
  Stage& st = *stage_;
  const size_t whole = st.size & ~(Stage::kBlock - 1);
  size_t done = 0;
  while (done < whole) {
    const ssize_t n = ::pwrite(st.fd.get(), st.buffer.get() + done, whole - done, st.offset + static_cast<off_t>(done));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EINVAL) break;  // no O_DIRECT here after all: the rest goes plainly
    if (n < 0) return FileError(errno, "write", path_);
    done += static_cast<size_t>(n);
    if (done % Stage::kBlock != 0) break;  // a short write off the block grid: the rest goes plainly
  }
  // The rest (the partial block, or what O_DIRECT refused) through the page cache.
  for (size_t plain = done; plain < st.size;) {
    const ssize_t n = ::pwrite(fd_.get(), st.buffer.get() + plain, st.size - plain, st.offset + static_cast<off_t>(plain));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return FileError(errno, "write", path_);
    plain += static_cast<size_t>(n);
  }
  // Keep the partial block: the next flush writes it again whole.
  const size_t keep_from = st.size & ~(Stage::kBlock - 1);
  std::memmove(st.buffer.get(), st.buffer.get() + keep_from, st.size - keep_from);
  st.offset += static_cast<int64_t>(keep_from);
  st.size -= keep_from;
  return absl::OkStatus();
}

absl::Status WritableFile::LeaveDirect() {
  // Every append that succeeded wrote all it staged (its partial block too), so the buffer
  // holds nothing the file lacks, except what a failed append left, which its caller cuts off
  // (a flush here could fail again on a full disk and keep a truncation from happening).
  stage_.reset();
  return absl::OkStatus();
}

void WritableFile::Hash(int64_t offset, std::initializer_list<std::string_view> pieces) {
  if (sha_ == nullptr) return;
  if (digest_ || offset != hashed_) {
    // Rewriting what the hash covers, or writing past a hole: no longer append-only.
    sha_.reset();
    return;
  }
  ProfileScope timed(&ProcessWriteProfile().hash_ns);
  for (std::string_view p : pieces) {
    sha_->Update(p.data(), p.size());
    hashed_ += static_cast<int64_t>(p.size());
  }
}

std::optional<std::string> WritableFile::ContentSha256() {
  if (digest_) return digest_;
  if (sha_ == nullptr || hashed_ != size_) return std::nullopt;
  digest_ = sha_->FinishHex();
  return digest_;
}

absl::StatusOr<std::unique_ptr<WritableFile>> WritableFile::OpenExisting(const std::string& path) {
  UniqueFd fd(::open(path.c_str(), O_RDWR | O_CLOEXEC | O_NOFOLLOW));
  if (!fd.valid()) return FileError(errno, "open", path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) return FileError(errno, "fstat", path);
  return std::unique_ptr<WritableFile>(new WritableFile(std::move(fd), path, nullptr, st.st_size, false));
}

absl::Status WritableFile::WriteAt(int64_t offset, const void* data, size_t size) {
  DUET_RETURN_IF_ERROR(LeaveDirect());
  const int64_t grow = std::max<int64_t>(0, offset + static_cast<int64_t>(size) - size_);
  if (budget_ != nullptr && grow > 0 && !budget_->Take(grow)) {
    return FileError(ENOSPC, "write", path_);
  }
  const auto* p = static_cast<const uint8_t*>(data);
  size_t done = 0;
  ProfileScope timed(&ProcessWriteProfile().write_ns);
  ProcessWriteProfile().bytes.fetch_add(static_cast<int64_t>(size), std::memory_order_relaxed);
  while (done < size) {
    const ssize_t n = ::pwrite(fd_.get(), p + done, size - done, offset + static_cast<off_t>(done));
    if (n < 0) {
      if (errno == EINTR) continue;
      size_ = std::max<int64_t>(size_, offset + static_cast<int64_t>(done));
      return FileError(errno, "write", path_);
    }
    done += static_cast<size_t>(n);
  }
  size_ = std::max<int64_t>(size_, offset + static_cast<int64_t>(size));
  Hash(offset, {std::string_view(static_cast<const char*>(data), size)});
  return absl::OkStatus();
}

absl::Status WritableFile::Append(const void* data, size_t size) {
  if (stage_ != nullptr) return AppendV({std::string_view(static_cast<const char*>(data), size)});
  return WriteAt(size_, data, size);
}

absl::Status WritableFile::AppendV(std::initializer_list<std::string_view> pieces) {
  size_t total = 0;
  for (std::string_view p : pieces) total += p.size();
  if (budget_ != nullptr && total > 0 && !budget_->Take(static_cast<int64_t>(total))) {
    return FileError(ENOSPC, "write", path_);
  }
  const int64_t offset = size_;
  if (stage_ != nullptr) {
    ProfileScope timed(&ProcessWriteProfile().write_ns);
    ProcessWriteProfile().bytes.fetch_add(static_cast<int64_t>(total), std::memory_order_relaxed);
    for (std::string_view p : pieces) {
      while (!p.empty()) {
        if (stage_->size == Stage::kCapacity) {
          if (absl::Status s = FlushStage(); !s.ok()) {
            size_ = stage_->offset + static_cast<int64_t>(stage_->size);
            return s;
          }
        }
        const size_t n = std::min(p.size(), Stage::kCapacity - stage_->size);
        std::memcpy(stage_->buffer.get() + stage_->size, p.data(), n);
        stage_->size += n;
        size_ += static_cast<int64_t>(n);
        p.remove_prefix(n);
      }
    }
    // Out before returning, as a plain write would be: nothing appended waits in this process.
    DUET_RETURN_IF_ERROR(FlushStage());
    Hash(offset, pieces);
    return absl::OkStatus();
  }
  std::vector<iovec> iov;
  for (std::string_view p : pieces) {
    if (!p.empty()) iov.push_back({const_cast<char*>(p.data()), p.size()});
  }
  size_t done = 0, first = 0;
  ProfileScope timed(&ProcessWriteProfile().write_ns);
  ProcessWriteProfile().bytes.fetch_add(static_cast<int64_t>(total), std::memory_order_relaxed);
  while (done < total) {
    const ssize_t n = ::pwritev(fd_.get(), iov.data() + first, static_cast<int>(iov.size() - first),
                                offset + static_cast<off_t>(done));
    if (n < 0) {
      if (errno == EINTR) continue;
      size_ = std::max<int64_t>(size_, offset + static_cast<int64_t>(done));
      return FileError(errno, "write", path_);
    }
    done += static_cast<size_t>(n);
    // Skip the pieces written whole; trim the one written in part.
    size_t left = static_cast<size_t>(n);
    while (first < iov.size() && left >= iov[first].iov_len) left -= iov[first++].iov_len;
    if (first < iov.size() && left > 0) {
      iov[first].iov_base = static_cast<char*>(iov[first].iov_base) + left;
      iov[first].iov_len -= left;
    }
  }
  size_ = offset + static_cast<int64_t>(total);
  Hash(offset, pieces);
  return absl::OkStatus();
}

absl::StatusOr<size_t> WritableFile::ReadAt(int64_t offset, void* data, size_t size) const {
  // Direct mode: everything appended is written already (FlushStage before each append returns).
  for (;;) {
    const ssize_t n = ::pread(fd_.get(), data, size, offset);
    if (n >= 0) return static_cast<size_t>(n);
    if (errno != EINTR) return FileError(errno, "read", path_);
  }
}

absl::Status WritableFile::Sync() {
  ProfileScope timed(&ProcessWriteProfile().sync_ns);
  if (::fdatasync(fd_.get()) != 0) return FileError(errno, "fdatasync", path_);
  return absl::OkStatus();
}

absl::Status WritableFile::Truncate(int64_t size) {
  DUET_RETURN_IF_ERROR(LeaveDirect());
  if (::ftruncate(fd_.get(), size) != 0) return FileError(errno, "ftruncate", path_);
  size_ = size;
  if (size < hashed_) sha_.reset();  // cut into what the hash covers
  return absl::OkStatus();
}

absl::Status WriteFileAtomically(const std::string& path, std::string_view content) {
  const std::string tmp = path + ".tmp";
  {
    UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC | O_NOFOLLOW, 0644));
    if (!fd.valid()) return FileError(errno, "open", tmp);
    size_t done = 0;
    while (done < content.size()) {
      const ssize_t n = ::write(fd.get(), content.data() + done, content.size() - done);
      if (n < 0) {
        if (errno == EINTR) continue;
        const int err = errno;
        ::unlink(tmp.c_str());
        return FileError(err, "write", tmp);
      }
      done += static_cast<size_t>(n);
    }
    if (::fsync(fd.get()) != 0) {
      const int err = errno;
      ::unlink(tmp.c_str());
      return FileError(err, "fsync", tmp);
    }
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) return FileError(errno, "rename", tmp);
  const std::string dir = std::filesystem::path(path).parent_path().string();
  UniqueFd dfd(::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (dfd.valid()) ::fsync(dfd.get());
  return absl::OkStatus();
}

absl::StatusOr<std::string> ReadFileToString(const std::string& path) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return FileError(errno, "open", path);
  std::string out;
  char buf[65536];
  for (;;) {
    const ssize_t n = ::read(fd.get(), buf, sizeof buf);
    if (n < 0) {
      if (errno == EINTR) continue;
      return FileError(errno, "read", path);
    }
    if (n == 0) break;
    out.append(buf, static_cast<size_t>(n));
  }
  return out;
}

absl::StatusOr<MappedFile> MappedFile::Open(const std::string& path) {
  UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (!fd.valid()) return FileError(errno, "open", path);
  struct stat st {};
  if (::fstat(fd.get(), &st) != 0) return FileError(errno, "fstat", path);
  if (st.st_size == 0) return MappedFile(nullptr, 0);
  void* p = ::mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_PRIVATE, fd.get(), 0);
  if (p == MAP_FAILED) return FileError(errno, "mmap", path);
  return MappedFile(static_cast<const uint8_t*>(p), static_cast<size_t>(st.st_size));
}

MappedFile::MappedFile(MappedFile&& other) noexcept
    : data_(std::exchange(other.data_, nullptr)), size_(std::exchange(other.size_, 0)) {}

MappedFile& MappedFile::operator=(MappedFile&& other) noexcept {
  if (this != &other) {
    if (data_ != nullptr) ::munmap(const_cast<uint8_t*>(data_), size_);
    data_ = std::exchange(other.data_, nullptr);
    size_ = std::exchange(other.size_, 0);
  }
  return *this;
}

MappedFile::~MappedFile() {
  if (data_ != nullptr) ::munmap(const_cast<uint8_t*>(data_), size_);
}

}  // namespace duet
