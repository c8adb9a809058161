#include <array>
#include <atomic>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "duet/drivers/mocap.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// How far behind the last delivered frame a datagram may be and still count as late (UDP
// reorders by a few frames at most).
constexpr int32_t kLateWindowFrames = 16;
// Frame numbers further ahead than this (30 s at 120 Hz) are a jump to be confirmed.
constexpr uint32_t kJumpWindowFrames = 3600;
// Consecutive frame numbers that confirm a jump.
constexpr size_t kConfirmFrames = 3;

class ReceiverImpl final : public ViconObjectStreamReceiver {
 public:
  ReceiverImpl(size_t objects_per_frame, const Clock* clock, FrameCallback cb, SeamLog* log)
      : socket_(io_), objects_per_frame_(objects_per_frame), clock_(clock), cb_(std::move(cb)),
        log_(log != nullptr ? log : NullSeamLog()) {}

  ~ReceiverImpl() override {
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }

  absl::Status Bind(const std::string& host, uint16_t port, const std::string& source) {
    asio::error_code ec;
    if (!source.empty()) {
      source_ = asio::ip::make_address(source, ec);
      if (ec) return absl::InvalidArgumentError(absl::StrCat("bad mocap source address ", source));
      filter_ = true;
    }
    const auto addr = asio::ip::make_address(host, ec);
    if (ec) return absl::InvalidArgumentError(absl::StrCat("bad mocap address ", host));
    const asio::ip::udp::endpoint ep(addr, port);
    socket_.open(ep.protocol(), ec);
    if (!ec) socket_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) socket_.set_option(asio::socket_base::receive_buffer_size(1 << 20), ec);
    if (!ec) socket_.bind(ep, ec);
    if (ec) {
      return absl::UnavailableError(
          absl::StrCat("mocap bind ", host, ":", port, ": ", ec.message()));
    }
    port_ = socket_.local_endpoint().port();
    local_ = absl::StrCat(host, ":", port_);
    Receive();
    thread_ = std::thread([this] { io_.run(); });
    return absl::OkStatus();
  }

  uint16_t port() const override { return port_; }
  MocapReceiverStats stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return stats_;
  }

  // Replay: no socket; datagrams come through Feed().
  absl::Status Fed(const std::string& local, const std::string& source) {
    if (!source.empty()) {
      asio::error_code ec;
      source_ = asio::ip::make_address(source, ec);
      if (ec) return absl::InvalidArgumentError(absl::StrCat("bad mocap source address ", source));
      filter_ = true;
    }
    local_ = local;
    return absl::OkStatus();
  }

  void Feed(std::string_view bytes, const std::string& source, MonoNs arrival_ns) override {
    asio::error_code ec;
    const asio::ip::address from = asio::ip::make_address(source.substr(0, source.rfind(':')), ec);
    Handle(bytes, from, source, arrival_ns);
  }

 private:
  void Receive() {
    socket_.async_receive_from(asio::buffer(buf_), from_, [this](const asio::error_code& ec, size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) {
        Handle(std::string_view(buf_.data(), n), from_.address(),
               absl::StrCat(from_.address().to_string(), ":", from_.port()), clock_->Now());
      }
      Receive();
    });
  }

  // Every datagram, received or replayed: logged as it came, then filtered and parsed.
  void Handle(std::string_view bytes, const asio::ip::address& from, const std::string& source, MonoNs now) {
    if (log_->enabled()) {
      devicelog::v1::Datagram d;
      d.set_source(source);
      d.set_local(local_);
      RecordSeam(log_, now, 0, d, std::make_shared<const std::string>(bytes));
    }
    if (filter_ && from != source_) {
      std::lock_guard<std::mutex> lock(mu_);
      if (stats_.foreign++ % 1000 == 0) spdlog::warn("mocap: ignored a datagram from {}", source);
    } else {
      OnDatagram(bytes, now);
    }
  }

  void OnDatagram(std::string_view bytes, MonoNs now) {
    auto parsed = ParseViconObjectStream(bytes);
    std::lock_guard<std::mutex> lock(mu_);
    ++stats_.datagrams;
    if (!parsed.ok()) {
      if (stats_.malformed++ % 1000 == 0) {
        spdlog::warn("mocap: dropped malformed datagram: {}", std::string(parsed.status().message()));
      }
      return;
    }
    if (have_pending_ && parsed->frame_number != pending_.frame_number) Deliver();
    // A frame at or a little behind the last one delivered arrived late (UDP reorders); one far
    // behind is a Tracker that restarted its frame numbers, and the core renumbers it.
    const int32_t behind = static_cast<int32_t>(last_delivered_ - parsed->frame_number);
    if (delivered_any_ && !have_pending_ && behind >= 0 && behind < kLateWindowFrames) {
      ++stats_.late;
      return;
    }
    if (!have_pending_) {
      pending_ = MocapFrame{parsed->frame_number, now, {}};
      have_pending_ = true;
    }
    stats_.unknown_items += static_cast<uint64_t>(parsed->unknown_items);
    for (auto& o : parsed->objects) pending_.objects.push_back(std::move(o));
    if (objects_per_frame_ > 0 && pending_.objects.size() >= objects_per_frame_) Deliver();
  }

  void Deliver() {
    have_pending_ = false;
    MocapFrame f = std::move(pending_);
    pending_ = MocapFrame{};
    const uint32_t ahead = f.frame_number - last_delivered_;
    if (!delivered_any_ || (ahead >= 1 && ahead <= kJumpWindowFrames)) {
      // The next frame, or one a few frames on: the skipped numbers are frames the Tracker lost.
      if (delivered_any_) stats_.frame_gaps += ahead - 1;
      stats_.rejected += candidates_.size();
      candidates_.clear();
      Emit(std::move(f));
      return;
    }
    // A jump: a Tracker that restarted (its next frames count on from the new number) or a
    // datagram that lies (whose successors do not). Held until kConfirmFrames consecutive
    // numbers confirm it, then delivered with their arrival times.
    if (!candidates_.empty() && f.frame_number == candidates_.back().frame_number + 1) {
      candidates_.push_back(std::move(f));
    } else {
      stats_.rejected += candidates_.size();
      candidates_.clear();
      candidates_.push_back(std::move(f));
    }
    if (candidates_.size() >= kConfirmFrames) {
      ++stats_.restarts;
      for (MocapFrame& c : candidates_) Emit(std::move(c));
      candidates_.clear();
    }
  }

  void Emit(MocapFrame f) {
    delivered_any_ = true;
    last_delivered_ = f.frame_number;
    ++stats_.frames;
    cb_(std::move(f));
  }

  asio::io_context io_;
  asio::ip::udp::socket socket_;
  asio::ip::udp::endpoint from_;
  asio::ip::address source_;
  bool filter_ = false;
  std::array<char, 65536> buf_{};
  const size_t objects_per_frame_;
  const Clock* clock_;
  FrameCallback cb_;
  SeamLog* const log_;
  std::string local_;
  uint16_t port_ = 0;
  std::thread thread_;
  mutable std::mutex mu_;
  MocapReceiverStats stats_;
  MocapFrame pending_;
  bool have_pending_ = false;
  std::vector<MocapFrame> candidates_;  // frames after a jump, waiting for confirmation
  bool delivered_any_ = false;
  uint32_t last_delivered_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<ViconObjectStreamReceiver>> ViconObjectStreamReceiver::Start(
    const std::string& host, uint16_t port, size_t objects_per_frame, const Clock* clock,
    FrameCallback callback, const std::string& source, SeamLog* log) {
  auto r = std::make_unique<ReceiverImpl>(objects_per_frame, clock, std::move(callback), log);
  if (absl::Status s = r->Bind(host, port, source); !s.ok()) return s;
  return r;
}

absl::StatusOr<std::unique_ptr<ViconObjectStreamReceiver>> ViconObjectStreamReceiver::Replay(
    const std::string& local, size_t objects_per_frame, const Clock* clock, FrameCallback callback,
    const std::string& source, SeamLog* log) {
  auto r = std::make_unique<ReceiverImpl>(objects_per_frame, clock, std::move(callback), log);
  if (absl::Status s = r->Fed(local, source); !s.ok()) return s;
  return r;
}

}  // namespace duet
