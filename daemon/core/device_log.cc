#include "daemon/core/device_log.h"

#include <chrono>
#include <filesystem>

#include <google/protobuf/descriptor.h>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/foxglove_convert.h"
#include "duet/base/file.h"
#include "duet/base/status_macros.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

// A log's open chunk reaches the disk this often, so a crash loses at most this much of it.
constexpr int64_t kLogFlushNs = 1000 * kNsPerMs;

}  // namespace

struct DeviceLogTake::Item {
  uint32_t seam = 0;
  uint64_t sequence = 0;
  SeamRecord record;
  std::string device, name, schema;  // the seam's, copied so the writer needs no lock
  int64_t bytes() const {
    return static_cast<int64_t>(record.header.size() + (record.payload ? record.payload->size() : 0) + 64);
  }
};

struct DeviceLogTake::File {
  std::unique_ptr<mcap::Writer> writer;
  std::map<std::string, uint16_t> schemas;   // schema name -> id
  std::map<uint32_t, uint16_t> channels;     // seam index -> channel id
  DeviceLogRecord record;
  MonoNs last_flush_ns = 0;
  bool failed = false;
};

class DeviceLogHub::HubSeam final : public SeamLog {
 public:
  HubSeam(DeviceLogHub* hub, uint32_t index) : hub_(hub), index_(index) {}
  bool enabled() const override { return hub_->logging(); }
  void Record(SeamRecord record) override {
    if (hub_->logging()) hub_->Push(index_, std::move(record));
  }

 private:
  DeviceLogHub* const hub_;
  const uint32_t index_;
};

DeviceLogHub::DeviceLogHub(const Clock* clock, DeviceLogOptions options)
    : clock_(clock), utc_minus_mono_ns_(clock->UtcNs() - clock->Now()), options_(std::move(options)) {
  logging_.store(options_.always);
}

DeviceLogHub::~DeviceLogHub() = default;

SeamLog* DeviceLogHub::Seam(const std::string& device_id, const std::string& seam, const std::string& schema) {
  std::lock_guard<std::mutex> lock(mu_);
  auto key = std::make_tuple(device_id, seam);
  if (auto it = by_name_.find(key); it != by_name_.end()) return seam_logs_[it->second].get();
  const auto index = static_cast<uint32_t>(seams_.size());
  seams_.push_back(SeamInfo{device_id, seam, schema, 0});
  seam_logs_.push_back(std::make_unique<HubSeam>(this, index));
  by_name_[key] = index;
  return seam_logs_.back().get();
}

void DeviceLogHub::UpdateLogging() { logging_.store(options_.always || retained_ > 0); }

void DeviceLogHub::Retain() {
  std::lock_guard<std::mutex> lock(mu_);
  ++retained_;
  UpdateLogging();
}

void DeviceLogHub::Release() {
  std::lock_guard<std::mutex> lock(mu_);
  if (retained_ > 0) --retained_;
  UpdateLogging();
  if (!logging_.load()) {
    preroll_.clear();
    stats_.preroll_bytes = 0;
  }
}

void DeviceLogHub::Push(uint32_t seam, SeamRecord record) {
  auto item = std::make_shared<DeviceLogTake::Item>();
  item->record = std::move(record);
  item->seam = seam;
  std::lock_guard<std::mutex> lock(mu_);
  SeamInfo& info = seams_[seam];
  item->sequence = info.count++;
  item->device = info.device;
  item->name = info.seam;
  item->schema = info.schema;
  ++stats_.records;
  std::shared_ptr<const DeviceLogTake::Item> shared = std::move(item);
  for (DeviceLogTake* take : takes_) take->Push(shared);
  // The rolling window: older than the pre-roll, or beyond its byte cap.
  const MonoNs horizon = shared->record.arrival_ns - static_cast<MonoNs>(options_.preroll_s * 1e9);
  stats_.preroll_bytes += shared->bytes();
  preroll_.push_back(std::move(shared));
  while (!preroll_.empty() &&
         (preroll_.front()->record.arrival_ns < horizon || stats_.preroll_bytes > options_.max_preroll_bytes)) {
    if (preroll_.front()->record.arrival_ns >= horizon) ++stats_.preroll_evicted;
    stats_.preroll_bytes -= preroll_.front()->bytes();
    preroll_.pop_front();
  }
}

absl::StatusOr<std::unique_ptr<DeviceLogTake>> DeviceLogHub::BeginTake(const std::string& take_dir, MonoNs from_ns,
                                                                       bool release) {
  const std::string dir = take_dir + "/devicelog";
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", dir, ": ", ec.message()));
  if (!options_.config_json.empty()) {
    DUET_RETURN_IF_ERROR(WriteFileAtomically(dir + "/config.json", options_.config_json));
  }
  std::unique_ptr<DeviceLogTake> take(new DeviceLogTake(this, dir, from_ns, utc_minus_mono_ns_, release));
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (const auto& item : preroll_) {
      if (item->record.arrival_ns >= from_ns) take->Push(item);
    }
    takes_.push_back(take.get());
    stats_.takes_open = static_cast<int>(takes_.size());
  }
  take->thread_ = StartClockThread(clock_, [t = take.get()] { t->Run(); });
  return take;
}

void DeviceLogHub::Detach(DeviceLogTake* take) {
  std::lock_guard<std::mutex> lock(mu_);
  std::erase(takes_, take);
  stats_.takes_open = static_cast<int>(takes_.size());
}

DeviceLogStats DeviceLogHub::stats() const {
  std::lock_guard<std::mutex> lock(mu_);
  return stats_;
}

DeviceLogTake::DeviceLogTake(DeviceLogHub* hub, std::string dir, MonoNs from_ns, int64_t utc_offset_ns, bool release)
    : hub_(hub), dir_(std::move(dir)), from_ns_(from_ns), utc_offset_ns_(utc_offset_ns), release_(release) {}

DeviceLogTake::~DeviceLogTake() {
  if (finished_) return;
  std::vector<DeviceLogRecord> ignored;
  (void)Finish(INT64_MAX, &ignored);
}

void DeviceLogTake::Push(std::shared_ptr<const Item> item) {
  std::lock_guard<std::mutex> lock(mu_);
  if (finishing_) return;
  const int64_t bytes = item->bytes();
  if (queued_bytes_ + bytes > hub_->options_.max_queue_bytes) {
    ++dropped_[item->seam];
    return;
  }
  queued_bytes_ += bytes;
  queue_.push_back(std::move(item));
  hub_->clock_->NotifyAll(cv_);
}

void DeviceLogTake::Run() {
  for (;;) {
    std::deque<std::shared_ptr<const Item>> batch;
    MonoNs until = INT64_MAX;
    bool finishing = false;
    {
      std::unique_lock<std::mutex> lock(mu_);
      WaitUntilOr(*hub_->clock_, lock, cv_, hub_->clock_->Now() + 200 * kNsPerMs,
                  [&] { return !queue_.empty() || finishing_; });
      batch.swap(queue_);
      queued_bytes_ = 0;
      until = until_ns_;
      finishing = finishing_;
    }
    for (const auto& item : batch) {
      if (item->record.arrival_ns < from_ns_ || item->record.arrival_ns > until) continue;
      if (absl::Status s = WriteItem(*item); !s.ok() && error_.ok()) error_ = s;
    }
    // Chunks reach the disk as the take goes, so a crash keeps all but the last second.
    const MonoNs now = hub_->clock_->Now();
    for (auto& [device, f] : files_) {
      if (f->failed || now - f->last_flush_ns < kLogFlushNs) continue;
      f->last_flush_ns = now;
      if (absl::Status s = f->writer->FlushChunk(); !s.ok()) {
        f->failed = true;
        if (error_.ok()) error_ = s;
      }
    }
    if (finishing) {
      std::lock_guard<std::mutex> lock(mu_);
      if (queue_.empty()) {
        done_ = true;
        hub_->clock_->NotifyAll(cv_);
        return;
      }
    }
  }
}

absl::Status DeviceLogTake::WriteItem(const Item& item) {
  std::unique_ptr<File>& f = files_[item.device];
  if (f == nullptr) {
    f = std::make_unique<File>();
    f->record.device_id = item.device;
    f->record.file = absl::StrCat("devicelog/", item.device, ".mcap");
    f->record.compression = mcap::CompressionConfigName(hub_->options_.compression);
    const std::string path = absl::StrCat(dir_, "/", item.device, ".mcap");
    std::error_code ec;
    fs::create_directories(fs::path(path).parent_path(), ec);
    mcap::WriterOptions o;
    o.profile = "duet-devicelog";
    o.chunk_size = 1 << 20;
    o.compression = hub_->options_.compression;
    o.zstd_level = hub_->options_.zstd_level;
    auto file = WritableFile::Create(path);
    if (!file.ok()) {
      f->failed = true;
      return file.status();
    }
    auto writer = mcap::Writer::Open(std::move(*file), o);
    if (!writer.ok()) {
      f->failed = true;
      return writer.status();
    }
    f->writer = std::move(*writer);
    f->last_flush_ns = hub_->clock_->Now();
  }
  if (f->failed) return absl::OkStatus();
  auto fail = [&](const absl::Status& s) {
    f->failed = true;
    spdlog::error("device log {}: {}", f->record.file, std::string(s.message()));
    return s;
  };
  auto ch = f->channels.find(item.seam);
  if (ch == f->channels.end()) {
    auto schema = f->schemas.find(item.schema);
    if (schema == f->schemas.end()) {
      const google::protobuf::Descriptor* d =
          google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(item.schema);
      if (d == nullptr) return fail(absl::InternalError(absl::StrCat("no schema ", item.schema)));
      auto id = f->writer->AddSchema(item.schema, "protobuf", DescriptorSet(d));
      if (!id.ok()) return fail(id.status());
      schema = f->schemas.emplace(item.schema, *id).first;
    }
    std::map<std::string, std::string> metadata = {
        {"device", item.device},
        {"seam", item.name},
        {"utc_minus_monotonic_ns", absl::StrCat(utc_offset_ns_)},
    };
    auto id = f->writer->AddChannel(schema->second, absl::StrCat("/", item.name), "protobuf", std::move(metadata));
    if (!id.ok()) return fail(id.status());
    ch = f->channels.emplace(item.seam, *id).first;
  }
  std::string head = item.record.header;
  std::string_view payload;
  if (item.record.payload) {
    payload = *item.record.payload;
    AppendBytesFieldHeader(kSeamPayloadField, payload.size(), &head);
  }
  const auto arrival = static_cast<uint64_t>(item.record.arrival_ns);
  const auto device = static_cast<uint64_t>(item.record.device_ns != 0 ? item.record.device_ns : item.record.arrival_ns);
  if (absl::Status s = f->writer->WriteParts(ch->second, static_cast<uint32_t>(item.sequence), arrival, device, {head, payload});
      !s.ok()) {
    return fail(s);
  }
  DeviceLogRecord& r = f->record;
  if (r.messages == 0) r.first_ns = item.record.arrival_ns;
  r.last_ns = std::max<int64_t>(r.last_ns, item.record.arrival_ns);
  ++r.messages;
  ++r.seams[item.name];
  return absl::OkStatus();
}

absl::Status DeviceLogTake::Finish(MonoNs until_ns, std::vector<DeviceLogRecord>* out) {
  if (finished_) return absl::FailedPreconditionError("device log already finished");
  finished_ = true;
  hub_->Detach(this);
  if (release_) hub_->Release();
  std::map<uint32_t, uint64_t> dropped;
  {
    std::unique_lock<std::mutex> lock(mu_);
    until_ns_ = until_ns;
    finishing_ = true;
    hub_->clock_->NotifyAll(cv_);
    cv_.wait(lock, [&] { return done_; });
    dropped = dropped_;
  }
  thread_.join();
  out->clear();
  for (auto& [device, f] : files_) {
    if (f->writer != nullptr) {
      if (absl::Status s = f->writer->Close(); !s.ok()) {
        if (error_.ok()) error_ = s;
      } else {
        f->record.sha256 = f->writer->sha256().value_or("");
      }
    }
  }
  for (const auto& [seam, n] : dropped) {
    const DeviceLogHub::SeamInfo info = hub_->seam_info(seam);
    auto& f = files_[info.device];
    if (f == nullptr) {
      f = std::make_unique<File>();
      f->record.device_id = info.device;
    }
    f->record.dropped[info.seam] += static_cast<int64_t>(n);
  }
  for (auto& [device, f] : files_) out->push_back(f->record);
  return error_;
}

DeviceLogHub::SeamInfo DeviceLogHub::seam_info(uint32_t index) const {
  std::lock_guard<std::mutex> lock(mu_);
  return seams_[index];
}

std::shared_ptr<void> DeviceLogHolds::Acquire() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    ++held_;
  }
  std::shared_ptr<DeviceLogHolds> self = shared_from_this();
  return std::shared_ptr<void>(nullptr, [self](void*) {
    {
      std::lock_guard<std::mutex> lock(self->mu_);
      --self->held_;
    }
    self->clock_->NotifyAll(self->cv_);
  });
}

bool DeviceLogHolds::WaitReleased(MonoNs deadline) {
  std::unique_lock<std::mutex> lock(mu_);
  return WaitUntilOr(*clock_, lock, cv_, deadline, [&] { return held_ == 0; });
}

}  // namespace duet
