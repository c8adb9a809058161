#pragma once
// Files for the recorder: an append/positional writer with an optional shared write budget (the
// fault-injection layer that stands in for a full disk where no small filesystem can be
// mounted), atomic whole-file replacement, and read-only mappings.

#include <sys/types.h>

#include <atomic>
#include <cstdint>
#include <initializer_list>
#include <mutex>
#include <optional>
#include <memory>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "duet/base/clock.h"
#include "duet/base/checksum.h"
#include "duet/base/unique_fd.h"

namespace duet {

// Bytes that may still be written before writes fail with ENOSPC. Shared by every file of a
// take; thread-safe. A budget of -1 is unlimited.
//
// It can also stand in for a slow disk: with `bytes_per_s` > 0 every write of 64 KiB or more
// waits its turn at that rate (one queue for all files, as on one disk); smaller writes take
// their share without waiting, as the kernel throttles the process dirtying pages fastest. A
// test can so feed a stream faster than the "disk" takes it. With `latency_ns` every write, of
// any size, takes that long more in the thread that makes it (a stalling or distant disk with
// room for many requests at once). The waits are on `clock` (the studio's; a replay's virtual
// one), the steady clock when null.
class WriteBudget {
 public:
  explicit WriteBudget(int64_t bytes = -1, double bytes_per_s = 0, int64_t latency_ns = 0,
                       const Clock* clock = nullptr)
      : remaining_(bytes), bytes_per_s_(bytes_per_s), latency_ns_(latency_ns), clock_(clock) {}
  // True when `n` bytes may be written (and takes them); waits for the rate limit first.
  bool Take(int64_t n);
  // Gives `n` bytes back (the take's space reserve being released).
  void Grant(int64_t n);

 private:
  std::atomic<int64_t> remaining_;
  const double bytes_per_s_;
  const int64_t latency_ns_;
  const Clock* const clock_;
  std::mutex rate_mu_;
  int64_t next_free_ns_ = 0;  // steady-clock time the "disk" is free again (rate limit)
};

// Where the process's writers spend their time, summed over every file (nanoseconds of thread
// time measured around each step): what `duet bench throughput` prints as the writer's profile.
struct WriteProfile {
  std::atomic<int64_t> hash_ns{0};      // CRC-32 and SHA-256
  std::atomic<int64_t> compress_ns{0};  // chunk compression
  std::atomic<int64_t> copy_ns{0};      // payloads into chunk buffers
  std::atomic<int64_t> write_ns{0};     // write/pwritev system calls
  std::atomic<int64_t> sync_ns{0};      // fdatasync
  std::atomic<int64_t> bytes{0};        // bytes written to files
};
WriteProfile& ProcessWriteProfile();

// Adds the steady-clock time from its construction to its destruction to a profile counter.
class ProfileScope {
 public:
  explicit ProfileScope(std::atomic<int64_t>* counter);
  ~ProfileScope();
  ProfileScope(const ProfileScope&) = delete;
  ProfileScope& operator=(const ProfileScope&) = delete;

 private:
  std::atomic<int64_t>* counter_;
  int64_t start_ns_;
};

// A file opened for writing. Errors are absl::Status: ENOSPC and EDQUOT become
// RESOURCE_EXHAUSTED, others follow absl::ErrnoToStatusCode. Thread-compatible.
class WritableFile {
 public:
  // Creates or truncates `path`. `direct`: appends reach the disk with O_DIRECT in whole 4 KiB
  // blocks, past the page cache, and only each append's last partial block through it (kept
  // and rewritten whole by the next append), so what an append returned from is in the kernel
  // as without it (a killed process loses nothing appended). For bulk streams: on this project's
  // machines the page-cache path cost 0.4-3.3 ns of kernel CPU per byte, O_DIRECT 0.2
  // (docs/sync-accuracy.md). A filesystem without O_DIRECT (tmpfs) gets plain writes.
  static absl::StatusOr<std::unique_ptr<WritableFile>> Create(
      const std::string& path, std::shared_ptr<WriteBudget> budget = nullptr, bool direct = false);
  ~WritableFile();
  WritableFile(const WritableFile&) = delete;
  WritableFile& operator=(const WritableFile&) = delete;
  // Opens an existing file for in-place repair (no truncation).
  static absl::StatusOr<std::unique_ptr<WritableFile>> OpenExisting(const std::string& path);

  absl::Status Append(const void* data, size_t size);
  absl::Status Append(std::string_view data) { return Append(data.data(), data.size()); }
  // Appends the pieces in order with one system call (pwritev), as one write.
  absl::Status AppendV(std::initializer_list<std::string_view> pieces);
  absl::Status WriteAt(int64_t offset, const void* data, size_t size);
  absl::StatusOr<size_t> ReadAt(int64_t offset, void* data, size_t size) const;
  absl::Status Sync();
  absl::Status Truncate(int64_t size);
  int64_t size() const { return size_; }
  const std::string& path() const { return path_; }

  // SHA-256 of the file's content, hashed as it was appended, so nobody reads the file back:
  // available for a file made by Create() whose every write was an append (or a rewrite that
  // was truncated away again); nullopt otherwise (a header rewritten in place), and for any
  // file once this was called and more was written. Lowercase hex.
  std::optional<std::string> ContentSha256();

 private:
  WritableFile(UniqueFd fd, std::string path, std::shared_ptr<WriteBudget> budget, int64_t size, bool hash);
  // Extends the running hash with bytes just written at `offset`, or gives it up.
  void Hash(int64_t offset, std::initializer_list<std::string_view> pieces);
  // Direct mode: the staged bytes from the last whole block on. Writes the whole blocks with
  // O_DIRECT and the partial one through the page cache (it stays staged).
  absl::Status FlushStage();
  // Back to plain writes (before a write in place, a read, a truncation).
  absl::Status LeaveDirect();
  struct Stage;
  UniqueFd fd_;
  std::unique_ptr<Stage> stage_;  // direct mode only
  std::string path_;
  std::shared_ptr<WriteBudget> budget_;
  int64_t size_;
  std::unique_ptr<Sha256> sha_;  // null once the content stopped being append-only
  int64_t hashed_ = 0;           // bytes the hash covers, from offset 0
  std::optional<std::string> digest_;
};

// Writes `content` to `path` by temp file, fsync, rename and fsync of the folder, so a reader
// sees the old or the new file, never a mix.
absl::Status WriteFileAtomically(const std::string& path, std::string_view content);
absl::StatusOr<std::string> ReadFileToString(const std::string& path);

// A read-only memory map of a whole file.
class MappedFile {
 public:
  static absl::StatusOr<MappedFile> Open(const std::string& path);
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  ~MappedFile();
  const uint8_t* data() const { return data_; }
  size_t size() const { return size_; }
  std::string_view view() const { return {reinterpret_cast<const char*>(data_), size_}; }

 private:
  MappedFile(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  const uint8_t* data_ = nullptr;
  size_t size_ = 0;
};

// absl::Status for a failed call on `path`, with ENOSPC as RESOURCE_EXHAUSTED.
absl::Status FileError(int error_number, std::string_view call, std::string_view path);

}  // namespace duet
