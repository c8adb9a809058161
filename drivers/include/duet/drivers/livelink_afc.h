#pragma once
// A phone's files over USB: libimobiledevice's house_arrest service vends the Live Link Face
// app's Documents folder and AFC reads it, through usbmuxd (which owns the phone's USB
// interface). Used instead of /Transport when the phone is configured by UDID. The AFC calls sit
// behind a seam (AfcSession) that a test's fake tree implements too.

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace duet {

// One open file on the phone; closed on destruction.
class AfcFile {
 public:
  virtual ~AfcFile() = default;
  // Up to `n` bytes into `buf`; 0 at the end of the file.
  virtual absl::StatusOr<size_t> Read(char* buf, size_t n) = 0;
};

// The app's Documents on one phone, paths relative to it ("/takes/x.csv").
class AfcSession {
 public:
  virtual ~AfcSession() = default;
  // The file's size (AFC's st_size). NOT_FOUND when it is not there.
  virtual absl::StatusOr<int64_t> FileSize(const std::string& path) = 0;
  virtual absl::StatusOr<std::unique_ptr<AfcFile>> Open(const std::string& path) = 0;
};

// Opens the Documents of app `app_id` on the phone with `udid` (libimobiledevice: usbmuxd lookup,
// lockdownd handshake, house_arrest VendDocuments, AFC). UNAVAILABLE when the phone is not
// attached or not paired (trusted), NOT_FOUND when the app is not installed.
using AfcOpener = std::function<absl::StatusOr<std::unique_ptr<AfcSession>>(const std::string& udid,
                                                                             const std::string& app_id)>;
absl::StatusOr<std::unique_ptr<AfcSession>> OpenAppDocumentsOverUsb(const std::string& udid, const std::string& app_id);

// Where a path the app names (in /RecordStopConfirm: its sandbox path, ".../Documents/<rel>")
// lies in the vended Documents: "/<rel>"; a path without "/Documents/" is taken as relative.
std::string DocumentsPathOf(const std::string& phone_path);

// Copies `phone_path` into `dest` (created or replaced), checking the bytes read against the
// size AFC reports: DATA_LOSS for a read that ends short. The bytes copied.
absl::StatusOr<int64_t> FetchOverAfc(AfcSession* session, const std::string& phone_path, const std::string& dest);

}  // namespace duet
