#pragma once
// A phone app's Documents as a folder on disk, behind the AFC seam (duet/drivers/livelink_afc.h):
// what house_arrest + AFC would show of it. It can cut the next reads short (a USB transfer that
// stops halfway) and count what was opened.

#include <atomic>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "duet/drivers/livelink_afc.h"

namespace duet::testing {

class FakeAfcTree {
 public:
  explicit FakeAfcTree(std::string root) : root_(std::move(root)) {}

  // Puts `bytes` at `path` (relative to Documents).
  void Put(const std::string& path, const std::string& bytes) {
    const std::filesystem::path p = std::filesystem::path(root_) / path;
    std::filesystem::create_directories(p.parent_path());
    std::ofstream(p, std::ios::binary) << bytes;
  }
  // The next `n` opened files end after half their size.
  void CutNextReads(int n) { cut_ = n; }
  int opens() const { return opens_; }

  // An opener for PhoneTakes: answers only for `udid` and `app_id`, like a phone on USB with the
  // app installed.
  AfcOpener Opener(std::string udid, std::string app_id) {
    return [this, udid, app_id](const std::string& u, const std::string& a) -> absl::StatusOr<std::unique_ptr<AfcSession>> {
      if (u != udid) return absl::UnavailableError(absl::StrCat("phone ", u, " is not attached over USB"));
      if (a != app_id) return absl::NotFoundError(absl::StrCat("no Documents of ", a));
      return std::unique_ptr<AfcSession>(new Session(this));
    };
  }

 private:
  class File final : public AfcFile {
   public:
    File(const std::string& path, int64_t limit) : in_(path, std::ios::binary), limit_(limit) {}
    absl::StatusOr<size_t> Read(char* buf, size_t n) override {
      const int64_t want = std::min<int64_t>(static_cast<int64_t>(n), limit_ - done_);
      if (want <= 0) return size_t{0};
      in_.read(buf, want);
      const auto got = static_cast<size_t>(in_.gcount());
      done_ += static_cast<int64_t>(got);
      return got;
    }

   private:
    std::ifstream in_;
    int64_t limit_, done_ = 0;
  };
  class Session final : public AfcSession {
   public:
    explicit Session(FakeAfcTree* tree) : tree_(tree) {}
    absl::StatusOr<int64_t> FileSize(const std::string& path) override {
      std::error_code ec;
      const auto size = std::filesystem::file_size(tree_->root_ + path, ec);
      if (ec) return absl::NotFoundError(absl::StrCat("no ", path, " in the app's Documents"));
      return static_cast<int64_t>(size);
    }
    absl::StatusOr<std::unique_ptr<AfcFile>> Open(const std::string& path) override {
      auto size = FileSize(path);
      if (!size.ok()) return size.status();
      ++tree_->opens_;
      const bool cut = tree_->cut_.fetch_sub(1) > 0;
      return std::unique_ptr<AfcFile>(new File(tree_->root_ + path, cut ? *size / 2 : *size));
    }

   private:
    FakeAfcTree* tree_;
  };

  const std::string root_;
  std::atomic<int> cut_{0};
  std::atomic<int> opens_{0};
};

}  // namespace duet::testing
