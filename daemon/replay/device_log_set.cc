#include "daemon/replay/device_log_set.h"

#include <algorithm>
#include <deque>
#include <filesystem>
#include <future>
#include <limits>
#include <random>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "duet/base/file.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "duet/drivers/device_log.h"

namespace duet {

namespace fs = std::filesystem;

namespace {

// What a fault changed in a record's bytes, applied when the record is read (the log's bytes
// stay as they are): a simulated device's stamp moved, an overrun counted, a PCM read silenced.
struct Edits {
  int64_t stamp_shift_ns = 0;
  uint32_t extra_xruns = 0;
  bool silenced = false;
  bool any() const { return stamp_shift_ns != 0 || extra_xruns != 0 || silenced; }
};

// Where a record's bytes are, and what to change in them.
struct Source {
  uint32_t file = 0;
  uint32_t chunk = mcap::ChunkedReader::MessageRef::kOutsideChunks;
  uint64_t offset = 0;
  uint32_t size = 0;
  Edits edits;
};

struct Entry {
  MonoNs arrival_ns = 0;
  uint64_t sequence = 0;
  uint16_t seam = 0;  // into the device's seams
  Source source;
};

bool Earlier(const Entry& a, const Entry& b) {
  return a.arrival_ns != b.arrival_ns ? a.arrival_ns < b.arrival_ns : a.sequence < b.sequence;
}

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

// `data` of `schema` with `e` applied; false when nothing applies to it.
bool ApplyEdits(const std::string& schema, std::string_view data, const Edits& e, std::string* out) {
  if (schema == kPcmReadSchema && (e.extra_xruns != 0 || e.silenced)) {
    devicelog::v1::PcmRead read;
    if (!read.ParseFromArray(data.data(), static_cast<int>(data.size()))) return false;
    read.set_xruns(read.xruns() + e.extra_xruns);
    if (e.silenced) std::fill(read.mutable_payload()->begin(), read.mutable_payload()->end(), '\0');
    *out = read.SerializeAsString();
    return true;
  }
  if (e.stamp_shift_ns == 0) return false;
  return schema == kSimFrameSchema      ? ShiftStamp<devicelog::v1::SimFrame>(data, e.stamp_shift_ns, out)
         : schema == kSimAudioSchema    ? ShiftStamp<devicelog::v1::SimAudio>(data, e.stamp_shift_ns, out)
         : schema == kSimTimecodeSchema ? ShiftStamp<devicelog::v1::SimTimecode>(data, e.stamp_shift_ns, out)
                                        : false;
}

}  // namespace

class DeviceLogSet::Device final : public DeviceReplay {
 public:
  struct Seam {
    std::string seam, schema;
  };
  Device(const DeviceLogSet* set, std::string id) : set_(set), id_(std::move(id)) {}
  const std::string& device_id() const override { return id_; }
  size_t size() const override { return entries_.size(); }
  MonoNs last_arrival_ns() const override { return entries_.empty() ? 0 : entries_.back().arrival_ns; }
  std::unique_ptr<ReplayCursor> Read() const override;

  uint16_t SeamIndex(const std::string& seam, const std::string& schema) {
    for (size_t i = 0; i < seams_.size(); ++i) {
      if (seams_[i].seam == seam && seams_[i].schema == schema) return static_cast<uint16_t>(i);
    }
    seams_.push_back({seam, schema});
    return static_cast<uint16_t>(seams_.size() - 1);
  }
  const Seam& seam(const Entry& e) const { return seams_[e.seam]; }
  const DeviceLogSet& set() const { return *set_; }
  std::vector<Entry>& entries() { return entries_; }
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  const DeviceLogSet* set_;
  std::string id_;
  std::vector<Seam> seams_;
  std::vector<Entry> entries_;
};

// Reads a device's records as it goes: the records peeked at are kept (with the chunks their
// bytes lie in) until the cursor moves past them; the last two chunks read stay at hand, for a
// log whose records alternate between neighbouring chunks.
class DeviceLogSet::Cursor final : public ReplayCursor {
 public:
  explicit Cursor(const Device* device) : device_(device) {}

  const ReplayRecord* Peek(size_t ahead) override {
    const auto& entries = device_->entries();
    while (ahead_.size() <= ahead && next_ < entries.size() && !failed_) {
      ReplayRecord r;
      if (!Materialize(entries[next_], &r)) {
        failed_ = true;
        break;
      }
      ++next_;
      ahead_.push_back(std::move(r));
    }
    return ahead < ahead_.size() ? &ahead_[ahead] : nullptr;
  }

  void Next() override {
    if (!ahead_.empty()) {
      ahead_.pop_front();
    } else if (next_ < device_->entries().size()) {
      ++next_;
    }
  }

 private:
  bool Materialize(const Entry& e, ReplayRecord* r) {
    const Device::Seam& seam = device_->seam(e);
    r->seam = seam.seam;
    r->schema = seam.schema;
    r->arrival_ns = e.arrival_ns;
    r->sequence = e.sequence;
    const Source& src = e.source;
    std::shared_ptr<const std::string> bytes;
    if (src.chunk == mcap::ChunkedReader::MessageRef::kOutsideChunks) {
      auto data = device_->set().files_[src.file]->ReadOutside({0, 0, 0, src.chunk, src.offset, src.size});
      if (!data.ok()) return Fail(data.status());
      bytes = std::make_shared<const std::string>(*std::move(data));
      r->data = *bytes;
    } else {
      auto chunk = ChunkOf(src.file, src.chunk);
      if (!chunk.ok()) return Fail(chunk.status());
      bytes = *std::move(chunk);
      r->data = std::string_view(*bytes).substr(src.offset, src.size);
    }
    r->pin = bytes;
    if (src.edits.any()) {
      auto edited = std::make_shared<std::string>();
      if (ApplyEdits(seam.schema, r->data, src.edits, edited.get())) {
        r->data = *edited;
        r->pin = std::move(edited);
      }
    }
    return true;
  }

  absl::StatusOr<std::shared_ptr<const std::string>> ChunkOf(uint32_t file, uint32_t chunk) {
    for (const Held& h : held_) {
      if (h.bytes != nullptr && h.file == file && h.chunk == chunk) return h.bytes;
    }
    auto bytes = device_->set().Chunk(file, chunk);
    if (!bytes.ok()) return bytes.status();
    device_->set().Prefetch(file, chunk + 1);  // a device's records run through its file in order
    held_[1] = std::move(held_[0]);
    held_[0] = {file, chunk, *bytes};
    return bytes;
  }

  bool Fail(absl::Status s) {
    device_->set().NoteReadError(std::move(s));
    return false;
  }

  struct Held {
    uint32_t file = 0, chunk = 0;
    std::shared_ptr<const std::string> bytes;
  };
  const Device* device_;
  size_t next_ = 0;  // the first entry not yet in ahead_
  std::deque<ReplayRecord> ahead_;
  Held held_[2];
  bool failed_ = false;
};

std::unique_ptr<ReplayCursor> DeviceLogSet::Device::Read() const { return std::make_unique<Cursor>(this); }

DeviceLogSet::~DeviceLogSet() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (prefetcher_.joinable()) prefetcher_.join();
}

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
  set->empty_ = std::make_unique<Device>(set.get(), "");
  set->first_ns_ = std::numeric_limits<MonoNs>::max();
  set->last_ns_ = std::numeric_limits<MonoNs>::min();
  bool have_offset = false;
  // Each file is indexed (its chunks decompressed once and let go) on a thread of its own.
  std::vector<std::future<absl::StatusOr<std::unique_ptr<mcap::ChunkedReader>>>> reads;
  for (const fs::path& path : files) {
    reads.push_back(std::async(std::launch::async, [path] { return mcap::ChunkedReader::Open(path.string()); }));
  }
  for (size_t i = 0; i < files.size(); ++i) {
    const fs::path& path = files[i];
    auto read = reads[i].get();
    if (!read.ok()) return read.status();
    mcap::ChunkedReader& reader = **read;
    const auto file = static_cast<uint32_t>(set->files_.size());
    // A log cut short by a crash (tail_problem) is replayed as far as it goes.
    std::map<uint16_t, std::pair<Device*, uint16_t>> by_channel;  // channel -> device, seam
    for (const mcap::ChunkedReader::MessageRef& m : reader.messages()) {
      auto known = by_channel.find(m.channel_id);
      if (known == by_channel.end()) {
        auto ch = reader.channels().find(m.channel_id);
        if (ch == reader.channels().end()) return absl::DataLossError(absl::StrCat(path.string(), ": a message of no channel"));
        const auto& meta = ch->second.metadata;
        auto device = meta.find("device");
        auto seam = meta.find("seam");
        auto schema = reader.schemas().find(ch->second.schema_id);
        if (device == meta.end() || seam == meta.end() || schema == reader.schemas().end()) {
          return absl::DataLossError(absl::StrCat(path.string(), ": channel ", ch->second.topic, " names no device, seam or schema"));
        }
        std::unique_ptr<Device>& d = set->devices_[device->second];
        if (!d) d = std::make_unique<Device>(set.get(), device->second);
        known = by_channel.emplace(m.channel_id, std::make_pair(d.get(), d->SeamIndex(seam->second, schema->second.name))).first;
        if (!have_offset) {
          if (auto off = meta.find("utc_minus_monotonic_ns"); off != meta.end()) {
            have_offset = absl::SimpleAtoi(off->second, &set->utc_minus_mono_ns_);
          }
        }
      }
      Entry e;
      e.arrival_ns = static_cast<MonoNs>(m.log_time);
      e.sequence = m.sequence;
      e.seam = known->second.second;
      e.source = {file, m.chunk, m.offset, m.size, {}};
      set->first_ns_ = std::min(set->first_ns_, e.arrival_ns);
      set->last_ns_ = std::max(set->last_ns_, e.arrival_ns);
      known->second.first->entries().push_back(e);
    }
    (void)reader.TakeMessages();
    set->chunks_.emplace_back(reader.chunk_count());
    set->files_.push_back(std::move(*read));
  }
  for (auto& [id, d] : set->devices_) std::stable_sort(d->entries().begin(), d->entries().end(), Earlier);
  if (set->devices_.empty()) return absl::NotFoundError(absl::StrCat("the device logs in ", logs.string(), " hold no records"));
  if (fs::exists(logs / "config.json")) {
    auto config = ReadFileToString((logs / "config.json").string());
    if (!config.ok()) return config.status();
    set->config_json_ = *config;
  }
  set->prefetcher_ = std::thread([s = set.get()] { s->PrefetchLoop(); });
  return set;
}

const DeviceReplay* DeviceLogSet::For(const std::string& device_id) const {
  auto it = devices_.find(device_id);
  return it == devices_.end() ? empty_.get() : it->second.get();
}

absl::StatusOr<std::shared_ptr<const std::string>> DeviceLogSet::Chunk(uint32_t file, uint32_t chunk) const {
  const ChunkKey key{file, chunk};
  {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      if (auto held = chunks_[file][chunk].lock()) return held;
      if (auto it = ready_.find(key); it != ready_.end()) {
        std::shared_ptr<const std::string> bytes = std::move(it->second);
        ready_.erase(it);
        chunks_[file][chunk] = bytes;
        cv_.notify_all();  // room to read ahead again
        return bytes;
      }
      if (reading_ != key) break;
      cv_.wait(lock);  // being read ahead: wait for it rather than read it twice
    }
    if (auto it = std::find(wanted_.begin(), wanted_.end(), key); it != wanted_.end()) wanted_.erase(it);
  }
  // Read outside the lock: other devices' cursors read their own files meanwhile.
  auto bytes = files_[file]->ReadChunk(chunk);
  if (!bytes.ok()) return bytes.status();
  std::lock_guard<std::mutex> lock(mu_);
  if (auto held = chunks_[file][chunk].lock()) return held;  // another cursor was quicker
  chunks_[file][chunk] = *bytes;
  return bytes;
}

void DeviceLogSet::Prefetch(uint32_t file, uint32_t chunk) const {
  const ChunkKey key{file, chunk};
  std::lock_guard<std::mutex> lock(mu_);
  if (file >= chunks_.size() || chunk >= chunks_[file].size() || !chunks_[file][chunk].expired()) return;
  if (ready_.count(key) || reading_ == key || std::find(wanted_.begin(), wanted_.end(), key) != wanted_.end()) return;
  wanted_.push_back(key);
  cv_.notify_all();
}

void DeviceLogSet::PrefetchLoop() {
  std::unique_lock<std::mutex> lock(mu_);
  while (true) {
    cv_.wait(lock, [this] { return stopping_ || (!wanted_.empty() && ready_.size() < kMaxReadAhead); });
    if (stopping_) return;
    const ChunkKey key = wanted_.front();
    wanted_.pop_front();
    if (!chunks_[key.first][key.second].expired()) continue;
    reading_ = key;
    lock.unlock();
    auto bytes = files_[key.first]->ReadChunk(key.second);
    lock.lock();
    reading_.reset();
    // A chunk that fails here is read again by the cursor that wants it, which reports it.
    if (bytes.ok()) ready_[key] = *std::move(bytes);
    cv_.notify_all();
  }
}

void DeviceLogSet::NoteReadError(absl::Status s) const {
  std::lock_guard<std::mutex> lock(mu_);
  if (read_error_.ok()) read_error_ = std::move(s);
}

absl::Status DeviceLogSet::read_error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return read_error_;
}

absl::Status DeviceLogSet::ApplyFaults(const std::vector<ReplayFault>& faults, uint64_t seed) {
  if (faults.empty()) return absl::OkStatus();
  // Times count from the first StartTake command.
  MonoNs t0 = first_ns_;
  for (auto c = For("console")->Read(); const ReplayRecord* r = c->Peek(); c->Next()) {
    devicelog::v1::Command command;
    if (ParseRecord(*r, &command) && command.method() == "/duet.v1.Studio/StartTake") {
      t0 = r->arrival_ns;
      break;
    }
  }
  for (const ReplayFault& f : faults) {
    if (f.kind == ReplayFault::Kind::kDiskFull || f.kind == ReplayFault::Kind::kSlowDisk) continue;
    auto it = devices_.find(f.device);
    if (it == devices_.end()) {
      return absl::InvalidArgumentError(absl::StrCat("--fault ", f.spec, ": the log has no device ", f.device,
                                                     " (it has ", absl::StrJoin(devices(), ", "), ")"));
    }
    Device& device = *it->second;
    std::vector<Entry>& records = device.entries();
    std::mt19937_64 rng(seed ^ std::hash<std::string>()(f.spec));
    std::uniform_real_distribution<double> unit(0, 1);
    auto seam_of = [&](const Entry& e) -> const std::string& { return device.seam(e).seam; };
    auto hit = [&](const Entry& e) { return f.seam.empty() || seam_of(e) == f.seam; };
    // A simulated device's own stamp moves with its arrival.
    auto shift = [](Entry& e, int64_t ns) {
      e.arrival_ns += ns;
      e.source.edits.stamp_shift_ns += ns;
    };
    const MonoNs from = t0 + static_cast<MonoNs>(f.at_s * 1e9);
    const MonoNs until = from + static_cast<MonoNs>(f.for_s * 1e9);
    std::vector<Entry> out;
    out.reserve(records.size());
    switch (f.kind) {
      case ReplayFault::Kind::kDrop:
        for (Entry& r : records) {
          if (!(hit(r) && unit(rng) * 100 < f.percent)) out.push_back(r);
        }
        break;
      case ReplayFault::Kind::kDuplicate:
        for (Entry& r : records) {
          const bool twice = hit(r) && unit(rng) * 100 < f.percent;
          out.push_back(r);
          if (twice) out.push_back(r);
        }
        break;
      case ReplayFault::Kind::kReorder:
        // The record comes after the next one of its seam: their arrival slots swap.
        for (size_t i = 0; i + 1 < records.size(); ++i) {
          if (!hit(records[i]) || records[i + 1].seam != records[i].seam || unit(rng) * 100 >= f.percent) continue;
          std::swap(records[i].source, records[i + 1].source);
          ++i;
        }
        out = std::move(records);
        break;
      case ReplayFault::Kind::kJitter: {
        std::uniform_real_distribution<double> ms(-f.ms, f.ms);
        for (Entry& r : records) {
          if (hit(r)) shift(r, static_cast<int64_t>(ms(rng) * 1e6));
          out.push_back(r);
        }
        break;
      }
      case ReplayFault::Kind::kStep:
        for (Entry& r : records) {
          if (r.arrival_ns >= from) shift(r, static_cast<int64_t>(f.ms * 1e6));
          out.push_back(r);
        }
        break;
      case ReplayFault::Kind::kUnplug:
        for (Entry& r : records) {
          if (r.arrival_ns < from || r.arrival_ns >= until) out.push_back(r);
        }
        break;
      case ReplayFault::Kind::kXrun:
      case ReplayFault::Kind::kLtcLoss: {
        const bool xrun = f.kind == ReplayFault::Kind::kXrun;
        const MonoNs lost_until = xrun ? from + 100 * kNsPerMs : until;
        bool any = false;
        for (Entry& r : records) {
          if (seam_of(r) != "pcm" || device.seam(r).schema != kPcmReadSchema || r.arrival_ns < from) {
            out.push_back(r);
            continue;
          }
          any = true;
          if (xrun) {
            if (r.arrival_ns < lost_until) continue;  // overwritten in the ring before they were read
            ++r.source.edits.extra_xruns;             // recovered before every later read
          } else if (r.arrival_ns < lost_until) {
            r.source.edits.silenced = true;
          }
          out.push_back(r);
        }
        if (!any) return absl::InvalidArgumentError(absl::StrCat("--fault ", f.spec, ": ", f.device, " logged no PCM reads then"));
        break;
      }
      case ReplayFault::Kind::kDiskFull:
      case ReplayFault::Kind::kSlowDisk:
        break;
    }
    std::stable_sort(out.begin(), out.end(), Earlier);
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
  for (const auto& [id, d] : devices_) n += d->size();
  return n;
}

}  // namespace duet
