// A head rig's color and depth nodes as one device. One capture thread per stream owns its video
// node and the metadata node beside it; YUYV and NV12 frames go to a JPEG worker thread through
// a bounded queue, so encoding never holds a buffer away from the driver.

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "duet/base/status_macros.h"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/frame_pool.h"
#include "duet/drivers/replay.h"
#include "duet/drivers/v4l2.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet::v4l2 {
namespace {

// A raw YUYV/NV12 frame waiting for the encoder.
struct RawFrame {
  uint64_t sequence = 0;
  bool counter_restarted = false;
  MonoNs timestamp_ns = 0;
  std::optional<HardwareClock> hardware_clock;
  std::vector<uint8_t> pixels;
};

// Encodes raw frames to JPEG on its own thread and pushes them, in order.
class JpegWorker {
 public:
  JpegWorker(uint32_t fourcc, int width, int height, int quality, size_t capacity)
      : fourcc_(fourcc), width_(width), height_(height), quality_(quality), capacity_(capacity) {}
  ~JpegWorker() { Stop(); }

  void Start(StreamOutput* out) {
    out_ = out;
    stop_ = false;
    thread_ = std::thread([this] { Loop(); });
  }
  void Stop() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stop_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    queue_.clear();
  }
  // False (the frame is dropped) when the queue is full.
  bool Offer(std::shared_ptr<RawFrame> f) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (queue_.size() >= capacity_) return false;
      queue_.push_back(std::move(f));
    }
    cv_.notify_one();
    return true;
  }
  std::shared_ptr<RawFrame> AcquireRaw() { return raw_pool_.Acquire(); }

 private:
  void Loop() {
    JpegEncoder encoder;
    bool restarted = false;  // a restart marked on a frame that failed to encode goes with the next
    while (true) {
      std::shared_ptr<RawFrame> f;
      {
        std::unique_lock<std::mutex> lock(mu_);
        cv_.wait(lock, [this] { return stop_ || !queue_.empty(); });
        if (stop_) return;
        f = std::move(queue_.front());
        queue_.pop_front();
      }
      std::shared_ptr<ImageFrame> img = pool_.Acquire();
      img->sequence = f->sequence;
      img->counter_restarted = restarted || f->counter_restarted;
      img->timestamp_ns = f->timestamp_ns;
      img->hardware_clock = f->hardware_clock;
      if (absl::Status s = encoder.Encode(fourcc_, width_, height_, f->pixels, quality_, &img->data); !s.ok()) {
        spdlog::warn("JPEG encoder: {}", std::string(s.message()));
        restarted = img->counter_restarted;
        continue;
      }
      restarted = false;
      out_->PushImage(std::move(img));
    }
  }

  const uint32_t fourcc_;
  const int width_, height_, quality_;
  const size_t capacity_;
  StreamOutput* out_ = nullptr;
  FramePool<ImageFrame> pool_;
  FramePool<RawFrame> raw_pool_{16};
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<RawFrame>> queue_;
  bool stop_ = false;
  std::thread thread_;
};

bool IsRaw(uint32_t fourcc) { return fourcc == FourCc("YUYV") || fourcc == FourCc("NV12"); }

// Bytes a frame of the format must hold; 0 when it varies (MJPEG).
size_t ExpectedBytes(uint32_t fourcc, int w, int h) {
  const size_t px = static_cast<size_t>(w) * static_cast<size_t>(h);
  if (fourcc == FourCc("YUYV") || fourcc == FourCc("Z16 ") || fourcc == FourCc("Y16 ")) return px * 2;
  if (fourcc == FourCc("NV12")) return px * 3 / 2;
  return 0;
}

// The nodes of one stream: the video node and, on the same USB interface, a metadata node.
struct OpenedNodes {
  std::unique_ptr<Node> video;
  std::unique_ptr<Node> meta;
};

// One stream's capture: finds and opens its nodes, reads frames, re-opens after a loss.
class StreamCapture {
 public:
  StreamCapture(const RigConfig& rig, const ImageStreamConfig& stream, std::string name, Syscalls* sys, const Clock* clock)
      : rig_(rig), stream_(stream), name_(std::move(name)), sys_(sys), clock_(clock) {
    if (IsRaw(stream_.fourcc)) {
      jpeg_ = std::make_unique<JpegWorker>(stream_.fourcc, stream_.width, stream_.height, rig_.jpeg_quality,
                                           static_cast<size_t>(std::max(1, rig_.jpeg_queue)));
    }
    period_ns_ = 1e9 * static_cast<double>(stream_.fps.den) / static_cast<double>(stream_.fps.num);
    events_ = SeamOf(rig_.log, rig_.actor + "/rig", "events", kSeamEventSchema);
  }
  ~StreamCapture() { Stop(); }

  const std::string& name() const { return name_; }
  // "color" or "depth": the part of the stream's name after the actor (the seam's name).
  std::string Suffix() const { return name_.substr(name_.rfind('/') + 1); }

  // Replay (RigConfig::replay): no node is opened; the rig hands over the logged reads.
  void StartReplay(StreamOutput* out) {
    out_ = out;
    video_log_ = SeamOf(rig_.log, rig_.actor + "/rig", Suffix(), kV4l2BufferSchema);
    meta_log_ = SeamOf(rig_.log, rig_.actor + "/rig", Suffix() + "_meta", kV4l2BufferSchema);
    if (jpeg_) inline_encoder_ = std::make_unique<JpegEncoder>();
  }
  // A logged buffer of the video node, after the metadata buffers the live loop drained before
  // it handled that buffer (`metas`): through the same checks, pairing and conversion as live.
  void ReplayBuffer(const ReplayRecord& video, const std::vector<const ReplayRecord*>& metas) {
    for (const ReplayRecord* m : metas) {
      devicelog::v1::V4l2Buffer r;
      if (!ParseRecord(*m, &r)) continue;
      if (meta_log_->enabled()) Relog(meta_log_, *m, r);
      KeepMeta(r.sequence(), std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(r.payload().data()), r.payload().size()));
    }
    devicelog::v1::V4l2Buffer r;
    if (!ParseRecord(video, &r)) return;
    if (video_log_->enabled()) Relog(video_log_, video, r);
    Buffer b;
    b.index = r.index();
    b.data = std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(r.payload().data()), r.payload().size());
    b.flags = r.flags();
    b.timestamp_ns = r.timestamp_ns();
    b.sequence = r.sequence();
    Handle(b, &replay_reanchor_, &replay_warned_clock_, true);
  }
  // A logged loss or return of the stream (the "events" seam): what the live loop reported, and,
  // for a return, what its re-open did to the counter.
  void ReplayEvent(const std::string& detail, bool lost) {
    if (!lost) {
      replay_reanchor_ = true;
      last_sequence_.reset();
      meta_.clear();
      Count(&NodeStats::reopens);
    }
    Fault(detail, lost);
  }

  // Opens the nodes now: a rig that is absent or cannot do the mode fails the start.
  absl::Status Start(StreamOutput* out) {
    auto nodes = OpenNodes();
    if (!nodes.ok()) return nodes.status();
    out_ = out;
    if (jpeg_) jpeg_->Start(out);
    thread_.Start([this, n = std::move(*nodes)]() mutable { Loop(std::move(n)); });
    return absl::OkStatus();
  }
  void Stop() {
    thread_.Stop();
    if (jpeg_) jpeg_->Stop();
  }
  NodeStats stats() const {
    std::lock_guard<std::mutex> lock(mu_);
    return stats_;
  }
  // The rig's USB device arrived: try the nodes now instead of at the end of the backoff.
  void Nudge() { thread_.Wake(); }
  void ReportFault(const std::string& detail, bool lost) {
    if (out_ != nullptr) Fault(detail, lost);
  }

 private:
  // A loss or return, logged on the rig's "events" seam ("<stream>: <detail>") and reported.
  void Fault(const std::string& detail, bool lost) {
    if (events_->enabled()) {
      devicelog::v1::SeamEvent e;
      e.set_what(lost ? "lost" : "regained");
      e.set_detail(absl::StrCat(name_, ": ", detail));
      RecordSeam(events_, clock_->Now(), 0, e);
    }
    out_->ReportFault(detail, lost);
  }

  // A replayed buffer logged again (a replay that logs its own seams), as Node logs it.
  static void Relog(SeamLog* log, const ReplayRecord& rec, const devicelog::v1::V4l2Buffer& r) {
    devicelog::v1::V4l2Buffer head = r;
    head.clear_payload();
    RecordSeam(log, rec.arrival_ns, r.timestamp_ns(), head, std::make_shared<const std::string>(r.payload()));
  }

  void KeepMeta(uint32_t sequence, std::span<const uint8_t> data) {
    if (auto m = ParseUvcMeta(data); m.ok()) {
      meta_.emplace_back(sequence, *m);
      if (meta_.size() > 16) meta_.pop_front();
    } else {
      spdlog::debug("{}: {}", name_, std::string(m.status().message()));
    }
  }

  absl::StatusOr<OpenedNodes> OpenNodes() {
    auto nodes = NodesOf(rig_.list_nodes ? rig_.list_nodes() : ListNodes(rig_.sysfs_root, rig_.dev_root), rig_.device);
    if (!nodes.ok()) return absl::UnavailableError(absl::StrCat(name_, ": ", nodes.status().message()));
    const Mode want{stream_.fourcc, stream_.width, stream_.height, stream_.fps};
    OpenedNodes out;
    std::string refused;
    std::string interface;
    for (const NodeInfo& n : *nodes) {
      auto node = Node::Open(sys_, n.dev_path);
      if (!node.ok() || !(*node)->video_capture()) continue;
      auto modes = (*node)->Modes();
      if (!modes.ok()) continue;
      // The stream's node is the one offering its pixel format (a RealSense has depth and color
      // on separate interfaces of one USB device).
      if (std::none_of(modes->begin(), modes->end(), [&](const Mode& m) { return m.fourcc == want.fourcc; })) continue;
      if (absl::Status s = (*node)->SetMode(want); !s.ok()) {
        refused = std::string(s.message());
        continue;
      }
      interface = n.interface;
      out.video = std::move(*node);
      out.video->set_seam_log(SeamOf(rig_.log, rig_.actor + "/rig", Suffix(), kV4l2BufferSchema), clock_);
      break;
    }
    if (out.video == nullptr) {
      if (!refused.empty()) return absl::InvalidArgumentError(absl::StrCat(name_, ": ", refused));
      return absl::InvalidArgumentError(absl::StrCat(name_, ": no node of ", rig_.device, " offers ", FourCcName(want.fourcc)));
    }
    DUET_RETURN_IF_ERROR(out.video->StartStreaming(rig_.buffers));
    for (const NodeInfo& n : *nodes) {
      if (n.interface != interface || n.dev_path == out.video->path()) continue;
      auto node = Node::Open(sys_, n.dev_path);
      if (!node.ok() || !(*node)->meta_capture()) continue;
      auto format = (*node)->MetaFormat();
      if (!format.ok() || (*format != FourCc("UVCH") && *format != FourCc("D4XX"))) continue;
      if (!(*node)->StartStreaming(rig_.buffers).ok()) continue;
      out.meta = std::move(*node);
      out.meta->set_seam_log(SeamOf(rig_.log, rig_.actor + "/rig", Suffix() + "_meta", kV4l2BufferSchema), clock_);
      break;
    }
    {
      std::lock_guard<std::mutex> lock(mu_);
      stats_.path = out.video->path();
    }
    return out;
  }

  void Count(uint64_t NodeStats::*field, uint64_t n = 1) {
    std::lock_guard<std::mutex> lock(mu_);
    stats_.*field += n;
  }

  // Reads metadata buffers that are ready and keeps the last few by sequence.
  void DrainMeta(Node* meta) {
    while (true) {
      auto b = meta->Dequeue(0);
      if (!b.ok()) return;
      KeepMeta(b->sequence, b->data);
      if (!meta->Requeue(*b).ok()) return;
    }
  }
  std::optional<HardwareClock> MetaFor(uint32_t sequence) {
    for (const auto& [seq, m] : meta_) {
      if (seq == sequence) return m;
    }
    return std::nullopt;
  }

  void Loop(OpenedNodes nodes) {
    ReopenBackoff backoff;
    const int watchdog_ms = std::max(50, static_cast<int>(std::ceil(rig_.watchdog_periods * period_ns_ / 1e6)));
    bool reanchor = false;
    bool warned_clock = false;
    while (!thread_.stopping()) {
      if (nodes.video == nullptr) {
        if (!thread_.SleepFor(backoff.NextMs())) break;
        auto n = OpenNodes();
        if (!n.ok()) continue;
        nodes = std::move(*n);
        backoff.Reset();
        reanchor = true;
        last_sequence_.reset();
        meta_.clear();
        Count(&NodeStats::reopens);
        Fault(absl::StrCat(nodes.video->path(), " streaming again"), false);
        continue;
      }
      auto b = nodes.video->Dequeue(watchdog_ms);
      if (!b.ok()) {
        if (b.status().code() == absl::StatusCode::kDeadlineExceeded) {
          Count(&NodeStats::watchdog);
          Fault(absl::StrCat(nodes.video->path(), ": no frame for ", rig_.watchdog_periods, " periods; re-opening"), true);
        } else {
          Fault(std::string(b.status().message()), true);
        }
        nodes = OpenedNodes{};
        continue;
      }
      if (nodes.meta) DrainMeta(nodes.meta.get());
      Handle(*b, &reanchor, &warned_clock, nodes.meta != nullptr);
      if (absl::Status s = nodes.video->Requeue(*b); !s.ok()) {
        Fault(std::string(s.message()), true);
        nodes = OpenedNodes{};
      }
    }
  }

  void Handle(const Buffer& b, bool* reanchor, bool* warned_clock, bool has_meta) {
    // The driver's frame counter: a jump is frames it dropped.
    if (last_sequence_ && b.sequence > *last_sequence_ + 1) Count(&NodeStats::sequence_gaps, b.sequence - *last_sequence_ - 1);
    if (last_sequence_ && b.sequence <= *last_sequence_) *reanchor = true;  // the counter restarted
    last_sequence_ = b.sequence;
    if (b.error()) {
      Count(&NodeStats::error_buffers);
      return;
    }
    const size_t expected = ExpectedBytes(stream_.fourcc, stream_.width, stream_.height);
    const bool jpeg_ok = expected != 0 || (b.data.size() >= 4 && b.data[0] == 0xFF && b.data[1] == 0xD8);
    if ((expected != 0 && b.data.size() != expected) || !jpeg_ok) {
      Count(&NodeStats::bad_size);
      return;
    }
    MonoNs ts = b.timestamp_ns;
    if (!b.monotonic()) {
      if (!*warned_clock) spdlog::warn("{}: buffer timestamps are not CLOCK_MONOTONIC; using the dequeue time", name_);
      *warned_clock = true;
      std::lock_guard<std::mutex> lock(mu_);
      stats_.non_monotonic = true;
      ts = clock_->Now();
    }
    if (*reanchor) {
      // A re-opened node counts from 0 again: the core places it on the old counter by time. The
      // mark stays until a frame carrying it is handed on.
      restart_pending_ = true;
      *reanchor = false;
    }
    const uint64_t counter = b.sequence;
    std::optional<HardwareClock> hw = has_meta ? MetaFor(b.sequence) : std::nullopt;
    if (hw) Count(&NodeStats::metadata);
    if (inline_encoder_) {
      // On replay the frame is encoded here, on the replay's clock, not by a worker racing it.
      std::shared_ptr<ImageFrame> img = pool_.Acquire();
      img->sequence = counter;
      img->counter_restarted = restart_pending_;
      img->timestamp_ns = ts;
      img->hardware_clock = hw;
      if (absl::Status s = inline_encoder_->Encode(stream_.fourcc, stream_.width, stream_.height, b.data, rig_.jpeg_quality,
                                                   &img->data);
          !s.ok()) {
        spdlog::warn("JPEG encoder: {}", std::string(s.message()));
        return;
      }
      restart_pending_ = false;
      out_->PushImage(std::move(img));
    } else if (jpeg_) {
      std::shared_ptr<RawFrame> raw = jpeg_->AcquireRaw();
      raw->sequence = counter;
      raw->counter_restarted = restart_pending_;
      raw->timestamp_ns = ts;
      raw->hardware_clock = hw;
      raw->pixels.assign(b.data.begin(), b.data.end());
      if (!jpeg_->Offer(std::move(raw))) {
        Count(&NodeStats::encoder_drops);
        return;
      }
      restart_pending_ = false;
    } else {
      std::shared_ptr<ImageFrame> img = pool_.Acquire();
      img->sequence = counter;
      img->counter_restarted = restart_pending_;
      restart_pending_ = false;
      img->timestamp_ns = ts;
      img->hardware_clock = hw;
      img->data.assign(reinterpret_cast<const char*>(b.data.data()), b.data.size());
      out_->PushImage(std::move(img));
    }
    Count(&NodeStats::frames);
  }

  const RigConfig& rig_;
  const ImageStreamConfig stream_;
  const std::string name_;
  Syscalls* const sys_;
  const Clock* const clock_;
  double period_ns_ = 0;
  StreamOutput* out_ = nullptr;
  std::unique_ptr<JpegWorker> jpeg_;
  FramePool<ImageFrame> pool_;
  // Capture thread only.
  std::optional<uint32_t> last_sequence_;
  bool restart_pending_ = false;  // the node re-opened; no frame has told the core yet
  std::deque<std::pair<uint32_t, HardwareClock>> meta_;
  SeamLog* events_ = nullptr;
  // Replay only (the rig's feeder thread).
  bool replay_reanchor_ = false, replay_warned_clock_ = false;
  SeamLog* video_log_ = nullptr;
  SeamLog* meta_log_ = nullptr;
  std::unique_ptr<JpegEncoder> inline_encoder_;
  DeviceThread thread_;
  mutable std::mutex mu_;
  NodeStats stats_;
};

class RigImpl final : public RigDevice {
 public:
  RigImpl(RigConfig config, Syscalls* sys, const Clock* clock) : config_(std::move(config)), clock_(clock) {
    info_.id = config_.actor + "/rig";
    info_.kind = "head_rig";
    info_.backend = "v4l2";
    auto add = [&](const ImageStreamConfig& s, StreamKind kind, const char* suffix, const char* format) {
      if (!s.enabled) return;
      StreamDescriptor d;
      d.name = absl::StrCat(config_.actor, "/", suffix);
      d.kind = kind;
      d.actor = config_.actor;
      d.device_id = info_.id;
      d.rate = s.fps;
      d.width = s.width;
      d.height = s.height;
      d.format = format;
      d.timestamps = TimestampKind::kStamped;  // uvcvideo stamps the start of exposure
      d.counter_bits = 63;                     // the core carries the node's counter across re-opens
      info_.streams.push_back(d);
      captures_.push_back(std::make_unique<StreamCapture>(config_, s, d.name, sys, clock));
    };
    add(config_.color, StreamKind::kColor, "color", "jpeg");
    add(config_.depth, StreamKind::kDepth, "depth", "16UC1");
  }
  ~RigImpl() override { Stop(); }
  const DeviceInfo& info() const override { return info_; }

  absl::Status Start(const StreamOutputs& outputs) override {
    if (config_.replay != nullptr) return StartReplay(outputs);
    for (size_t i = 0; i < captures_.size(); ++i) {
      auto out = outputs.For(info_.streams[i].name);
      if (!out.ok()) return out.status();
      if (absl::Status s = captures_[i]->Start(*out); !s.ok()) {
        Stop();
        return s;
      }
    }
    if (config_.rig_usb) {
      presence_ = std::make_unique<RigPresence>(*config_.rig_usb, [this](bool present, const std::string& path) {
        const std::string what = absl::StrCat("USB rig ", config_.rig_usb->ToString(), present ? " arrived at " : " left ", path);
        for (auto& c : captures_) {
          if (present) {
            c->Nudge();
          } else {
            c->ReportFault(what, true);
          }
        }
      });
      usb_ = config_.usb_context ? config_.usb_context() : MakeLibusbContext();
      RigPresence* presence = presence_.get();
      SeamLog* log = SeamOf(config_.log, info_.id, "hotplug", kHotplugSchema);
      if (absl::Status s = usb_->Watch([presence, log, clock = clock_](bool arrived, const UsbDeviceId& d) {
            if (log->enabled()) {
              devicelog::v1::Hotplug h;
              h.set_arrived(arrived);
              h.set_vid(d.vid);
              h.set_pid(d.pid);
              h.set_serial(d.serial);
              h.set_path(d.path);
              RecordSeam(log, clock->Now(), 0, h);
            }
            presence->OnEvent(arrived, d);
          });
          !s.ok()) {
        // The rig still works without hotplug: re-opens then wait for their backoff.
        spdlog::warn("{}: no USB hotplug: {}", info_.id, std::string(s.message()));
        usb_.reset();
      }
    }
    return absl::OkStatus();
  }
  void Stop() override {
    feeder_.Stop();
    if (usb_) usb_->Stop();
    usb_.reset();
    for (auto& c : captures_) c->Stop();
  }
  uint64_t usb_arrivals() const override { return presence_ ? presence_->arrivals() : 0; }
  uint64_t usb_departures() const override { return presence_ ? presence_->departures() : 0; }
  std::vector<NodeStats> node_stats() const override {
    std::vector<NodeStats> out;
    for (const auto& c : captures_) out.push_back(c->stats());
    return out;
  }

 private:
  const RigConfig config_;
  const Clock* const clock_;
  DeviceInfo info_;
  std::vector<std::unique_ptr<StreamCapture>> captures_;
  // The rig on its log: one feeder hands each logged buffer to its stream's capture (with the
  // metadata buffers read after it, which the live loop drained before handling it), each
  // logged loss or return to the stream it names, and the USB events to the presence count.
  absl::Status StartReplay(const StreamOutputs& outputs) {
    std::map<std::string, StreamCapture*> by_seam, by_name;
    for (size_t i = 0; i < captures_.size(); ++i) {
      auto out = outputs.For(info_.streams[i].name);
      if (!out.ok()) return out.status();
      captures_[i]->StartReplay(*out);
      by_seam[captures_[i]->Suffix()] = captures_[i].get();
      by_name[captures_[i]->name()] = captures_[i].get();
    }
    if (config_.rig_usb) presence_ = std::make_unique<RigPresence>(*config_.rig_usb, [](bool, const std::string&) {});
    SeamLog* hotplug = SeamOf(config_.log, info_.id, "hotplug", kHotplugSchema);
    feeder_.Start(clock_, config_.replay, [this, by_seam, by_name, hotplug](const ReplayRecord& r) {
      if (auto it = by_seam.find(r.seam); it != by_seam.end()) {
        it->second->ReplayBuffer(r, MetasAfter(r));
      } else if (r.seam == "events") {
        devicelog::v1::SeamEvent e;
        if (!ParseRecord(r, &e)) return;
        const size_t colon = e.detail().find(": ");
        if (colon == std::string::npos) return;
        auto c = by_name.find(e.detail().substr(0, colon));
        if (c != by_name.end()) c->second->ReplayEvent(e.detail().substr(colon + 2), e.what() == "lost");
      } else if (r.seam == "hotplug") {
        devicelog::v1::Hotplug h;
        if (!ParseRecord(r, &h)) return;
        if (hotplug->enabled()) RecordSeam(hotplug, r.arrival_ns, 0, h);
        // The losses it caused are on the events seam; here it is only counted.
        if (presence_) presence_->OnEvent(h.arrived(), UsbDeviceId{static_cast<uint16_t>(h.vid()), static_cast<uint16_t>(h.pid()), h.serial(), h.path()});
      }
    });
    return absl::OkStatus();
  }

  std::unique_ptr<RigPresence> presence_;
  std::unique_ptr<UsbContext> usb_;
  // The metadata buffers logged after `video` up to its stream's next buffer: what the live loop
  // drained after dequeuing it. They follow it within the same poll, so a short look-ahead finds
  // them all; kMetaLookahead bounds it for a log whose video stopped and metadata did not.
  std::vector<const ReplayRecord*> MetasAfter(const ReplayRecord& video) {
    static constexpr size_t kMetaLookahead = 1024;
    const std::string meta_seam = video.seam + "_meta";
    std::vector<const ReplayRecord*> metas;
    for (size_t k = 1; k <= kMetaLookahead; ++k) {
      const ReplayRecord* r = feeder_.Ahead(k);
      if (r == nullptr || r->seam == video.seam) break;
      if (r->seam == meta_seam) metas.push_back(r);
    }
    return metas;
  }

  ReplayFeeder feeder_;
};

}  // namespace

std::unique_ptr<RigDevice> MakeRigDevice(RigConfig config, Syscalls* sys, const Clock* clock) {
  return std::make_unique<RigImpl>(std::move(config), sys, clock);
}

}  // namespace duet::v4l2
