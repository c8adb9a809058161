#include "daemon/core/frame_writer.h"

#include <cmath>
#include <deque>
#include <map>

#include "daemon/bundle/stream_sink.h"
#include "duet/time/cut.h"
#include "daemon/core/foxglove_convert.h"
#include "duet/base/arkit.h"
#include "duet/base/status_macros.h"
#include "duet/v1/face.pb.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawImage.pb.h"
#include "google/protobuf/descriptor.pb.h"

namespace duet {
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
    const google::protobuf::Descriptor* desc =
        d.kind == StreamKind::kColor   ? foxglove::CompressedImage::descriptor()
        : d.kind == StreamKind::kDepth ? foxglove::RawImage::descriptor()
        : d.kind == StreamKind::kFace  ? duet::v1::FaceWeights::descriptor()
                                       : foxglove::FrameTransforms::descriptor();
    McapSink::Options options;
    options.compression = compression_;
    options.zstd_level = zstd_level_;
    options.schema_name = desc->full_name();
    options.schema_data = DescriptorSet(desc);
    options.topic = "/" + d.name;
    options.metadata = {{"actor", d.actor},
                        {"device_id", d.device_id},
                        {"rate", d.rate.ToString()},
                        {"house_rate", t.house.ToString()}};
    if (d.kind == StreamKind::kFace) {
      std::string cols;
      for (const char* n : kArkitBlendshapes) cols += std::string(cols.empty() ? "" : ",") + n;
      for (const char* n : kLiveLinkHeadColumns) cols += std::string(",") + n;
      options.metadata["columns"] = cols;
    }
    DUET_ASSIGN_OR_RETURN(sink_, McapSink::Open(dir_ + "/" + rel_file_, std::move(budget), std::move(options)));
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
        DUET_RETURN_IF_ERROR(WriteFrame(t, frame, slot));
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
  absl::Status WriteFrame(const TakeTiming& t, const IndexedFrame& indexed, int64_t slot) {
    const CapturedFrame& f = *indexed.frame;
    const StreamDescriptor& d = stream_->descriptor();
    const uint64_t log_time = grid_.LogTimeNs(slot);
    const int64_t house_frame = grid_.HouseFrameOf(slot);
    // Duet's timing fields (100-103) are the same on all three Foxglove schemas.
    auto timed = [&](auto& m) {
      m.set_house_frame(house_frame);
      m.set_device_timestamp_ns(f.timestamp_ns);
      m.set_device_sequence(indexed.counter);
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
      first_sequence_ = static_cast<int64_t>(indexed.counter);
    }
    // A chunk holds the slots of one half second of the take: its bounds follow from the frames,
    // not from when the writer ran, so the same frames make the same file (replay, docs/replay.md).
    const int64_t period = (slot - start_slot_) / chunk_slots_;
    if (period != chunk_period_) {
      DUET_RETURN_IF_ERROR(sink_->CloseChunk());
      chunk_period_ = period;
    }
    ++count_;
    return sink_->Write(log_time, static_cast<uint64_t>(f.timestamp_ns), {bytes, payload});
  }

  // Makes the closed chunks durable (fdatasync). The open one closes at its half second's end.
  absl::Status Flush() override { return sink_ ? sink_->Flush() : absl::OkStatus(); }
  absl::Status Close() override { return sink_ ? sink_->Close() : absl::OkStatus(); }
  std::optional<std::string> WrittenSha256(const std::string& rel_file) const override {
    return rel_file == rel_file_ && sink_ ? sink_->digest() : std::nullopt;
  }
  void Salvage() override {
    if (sink_) sink_->Salvage();
  }

  void Fill(const TakeTiming& t, std::vector<StreamRecord>* out) const override {
    const StreamDescriptor& d = stream_->descriptor();
    StreamRecord r = NewRecord(d.name, StreamKindName(d.kind), rel_file_);
    r.first_frame = count_ > 0 ? first_slot_ : start_slot_;
    const int64_t house_first = grid_.HouseFrameOf(r.first_frame);
    r.first_frame_timecode = Timecode::OfFrameCount(house_first, t.house).ToString();
    // What is in the file: frames still in the open chunk are not, until the next flush (a
    // manifest written meanwhile must not promise what a crash would lose).
    r.count = sink_ ? sink_->durable_count() : 0;
    const auto stop_frame = t.stop_frame();
    r.expected_count = stop_frame ? StopSlot(*stop_frame) - start_slot_ : 0;
    r.first_device_index = first_sequence_;
    r.compression = mcap::CompressionConfigName(compression_);
    r.stored_bytes = sink_ ? sink_->stored_bytes() : 0;
    r.timecode_placed = timecode_placed_;
    r.timecode_refused = timecode_refused_;
    FinishRecord(&r);
    out->push_back(std::move(r));
  }
  StreamStartRecord StartRecord(const TakeTiming& t) const override {
    StreamStartRecord r;
    r.stream = stream_->descriptor().name;
    if (count_ > 0) r.first_frame = grid_.HouseFrameOf(first_slot_);
    return r;
  }

 private:
  std::string dir_, rel_file_;
  const mcap::Compression compression_;
  const int zstd_level_;
  int64_t chunk_slots_ = 1;       // slots per chunk: half a second
  int64_t chunk_period_ = 0;      // the half second the open chunk holds
  std::unique_ptr<McapSink> sink_;
  SlotGrid grid_;
  int64_t start_slot_ = 0, next_slot_ = 0, first_slot_ = 0, first_sequence_ = 0, count_ = 0;
  int64_t timecode_placed_ = 0, timecode_refused_ = 0;  // frames placed by their timecode, or not
  uint64_t cursor_ = 0;
  std::deque<std::shared_ptr<const IndexedFrame>> pending_;
  bool finished_ = false;
  bool primed_ = false;
  bool overrun_ = false;
};

}  // namespace

absl::StatusOr<std::unique_ptr<StreamWriter>> OpenFrameWriter(CaptureStream* stream, const std::string& dir,
                                                              std::string rel_file, mcap::Compression compression,
                                                              int zstd_level, const TakeTiming& t,
                                                              std::shared_ptr<WriteBudget> budget) {
  auto w = std::make_unique<FrameWriter>(stream, dir, std::move(rel_file), compression, zstd_level);
  DUET_RETURN_IF_ERROR(w->Open(t, std::move(budget)));
  return w;
}

}  // namespace duet
