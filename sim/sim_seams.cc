#include "sim/sim_seams.h"

#include <cstring>
#include <map>
#include <string>
#include <vector>

#include "duet/devicelog/v1/devicelog.pb.h"
#include "sim/sim.h"

namespace duet::sim {
namespace {

namespace dl = devicelog::v1;

// Logs each push, then forwards it.
class LoggedOutput final : public StreamOutput {
 public:
  LoggedOutput(std::string stream, StreamOutput* next, SeamLog* frames, SeamLog* events, const Clock* clock)
      : stream_(std::move(stream)), next_(next), frames_(frames), events_(events), clock_(clock) {}

  void PushImage(std::shared_ptr<const ImageFrame> frame) override {
    if (frames_->enabled()) {
      dl::SimFrame m = Header(*frame);
      RecordSeam(frames_, clock_->Now(), frame->timestamp_ns, m, std::shared_ptr<const std::string>(frame, &frame->data));
    }
    next_->PushImage(std::move(frame));
  }
  void PushMocap(std::shared_ptr<const MocapObjectsFrame> frame) override { next_->PushMocap(std::move(frame)); }
  void PushFace(std::shared_ptr<const FaceFrame> frame) override {
    if (frames_->enabled()) {
      dl::SimFrame m = Header(*frame);
      for (float w : frame->weights) m.add_weights(w);
      RecordSeam(frames_, clock_->Now(), frame->timestamp_ns, m);
    }
    next_->PushFace(std::move(frame));
  }
  void PushAudio(std::shared_ptr<const CapturedAudio> audio) override {
    if (frames_->enabled()) {
      dl::SimAudio m;
      m.set_stream(stream_);
      m.set_first_sample(audio->first_sample);
      m.set_timestamp_ns(audio->timestamp_ns);
      m.set_channels(static_cast<uint32_t>(audio->channels));
      // Logged as full-scale int32, little-endian (the log's format since the first sim logs).
      const std::vector<int32_t> samples = audio->Int32Samples();
      auto bytes = std::make_shared<std::string>(samples.size() * 4, '\0');
      for (size_t i = 0; i < samples.size(); ++i) {
        const auto v = static_cast<uint32_t>(samples[i]);
        const char le[4] = {static_cast<char>(v), static_cast<char>(v >> 8), static_cast<char>(v >> 16),
                            static_cast<char>(v >> 24)};
        std::memcpy(bytes->data() + 4 * i, le, 4);
      }
      RecordSeam(frames_, clock_->Now(), audio->timestamp_ns, m, std::move(bytes));
    }
    next_->PushAudio(std::move(audio));
  }
  void ReportFault(const std::string& detail, bool lost) override {
    if (events_->enabled()) {
      dl::SeamEvent m;
      m.set_what(lost ? "lost" : "regained");
      m.set_detail(stream_ + ": " + detail);
      RecordSeam(events_, clock_->Now(), 0, m);
    }
    next_->ReportFault(detail, lost);
  }

 private:
  dl::SimFrame Header(const CapturedFrame& f) const {
    dl::SimFrame m;
    m.set_stream(stream_);
    m.set_sequence(f.sequence);
    m.set_timestamp_ns(f.timestamp_ns);
    m.set_timecode_frame(f.timecode_frame);
    return m;
  }

  const std::string stream_;
  StreamOutput* const next_;
  SeamLog* const frames_;
  SeamLog* const events_;
  const Clock* const clock_;
};

class LoggedDevice final : public Device {
 public:
  LoggedDevice(std::unique_ptr<Device> inner, DeviceLogSink* sink, const Clock* clock)
      : inner_(std::move(inner)), clock_(clock), events_(sink->Seam(inner_->info().id, "events", kSeamEventSchema)) {
    // Audio goes to a seam of its own schema; images and face weights are frames.
    for (const StreamDescriptor& d : inner_->info().streams) {
      seams_[d.name] = d.kind == StreamKind::kAudio ? sink->Seam(inner_->info().id, "audio", kSimAudioSchema)
                                                    : sink->Seam(inner_->info().id, "frames", kSimFrameSchema);
    }
  }
  const DeviceInfo& info() const override { return inner_->info(); }
  absl::Status Start(const StreamOutputs& outputs) override {
    StreamOutputs wrapped;
    outputs_.clear();
    for (const StreamDescriptor& d : inner_->info().streams) {
      auto next = outputs.For(d.name);
      if (!next.ok()) return next.status();
      outputs_.push_back(std::make_unique<LoggedOutput>(d.name, *next, seams_[d.name], events_, clock_));
      wrapped.Bind(d.name, outputs_.back().get());
    }
    return inner_->Start(wrapped);
  }
  void Stop() override { inner_->Stop(); }
  std::string HealthProblem() const override { return inner_->HealthProblem(); }

 private:
  std::unique_ptr<Device> inner_;
  const Clock* clock_;
  SeamLog* events_;
  std::map<std::string, SeamLog*> seams_;
  std::vector<std::unique_ptr<LoggedOutput>> outputs_;
};

class LoggedTimecodeOutput final : public TimecodeOutput {
 public:
  LoggedTimecodeOutput(TimecodeOutput* next, SeamLog* seam, const Clock* clock) : next_(next), seam_(seam), clock_(clock) {}
  void PushTimecode(int64_t house_frame, MonoNs timestamp_ns) override {
    if (seam_->enabled()) {
      dl::SimTimecode m;
      m.set_house_frame(house_frame);
      m.set_timestamp_ns(timestamp_ns);
      RecordSeam(seam_, clock_->Now(), timestamp_ns, m);
    }
    next_->PushTimecode(house_frame, timestamp_ns);
  }

 private:
  TimecodeOutput* const next_;
  SeamLog* const seam_;
  const Clock* const clock_;
};

class LoggedTimecode final : public TimecodeDevice {
 public:
  LoggedTimecode(std::unique_ptr<TimecodeDevice> inner, DeviceLogSink* sink, const Clock* clock)
      : inner_(std::move(inner)), seam_(sink->Seam(inner_->info().id, "timecode", kSimTimecodeSchema)), clock_(clock) {}
  const DeviceInfo& info() const override { return inner_->info(); }
  absl::Status Start(TimecodeOutput* output) override {
    output_ = std::make_unique<LoggedTimecodeOutput>(output, seam_, clock_);
    return inner_->Start(output_.get());
  }
  void Stop() override { inner_->Stop(); }
  std::optional<double> SignalLevelDbfs() const override { return inner_->SignalLevelDbfs(); }

 private:
  std::unique_ptr<TimecodeDevice> inner_;
  SeamLog* seam_;
  const Clock* clock_;
  std::unique_ptr<LoggedTimecodeOutput> output_;
};

// A logged simulated device, pushing what its seams logged.
class ReplayedDevice final : public Device {
 public:
  ReplayedDevice(DeviceInfo info, const DeviceReplay* replay, const Clock* clock)
      : info_(std::move(info)), replay_(replay), clock_(clock) {}
  ~ReplayedDevice() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(const StreamOutputs& outputs) override {
    outputs_.clear();
    for (const StreamDescriptor& d : info_.streams) {
      auto out = outputs.For(d.name);
      if (!out.ok()) return out.status();
      outputs_[d.name] = {*out, d.kind};
    }
    feeder_.Start(clock_, replay_, [this](const ReplayRecord& r) { Feed(r); });
    return absl::OkStatus();
  }
  void Stop() override { feeder_.Stop(); }

 private:
  struct Bound {
    StreamOutput* output;
    StreamKind kind;
  };

  void Feed(const ReplayRecord& r) {
    if (r.seam == "frames") {
      dl::SimFrame m;
      if (!ParseRecord(r, &m)) return;
      auto it = outputs_.find(m.stream());
      if (it == outputs_.end()) return;
      auto fill = [&](CapturedFrame& f) {
        f.sequence = m.sequence();
        f.timestamp_ns = m.timestamp_ns();
        f.timecode_frame = m.timecode_frame();
      };
      if (it->second.kind == StreamKind::kFace) {
        auto f = std::make_shared<FaceFrame>();
        fill(*f);
        for (size_t i = 0; i < f->weights.size() && i < static_cast<size_t>(m.weights_size()); ++i) f->weights[i] = m.weights(static_cast<int>(i));
        it->second.output->PushFace(std::move(f));
      } else {
        auto f = std::make_shared<ImageFrame>();
        fill(*f);
        f->data = std::move(*m.mutable_payload());
        it->second.output->PushImage(std::move(f));
      }
    } else if (r.seam == "audio") {
      dl::SimAudio m;
      if (!ParseRecord(r, &m)) return;
      auto it = outputs_.find(m.stream());
      if (it == outputs_.end()) return;
      auto a = std::make_shared<CapturedAudio>();
      a->first_sample = m.first_sample();
      a->timestamp_ns = m.timestamp_ns();
      a->channels = static_cast<int>(m.channels());
      const std::string& b = m.payload();
      std::vector<int32_t> samples(b.size() / 4);
      for (size_t i = 0; i < samples.size(); ++i) {
        const auto* p = reinterpret_cast<const unsigned char*>(b.data() + 4 * i);
        samples[i] = static_cast<int32_t>(static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 |
                                          static_cast<uint32_t>(p[2]) << 16 | static_cast<uint32_t>(p[3]) << 24);
      }
      a->format = kSimAudioFormat;
      a->data.resize(samples.size() * BytesPerSample(a->format));
      ConvertFromInt32(a->format, samples.data(), samples.size(), a->data.data());
      it->second.output->PushAudio(std::move(a));
    } else if (r.seam == "events") {
      dl::SeamEvent m;
      if (!ParseRecord(r, &m)) return;
      // Logged as "<stream>: <detail>".
      const size_t colon = m.detail().find(": ");
      if (colon == std::string::npos) return;
      auto it = outputs_.find(m.detail().substr(0, colon));
      if (it == outputs_.end()) return;
      it->second.output->ReportFault(m.detail().substr(colon + 2), m.what() == "lost");
    }
  }

  const DeviceInfo info_;
  const DeviceReplay* const replay_;
  const Clock* const clock_;
  std::map<std::string, Bound> outputs_;
  ReplayFeeder feeder_;
};

class ReplayedTimecode final : public TimecodeDevice {
 public:
  ReplayedTimecode(DeviceInfo info, const DeviceReplay* replay, const Clock* clock)
      : info_(std::move(info)), replay_(replay), clock_(clock) {}
  ~ReplayedTimecode() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }
  absl::Status Start(TimecodeOutput* output) override {
    feeder_.Start(clock_, replay_, [output](const ReplayRecord& r) {
      dl::SimTimecode m;
      if (r.seam != "timecode" || !ParseRecord(r, &m)) return;
      output->PushTimecode(m.house_frame(), m.timestamp_ns());
    });
    return absl::OkStatus();
  }
  void Stop() override { feeder_.Stop(); }

 private:
  const DeviceInfo info_;
  const DeviceReplay* const replay_;
  const Clock* const clock_;
  ReplayFeeder feeder_;
};

}  // namespace

std::unique_ptr<Device> ReplayedSimDevice(DeviceInfo info, const DeviceReplay* replay, const Clock* clock) {
  return std::make_unique<ReplayedDevice>(std::move(info), replay, clock);
}

std::unique_ptr<TimecodeDevice> ReplayedSimTimecode(DeviceInfo info, const DeviceReplay* replay, const Clock* clock) {
  return std::make_unique<ReplayedTimecode>(std::move(info), replay, clock);
}

std::unique_ptr<Device> WithSeamLog(std::unique_ptr<Device> device, DeviceLogSink* sink, const Clock* clock) {
  if (sink == nullptr) return device;
  return std::make_unique<LoggedDevice>(std::move(device), sink, clock);
}

std::unique_ptr<TimecodeDevice> WithSeamLog(std::unique_ptr<TimecodeDevice> device, DeviceLogSink* sink,
                                            const Clock* clock) {
  if (sink == nullptr) return device;
  return std::make_unique<LoggedTimecode>(std::move(device), sink, clock);
}

}  // namespace duet::sim
