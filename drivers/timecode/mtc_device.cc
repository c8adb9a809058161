#include <alsa/asoundlib.h>
#include <poll.h>



#include "absl/strings/str_cat.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/timecode_devices.h"
#include "duet/drivers/replay.h"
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
  MtcDeviceImpl(std::string id, std::string port, FrameRate house, SeamLog* log, TimecodeReplay replay)
      : port_(std::move(port)), house_(house), log_(log != nullptr ? log : NullSeamLog()), replay_(replay) {
    info_.id = std::move(id);
    info_.kind = "timecode";
    info_.backend = "mtc";
  }
  ~MtcDeviceImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(TimecodeOutput* out) override {
    if (replay_.log != nullptr) {
      // Each logged read, at its arrival, through the same parsing as a live one.
      feeder_.Start(replay_.clock, replay_.log, [this, out](const ReplayRecord& r) {
        devicelog::v1::MidiRead read;
        if (!ParseRecord(r, &read)) return;
        const std::string& bytes = read.payload();
        Read(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), r.arrival_ns, out);
      });
      return absl::OkStatus();
    }
    auto midi = OpenRawMidi(port_);
    if (!midi.ok()) return midi.status();
    thread_.Start([this, out, m = std::move(*midi)]() mutable { Loop(out, std::move(m)); });
    return absl::OkStatus();
  }
  void Stop() override {
    feeder_.Stop();
    thread_.Stop();
  }

 private:
  // One rawmidi read: logged as read, then parsed into house frames.
  void Read(const uint8_t* buf, size_t n, MonoNs arrival, TimecodeOutput* out) {
    if (log_->enabled()) {
      devicelog::v1::MidiRead read;
      read.set_port(port_);
      RecordSeam(log_, arrival, 0, read, std::make_shared<const std::string>(reinterpret_cast<const char*>(buf), n));
    }
    for (const MtcReading& r : parser_.Feed(buf, n, arrival)) {
      if (r.reverse) continue;
      auto frame = HouseFrameOf(r.fields, house_);
      if (!frame.ok()) {
        spdlog::warn("{}: {}", info_.id, std::string(frame.status().message()));
        continue;
      }
      out->PushTimecode(*frame, r.arrival_ns);
    }
  }

  void Loop(TimecodeOutput* out, std::unique_ptr<RawMidi> midi) {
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
      Read(buf, static_cast<size_t>(n), arrival, out);
    }
  }

  DeviceInfo info_;
  const std::string port_;
  const FrameRate house_;
  SeamLog* const log_;
  const TimecodeReplay replay_;
  MtcParser parser_;  // used by one thread: the live loop or the replay feeder
  DeviceThread thread_;
  ReplayFeeder feeder_;
};

}  // namespace

std::unique_ptr<TimecodeDevice> MakeMtcTimecodeDevice(std::string id, std::string rawmidi, FrameRate house,
                                                      SeamLog* log, TimecodeReplay replay) {
  return std::make_unique<MtcDeviceImpl>(std::move(id), std::move(rawmidi), house, log, replay);
}

}  // namespace duet
