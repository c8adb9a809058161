#include "daemon/replay/device_log_set.h"

#include <algorithm>
#include <filesystem>
#include <future>
#include <limits>
#include <random>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "daemon/bundle/mcap.h"
#include "duet/base/file.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "duet/drivers/device_log.h"

namespace duet {

namespace fs = std::filesystem;

class DeviceLogSet::Device final : public DeviceReplay {
 public:
  explicit Device(std::string id) : id_(std::move(id)) {}
  const std::string& device_id() const override { return id_; }
  const std::vector<ReplayRecord>& records() const override { return records_; }
  std::vector<ReplayRecord>& mutable_records() { return records_; }

 private:
  std::string id_;
  std::vector<ReplayRecord> records_;
};

DeviceLogSet::~DeviceLogSet() = default;

absl::StatusOr<std::unique_ptr<DeviceLogSet>> DeviceLogSet::Load(const std::string& dir) {
  fs::path logs = dir;
  if (fs::is_directory(logs / "devicelog")) logs /= "devicelog";
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::recursive_directory_iterator(logs, ec)) {
    if (e.is_regular_file() && e.path().extension() == ".mcap") files.push_back(e.path());
  }
  if (ec) return absl::NotFoundError(absl::StrCat("cannot read ", logs.string(), ": ", ec.message()));
  if (files.empty()) return absl::NotFoundError(absl::StrCat("no device log (*.mcap) in ", logs.string()));
  std::sort(files.begin(), files.end());
  std::unique_ptr<DeviceLogSet> set(new DeviceLogSet());
  set->dir_ = logs.string();
  set->empty_ = std::make_unique<Device>("");
  set->first_ns_ = std::numeric_limits<MonoNs>::max();
  set->last_ns_ = std::numeric_limits<MonoNs>::min();
  bool have_offset = false;
  // Each file is read (and its chunks decompressed) on a thread of its own: the bulk of a load.
  struct Read {
    absl::StatusOr<MappedFile> map = absl::UnknownError("not read");
    absl::StatusOr<mcap::ScanResult> scan = absl::UnknownError("not read");
  };
  std::vector<std::future<Read>> reads;
  for (const fs::path& path : files) {
    reads.push_back(std::async(std::launch::async, [path] {
      Read r;
      r.map = MappedFile::Open(path.string());
      if (r.map.ok()) r.scan = mcap::Scan(r.map->view());
      return r;
    }));
  }
  for (size_t i = 0; i < files.size(); ++i) {
    const fs::path& path = files[i];
    Read read = reads[i].get();
    auto& map = read.map;
    if (!map.ok()) return map.status();
    auto& scan = read.scan;
    if (!scan.ok()) return absl::DataLossError(absl::StrCat(path.string(), ": ", scan.status().message()));
    // A log cut short by a crash (tail_problem) is replayed as far as it goes.
    for (const mcap::Message& m : scan->messages) {
      auto ch = scan->channels.find(m.channel_id);
      if (ch == scan->channels.end()) return absl::DataLossError(absl::StrCat(path.string(), ": a message of no channel"));
      const auto& meta = ch->second.metadata;
      auto device = meta.find("device");
      auto seam = meta.find("seam");
      auto schema = scan->schemas.find(ch->second.schema_id);
      if (device == meta.end() || seam == meta.end() || schema == scan->schemas.end()) {
        return absl::DataLossError(absl::StrCat(path.string(), ": channel ", ch->second.topic, " names no device, seam or schema"));
      }
      if (!have_offset) {
        if (auto off = meta.find("utc_minus_monotonic_ns"); off != meta.end()) {
          have_offset = absl::SimpleAtoi(off->second, &set->utc_minus_mono_ns_);
        }
      }
      std::unique_ptr<Device>& d = set->devices_[device->second];
      if (!d) d = std::make_unique<Device>(device->second);
      ReplayRecord r;
      r.seam = seam->second;
      r.schema = schema->second.name;
      r.arrival_ns = static_cast<MonoNs>(m.log_time);
      r.sequence = m.sequence;
      r.data = m.data;  // into the mapping or a decompressed chunk, both kept
      set->first_ns_ = std::min(set->first_ns_, r.arrival_ns);
      set->last_ns_ = std::max(set->last_ns_, r.arrival_ns);
      d->mutable_records().push_back(std::move(r));
    }
    for (auto& chunk : scan->chunk_buffers) set->chunks_.push_back(std::move(chunk));
    set->maps_.push_back(std::make_unique<MappedFile>(std::move(*map)));
  }
  for (auto& [id, d] : set->devices_) {
    std::stable_sort(d->mutable_records().begin(), d->mutable_records().end(), [](const ReplayRecord& a, const ReplayRecord& b) {
      return a.arrival_ns != b.arrival_ns ? a.arrival_ns < b.arrival_ns : a.sequence < b.sequence;
    });
  }
  if (set->devices_.empty()) return absl::NotFoundError(absl::StrCat("the device logs in ", logs.string(), " hold no records"));
  if (fs::exists(logs / "config.json")) {
    auto config = ReadFileToString((logs / "config.json").string());
    if (!config.ok()) return config.status();
    set->config_json_ = *config;
  }
  return set;
}

const DeviceReplay* DeviceLogSet::For(const std::string& device_id) const {
  auto it = devices_.find(device_id);
  return it == devices_.end() ? empty_.get() : it->second.get();
}

namespace {

// Shifts a simulated device's own stamp by `ns` (the logs of real devices carry raw bytes whose
// timing is their arrival or their PCM's timestamp fields).
template <typename M>
bool ShiftStamp(std::string_view data, int64_t ns, std::string* out) {
  M m;
  if (!m.ParseFromArray(data.data(), static_cast<int>(data.size()))) return false;
  m.set_timestamp_ns(m.timestamp_ns() + ns);
  *out = m.SerializeAsString();
  return true;
}

}  // namespace

absl::Status DeviceLogSet::ApplyFaults(const std::vector<ReplayFault>& faults, uint64_t seed) {
  // Times count from the first StartTake command.
  MonoNs t0 = first_ns_;
  for (const ReplayRecord& r : For("console")->records()) {
    devicelog::v1::Command c;
    if (ParseRecord(r, &c) && c.method() == "/duet.v1.Studio/StartTake") {
      t0 = r.arrival_ns;
      break;
    }
  }
  auto keep = [this](std::string s) -> std::string_view {
    rewritten_.push_back(std::move(s));
    return rewritten_.back();
  };
  auto shift = [&](ReplayRecord& r, int64_t ns) {
    r.arrival_ns += ns;
    std::string out;
    const bool ok = r.schema == kSimFrameSchema      ? ShiftStamp<devicelog::v1::SimFrame>(r.data, ns, &out)
                    : r.schema == kSimAudioSchema    ? ShiftStamp<devicelog::v1::SimAudio>(r.data, ns, &out)
                    : r.schema == kSimTimecodeSchema ? ShiftStamp<devicelog::v1::SimTimecode>(r.data, ns, &out)
                                                     : false;
    if (ok) r.data = keep(std::move(out));
  };
  for (const ReplayFault& f : faults) {
    if (f.kind == ReplayFault::Kind::kDiskFull || f.kind == ReplayFault::Kind::kSlowDisk) continue;
    auto it = devices_.find(f.device);
    if (it == devices_.end()) {
      return absl::InvalidArgumentError(absl::StrCat("--fault ", f.spec, ": the log has no device ", f.device,
                                                     " (it has ", absl::StrJoin(devices(), ", "), ")"));
    }
    std::vector<ReplayRecord>& records = it->second->mutable_records();
    std::mt19937_64 rng(seed ^ std::hash<std::string>()(f.spec));
    std::uniform_real_distribution<double> unit(0, 1);
    auto hit = [&](const ReplayRecord& r) { return f.seam.empty() || r.seam == f.seam; };
    const MonoNs from = t0 + static_cast<MonoNs>(f.at_s * 1e9);
    const MonoNs until = from + static_cast<MonoNs>(f.for_s * 1e9);
    std::vector<ReplayRecord> out;
    out.reserve(records.size());
    switch (f.kind) {
      case ReplayFault::Kind::kDrop:
        for (ReplayRecord& r : records) {
          if (!(hit(r) && unit(rng) * 100 < f.percent)) out.push_back(std::move(r));
        }
        break;
      case ReplayFault::Kind::kDuplicate:
        for (ReplayRecord& r : records) {
          const bool twice = hit(r) && unit(rng) * 100 < f.percent;
          out.push_back(r);
          if (twice) out.push_back(std::move(r));
        }
        break;
      case ReplayFault::Kind::kReorder:
        // The record comes after the next one of its seam: their arrival slots swap.
        for (size_t i = 0; i + 1 < records.size(); ++i) {
          if (!hit(records[i]) || records[i + 1].seam != records[i].seam || unit(rng) * 100 >= f.percent) continue;
          std::swap(records[i].data, records[i + 1].data);
          ++i;
        }
        out = std::move(records);
        break;
      case ReplayFault::Kind::kJitter: {
        std::uniform_real_distribution<double> ms(-f.ms, f.ms);
        for (ReplayRecord& r : records) {
          if (hit(r)) shift(r, static_cast<int64_t>(ms(rng) * 1e6));
          out.push_back(std::move(r));
        }
        break;
      }
      case ReplayFault::Kind::kStep:
        for (ReplayRecord& r : records) {
          if (r.arrival_ns >= from) shift(r, static_cast<int64_t>(f.ms * 1e6));
          out.push_back(std::move(r));
        }
        break;
      case ReplayFault::Kind::kUnplug:
        for (ReplayRecord& r : records) {
          if (r.arrival_ns < from || r.arrival_ns >= until) out.push_back(std::move(r));
        }
        break;
      case ReplayFault::Kind::kXrun:
      case ReplayFault::Kind::kLtcLoss: {
        const bool xrun = f.kind == ReplayFault::Kind::kXrun;
        const MonoNs lost_until = xrun ? from + 100 * kNsPerMs : until;
        bool any = false;
        for (ReplayRecord& r : records) {
          devicelog::v1::PcmRead read;
          if (r.seam != "pcm" || r.arrival_ns < from || !ParseRecord(r, &read)) {
            out.push_back(std::move(r));
            continue;
          }
          any = true;
          if (xrun) {
            if (r.arrival_ns < lost_until) continue;  // overwritten in the ring before they were read
            read.set_xruns(read.xruns() + 1);         // recovered before every later read
          } else {
            if (r.arrival_ns >= lost_until) {
              out.push_back(std::move(r));
              continue;
            }
            std::fill(read.mutable_payload()->begin(), read.mutable_payload()->end(), '\0');
          }
          r.data = keep(read.SerializeAsString());
          out.push_back(std::move(r));
        }
        if (!any) return absl::InvalidArgumentError(absl::StrCat("--fault ", f.spec, ": ", f.device, " logged no PCM reads then"));
        break;
      }
      case ReplayFault::Kind::kDiskFull:
      case ReplayFault::Kind::kSlowDisk:
        break;
    }
    std::stable_sort(out.begin(), out.end(), [](const ReplayRecord& a, const ReplayRecord& b) {
      return a.arrival_ns != b.arrival_ns ? a.arrival_ns < b.arrival_ns : a.sequence < b.sequence;
    });
    records = std::move(out);
  }
  return absl::OkStatus();
}

std::vector<std::string> DeviceLogSet::devices() const {
  std::vector<std::string> out;
  for (const auto& [id, d] : devices_) out.push_back(id);
  return out;
}

size_t DeviceLogSet::records() const {
  size_t n = 0;
  for (const auto& [id, d] : devices_) n += d->records().size();
  return n;
}

}  // namespace duet
