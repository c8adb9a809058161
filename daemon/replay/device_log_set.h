#pragma once
// A take's device logs (devicelog/<device>.mcap, docs/bundle-format.md) read back for replay:
// every record of every seam, per device, in arrival order, with the config the studio ran.

#include <deque>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "duet/base/file.h"
#include "daemon/replay/faults.h"
#include "duet/drivers/replay.h"

namespace duet {

class DeviceLogSet final : public ReplaySource {
 public:
  // `dir`: a take folder or its devicelog/ folder. NOT_FOUND when it holds no device log;
  // DATA_LOSS for a log that is not MCAP or whose records do not parse as their schema says.
  static absl::StatusOr<std::unique_ptr<DeviceLogSet>> Load(const std::string& dir);
  ~DeviceLogSet() override;

  const DeviceReplay* For(const std::string& device_id) const override;

  // Alters the records as `faults` say (faults.h; disk faults are the replay's, not the log's),
  // deterministically for one `seed`. INVALID_ARGUMENT for a fault naming no logged device.
  absl::Status ApplyFaults(const std::vector<ReplayFault>& faults, uint64_t seed);

  std::vector<std::string> devices() const;
  size_t records() const;
  MonoNs first_arrival_ns() const { return first_ns_; }
  MonoNs last_arrival_ns() const { return last_ns_; }
  // Wall time minus monotonic time of the logged run (the logs' metadata).
  int64_t utc_minus_mono_ns() const { return utc_minus_mono_ns_; }
  // devicelog/config.json: the config the studio was built from; empty when the log has none.
  const std::string& config_json() const { return config_json_; }
  const std::string& dir() const { return dir_; }

 private:
  class Device;
  DeviceLogSet() = default;

  std::string dir_;
  std::map<std::string, std::unique_ptr<Device>> devices_;
  std::unique_ptr<Device> empty_;
  MonoNs first_ns_ = 0, last_ns_ = 0;
  int64_t utc_minus_mono_ns_ = 0;
  std::string config_json_;
  // What the records' bytes point into.
  std::vector<std::unique_ptr<MappedFile>> maps_;
  std::vector<std::shared_ptr<const std::string>> chunks_;
  std::deque<std::string> rewritten_;  // records a fault changed
};

}  // namespace duet
