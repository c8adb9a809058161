#pragma once
// Core types to duet.v1 messages, shared by the services.

#include <cstdint>

#include "daemon/core/house_clock.h"
#include "duet/base/timecode.h"
#include "duet/v1/studio.pb.h"

namespace duet {

inline void ToProto(const FrameRate& r, v1::FrameRate* out) {
  out->set_num(r.num());
  out->set_den(r.den());
  out->set_drop_frame(r.drop_frame());
}

// A house frame as a timecode of that day (frames past midnight wrap, as labels do).
inline void ToProto(int64_t frame, const FrameRate& rate, v1::Timecode* out) {
  const int64_t day = rate.frames_per_day();
  const int64_t f = ((frame % day) + day) % day;
  out->set_frame(f);
  out->set_label(Timecode::OfFrameCount(f, rate).ToString());
  ToProto(rate, out->mutable_rate());
}

inline v1::LockState ToProto(LockState s) {
  switch (s) {
    case LockState::kLocked: return v1::LOCK_STATE_LOCKED;
    case LockState::kAcquiring: return v1::LOCK_STATE_ACQUIRING;
    case LockState::kFreeRunning: return v1::LOCK_STATE_FREE_RUNNING;
    case LockState::kNoSignal: return v1::LOCK_STATE_NO_SIGNAL;
  }
  return v1::LOCK_STATE_UNSPECIFIED;
}

}  // namespace duet
