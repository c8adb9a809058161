#include <algorithm>

#include "duet/drivers/timecode_parsers.h"

namespace duet {
namespace {

constexpr MonoNs kNsPerMidiByte = 320'000;  // 10 bits at 31250 baud
constexpr size_t kMaxSysEx = 64;            // a full-frame message is 10 bytes

MtcRate RateFromBits(int bits) {
  switch (bits & 3) {
    case 0: return MtcRate::k24;
    case 1: return MtcRate::k25;
    case 2: return MtcRate::k2997Df;
    default: return MtcRate::k30;
  }
}

}  // namespace

FrameRate MtcFrameRate(MtcRate rate) {
  switch (rate) {
    case MtcRate::k24: return FrameRate::Parse("24").value();
    case MtcRate::k25: return FrameRate::Parse("25").value();
    case MtcRate::k2997Df: return FrameRate::Parse("29.97df").value();
    case MtcRate::k30: break;
  }
  return FrameRate::Parse("30").value();
}

std::vector<MtcReading> MtcParser::Feed(const uint8_t* data, size_t n, MonoNs arrival_ns,
                                        bool spread_bytes) {
  std::vector<MtcReading> out;
  for (size_t i = 0; i < n; ++i) {
    const uint8_t b = data[i];
    const MonoNs t = arrival_ns + (spread_bytes ? static_cast<MonoNs>(i) * kNsPerMidiByte : 0);
    ++stats_.bytes;
    if (b >= 0xF8) continue;  // real-time messages may sit anywhere, even inside SysEx
    if (b == 0xF0) {
      if (in_sysex_) ++stats_.malformed;  // an unterminated SysEx
      in_sysex_ = true;
      sysex_.clear();
      pending_status_ = 0;
      continue;
    }
    if (b == 0xF7) {
      if (in_sysex_) EndSysEx(t, &out);
      in_sysex_ = false;
      continue;
    }
    if (b & 0x80) {
      if (in_sysex_) ++stats_.malformed;  // cut short by another status byte
      in_sysex_ = false;
      pending_status_ = b == 0xF1 ? 0xF1 : 0;
      continue;
    }
    if (in_sysex_) {
      if (sysex_.size() < kMaxSysEx) sysex_.push_back(b);
      continue;
    }
    if (pending_status_ == 0xF1) {
      QuarterFrame(b, t, &out);
      pending_status_ = 0;  // system common messages have no running status
    }
  }
  return out;
}

void MtcParser::QuarterFrame(uint8_t data, MonoNs t, std::vector<MtcReading>* out) {
  ++stats_.quarter_frames;
  const int piece = (data >> 4) & 7;
  int direction = 0;
  if (last_piece_ >= 0) {
    if (piece == (last_piece_ + 1) % 8) direction = 1;
    else if (piece == (last_piece_ + 7) % 8) direction = -1;
  }
  if (direction == 0 || direction != direction_) {
    if (last_piece_ >= 0 && direction == 0) ++stats_.out_of_order;
    run_ = direction == 0 ? 1 : 2;  // a direction change keeps this piece and the one before
    direction_ = direction;
  } else {
    ++run_;
  }
  last_piece_ = piece;
  nibbles_[piece] = data & 0x0F;
  piece_time_[piece] = t;
  const bool complete = run_ >= 8 && ((direction_ == 1 && piece == 7) || (direction_ == -1 && piece == 0));
  if (!complete) return;
  MtcReading r;
  r.rate = RateFromBits(nibbles_[7] >> 1);
  r.fields.frames = nibbles_[0] | ((nibbles_[1] & 1) << 4);
  r.fields.seconds = nibbles_[2] | ((nibbles_[3] & 3) << 4);
  r.fields.minutes = nibbles_[4] | ((nibbles_[5] & 3) << 4);
  r.fields.hours = nibbles_[6] | ((nibbles_[7] & 1) << 4);
  r.fields.drop_frame = r.rate == MtcRate::k2997Df;
  r.reverse = direction_ == -1;
  const FrameRate rate = MtcFrameRate(r.rate);
  absl::StatusOr<Timecode> tc = Timecode::FromFields(r.fields.hours, r.fields.minutes,
                                                     r.fields.seconds, r.fields.frames, rate);
  if (!tc.ok() || (nibbles_[1] & 0x0E) || (nibbles_[3] & 0x0C) || (nibbles_[5] & 0x0C) ||
      (nibbles_[7] & 0x08)) {
    ++stats_.malformed;
    return;
  }
  if (r.reverse) {
    // Running backwards the set starts at piece 7: it labels the frame that began then.
    r.arrival_ns = piece_time_[7];
    out->push_back(r);
    return;
  }
  // Piece 0 arrived as the assembled frame began; piece 4 as the next one did.
  r.arrival_ns = piece_time_[0];
  out->push_back(r);
  MtcReading next = r;
  next.fields = FieldsOf(tc->AddFrames(1));
  next.arrival_ns = piece_time_[4];
  out->push_back(next);
}

void MtcParser::EndSysEx(MonoNs t, std::vector<MtcReading>* out) {
  // Universal real-time (7F), any device id, sub-ids 01 01: a full timecode message.
  if (sysex_.size() < 4 || sysex_[0] != 0x7F || sysex_[2] != 0x01 || sysex_[3] != 0x01) return;
  if (sysex_.size() != 8) {
    ++stats_.malformed;
    return;
  }
  MtcReading r;
  r.full_frame = true;
  r.rate = RateFromBits(sysex_[4] >> 5);
  r.fields.hours = sysex_[4] & 0x1F;
  r.fields.minutes = sysex_[5];
  r.fields.seconds = sysex_[6];
  r.fields.frames = sysex_[7];
  r.fields.drop_frame = r.rate == MtcRate::k2997Df;
  r.arrival_ns = t;
  if (!Timecode::FromFields(r.fields.hours, r.fields.minutes, r.fields.seconds, r.fields.frames,
                            MtcFrameRate(r.rate))
           .ok()) {
    ++stats_.malformed;
    return;
  }
  ++stats_.full_frames;
  // A locate restarts quarter-frame assembly.
  last_piece_ = -1;
  direction_ = 0;
  run_ = 0;
  out->push_back(r);
}

}  // namespace duet
