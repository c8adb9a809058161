#include <alsa/asoundlib.h>
#include <poll.h>

#include <atomic>
#include <thread>

#include "absl/strings/str_cat.h"
#include "duet/drivers/hardware.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

MonoNs Now() {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return int64_t{t.tv_sec} * kNsPerSecond + t.tv_nsec;
}

// Owns one snd_rawmidi_t input.
struct RawMidi {
  snd_rawmidi_t* in = nullptr;
  ~RawMidi() {
    if (in != nullptr) snd_rawmidi_close(in);
  }
};

class MtcDeviceImpl final : public TimecodeDevice {
 public:
  MtcDeviceImpl(std::string id, std::string port, FrameRate house) : port_(std::move(port)), house_(house) {
    info_.id = std::move(id);
    info_.kind = "timecode";
    info_.backend = "mtc";
  }
  ~MtcDeviceImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(TimecodeOutput* out) override {
    auto midi = std::make_unique<RawMidi>();
    if (int err = snd_rawmidi_open(&midi->in, nullptr, port_.c_str(), SND_RAWMIDI_NONBLOCK); err < 0) {
      midi->in = nullptr;
      return absl::UnavailableError(absl::StrCat("snd_rawmidi_open(", port_, "): ", snd_strerror(err)));
    }
    stop_ = false;
    thread_ = std::thread([this, out, m = std::move(midi)]() mutable { Loop(out, std::move(m)); });
    return absl::OkStatus();
  }
  void Stop() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  void Loop(TimecodeOutput* out, std::unique_ptr<RawMidi> midi) {
    MtcParser parser;
    uint8_t buf[256];
    int backoff_ms = 100;
    while (!stop_) {
      if (midi == nullptr) {
        std::this_thread::sleep_for(std::chrono::milliseconds(backoff_ms));
        midi = std::make_unique<RawMidi>();
        if (snd_rawmidi_open(&midi->in, nullptr, port_.c_str(), SND_RAWMIDI_NONBLOCK) < 0) {
          midi->in = nullptr;
          midi.reset();
          backoff_ms = std::min(backoff_ms * 2, 2000);
          continue;
        }
        backoff_ms = 100;
      }
      pollfd fds[4];
      const int nfds = snd_rawmidi_poll_descriptors(midi->in, fds, 4);
      if (poll(fds, static_cast<nfds_t>(nfds), 200) <= 0) continue;
      const MonoNs arrival = Now();
      const ssize_t n = snd_rawmidi_read(midi->in, buf, sizeof buf);
      if (n == -EAGAIN) continue;
      if (n < 0) {
        spdlog::warn("{}: {}: {}", info_.id, port_, snd_strerror(static_cast<int>(n)));
        midi.reset();
        continue;
      }
      for (const MtcReading& r : parser.Feed(buf, static_cast<size_t>(n), arrival)) {
        if (r.reverse) continue;
        auto frame = HouseFrameOf(r.fields, house_);
        if (!frame.ok()) {
          spdlog::warn("{}: {}", info_.id, std::string(frame.status().message()));
          continue;
        }
        out->PushTimecode(*frame, r.arrival_ns);
      }
    }
  }

  DeviceInfo info_;
  const std::string port_;
  const FrameRate house_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace

std::unique_ptr<TimecodeDevice> MakeMtcTimecodeDevice(std::string id, std::string rawmidi, FrameRate house) {
  return std::make_unique<MtcDeviceImpl>(std::move(id), std::move(rawmidi), house);
}

}  // namespace duet
