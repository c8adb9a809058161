// A Live Link Face phone: the face stream (UDP, asio), the OSC control (liblo) and /Transport
// file transfers (TCP, asio).

#include <arpa/inet.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <thread>

#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "duet/drivers/device_thread.h"
#include "duet/drivers/frame_pool.h"
#include "duet/drivers/livelink.h"
#include "osc_reply.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

// The local address of a socket towards `host`: what the phone must send its replies to.
std::string LocalAddressTowards(const std::string& host, uint16_t port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return "127.0.0.1";
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port);
  std::string out = "127.0.0.1";
  if (::inet_pton(AF_INET, host.c_str(), &to.sin_addr) == 1 &&
      ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof to) == 0) {
    sockaddr_in me{};
    socklen_t len = sizeof me;
    char buf[INET_ADDRSTRLEN] = {};
    if (::getsockname(fd, reinterpret_cast<sockaddr*>(&me), &len) == 0 && ::inet_ntop(AF_INET, &me.sin_addr, buf, sizeof buf)) {
      out = buf;
    }
  }
  ::close(fd);
  return out;
}

class LiveLinkPhone final : public PhoneDevice {
 public:
  LiveLinkPhone(PhoneConfig config, const Clock* clock) : config_(std::move(config)), clock_(clock), udp_(io_) {
    info_.id = config_.actor + "/phone";
    info_.kind = "phone";
    info_.backend = "livelink";
    StreamDescriptor face;
    face.name = config_.actor + "/face";
    face.kind = StreamKind::kFace;
    face.actor = config_.actor;
    face.device_id = info_.id;
    face.rate = config_.face_rate;
    face.format = "arkit-61";
    face.timestamps = TimestampKind::kArrival;
    face.counter_bits = 32;
    face.timecode_placed = true;  // each packet carries the phone's timecode
    info_.streams = {face};
  }
  ~LiveLinkPhone() override { Stop(); }

  const DeviceInfo& info() const override { return info_; }
  const PhoneConfig& config() const override { return config_; }
  uint16_t livelink_port() const override { return bound_livelink_; }
  uint16_t reply_port() const override { return bound_reply_; }

  absl::Status Start(const StreamOutputs& outputs) override {
    auto out = outputs.For(info_.streams[0].name);
    if (!out.ok()) return out.status();
    out_ = *out;
    if (config_.replay != nullptr) {
      // The logged datagrams, each at its arrival, through the same parsing; nothing is sent.
      feeder_.Start(clock_, config_.replay, [this](const ReplayRecord& rec) {
        devicelog::v1::Datagram d;
        if (!ParseRecord(rec, &d)) return;
        if (rec.seam == "livelink") {
          OnDatagram(d.payload(), rec.arrival_ns);
        } else if (rec.seam == "osc") {
          auto reply = DecodeOscReply(d.payload().data(), d.payload().size());
          if (!reply.ok()) return;  // liblo refused it live too: it never reached Duet
          LogOsc(d.payload(), d.source(), rec.arrival_ns);
          OnReply(*std::move(reply), rec.arrival_ns);
        }
      });
      return absl::OkStatus();
    }
    // The face stream.
    asio::error_code ec;
    udp_.open(asio::ip::udp::v4(), ec);
    if (!ec) udp_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) udp_.bind(asio::ip::udp::endpoint(asio::ip::address_v4::any(), config_.livelink_port), ec);
    if (ec) return absl::UnavailableError(absl::StrCat(info_.id, ": Live Link port ", config_.livelink_port, ": ", ec.message()));
    bound_livelink_ = udp_.local_endpoint().port();
    Receive();
    io_thread_ = std::thread([this] { io_.run(); });
    // OSC replies.
    const std::string port = config_.reply_port ? std::to_string(config_.reply_port) : std::string();
    osc_ = lo_server_thread_new(port.empty() ? nullptr : port.c_str(), nullptr);
    if (osc_ == nullptr) {
      Stop();
      return absl::UnavailableError(absl::StrCat(info_.id, ": cannot listen for OSC replies on port ", config_.reply_port));
    }
    bound_reply_ = static_cast<uint16_t>(lo_server_thread_get_port(osc_));
    lo_server_thread_add_method(osc_, nullptr, nullptr, &LiveLinkPhone::OnOsc, this);
    lo_server_thread_start(osc_);
    phone_ = lo_address_new(config_.osc_host.c_str(), std::to_string(config_.osc_port).c_str());
    local_ip_ = LocalAddressTowards(config_.osc_host, config_.osc_port);
    // Tell the app where to answer, then keep asking for its battery.
    poll_.Start([this] {
      while (!poll_.stopping()) {
        Send("/OSCSetSendTarget", {local_ip_}, {static_cast<int>(bound_reply_)});
        Send("/BatteryQuery", {}, {});
        if (!poll_.SleepFor(std::max(200, config_.battery_poll_ms))) break;
      }
    });
    return absl::OkStatus();
  }

  void Stop() override {
    feeder_.Stop();
    poll_.Stop();
    io_.stop();
    if (io_thread_.joinable()) io_thread_.join();
    if (osc_ != nullptr) {
      lo_server_thread_stop(osc_);
      lo_server_thread_free(osc_);
      osc_ = nullptr;
    }
    if (phone_ != nullptr) {
      lo_address_free(phone_);
      phone_ = nullptr;
    }
  }

  absl::Status RecordStart(const std::string& slate, int take) override {
    Send("/Slate", {slate}, {});
    Send("/Take", {}, {take});
    auto reply = Command("/RecordStart", {slate}, {take}, "/RecordStartConfirm");
    if (!reply.ok()) {
      std::lock_guard<std::mutex> lock(mu_);
      start_failed_ = true;
      return reply.status();
    }
    std::lock_guard<std::mutex> lock(mu_);
    state_.recording = true;
    start_failed_ = false;
    if (!reply->empty()) state_.last_timecode = (*reply)[0];
    return absl::OkStatus();
  }

  absl::StatusOr<RecordStopResult> RecordStop() override {
    auto reply = Command("/RecordStop", {}, {}, "/RecordStopConfirm");
    if (!reply.ok()) return reply.status();
    std::lock_guard<std::mutex> lock(mu_);
    state_.recording = false;
    if (reply->size() < 3) {
      ++state_.osc_malformed;
      return absl::DataLossError(absl::StrCat(info_.id, ": /RecordStopConfirm with ", reply->size(), " arguments, expected 3"));
    }
    state_.last_timecode = (*reply)[0];
    return RecordStopResult{(*reply)[0], (*reply)[1], (*reply)[2]};
  }

  absl::StatusOr<int64_t> Fetch(const std::string& phone_path, const std::string& dest) override {
    absl::Status last = absl::UnknownError("no try");
    for (int attempt = 0; attempt < std::max(1, config_.retries); ++attempt) {
      auto got = FetchOnce(phone_path, dest);
      if (got.ok()) return got;
      last = got.status();
      spdlog::warn("{}: fetching {} (try {} of {}): {}", info_.id, phone_path, attempt + 1, config_.retries,
                   std::string(last.message()));
    }
    return last;
  }

  std::string HealthProblem() const override {
    const PhoneState s = state();
    if (s.health == "ok") return {};
    return absl::StrCat(s.health, s.battery >= 0 ? absl::StrCat(" (battery ", static_cast<int>(s.battery * 100 + 0.5), " %)") : "");
  }

  PhoneState state() const override {
    std::lock_guard<std::mutex> lock(mu_);
    PhoneState s = state_;
    const MonoNs now = clock_->Now();
    const int64_t window = 3LL * std::max(200, config_.battery_poll_ms) * 1'000'000;
    s.reachable = last_reply_ != 0 && now - last_reply_ < window;
    const bool streaming = last_packet_ != 0 && now - last_packet_ < 1'000'000'000;
    if (!s.reachable && !streaming) {
      s.health = "not on the network";
    } else if (!s.reachable) {
      s.health = "app not answering";
    } else if (start_failed_) {
      s.health = "not recording after a start";
    } else if (s.battery >= 0 && s.battery < config_.battery_floor) {
      s.health = "battery low";
    } else {
      s.health = "ok";
    }
    return s;
  }

 private:
  // OSC from the app: every reply proves it reachable; confirms wake the command waiting.
  static int OnOsc(const char* path, const char* types, lo_arg** argv, int argc, lo_message msg, void* user) {
    auto* self = static_cast<LiveLinkPhone*>(user);
    const MonoNs now = self->clock_->Now();
    if (SeamLog* log = self->config_.osc_log; log != nullptr && log->enabled()) {
      std::string source;
      if (lo_address from = lo_message_get_source(msg)) {
        source = absl::StrCat(lo_address_get_hostname(from), ":", lo_address_get_port(from));
      }
      size_t size = 0;
      void* bytes = lo_message_serialise(msg, path, nullptr, &size);
      if (bytes != nullptr) {
        self->LogOsc(std::string_view(static_cast<const char*>(bytes), size), source, now);
        free(bytes);
      }
    }
    self->OnReply(ReadOscReply(path, types, argv, argc), now);
    return 0;
  }

  // Each OSC reply (liblo's message, serialised again) on the device log's "osc" seam.
  void LogOsc(std::string_view bytes, const std::string& source, MonoNs arrival) {
    SeamLog* log = config_.osc_log;
    if (log == nullptr || !log->enabled()) return;
    devicelog::v1::Datagram d;
    d.set_source(source);
    d.set_local(absl::StrCat("udp:", bound_reply_));
    RecordSeam(log, arrival, 0, d, std::make_shared<const std::string>(bytes));
  }

  // Every reply proves the app reachable; a confirm wakes the command waiting for it.
  void OnReply(OscReply r, MonoNs arrival) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      last_reply_ = arrival;
      if (r.malformed) ++state_.osc_malformed;
      if (r.path == "/Battery" && r.number && *r.number >= 0 && *r.number <= 1.0001f) state_.battery = *r.number;
      replies_.push_back({r.path, std::move(r.strings), arrival});
      if (replies_.size() > 32) replies_.erase(replies_.begin());
    }
    clock_->NotifyAll(cv_);
  }

  void Send(const char* path, const std::vector<std::string>& strings, const std::vector<int>& ints) {
    if (osc_ == nullptr || phone_ == nullptr) return;
    lo_message m = lo_message_new();
    for (const std::string& s : strings) lo_message_add_string(m, s.c_str());
    for (int i : ints) lo_message_add_int32(m, i);
    // From the reply socket, so an app that answers to the source reaches us too.
    lo_send_message_from(phone_, lo_server_thread_get_server(osc_), path, m);
    lo_message_free(m);
  }

  // Sends `path` until `confirm` arrives; its string arguments.
  absl::StatusOr<std::vector<std::string>> Command(const char* path, const std::vector<std::string>& strings,
                                                   const std::vector<int>& ints, const std::string& confirm) {
    // A confirm counts when it answers this try: it came after the try was sent (in a replay, up
    // to the slack before, livelink.h).
    const MonoNs slack = config_.replay != nullptr ? static_cast<MonoNs>(kReplayConfirmSlackMs) * kNsPerMs : 0;
    for (int attempt = 0; attempt < std::max(1, config_.retries); ++attempt) {
      const MonoNs sent = clock_->Now();
      Send(path, strings, ints);
      std::unique_lock<std::mutex> lock(mu_);
      std::vector<std::string> args;
      const MonoNs deadline = sent + static_cast<MonoNs>(config_.confirm_timeout_ms) * kNsPerMs;
      const bool got = WaitUntilOr(*clock_, lock, cv_, deadline, [&] {
        for (auto it = replies_.begin(); it != replies_.end(); ++it) {
          if (it->path == confirm && it->arrival >= sent - slack) {
            args = std::move(it->strings);
            replies_.erase(it);  // a confirm answers one command
            return true;
          }
        }
        return false;
      });
      if (got) return args;
      spdlog::warn("{}: no {} for {} (try {} of {})", info_.id, confirm, path, attempt + 1, config_.retries);
    }
    return absl::DeadlineExceededError(absl::StrCat(info_.id, ": the app did not confirm ", path, " (", config_.retries,
                                                    " tries of ", config_.confirm_timeout_ms, " ms)"));
  }

  absl::StatusOr<int64_t> FetchOnce(const std::string& phone_path, const std::string& dest) {
    asio::io_context io;
    asio::error_code ec;
    asio::ip::tcp::acceptor acceptor(io);
    const auto addr = asio::ip::make_address(local_ip_, ec);
    if (ec) return absl::InternalError(absl::StrCat("local address ", local_ip_));
    acceptor.open(asio::ip::tcp::v4(), ec);
    if (!ec) acceptor.bind(asio::ip::tcp::endpoint(addr, 0), ec);
    if (!ec) acceptor.listen(1, ec);
    if (ec) return absl::UnavailableError(absl::StrCat("listen for /Transport: ", ec.message()));
    const uint16_t port = acceptor.local_endpoint().port();
    Send("/Transport", {absl::StrCat(local_ip_, ":", port), phone_path}, {});
    asio::ip::tcp::socket sock(io);
    std::ofstream out(dest, std::ios::binary | std::ios::trunc);
    if (!out) return absl::InternalError(absl::StrCat("cannot write ", dest));
    std::array<char, 65536> buf{};
    std::array<unsigned char, 4> size_bytes{};
    int64_t expected = -1, received = 0;
    absl::Status result = absl::DeadlineExceededError(
        absl::StrCat("the app did not connect for ", phone_path, " within ", config_.transfer_timeout_ms, " ms"));
    std::function<void()> read_body = [&] {
      sock.async_read_some(asio::buffer(buf), [&](const asio::error_code& e, size_t n) {
        if (n > 0) {
          const size_t take = static_cast<size_t>(std::min<int64_t>(static_cast<int64_t>(n), expected - received));
          out.write(buf.data(), static_cast<std::streamsize>(take));
          received += static_cast<int64_t>(take);
        }
        if (received == expected) {
          result = absl::OkStatus();
          io.stop();
          return;
        }
        if (e) {
          result = absl::DataLossError(absl::StrCat(phone_path, ": the transfer ended after ", received, " of ", expected, " bytes"));
          io.stop();
          return;
        }
        read_body();
      });
    };
    acceptor.async_accept(sock, [&](const asio::error_code& e) {
      if (e) return;
      asio::async_read(sock, asio::buffer(size_bytes), [&](const asio::error_code& e2, size_t) {
        if (e2) {
          result = absl::DataLossError(absl::StrCat(phone_path, ": the connection closed before the size"));
          io.stop();
          return;
        }
        expected = static_cast<int64_t>(static_cast<uint32_t>(size_bytes[0]) << 24 | static_cast<uint32_t>(size_bytes[1]) << 16 |
                                        static_cast<uint32_t>(size_bytes[2]) << 8 | size_bytes[3]);
        if (expected == 0) {
          result = absl::OkStatus();
          io.stop();
          return;
        }
        read_body();
      });
    });
    io.run_for(std::chrono::milliseconds(config_.transfer_timeout_ms));
    out.close();
    if (!result.ok()) return result;
    if (!out) return absl::DataLossError(absl::StrCat("writing ", dest, " failed"));
    return received;
  }

  void Receive() {
    udp_.async_receive(asio::buffer(buf_), [this](const asio::error_code& ec, size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec) OnDatagram(std::string_view(buf_.data(), n), clock_->Now());
      Receive();
    });
  }

  // One Live Link datagram: logged before it is parsed.
  void OnDatagram(std::string_view bytes, MonoNs now) {
    if (SeamLog* log = config_.livelink_log; log != nullptr && log->enabled()) {
      devicelog::v1::Datagram d;
      d.set_local(absl::StrCat("udp:", bound_livelink_));
      RecordSeam(log, now, 0, d, std::make_shared<const std::string>(bytes));
    }
    OnPacket(bytes, now);
  }

  void OnPacket(std::string_view bytes, MonoNs now) {
    auto p = ParseLiveLinkPacket(bytes);
    absl::StatusOr<std::array<float, kFaceValues>> w = p.ok() ? FaceWeightsFromLiveLink(p->values) : p.status();
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!w.ok()) {
        if (state_.malformed++ % 1000 == 0) spdlog::warn("{}: Live Link packet refused: {}", info_.id, std::string(w.status().message()));
        return;
      }
      ++state_.packets;
      last_packet_ = now;
    }
    std::shared_ptr<FaceFrame> f = pool_.Acquire();
    f->sequence = p->frame;
    f->timestamp_ns = now;
    // The packet's frame time at its own rate, as a frame count at the stream's.
    const Rational rate = config_.face_rate;
    f->timecode_frame = static_cast<int64_t>(static_cast<__int128>(p->frame) * rate.num * p->rate_den /
                                             (static_cast<__int128>(rate.den) * p->rate_num));
    f->weights = *w;
    out_->PushFace(std::move(f));
  }

  const PhoneConfig config_;
  const Clock* clock_;
  DeviceInfo info_;
  StreamOutput* out_ = nullptr;
  asio::io_context io_;
  asio::ip::udp::socket udp_;
  std::array<char, 4096> buf_{};
  std::thread io_thread_;
  FramePool<FaceFrame> pool_;
  lo_server_thread osc_ = nullptr;
  lo_address phone_ = nullptr;
  std::string local_ip_ = "127.0.0.1";
  uint16_t bound_livelink_ = 0, bound_reply_ = 0;
  DeviceThread poll_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  struct Reply {
    std::string path;
    std::vector<std::string> strings;
    MonoNs arrival;
  };
  std::vector<Reply> replies_;
  ReplayFeeder feeder_;
  PhoneState state_;
  MonoNs last_reply_ = 0, last_packet_ = 0;
  bool start_failed_ = false;
};

}  // namespace

std::unique_ptr<PhoneDevice> MakeLiveLinkPhone(PhoneConfig config, const Clock* clock) {
  return std::make_unique<LiveLinkPhone>(std::move(config), clock);
}

}  // namespace duet
