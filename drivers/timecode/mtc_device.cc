#include <alsa/asoundlib.h>
#include <poll.h>



#include "absl/strings/str_cat.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/hardware.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// Owns one snd_rawmidi_t input.
struct RawMidi {
  snd_rawmidi_t* in = nullptr;
  ~RawMidi() {
    if (in != nullptr) snd_rawmidi_close(in);
  }
};

absl::StatusOr<std::unique_ptr<RawMidi>> OpenRawMidi(const std::string& port) {
  auto midi = std::make_unique<RawMidi>();
  if (int err = snd_rawmidi_open(&midi->in, nullptr, port.c_str(), SND_RAWMIDI_NONBLOCK); err < 0) {
    midi->in = nullptr;
    return absl::UnavailableError(absl::StrCat("snd_rawmidi_open(", port, "): ", snd_strerror(err)));
  }
  return midi;
}

class MtcDeviceImpl final : public TimecodeDevice {
 public:
  MtcDeviceImpl(std::string id, std::string port, FrameRate house, SeamLog* log)
      : port_(std::move(port)), house_(house), log_(log != nullptr ? log : NullSeamLog()) {
    info_.id = std::move(id);
    info_.kind = "timecode";
    info_.backend = "mtc";
  }
  ~MtcDeviceImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(TimecodeOutput* out) override {
    auto midi = OpenRawMidi(port_);
    if (!midi.ok()) return midi.status();
    thread_.Start([this, out, m = std::move(*midi)]() mutable { Loop(out, std::move(m)); });
    return absl::OkStatus();
  }
  void Stop() override { thread_.Stop(); }

 private:
  void Loop(TimecodeOutput* out, std::unique_ptr<RawMidi> midi) {
    MtcParser parser;
    uint8_t buf[256];
    ReopenBackoff backoff;
    while (!thread_.stopping()) {
      if (midi == nullptr) {
        if (!thread_.SleepFor(backoff.NextMs())) break;
        auto m = OpenRawMidi(port_);
        if (!m.ok()) continue;
        midi = std::move(*m);
        backoff.Reset();
      }
      pollfd fds[4];
      const int nfds = snd_rawmidi_poll_descriptors(midi->in, fds, 4);
      if (poll(fds, static_cast<nfds_t>(nfds), 200) <= 0) continue;
      const MonoNs arrival = SystemClock::Get()->Now();
      const ssize_t n = snd_rawmidi_read(midi->in, buf, sizeof buf);
      if (n == -EAGAIN) continue;
      if (n < 0) {
        spdlog::warn("{}: {}: {}", info_.id, port_, snd_strerror(static_cast<int>(n)));
        midi.reset();
        continue;
      }
      if (log_->enabled()) {
        devicelog::v1::MidiRead read;
        read.set_port(port_);
        RecordSeam(log_, arrival, 0, read, std::make_shared<const std::string>(reinterpret_cast<const char*>(buf), static_cast<size_t>(n)));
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
  SeamLog* const log_;
  DeviceThread thread_;
};

}  // namespace

std::unique_ptr<TimecodeDevice> MakeMtcTimecodeDevice(std::string id, std::string rawmidi, FrameRate house,
                                                      SeamLog* log) {
  return std::make_unique<MtcDeviceImpl>(std::move(id), std::move(rawmidi), house, log);
}

}  // namespace duet
