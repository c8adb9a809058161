#include "daemon/core/recorder.h"

#include <fcntl.h>
#include <atomic>
#include <soxr.h>
#include <unistd.h>

#include <algorithm>
#include <limits>
#include <cmath>
#include <deque>
#include <filesystem>
#include <set>

#include "absl/strings/str_cat.h"
#include "daemon/bundle/bwf.h"
#include "daemon/bundle/mcap.h"
#include "daemon/core/cut.h"
#include "daemon/core/interact_export.h"
#include "daemon/core/live_mic.h"
#include "duet/base/checksum.h"
#include "duet/base/status_macros.h"
#include "duet/base/arkit.h"
#include "duet/v1/face.pb.h"
#include "foxglove/CompressedImage.pb.h"
#include "daemon/core/foxglove_convert.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawImage.pb.h"
#include "google/protobuf/descriptor.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

// Chunks, WAV headers and the manifest reach the disk this often: a crash loses less than this
// plus one writer poll.
constexpr int64_t kFlushPeriodNs = 500 * kNsPerMs;

}  // namespace

mcap::Compression BundleCompression::For(StreamKind kind) const {
  switch (kind) {
    case StreamKind::kColor: return color;
    case StreamKind::kDepth: return depth;
    case StreamKind::kFace: return face;
    case StreamKind::kMocap: return mocap;
    case StreamKind::kAudio: return mcap::Compression::kNone;
  }
  return mcap::Compression::kNone;
}

// One stream's writer and its thread. `mu` guards the writer: its thread polls under it, the
// take's thread fills the manifest under it.
struct WriterSlot {
  std::unique_ptr<StreamWriter> writer;
  std::thread thread;
  std::mutex mu;
  absl::Status status;    // guarded by mu: the first error
  bool finished = false;  // guarded by mu: done or failed
  std::atomic<bool> done{false};  // `finished` once set, readable without mu
};

// Shared by all writers of one take. Read-mostly; the stop frame is set once.
struct TakeTiming {
  FrameRate house;
  HouseClock* clock_map = nullptr;
  int64_t start_frame = 0;
  int64_t start_utc_ns = 0;
  // Set once by SetStop. Writers read it after draining their ring: whatever they drained
  // arrived before the stop was decided, so none of it can lie past the stop frame.
  const std::atomic<int64_t>* stop = nullptr;
  double timeout_ns = 2e9;
  std::optional<int64_t> stop_frame() const {
    const int64_t v = stop != nullptr ? stop->load(std::memory_order_acquire) : -1;
    return v >= 0 ? std::optional<int64_t>(v) : std::nullopt;
  }
};

// The smallest house frame >= `from` where `ok` (monotonic: false, then true from some frame on).
template <typename Pred>
int64_t FirstFrameWhere(int64_t from, Pred ok) {
  if (ok(from)) return from;
  int64_t step = 1;
  while (!ok(from + step)) {
    if (step > (int64_t{1} << 40)) return from + step;
    step *= 2;
  }
  int64_t lo = from + step / 2, hi = from + step;  // ok(hi), !ok(lo)
  while (hi - lo > 1) {
    const int64_t mid = lo + (hi - lo) / 2;
    (ok(mid) ? hi : lo) = mid;
  }
  return hi;
}

class StreamWriter {
 public:
  explicit StreamWriter(CaptureStream* stream) : stream_(stream) {}
  virtual ~StreamWriter() = default;
  // Moves newly captured data into the files.
  virtual absl::Status Poll(const TakeTiming& t, MonoNs now) = 0;
  virtual bool done(const TakeTiming& t) const = 0;
  // The first house frame a stop may still be set at: nothing at or after it is written yet.
  virtual int64_t EarliestStop(const TakeTiming& t) const = 0;
  virtual absl::Status Flush() = 0;
  virtual absl::Status Close() = 0;
  // Recovery after a write error: make what is on disk as readable as possible.
  virtual void Salvage() = 0;
  virtual void Fill(const TakeTiming& t, std::vector<StreamRecord>* out) const = 0;
  // Where the device's own data began in the take (first_frame -1 while none has come).
  virtual StreamStartRecord StartRecord(const TakeTiming& t) const = 0;
  // Live-microphone switches so far (audio writers only).
  virtual void FillLiveMic(std::vector<LiveMicRecord>* out) const {}
  virtual std::vector<std::string> files() const = 0;
  // The SHA-256 of `rel_file` as hashed while it was written, once closed; nullopt when it must
  // be read back (a BWF, whose header is rewritten in place).
  virtual std::optional<std::string> WrittenSha256(const std::string& rel_file) const { return std::nullopt; }

 protected:
  // Called after each ring read with how many items it brought. A stream counts as lost once
  // the stop frame has passed and it has sent nothing for the device timeout (a live stream
  // that is merely slow, or still settling its cut, is waited for).
  bool LostAfterStop(const TakeTiming& t, std::optional<int64_t> stop_frame, MonoNs now, size_t new_items) {
    if (new_items > 0 || last_data_ns_ == 0) last_data_ns_ = now;
    if (!stop_frame) return false;
    return StreamLost(t.clock_map->MonoOfFrame(static_cast<double>(*stop_frame)), now, last_data_ns_, t.timeout_ns);
  }

  // Called for each item written (stream index `index`): the fit as the take's items left it.
  void NoteFit(int64_t index) {
    std::optional<FitSnapshot> s = stream_->FitAt(index);
    if (!s) return;
    if (!first_fit_) first_fit_ = s;
    last_fit_ = std::move(s);
  }

  // The clock fit's record, with what its gate and the counter did during the take: as the
  // last item written left them, so the record follows from the items alone (replay); the fit as
  // it stands now for a stream that wrote nothing.
  void FillFit(StreamRecord* r) const {
    if (first_fit_ && last_fit_) {
      r->clock_fit = last_fit_->fit;
      r->clock_fit.outliers = last_fit_->timeline.outliers - first_fit_->timeline.outliers;
      r->clock_fit.refits = last_fit_->timeline.discontinuities - first_fit_->timeline.discontinuities;
      r->counter_jumps = last_fit_->counter.jumps - first_fit_->counter.jumps;
      r->counter_wraps = last_fit_->counter.wraps - first_fit_->counter.wraps;
      return;
    }
    r->clock_fit = stream_->fit_record();
    const StreamStats now = stream_->stats();
    r->clock_fit.outliers = now.timeline.outliers - stats_at_open_.timeline.outliers;
    r->clock_fit.refits = now.timeline.discontinuities - stats_at_open_.timeline.discontinuities;
    r->counter_jumps = now.counter.jumps - stats_at_open_.counter.jumps;
    r->counter_wraps = now.counter.wraps - stats_at_open_.counter.wraps;
  }


 public:
  const StreamDescriptor& stream_descriptor() const { return stream_->descriptor(); }

 protected:
  CaptureStream* stream_;
  const StreamStats stats_at_open_ = stream_->stats();
  MonoNs last_data_ns_ = 0;
  std::optional<FitSnapshot> first_fit_, last_fit_;  // after the first and the last item written
};

namespace {

// Color, depth and mocap: one MCAP file each.
class FrameWriter final : public StreamWriter {
 public:
  FrameWriter(CaptureStream* stream, std::string dir, std::string rel_file, mcap::Compression compression,
              int zstd_level)
      : StreamWriter(stream), dir_(std::move(dir)), rel_file_(std::move(rel_file)),
        compression_(compression), zstd_level_(zstd_level) {}

  absl::Status Open(const TakeTiming& t, std::shared_ptr<WriteBudget> budget) {
    const StreamDescriptor& d = stream_->descriptor();
    grid_ = SlotGrid(d.rate, t.house);
    start_slot_ = grid_.FirstSlot(t.start_frame);
    next_slot_ = start_slot_;
    chunk_slots_ = std::max<int64_t>(1, std::llround(d.rate.value() * kFlushPeriodNs / 1e9));
    cursor_ = stream_->frames().oldest_seq();
    // Direct: chunks go to the disk past the page cache (WritableFile::Create says why).
    DUET_ASSIGN_OR_RETURN(auto file, WritableFile::Create(dir_ + "/" + rel_file_, std::move(budget), /*direct=*/true));
    mcap::WriterOptions options{"", "duet"};
    options.compression = compression_;
    options.zstd_level = zstd_level_;
    DUET_ASSIGN_OR_RETURN(mcap_, mcap::Writer::Open(std::move(file), options));
    const google::protobuf::Descriptor* desc =
        d.kind == StreamKind::kColor   ? foxglove::CompressedImage::descriptor()
        : d.kind == StreamKind::kDepth ? foxglove::RawImage::descriptor()
        : d.kind == StreamKind::kFace  ? duet::v1::FaceWeights::descriptor()
                                       : foxglove::FrameTransforms::descriptor();
    DUET_ASSIGN_OR_RETURN(uint16_t schema,
                          mcap_->AddSchema(desc->full_name(), "protobuf", DescriptorSet(desc)));
    std::map<std::string, std::string> meta{{"actor", d.actor},
                                            {"device_id", d.device_id},
                                            {"rate", d.rate.ToString()},
                                            {"house_rate", t.house.ToString()}};
    if (d.kind == StreamKind::kFace) {
      std::string cols;
      for (const char* n : kArkitBlendshapes) cols += std::string(cols.empty() ? "" : ",") + n;
      for (const char* n : kLiveLinkHeadColumns) cols += std::string(",") + n;
      meta["columns"] = cols;
    }
    DUET_ASSIGN_OR_RETURN(channel_, mcap_->AddChannel(schema, "/" + d.name, "protobuf", meta));
    return absl::OkStatus();
  }

  int64_t StopSlot(int64_t stop_frame) const { return grid_.FirstSlot(stop_frame); }

  int64_t EarliestStop(const TakeTiming& t) const override {
    return FirstFrameWhere(t.start_frame + 1, [&](int64_t h) { return StopSlot(h) >= next_slot_; });
  }

  absl::Status Poll(const TakeTiming& t, MonoNs now) override {
    uint64_t missed = 0;
    auto fresh = stream_->frames().ReadFrom(&cursor_, &missed);
    for (auto& f : fresh) pending_.push_back(std::move(f));
    if (missed > 0 && primed_) {
      drops_["ring_overrun"] += static_cast<int64_t>(missed);
      overrun_ = true;  // the next gap is what the ring lost
    }
    primed_ = true;  // before the first read, evictions only trim the pre-roll
    const std::optional<int64_t> stop_frame = t.stop_frame();
    const bool lost = LostAfterStop(t, stop_frame, now, fresh.size());
    const auto fit = stream_->fit();
    while (!pending_.empty() && fit && !finished_) {
      const IndexedFrame& frame = *pending_.front();
      const auto pos = t.clock_map->FrameAt(static_cast<MonoNs>(fit->Map(static_cast<double>(frame.index))));
      if (!pos) break;
      const FramePlacement placed = PlaceFrame(stream_->descriptor(), *frame.frame, *pos, t.house);
      const int64_t slot = grid_.SlotAt(placed.position);
      const SlotDecision decision = DecideSlot(
          slot, start_slot_, next_slot_, stop_frame ? std::optional<int64_t>(StopSlot(*stop_frame)) : std::nullopt);
      if (decision.action == SlotAction::kPastStop) {
        // Frames lost before the stop (a ring that overran at the end) are a gap too.
        const int64_t end = StopSlot(*stop_frame);
        if (next_slot_ < end) gaps_.push_back({next_slot_, end - next_slot_, GapCause()});
        next_slot_ = std::max(next_slot_, end);
        finished_ = true;
        break;
      }
      if (decision.action == SlotAction::kDuplicate) {
        ++drops_["duplicate"];
      } else if (decision.action == SlotAction::kWrite) {
        if (decision.missing > 0) gaps_.push_back({next_slot_, decision.missing, GapCause()});
        overrun_ = false;
        DUET_RETURN_IF_ERROR(WriteFrame(t, *frame.frame, slot));
        NoteFit(frame.index);
        next_slot_ = slot + 1;
        if (placed.by_timecode) ++timecode_placed_;
        if (placed.timecode_refused) ++timecode_refused_;
      }
      pending_.pop_front();
    }
    if (lost && !finished_) {
      const int64_t end = StopSlot(*stop_frame);
      if (next_slot_ < end) gaps_.push_back({next_slot_, end - next_slot_, "device_lost"});
      finished_ = true;
    }
    return absl::OkStatus();
  }

  bool done(const TakeTiming& t) const override { return finished_; }

  // Why the frames before the next one written are missing: the ring overran (this writer fell
  // behind), or the device never delivered them.
  const char* GapCause() const { return overrun_ ? "ring_overrun" : "missing"; }

  // `f` is of the stream's kind: CaptureStream only rings frames of the type its kind takes.
  absl::Status WriteFrame(const TakeTiming& t, const CapturedFrame& f, int64_t slot) {
    const StreamDescriptor& d = stream_->descriptor();
    const uint64_t log_time = grid_.LogTimeNs(slot);
    const int64_t house_frame = grid_.HouseFrameOf(slot);
    // Duet's timing fields (100-103) are the same on all three Foxglove schemas.
    auto timed = [&](auto& m) {
      m.set_house_frame(house_frame);
      m.set_device_timestamp_ns(f.timestamp_ns);
      m.set_device_sequence(f.sequence);
      m.set_stream_frame(slot);
      return m.SerializeAsString();
    };
    // The camera's own clocks, where a metadata node gave them.
    auto hardware = [&](duet::v1::HardwareClock* h) {
      const auto& hw = static_cast<const ImageFrame&>(f).hardware_clock;
      if (!hw) return;
      h->set_host_ns(hw->host_ns);
      h->set_usb_sof(hw->usb_sof);
      h->set_has_pts(hw->has_pts);
      h->set_pts(hw->pts);
      h->set_has_scr(hw->has_scr);
      h->set_scr_stc(hw->scr_stc);
      h->set_scr_sof(hw->scr_sof);
      h->set_has_frame_counter(hw->has_frame_counter);
      h->set_frame_counter(hw->frame_counter);
      h->set_optical_us(hw->optical_us);
    };
    std::string bytes;
    std::string_view payload;  // image bytes, framed as the message's `data` field after `bytes`
    if (d.kind == StreamKind::kColor) {
      foxglove::CompressedImage m;
      FillImageHeader(log_time, d.actor + "/color", d.format, &m);
      if (static_cast<const ImageFrame&>(f).hardware_clock) hardware(m.mutable_hardware_clock());
      payload = static_cast<const ImageFrame&>(f).data;
      bytes = timed(m);
      AppendBytesFieldHeader(foxglove::CompressedImage::kDataFieldNumber, payload.size(), &bytes);
    } else if (d.kind == StreamKind::kDepth) {
      foxglove::RawImage m;
      FillDepthHeader(log_time, d.actor + "/depth", d.width, d.height, d.format, &m);
      if (static_cast<const ImageFrame&>(f).hardware_clock) hardware(m.mutable_hardware_clock());
      payload = static_cast<const ImageFrame&>(f).data;
      bytes = timed(m);
      AppendBytesFieldHeader(foxglove::RawImage::kDataFieldNumber, payload.size(), &bytes);
    } else if (d.kind == StreamKind::kFace) {
      duet::v1::FaceWeights m;
      SetTimestamp(m.mutable_timestamp(), log_time);
      m.set_frame_id(d.actor + "/face");
      for (float w : static_cast<const FaceFrame&>(f).weights) m.add_weights(w);
      bytes = timed(m);
    } else {
      foxglove::FrameTransforms m;
      FillFrameTransforms(static_cast<const MocapObjectsFrame&>(f).objects, log_time, &m);
      bytes = timed(m);
    }
    if (count_ == 0) {
      first_slot_ = slot;
      first_sequence_ = static_cast<int64_t>(f.sequence);
    }
    // A chunk holds the slots of one half second of the take: its bounds follow from the frames,
    // not from when the writer ran, so the same frames make the same file (replay, docs/replay.md).
    const int64_t period = (slot - start_slot_) / chunk_slots_;
    if (period != chunk_period_) {
      DUET_RETURN_IF_ERROR(mcap_->FlushChunk());
      in_closed_chunks_ = count_;
      chunk_period_ = period;
    }
    ++count_;
    return mcap_->WriteParts(channel_, static_cast<uint32_t>(count_ - 1), log_time,
                             static_cast<uint64_t>(f.timestamp_ns), {bytes, payload});
  }

  // Makes the closed chunks durable (fdatasync). The open one closes at its half second's end.
  absl::Status Flush() override {
    if (!mcap_) return absl::OkStatus();
    DUET_RETURN_IF_ERROR(mcap_->Sync());
    on_disk_ = in_closed_chunks_;
    return absl::OkStatus();
  }
  absl::Status Close() override {
    if (!mcap_) return absl::OkStatus();
    absl::Status s = mcap_->Close();
    if (s.ok()) {
      sha256_ = mcap_->sha256();
      on_disk_ = count_;
    }
    stored_bytes_ = static_cast<int64_t>(mcap_->stored_bytes());
    mcap_.reset();
    return s;
  }
  std::optional<std::string> WrittenSha256(const std::string& rel_file) const override {
    return rel_file == rel_file_ ? sha256_ : std::nullopt;
  }
  void Salvage() override {
    // A failed close leaves the file linearly readable up to its last complete chunk.
    if (mcap_) (void)mcap_->Close();
    mcap_.reset();
  }

  void Fill(const TakeTiming& t, std::vector<StreamRecord>* out) const override {
    const StreamDescriptor& d = stream_->descriptor();
    StreamRecord r;
    r.name = d.name;
    r.kind = StreamKindName(d.kind);
    r.actor = d.actor;
    r.device_id = d.device_id;
    r.file = rel_file_;
    r.rate = d.rate.ToString();
    r.first_frame = count_ > 0 ? first_slot_ : start_slot_;
    const int64_t house_first = grid_.HouseFrameOf(r.first_frame);
    r.first_frame_timecode = Timecode::OfFrameCount(house_first, t.house).ToString();
    // What is in the file: frames still in the open chunk are not, until the next flush (a
    // manifest written meanwhile must not promise what a crash would lose).
    r.count = on_disk_;
    const auto stop_frame = t.stop_frame();
    r.expected_count = stop_frame ? StopSlot(*stop_frame) - start_slot_ : 0;
    r.first_device_index = first_sequence_;
    r.compression = mcap::CompressionConfigName(compression_);
    r.stored_bytes = stored_bytes_;
    r.gaps = gaps_;
    r.drops = drops_;
    r.timecode_placed = timecode_placed_;
    r.timecode_refused = timecode_refused_;
    FillFit(&r);
    out->push_back(std::move(r));
  }
  StreamStartRecord StartRecord(const TakeTiming& t) const override {
    StreamStartRecord r;
    r.stream = stream_->descriptor().name;
    if (count_ > 0) r.first_frame = grid_.HouseFrameOf(first_slot_);
    return r;
  }
  std::vector<std::string> files() const override { return {rel_file_}; }

 private:
  std::string dir_, rel_file_;
  const mcap::Compression compression_;
  const int zstd_level_;
  std::optional<std::string> sha256_;
  int64_t stored_bytes_ = 0;
  int64_t on_disk_ = 0;  // frames in complete, synced chunks
  int64_t in_closed_chunks_ = 0;  // frames in complete chunks
  int64_t chunk_slots_ = 1;       // slots per chunk: half a second
  int64_t chunk_period_ = 0;      // the half second the open chunk holds
  std::unique_ptr<mcap::Writer> mcap_;
  uint16_t channel_ = 0;
  SlotGrid grid_;
  int64_t start_slot_ = 0, next_slot_ = 0, first_slot_ = 0, first_sequence_ = 0, count_ = 0;
  int64_t timecode_placed_ = 0, timecode_refused_ = 0;  // frames placed by their timecode, or not
  uint64_t cursor_ = 0;
  std::deque<std::shared_ptr<const IndexedFrame>> pending_;
  std::vector<GapRecord> gaps_;
  std::map<std::string, int64_t> drops_;
  bool finished_ = false;
  bool primed_ = false;
  bool overrun_ = false;
};

// A two-channel head-rig capture: one BWF per microphone.
class AudioWriter final : public StreamWriter {
 public:
  AudioWriter(CaptureStream* stream, std::string dir, std::vector<std::string> rel_files,
              std::vector<std::string> names, std::function<void(const LiveMicRecord&)> on_live_mic)
      : StreamWriter(stream), dir_(std::move(dir)), rel_files_(std::move(rel_files)),
        names_(std::move(names)), on_live_mic_(std::move(on_live_mic)) {}

  absl::Status Open(const TakeTiming& t, const TakeInfo& info, std::shared_ptr<WriteBudget> budget) {
    const StreamDescriptor& d = stream_->descriptor();
    rate_ = static_cast<int>(d.rate.num / d.rate.den);
    cursor_ = stream_->audio().oldest_seq();
    house_ = t.house;
    start_frame_ = t.start_frame;
    if (names_.size() >= 2 && names_[0] == "main" && names_[1] == "backup") selector_.emplace(rate_);
    const Timecode start = Timecode::OfFrameCount(t.start_frame, t.house);
    time_reference_ = start.SamplesSinceMidnight(rate_);
    // The microphone's native format is kept; a format the BWF cannot hold is a config error
    // the backend should have refused, so it fails the take loudly.
    DUET_ASSIGN_OR_RETURN(const BwfSampleFormat format, BwfSampleFormatFor(d.format));
    for (size_t c = 0; c < rel_files_.size(); ++c) {
      BwfInfo bi;
      bi.sample_rate = rate_;
      bi.format = format;
      bi.channels = 1;
      bi.time_reference = time_reference_;
      bi.timecode_rate = t.house;
      bi.description = absl::StrCat("duet take ", info.id, " ", names_[c]);
      bi.originator_reference = absl::StrCat(info.slate, "_", info.take_number, "_", names_[c]);
      bi.scene = info.slate;
      bi.take = absl::StrCat(info.take_number);
      bi.track_name = names_[c];
      bi.note = info.notes;
      bi.origination_utc_ns = t.start_utc_ns;
      DUET_ASSIGN_OR_RETURN(auto w, BwfWriter::Create(dir_ + "/" + rel_files_[c], bi, budget));
      bwf_.push_back(std::move(w));
    }
    out_.resize(bwf_.size());
    return absl::OkStatus();
  }

  struct Cut {
    int64_t sample = 0;
    const char* by = "";  // "ltc" or "clock_fit" (StreamRecord::start_cut)
  };
  // What places a cut at one house frame: the house clock's time for it, the stream's clock fit
  // and the stream's own LTC line (when its device decodes one).
  struct CutFits {
    double mono_ns = 0;
    LinearMap fit;
    std::optional<AudioTimecodeLine> line;
  };

  // The device sample under house frame `frame` by `f`: on the stream's own LTC line when it
  // agrees with the house clock (the interface's sample clock then places the cut, no timestamp
  // does), else where the stream's clock fit maps the house clock's time for it.
  Cut CutBy(const TakeTiming& t, int64_t frame, const CutFits& f) const {
    if (f.line) {
      const std::optional<double> off = LineDisagreementNs(*f.line, f.fit, frame, f.mono_ns);
      if (off && std::fabs(*off) < TimecodeLineToleranceNs(t.house)) {
        if (const auto s = CutSampleOnLine(*f.line, frame)) return Cut{*s, "ltc"};
      } else if (off && !line_refused_) {
        line_refused_ = true;
        spdlog::warn("{}: its LTC puts frame {} {:.1f} ms from the house clock: not the house generator, cut by the clock fit",
                     stream_->descriptor().name, frame, *off / 1e6);
      }
    }
    return Cut{CutSample(f.fit, f.mono_ns).value_or(0), "clock_fit"};
  }

  // The fits as the data that settles a cut at `frame` left them: the house clock's after its
  // reading of the frame half the settle (`settle` samples, half a second) later, the stream's
  // after the period that holds the sample the settle past the frame's time, with that period's
  // LTC line. The cut then follows from the inputs alone, not from when the writer
  // polled, so a replay cuts where the take did (the fits as they stood at a poll put a JACK
  // take's cut 3 samples from its replay's), and it sits inside the fit window instead of at its
  // newest end, where a lower-envelope fit is least certain. nullopt until that data is here.
  std::optional<CutFits> SettledFits(const TakeTiming& t, int64_t frame, int64_t settle) const {
    const double settle_ns = static_cast<double>(settle) * 1e9 / rate_;
    const int64_t settle_frames = CeilDiv(static_cast<__int128>(settle) * t.house.num(),
                                          static_cast<__int128>(2 * rate_) * t.house.den());
    CutFits f;
    if (const auto h = t.clock_map->FitAt(frame + settle_frames); h && h->fit.slope_ns > 0) {
      f.mono_ns = LinearMap{h->fit.x0, h->fit.y0_ns, h->fit.slope_ns}.Map(static_cast<double>(frame));
    } else {
      // No reading of a frame that late: not yet, or the house clock free-runs on a line that no
      // longer moves; after a second of audio past the frame, its line as it stands.
      const auto mono = t.clock_map->MonoOfFrame(static_cast<double>(frame));
      if (!mono || arrivals_.empty() || static_cast<double>(arrivals_.back().timestamp_ns) < *mono + 2 * settle_ns) {
        return std::nullopt;
      }
      f.mono_ns = *mono;
    }
    const double ns_per_sample = 1e9 / rate_;
    for (const Arrival& a : arrivals_) {
      if (static_cast<double>(a.timestamp_ns) + static_cast<double>(a.frames) * ns_per_sample < f.mono_ns + settle_ns) continue;
      if (const auto s = stream_->FitAt(a.first_sample); s && s->fit.slope_ns > 0) {
        f.fit = LinearMap{s->fit.x0, s->fit.y0_ns, s->fit.slope_ns};
      } else if (const auto now = stream_->fit()) {
        f.fit = *now;  // older than the fit history holds: the fit as it stands
      } else {
        return std::nullopt;
      }
      f.line = a.line;
      return f;
    }
    return std::nullopt;
  }

  std::optional<int64_t> SettledSample(const TakeTiming& t, int64_t frame, int64_t settle, std::string* by) const {
    const std::optional<CutFits> f = SettledFits(t, frame, settle);
    if (!f) return std::nullopt;
    const Cut c = CutBy(t, frame, *f);
    *by = c.by;
    return c.sample;
  }

  // The device's own LTC line as its newest period with one carried it (a fit over the last
  // minute); nullopt when none of the periods kept has one.
  std::optional<AudioTimecodeLine> NewestLine() const {
    for (auto a = arrivals_.rbegin(); a != arrivals_.rend(); ++a) {
      if (a->line) return a->line;
    }
    return std::nullopt;
  }

  // Where a cut at `frame` would fall by the fits as they stand now (how far to write before the
  // stop is settled, the earliest stop).
  std::optional<int64_t> EstimatedSample(const TakeTiming& t, int64_t frame) const {
    const auto fit = stream_->fit();
    const auto mono = t.clock_map->MonoOfFrame(static_cast<double>(frame));
    if (!fit || !mono) return std::nullopt;
    return CutBy(t, frame, CutFits{*mono, *fit, NewestLine()}).sample;
  }

  // What one poll brings goes to each file in one write (a disk whose every write is slow then
  // costs latency, not samples).
  absl::Status Poll(const TakeTiming& t, MonoNs now) override {
    absl::Status s = Place(t, now);
    absl::Status w = WriteOut();
    return s.ok() ? w : s;
  }

  int64_t EarliestStop(const TakeTiming& t) const override {
    if (!start_sample_) return t.start_frame + 1;  // nothing written yet
    return FirstFrameWhere(t.start_frame + 1, [&](int64_t h) {
      const std::optional<int64_t> s = EstimatedSample(t, h);
      return !s || *s >= next_sample_;
    });
  }

  absl::Status Place(const TakeTiming& t, MonoNs now) {
    uint64_t missed = 0;
    auto fresh = stream_->audio().ReadFrom(&cursor_, &missed);
    for (auto& b : fresh) {
      arrivals_.push_back({b->first_sample, b->frames(), b->timestamp_ns, b->timecode_line});
      while (arrivals_.size() > kArrivals) arrivals_.pop_front();
      pending_.push_back(std::move(b));
    }
    if (missed > 0 && primed_) {
      drops_["ring_overrun"] += static_cast<int64_t>(missed);
      overrun_ = true;
    }
    primed_ = true;
    const std::optional<int64_t> stop_frame = t.stop_frame();
    const bool lost = LostAfterStop(t, stop_frame, now, fresh.size());
    const int64_t settle = rate_ / 2;
    if (!start_sample_) {
      start_sample_ = SettledSample(t, t.start_frame, settle, &start_cut_);
      if (start_sample_) next_sample_ = *start_sample_;
    }
    if (stop_frame && !stop_sample_) stop_sample_ = SettledSample(t, *stop_frame, settle, &stop_cut_);
    if (!start_sample_) {
      if (lost) {  // nothing around the start ever arrived
        gaps_.push_back({0, ExpectedSamples(t), "device_lost"});
        finished_ = true;
      }
      return absl::OkStatus();
    }
    // Until the stop sample is settled, write only up to 100 ms before its current estimate.
    int64_t limit = INT64_MAX;
    if (stop_sample_) {
      limit = *stop_sample_;
    } else if (stop_frame) {
      const auto estimate = EstimatedSample(t, *stop_frame);
      limit = estimate ? *estimate - rate_ / 10 : next_sample_;
    }
    while (!pending_.empty() && !finished_) {
      const CapturedAudio& b = *pending_.front();
      const int64_t end = b.first_sample + b.frames();
      if (end > next_sample_ && b.first_sample > next_sample_) {
        const int64_t gap = std::min(b.first_sample, limit) - next_sample_;
        if (gap > 0) {
          gaps_.push_back({next_sample_ - *start_sample_, gap, overrun_ ? "ring_overrun" : "missing"});
          overrun_ = false;
          DUET_RETURN_IF_ERROR(WriteSilence(gap));
          next_sample_ += gap;
        }
      }
      const int64_t from = std::max(b.first_sample, next_sample_);
      const int64_t to = std::min(end, limit);
      if (to > from) {
        if (!first_data_offset_) first_data_offset_ = from - *start_sample_;
        DUET_RETURN_IF_ERROR(WriteRange(b, from, to));
        NoteFit(b.first_sample);
        next_sample_ = to;
      }
      if (stop_sample_ && next_sample_ >= *stop_sample_) {
        finished_ = true;
        break;
      }
      if (!stop_sample_ && end > next_sample_) break;  // keep the rest until the stop is settled
      pending_.pop_front();
    }
    if (lost && !finished_) {
      const int64_t expected = ExpectedSamples(t);
      const int64_t have = next_sample_ - *start_sample_;
      if (have < expected) gaps_.push_back({have, expected - have, "device_lost"});
      finished_ = true;
    }
    return absl::OkStatus();
  }

  int64_t ExpectedSamples(const TakeTiming& t) const {
    const auto stop_frame = t.stop_frame();
    return stop_frame ? duet::ExpectedSamples(t.start_frame, *stop_frame, rate_, t.house) : 0;
  }

  absl::Status WriteRange(const CapturedAudio& b, int64_t from, int64_t to) {
    const int64_t n = to - from;
    const size_t off = static_cast<size_t>(from - b.first_sample);
    for (size_t c = 0; c < bwf_.size(); ++c) {
      std::vector<int32_t>& ch = out_[c];
      for (int64_t i = 0; i < n; ++i) {
        ch.push_back(b.samples[(off + static_cast<size_t>(i)) * static_cast<size_t>(b.channels) + c]);
      }
    }
    if (selector_) {
      for (const LiveMicSwitch& sw : selector_->Feed(b.samples.data() + off * static_cast<size_t>(b.channels),
                                                     b.channels, n, from - *start_sample_)) {
        LiveMicRecord r;
        r.actor = stream_->descriptor().actor;
        r.mic = sw.mic;
        r.at_sample = sw.at_sample;
        r.reason = sw.reason;
        r.house_frame = HouseFrameOfSample(start_frame_, sw.at_sample, rate_, house_);
        r.timecode = Timecode::OfFrameCount(r.house_frame, house_).ToString();
        live_mic_.push_back(r);
        if (on_live_mic_) on_live_mic_(r);
      }
    }
    return absl::OkStatus();
  }

  absl::Status WriteSilence(int64_t n) {
    for (std::vector<int32_t>& ch : out_) ch.insert(ch.end(), static_cast<size_t>(n), 0);
    return absl::OkStatus();
  }

  // The samples placed since the last call, into the files.
  absl::Status WriteOut() {
    for (size_t c = 0; c < bwf_.size(); ++c) {
      if (out_[c].empty()) continue;
      absl::Status s = bwf_[c]->Write(out_[c].data(), static_cast<int64_t>(out_[c].size()));
      out_[c].clear();
      DUET_RETURN_IF_ERROR(s);
    }
    return absl::OkStatus();
  }

  bool done(const TakeTiming& t) const override { return finished_; }
  absl::Status Flush() override {
    DUET_RETURN_IF_ERROR(WriteOut());
    for (auto& w : bwf_) DUET_RETURN_IF_ERROR(w->RefreshHeader());
    return absl::OkStatus();
  }
  absl::Status Close() override {
    absl::Status first = WriteOut();
    for (auto& w : bwf_) {
      absl::Status s = w->Close();
      if (first.ok() && !s.ok()) first = s;
    }
    return first;
  }
  void Salvage() override {
    for (auto& w : bwf_) (void)w->Close();
    for (const std::string& f : rel_files_) (void)RepairWavHeader(dir_ + "/" + f);
  }

  void Fill(const TakeTiming& t, std::vector<StreamRecord>* out) const override {
    const StreamDescriptor& d = stream_->descriptor();
    for (size_t c = 0; c < bwf_.size(); ++c) {
      StreamRecord r;
      r.name = d.actor + "/mic/" + names_[c];
      r.kind = "audio";
      r.actor = d.actor;
      r.device_id = d.device_id;
      r.file = rel_files_[c];
      r.rate = d.rate.ToString();
      r.first_frame = t.start_frame;
      r.first_frame_timecode = Timecode::OfFrameCount(t.start_frame, t.house).ToString();
      r.count = bwf_[c]->frames_written();
      r.expected_count = ExpectedSamples(t);
      r.first_device_index = start_sample_.value_or(0);
      r.start_cut = start_cut_;
      r.stop_cut = stop_cut_;
      r.time_reference = time_reference_;
      r.sample_format = d.format;
      r.gaps = gaps_;
      r.drops = drops_;
      FillFit(&r);
      out->push_back(std::move(r));
    }
  }
  StreamStartRecord StartRecord(const TakeTiming& t) const override {
    StreamStartRecord r;
    r.stream = stream_->descriptor().name;
    if (first_data_offset_) {
      r.first_frame = HouseFrameOfSample(start_frame_, *first_data_offset_, rate_, house_);
    }
    return r;
  }
  std::vector<std::string> files() const override { return rel_files_; }
  void FillLiveMic(std::vector<LiveMicRecord>* out) const override {
    out->insert(out->end(), live_mic_.begin(), live_mic_.end());
  }

 private:
  std::string dir_;
  std::vector<std::string> rel_files_, names_;
  std::function<void(const LiveMicRecord&)> on_live_mic_;
  std::optional<LiveMicSelector> selector_;  // when the stream has a main and a backup
  std::vector<LiveMicRecord> live_mic_;
  FrameRate house_;
  int64_t start_frame_ = 0;
  std::vector<std::unique_ptr<BwfWriter>> bwf_;
  std::vector<std::vector<int32_t>> out_;  // per file: samples placed, not yet written
  int rate_ = 48000;
  int64_t time_reference_ = 0;
  uint64_t cursor_ = 0;
  std::deque<std::shared_ptr<const CapturedAudio>> pending_;
  std::optional<int64_t> start_sample_, stop_sample_;
  std::string start_cut_, stop_cut_;          // what placed them: "ltc" or "clock_fit"
  struct Arrival {                            // a period as it came, for settling cuts
    int64_t first_sample = 0;
    int64_t frames = 0;
    MonoNs timestamp_ns = 0;
    std::optional<AudioTimecodeLine> line;
  };
  static constexpr size_t kArrivals = 1000;   // periods: 10 s of 10 ms periods
  std::deque<Arrival> arrivals_;
  mutable bool line_refused_ = false;         // its disagreement with the house clock was logged
  std::optional<int64_t> first_data_offset_;  // samples from the start to the device's first
  int64_t next_sample_ = 0;
  std::vector<GapRecord> gaps_;
  std::map<std::string, int64_t> drops_;
  bool finished_ = false;
  bool primed_ = false;
  bool overrun_ = false;
};

}  // namespace

absl::StatusOr<std::vector<int32_t>> ConformAudio(const std::vector<int32_t>& in,
                                                  int64_t out_count) {
  std::vector<int32_t> out(static_cast<size_t>(out_count) + 64, 0);
  if (in.empty()) {
    out.resize(static_cast<size_t>(out_count));
    return out;
  }
  const soxr_io_spec_t io = soxr_io_spec(SOXR_INT32_I, SOXR_INT32_I);
  const soxr_quality_spec_t q = soxr_quality_spec(SOXR_VHQ, 0);
  size_t idone = 0, odone = 0;
  // The take's device samples span exactly the take's house duration: resample by the ratio of
  // the counts so the first and last samples land on the first and last export samples.
  const soxr_error_t err = soxr_oneshot(static_cast<double>(in.size()), static_cast<double>(out_count),
                                        1, in.data(), in.size(), &idone, out.data(), out.size(),
                                        &odone, &io, &q, nullptr);
  if (err != nullptr) return absl::InternalError(absl::StrCat("soxr: ", err));
  out.resize(static_cast<size_t>(out_count));  // pads with silence or trims soxr's rounding
  return out;
}

TakeRecorder::TakeRecorder(RecorderParams params)
    : params_(std::move(params)),
      started_ns_(params_.clock->Now()),
      outliers_at_start_(params_.house->stats().timeline.outliers) {
  info_ = params_.info;
}

absl::StatusOr<std::unique_ptr<TakeRecorder>> TakeRecorder::Start(RecorderParams params) {
  std::unique_ptr<TakeRecorder> r(new TakeRecorder(std::move(params)));
  const std::string& dir = r->params_.info.path;
  std::error_code ec;
  fs::create_directories(dir + "/export", ec);
  if (ec) return FileError(ec.value(), "mkdir", dir);
  // A space reserve: released when the disk fills, so the bundle can still be closed.
  r->reserve_path_ = dir + "/.reserve";
  {
    UniqueFd fd(::open(r->reserve_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600));
    if (!fd.valid()) return FileError(errno, "open", r->reserve_path_);
    if (r->params_.reserve_bytes > 0) {
      const int err = ::posix_fallocate(fd.get(), 0, r->params_.reserve_bytes);
      if (err != 0) {
        ::unlink(r->reserve_path_.c_str());
        return FileError(err, "fallocate", r->reserve_path_);
      }
    }
  }
  TakeTiming t = r->Timing();
  for (CaptureStream* s : r->params_.streams) {
    const StreamDescriptor& d = s->descriptor();
    const std::string actor_dir = d.actor.empty() ? "" : d.actor + "/";
    if (!actor_dir.empty()) fs::create_directories(dir + "/" + d.actor, ec);
    if (d.kind == StreamKind::kAudio) {
      std::vector<std::string> files, names;
      for (const std::string& ch : d.channel_names) {
        files.push_back(actor_dir + ch + ".wav");
        names.push_back(ch);
      }
      auto w = std::make_unique<AudioWriter>(s, dir, files, names, r->params_.on_live_mic);
      DUET_RETURN_IF_ERROR(w->Open(t, r->params_.info, r->params_.budget));
      r->slots_.push_back(std::make_unique<WriterSlot>());
      r->slots_.back()->writer = std::move(w);
    } else {
      const std::string leaf = d.name.substr(d.name.rfind('/') + 1);
      auto w = std::make_unique<FrameWriter>(s, dir, actor_dir + leaf + ".mcap", r->params_.compression.For(d.kind),
                                             r->params_.compression.zstd_level);
      DUET_RETURN_IF_ERROR(w->Open(t, r->params_.budget));
      r->slots_.push_back(std::make_unique<WriterSlot>());
      r->slots_.back()->writer = std::move(w);
    }
  }
  DUET_RETURN_IF_ERROR(WriteManifest(dir, r->Snapshot(TakeState::kRecording)));
  for (CaptureStream* s : r->params_.streams) {
    if (s->descriptor().kind == StreamKind::kAudio) s->HoldLine(true);  // released when the writers end
  }
  r->thread_ = StartClockThread(r->params_.clock, [raw = r.get()] { raw->Run(); });
  return r;
}

TakeRecorder::~TakeRecorder() {
  Abort();
  if (thread_.joinable()) thread_.join();
  for (auto& slot : slots_) {
    if (slot->thread.joinable()) slot->thread.join();
  }
}

std::vector<std::unique_lock<std::mutex>> TakeRecorder::PauseWriters() const {
  for (;;) {
    std::vector<std::unique_lock<std::mutex>> held;
    for (const auto& slot : slots_) {
      std::unique_lock<std::mutex> lock(slot->mu, std::try_to_lock);
      if (!lock.owns_lock()) break;
      held.push_back(std::move(lock));
    }
    if (held.size() == slots_.size()) return held;
    held.clear();
    // On the clock: the writer holding its lock may be in a (virtual-time) slow write.
    SleepUntil(*params_.clock, params_.clock->Now() + kNsPerMs);
  }
}

absl::StatusOr<int64_t> TakeRecorder::SetStop(int64_t stop_frame, bool or_earliest) {
  // Between two polls of every writer: what they wrote so far decides whether the stop can
  // still be exact, and each one's next poll sees it.
  std::vector<std::unique_lock<std::mutex>> paused = PauseWriters();
  const TakeTiming t = Timing();
  int64_t earliest = t.start_frame + 1;
  for (const auto& slot : slots_) {
    if (!slot->finished) earliest = std::max(earliest, slot->writer->EarliestStop(t));
  }
  if (stop_frame < earliest) {
    if (!or_earliest) {
      return absl::OutOfRangeError(absl::StrCat("stop ", Timecode::OfFrameCount(stop_frame, t.house).ToString(),
                                                " has passed; the earliest stop still possible is ",
                                                Timecode::OfFrameCount(earliest, t.house).ToString()));
    }
    stop_frame = earliest;
  }
  TakeInfo changed;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (IsTerminal(info_.state)) return absl::FailedPreconditionError("take already ended");
    // A stop may be brought forward (never pushed back).
    if (info_.stop_frame && stop_frame >= *info_.stop_frame) {
      return absl::FailedPreconditionError("take already has a stop frame at or before that one");
    }
    if (stop_frame <= *info_.start_frame) {
      return absl::InvalidArgumentError("stop frame must be after the start frame");
    }
    info_.stop_frame = stop_frame;
    info_.state = TakeState::kStopping;
    stop_frame_.store(stop_frame, std::memory_order_release);
    changed = info_;
  }
  paused.clear();
  params_.clock->NotifyAll(cv_);
  if (params_.on_change) params_.on_change(changed);
  return stop_frame;
}

void TakeRecorder::Abort() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (IsTerminal(info_.state) || info_.state == TakeState::kFinalizing) return;
    abort_ = true;
  }
  params_.clock->NotifyAll(cv_);
}

TakeInfo TakeRecorder::info() const {
  std::lock_guard<std::mutex> lock(mu_);
  return info_;
}

std::vector<DeviceStartRecord> TakeRecorder::DeviceStarts() const { return *DeviceStartsIf(true); }

std::optional<std::vector<DeviceStartRecord>> TakeRecorder::DeviceStartsIf(bool wait) const {
  const TakeTiming t = Timing();
  std::vector<std::pair<std::string, StreamStartRecord>> streams;
  for (const auto& slot : slots_) {
    std::unique_lock<std::mutex> lock(slot->mu, std::defer_lock);
    if (wait) {
      lock.lock();
    } else if (!lock.try_lock()) {
      return std::nullopt;
    }
    streams.emplace_back(slot->writer->stream_descriptor().device_id, slot->writer->StartRecord(t));
  }
  return GroupDeviceStarts(t.start_frame, t.house, std::move(streams));
}

std::vector<DeviceStartRecord> GroupDeviceStarts(int64_t start_frame, const FrameRate& house,
                                                 std::vector<std::pair<std::string, StreamStartRecord>> streams) {
  std::vector<DeviceStartRecord> out;
  for (auto& [device_id, s] : streams) {
    if (s.first_frame >= 0) {
      s.late_frames = s.first_frame - start_frame;
      s.first_timecode = Timecode::OfFrameCount(s.first_frame, house).ToString();
    }
    const std::string& id = device_id;  // clang before 16 cannot capture a structured binding
    auto it = std::find_if(out.begin(), out.end(), [&id](const DeviceStartRecord& d) { return d.device_id == id; });
    if (it == out.end()) {
      out.push_back(DeviceStartRecord{device_id});
      it = out.end() - 1;
    }
    it->streams.push_back(std::move(s));
  }
  for (DeviceStartRecord& d : out) {
    bool all = true;
    int64_t latest = start_frame;
    for (const StreamStartRecord& s : d.streams) {
      all = all && s.first_frame >= 0;
      latest = std::max(latest, s.first_frame);
    }
    if (!all) continue;
    d.first_frame = latest;
    d.late_frames = latest - start_frame;
    d.first_timecode = Timecode::OfFrameCount(latest, house).ToString();
  }
  return out;
}

void TakeRecorder::Wait() {
  std::unique_lock<std::mutex> lock(mu_);
  // On the clock: a replay's virtual time goes on while a command waits for the take to end.
  WaitUntilOr(*params_.clock, lock, cv_, std::numeric_limits<MonoNs>::max(), [&] { return IsTerminal(info_.state); });
}

void TakeRecorder::SetState(TakeState s, const std::string& failure) {
  TakeInfo changed;
  {
    std::lock_guard<std::mutex> lock(mu_);
    info_.state = s;
    if (!failure.empty()) info_.failure = failure;
    changed = info_;
  }
  params_.clock->NotifyAll(cv_);
  if (params_.on_change) params_.on_change(changed);
}

void TakeRecorder::AddHistory(CommandRecord entry) {
  std::lock_guard<std::mutex> lock(mu_);
  history_.push_back(std::move(entry));
}

TakeManifest TakeRecorder::Snapshot(TakeState state) const { return *SnapshotIf(state, true); }

std::optional<TakeManifest> TakeRecorder::SnapshotIf(TakeState state, bool wait) const {
  TakeManifest m = params_.manifest;
  const TakeTiming t = Timing();
  TakeInfo info;
  {
    std::lock_guard<std::mutex> lock(mu_);
    info = info_;
    m.device_logs = device_logs_;
    m.history.insert(m.history.end(), history_.begin(), history_.end());
  }
  m.state = TakeStateName(state);
  m.start_frame = t.start_frame;
  m.start_timecode = Timecode::OfFrameCount(t.start_frame, t.house).ToString();
  if (info.stop_frame) {
    m.stop_frame = *info.stop_frame;
    m.stop_timecode = Timecode::OfFrameCount(*info.stop_frame, t.house).ToString();
  }
  m.failure = info.failure;
  // The house fit as the take's own readings left it (its stop frame's), once that has come.
  std::optional<FitSnapshot> at_start, at_stop;
  {
    std::lock_guard<std::mutex> lock(fit_mu_);
    at_start = house_at_start_;
  }
  if (info.stop_frame) at_stop = params_.house->FitAt(*info.stop_frame);
  if (at_start && at_stop) {
    m.house_clock_fit = at_stop->fit;
    m.timecode_outliers = at_stop->timeline.outliers - at_start->timeline.outliers;
  } else {
    m.house_clock_fit = params_.house->fit_record();
    m.timecode_outliers = params_.house->stats().timeline.outliers - outliers_at_start_;
  }
  m.house_clock_fit.outliers = m.timecode_outliers;
  m.timecode_events.clear();
  bool free_ran = params_.house->lock() == LockState::kFreeRunning;
  for (const HouseClockEvent& e : params_.house->EventsBetween(started_ns_, params_.clock->Now())) {
    TimecodeEventRecord r;
    r.type = HouseClockEventName(e.type);
    r.house_frame = e.house_frame;
    r.timecode = Timecode::OfFrameCount(e.house_frame, t.house).ToString();
    r.detail = e.detail;
    m.timecode_events.push_back(std::move(r));
    free_ran = free_ran || e.type == HouseClockEvent::Type::kFreeRunning ||
               e.type == HouseClockEvent::Type::kJumpHeld || e.type == HouseClockEvent::Type::kNoSignal;
  }
  m.streams.clear();
  m.live_mic.clear();
  for (const auto& slot : slots_) {
    std::unique_lock<std::mutex> lock(slot->mu, std::defer_lock);
    if (wait) {
      lock.lock();
    } else if (!lock.try_lock()) {
      return std::nullopt;
    }
    slot->writer->Fill(t, &m.streams);
    slot->writer->FillLiveMic(&m.live_mic);
  }
  auto starts = DeviceStartsIf(wait);
  if (!starts) return std::nullopt;
  m.device_starts = std::move(*starts);
  if (free_ran) {
    for (StreamRecord& s : m.streams) s.free_running = true;
  }
  m.updated_utc = UtcNow();
  return m;
}

void TakeRecorder::NoteHouseAtStart() {
  std::lock_guard<std::mutex> lock(fit_mu_);
  if (!house_at_start_) house_at_start_ = params_.house->FitAt(*params_.info.start_frame);
}

TakeTiming TakeRecorder::Timing() const {
  TakeTiming t;
  t.house = params_.house->rate();
  t.clock_map = params_.house;
  t.start_frame = *params_.info.start_frame;
  t.start_utc_ns = params_.start_utc_ns;
  t.stop = &stop_frame_;
  t.timeout_ns = params_.device_timeout_s * 1e9;
  return t;
}

void TakeRecorder::Drive(WriterSlot* slot, const TakeTiming& t) {
  MonoNs last_flush = params_.clock->Now();
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mu_);
      WaitUntilOr(*params_.clock, lock, cv_, params_.clock->Now() + 20 * kNsPerMs, [&] { return abort_ || stop_writers_; });
      if (abort_ || stop_writers_) return;
    }
    const MonoNs now = params_.clock->Now();
    bool finished = false;
    {
      std::lock_guard<std::mutex> lock(slot->mu);
      absl::Status status = slot->writer->Poll(t, now);
      if (status.ok() && now - last_flush >= kFlushPeriodNs) {
        last_flush = now;
        status = slot->writer->Flush();
      }
      if (!status.ok()) slot->status = status;
      finished = slot->finished = !status.ok() || slot->writer->done(t);
    }
    if (finished) slot->done.store(true, std::memory_order_release);
    if (finished) {
      {
        std::lock_guard<std::mutex> lock(mu_);
        writer_event_ = true;
      }
      params_.clock->NotifyAll(cv_);
      return;
    }
  }
}

void TakeRecorder::Run() {
  const TakeTiming t = Timing();
  {
    std::lock_guard<std::mutex> lock(mu_);
    writers_running_ = slots_.size();
  }
  for (auto& slot : slots_) {
    WriterSlot* raw = slot.get();
    raw->thread = StartClockThread(params_.clock, [this, raw, t] {
      Drive(raw, t);
      std::lock_guard<std::mutex> lock(mu_);
      --writers_running_;
      params_.clock->NotifyAll(cv_);
    });
  }
  MonoNs last_manifest = params_.clock->Now();
  absl::Status failure = absl::OkStatus();
  bool aborted = false;
  for (;;) {
    TakeState state;
    {
      std::unique_lock<std::mutex> lock(mu_);
      WaitUntilOr(*params_.clock, lock, cv_, params_.clock->Now() + 100 * kNsPerMs, [&] { return abort_ || writer_event_; });
      writer_event_ = false;
      aborted = abort_;
      state = info_.state;
    }
    if (aborted) break;
    bool all_done = t.stop_frame().has_value();
    // Only a writer that is done is asked for its status: one busy writing (on a slow disk) is
    // not waited for here, so the take's thread never blocks behind a write.
    for (auto& slot : slots_) {
      if (!slot->done.load(std::memory_order_acquire)) {
        all_done = false;
        continue;
      }
      std::lock_guard<std::mutex> lock(slot->mu);
      if (!slot->status.ok() && failure.ok()) failure = slot->status;
    }
    if (!failure.ok() || all_done) break;
    NoteHouseAtStart();
    const MonoNs now = params_.clock->Now();
    if (now - last_manifest >= kFlushPeriodNs) {
      last_manifest = now;
      // The periodic manifest is best effort: a failure here is reported by the files. A writer
      // in the middle of a write is not waited for: the manifest is refreshed next time.
      if (auto m = SnapshotIf(state, false)) (void)WriteManifest(params_.info.path, *m);
    }
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_writers_ = true;
  }
  params_.clock->NotifyAll(cv_);
  {
    // Waited for on the clock, not in join(): a writer in the middle of a (slow, virtual-time)
    // write needs the clock to move on.
    std::unique_lock<std::mutex> lock(mu_);
    WaitUntilOr(*params_.clock, lock, cv_, std::numeric_limits<MonoNs>::max(), [&] { return writers_running_ == 0; });
  }
  for (auto& slot : slots_) slot->thread.join();
  for (CaptureStream* s : params_.streams) {
    if (s->descriptor().kind == StreamKind::kAudio) s->HoldLine(false);
  }
  if (failure.ok() && !aborted && params_.device_log != nullptr && params_.log_holds != nullptr &&
      !params_.log_holds->WaitReleased(params_.clock->Now() + int64_t{kDeviceLogHoldMaxMs} * kNsPerMs)) {
    spdlog::warn("take {}: the device log closes with a device exchange still open after {} ms", params_.info.id,
                 kDeviceLogHoldMaxMs);
  }
  FinishDeviceLog();
  if (!failure.ok()) {
    Fail(failure);
    return;
  }
  if (aborted) {
    for (auto& slot : slots_) (void)slot->writer->Close();
    ::unlink(reserve_path_.c_str());
    TakeManifest m = Snapshot(TakeState::kAborted);
    ListWhatIsOnDisk(&m);  // what an aborted take kept can be verified
    (void)WriteManifest(params_.info.path, m);
    SetState(TakeState::kAborted);
    return;
  }
  SetState(TakeState::kFinalizing);
  if (absl::Status s = Finalize(); !s.ok()) {
    Fail(s);
    return;
  }
  SetState(TakeState::kComplete);
}

void TakeRecorder::FinishDeviceLog() {
  if (params_.device_log == nullptr) return;
  std::vector<DeviceLogRecord> logs;
  if (absl::Status s = params_.device_log->Finish(params_.clock->Now(), &logs); !s.ok()) {
    // The log is a diagnostic beside the take: its failure (a full disk fails the take's own
    // files too) is said, and what it holds stays listed.
    spdlog::error("take {}: device log: {}", params_.info.id, std::string(s.message()));
  }
  params_.device_log.reset();
  std::lock_guard<std::mutex> lock(mu_);
  device_logs_ = std::move(logs);
}

void TakeRecorder::ListWhatIsOnDisk(TakeManifest* m) const {
  for (StreamRecord& r : m->streams) {
    const std::string path = params_.info.path + "/" + r.file;
    if (r.kind == "audio") {
      if (auto w = ReadWavSummary(path); w.ok()) r.count = w->frames;
    } else if (auto map = MappedFile::Open(path); map.ok()) {
      if (auto scan = mcap::Scan(map->view()); scan.ok()) r.count = static_cast<int64_t>(scan->messages.size());
    }
    if (auto sha = Sha256File(path); sha.ok()) r.sha256 = *sha;
  }
}

void TakeRecorder::Fail(const absl::Status& status) {
  spdlog::error("take {} failed: {}", params_.info.id, std::string(status.message()));
  ::unlink(reserve_path_.c_str());  // room to close the files and write the manifest
  if (params_.budget != nullptr) params_.budget->Grant(params_.reserve_bytes);
  for (auto& slot : slots_) slot->writer->Salvage();
  {
    std::lock_guard<std::mutex> lock(mu_);
    info_.failure = std::string(status.message());
  }
  TakeManifest m = Snapshot(TakeState::kFailed);
  ListWhatIsOnDisk(&m);
  if (absl::Status s = WriteManifest(params_.info.path, m); !s.ok()) {
    spdlog::error("take {}: manifest not written: {}", params_.info.id, std::string(s.message()));
  }
  SetState(TakeState::kFailed, std::string(status.message()));
}

absl::Status TakeRecorder::Finalize() {
  // Each writer closes its files (the last chunk, the summary, fdatasync) on its own thread.
  std::vector<absl::Status> closed(slots_.size());
  {
    std::mutex mu;
    std::condition_variable cv;
    size_t left = slots_.size();
    std::vector<std::thread> closers;
    for (size_t i = 0; i < slots_.size(); ++i) {
      closers.push_back(StartClockThread(params_.clock, [&, i] {
        closed[i] = slots_[i]->writer->Close();
        std::lock_guard<std::mutex> lock(mu);
        --left;
        params_.clock->NotifyAll(cv);
      }));
    }
    {
      // On the clock, as for the writers above.
      std::unique_lock<std::mutex> lock(mu);
      WaitUntilOr(*params_.clock, lock, cv, std::numeric_limits<MonoNs>::max(), [&] { return left == 0; });
    }
    for (auto& c : closers) c.join();
  }
  for (const absl::Status& s : closed) DUET_RETURN_IF_ERROR(s);
  TakeManifest m = Snapshot(TakeState::kFinalizing);
  DUET_RETURN_IF_ERROR(WriteExports(&m));
  DUET_RETURN_IF_ERROR(WriteInteractExport(params_.info.path, &m, params_.budget, params_.skeletons));
  for (StreamRecord& r : m.streams) {
    std::optional<std::string> sha;
    for (const auto& slot : slots_) {
      if (!sha) sha = slot->writer->WrittenSha256(r.file);
    }
    if (sha) {
      r.sha256 = *sha;
    } else {
      DUET_ASSIGN_OR_RETURN(r.sha256, Sha256File(params_.info.path + "/" + r.file));
    }
  }
  ::unlink(reserve_path_.c_str());
  m.state = TakeStateName(TakeState::kComplete);
  return WriteManifest(params_.info.path, m);
}

absl::Status TakeRecorder::WriteExports(TakeManifest* m) {
  const int64_t n = ExpectedSamples(m->start_frame, m->stop_frame, params_.export_sample_rate, params_.house->rate());
  for (const std::string& actor : m->actors) {
    // The live microphone as the selector chose it while recording (LiveMicPlan): the one the
    // console showed as LIVE, stretch by stretch.
    const StreamRecord* main = nullptr;
    const StreamRecord* backup = nullptr;
    for (const StreamRecord& r : m->streams) {
      if (r.actor != actor || r.kind != "audio") continue;
      if (r.name.ends_with("/main")) main = &r;
      if (r.name.ends_with("/backup")) backup = &r;
    }
    std::vector<LiveMicSwitch> switches;
    for (const LiveMicRecord& sw : m->live_mic) {
      if (sw.actor == actor) switches.push_back({sw.at_sample, sw.mic, sw.reason});
    }
    const std::vector<MicStretch> plan = LiveMicPlan(main != nullptr, backup != nullptr, switches);
    if (plan.empty()) continue;
    const auto stream_of = [&](const std::string& mic) { return mic == "main" ? main : backup; };
    const StreamRecord* live = stream_of(plan[0].mic);
    DUET_ASSIGN_OR_RETURN(auto samples, ReadWavSamples(params_.info.path + "/" + live->file, nullptr));
    std::string note;
    if (plan.size() > 1) {
      const StreamRecord* other = stream_of(plan[1].mic);
      DUET_ASSIGN_OR_RETURN(auto other_samples, ReadWavSamples(params_.info.path + "/" + other->file, nullptr));
      const std::vector<int32_t> live_samples = samples;
      for (size_t k = 1; k < plan.size(); ++k) {
        const std::vector<int32_t>& from = plan[k].mic == plan[0].mic ? live_samples : other_samples;
        const int64_t end = k + 1 < plan.size() ? plan[k + 1].from_sample : static_cast<int64_t>(samples.size());
        for (int64_t i = plan[k].from_sample; i < end && i < static_cast<int64_t>(samples.size()) &&
                                              i < static_cast<int64_t>(from.size());
             ++i) {
          samples[static_cast<size_t>(i)] = from[static_cast<size_t>(i)];
        }
      }
      for (const LiveMicRecord& sw : m->live_mic) {
        if (sw.actor == actor) absl::StrAppend(&note, note.empty() ? "follows the live mic: " : ", ", sw.mic, " from ", sw.timecode);
      }
    }
    DUET_ASSIGN_OR_RETURN(auto conformed, ConformAudio(samples, n));
    ExportRecord e;
    e.file = "export/" + actor + ".wav";
    e.actor = actor;
    e.note = note;
    e.source = live->name;
    e.count = n;
    e.sample_rate = params_.export_sample_rate;
    DUET_RETURN_IF_ERROR(WriteWav(params_.info.path + "/" + e.file, e.sample_rate, 1, conformed,
                                  params_.budget));
    DUET_ASSIGN_OR_RETURN(e.sha256, Sha256File(params_.info.path + "/" + e.file));
    m->exports.push_back(std::move(e));
  }
  return absl::OkStatus();
}

}  // namespace duet
