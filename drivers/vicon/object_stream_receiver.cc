#include <array>
#include <atomic>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "duet/drivers/mocap.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// How far behind the last delivered frame a datagram may be and still count as late (UDP
// reorders by a few frames at most).
constexpr int32_t kLateWindowFrames = 16;

class ReceiverImpl final : public ViconObjectStreamReceiver {
 public:
  ReceiverImpl(size_t objects_per_frame, const Clock* clock, FrameCallback cb)
      : socket_(io_), objects_per_frame_(objects_per_frame), clock_(clock), cb_(std::move(cb)) {}

  ~ReceiverImpl() override {
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }

  absl::Status Bind(const std::string& host, uint16_t port) {
    asio::error_code ec;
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
    Receive();
    thread_ = std::thread([this] { io_.run(); });
    return absl::OkStatus();
  }

  uint16_t port() const override { return port_; }
  MocapReceiverStats stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return stats_;
  }

 private:
  void Receive() {
    socket_.async_receive(asio::buffer(buf_), [this](const asio::error_code& ec, size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) OnDatagram(std::string_view(buf_.data(), n));
      Receive();
    });
  }

  void OnDatagram(std::string_view bytes) {
    const MonoNs now = clock_->Now();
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
    for (auto& o : parsed->objects) pending_.objects.push_back(std::move(o));
    if (objects_per_frame_ > 0 && pending_.objects.size() >= objects_per_frame_) Deliver();
  }

  void Deliver() {
    have_pending_ = false;
    delivered_any_ = true;
    last_delivered_ = pending_.frame_number;
    ++stats_.frames;
    cb_(std::move(pending_));
    pending_ = MocapFrame{};
  }

  asio::io_context io_;
  asio::ip::udp::socket socket_;
  std::array<char, 65536> buf_{};
  const size_t objects_per_frame_;
  const Clock* clock_;
  FrameCallback cb_;
  uint16_t port_ = 0;
  std::thread thread_;
  mutable std::mutex mu_;
  MocapReceiverStats stats_;
  MocapFrame pending_;
  bool have_pending_ = false;
  bool delivered_any_ = false;
  uint32_t last_delivered_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<ViconObjectStreamReceiver>> ViconObjectStreamReceiver::Start(
    const std::string& host, uint16_t port, size_t objects_per_frame, const Clock* clock,
    FrameCallback callback) {
  auto r = std::make_unique<ReceiverImpl>(objects_per_frame, clock, std::move(callback));
  if (absl::Status s = r->Bind(host, port); !s.ok()) return s;
  return r;
}

}  // namespace duet
