#pragma once
// Live Link Face as the tests meet it: an OSC server on loopback (liblo) that answers the way the
// app does (confirms, confirms late, never answers), hands files over /Transport (TCP, also cut
// short), and the Live Link packets it streams.

#include <lo/lo.h>

#include <atomic>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"
#include "asio.hpp"
#include "duet/base/arkit.h"
#include "duet/drivers/livelink.h"

namespace duet::testing {

// The app: an OSC server that answers the way Live Link Face does, and sends files when asked.
// Where the app's sandbox keeps its Documents, as its confirms name paths.
inline const std::string kAppDocuments = "/var/mobile/Containers/Data/Application/4B1C2D3E-0000-4000-8000-00000000F00D/Documents";

class FakeLiveLinkApp {
 public:
  enum class Confirm { kAlways, kLate, kNever };
  FakeLiveLinkApp() {
    server_ = lo_server_thread_new(nullptr, nullptr);
    lo_server_thread_add_method(server_, nullptr, nullptr, &FakeLiveLinkApp::OnOsc, this);
    lo_server_thread_start(server_);
  }
  ~FakeLiveLinkApp() {
    lo_server_thread_stop(server_);
    lo_server_thread_free(server_);
    for (auto& t : senders_) t.join();
  }
  int port() const { return lo_server_thread_get_port(server_); }
  void set_confirm(Confirm c) { confirm_ = c; }
  void set_battery(float level) { battery_ = level; }
  // The next `n` transfers send half their file and hang up.
  void set_cut_transfers(int n) { cut_next_ = n; }
  void set_files(std::string csv, std::string mov) {
    std::lock_guard<std::mutex> lock(mu_);
    csv_ = std::move(csv);
    mov_ = std::move(mov);
  }
  int transfers() const { return transfers_; }
  std::vector<std::string> received() {
    std::lock_guard<std::mutex> lock(mu_);
    return received_;
  }

 private:
  static int OnOsc(const char* path, const char* types, lo_arg** argv, int argc, lo_message, void* user) {
    auto* self = static_cast<FakeLiveLinkApp*>(user);
    std::string p = path;
    std::vector<std::string> s;
    for (int i = 0; i < argc; ++i) {
      if (types[i] == 's') s.emplace_back(&argv[i]->s);
    }
    {
      std::lock_guard<std::mutex> lock(self->mu_);
      self->received_.push_back(p);
      if (p == "/OSCSetSendTarget" && argc == 2 && types[1] == 'i') {
        if (self->target_ != nullptr) lo_address_free(self->target_);
        self->target_ = lo_address_new(s[0].c_str(), std::to_string(argv[1]->i).c_str());
      }
    }
    if (p == "/OSCSetSendTarget") self->Reply("/OSCSetSendTargetConfirm", {});
    if (p == "/BatteryQuery") self->ReplyBattery(self->battery_);
    if (p == "/RecordStart" && self->confirm_ != Confirm::kNever) {
      if (self->confirm_ == Confirm::kLate) {
        // Past the first try's timeout: the retry's confirm is the one that counts.
        if (self->late_once_.exchange(true)) self->Reply("/RecordStartConfirm", {"00:00:00.000"});
      } else {
        self->Reply("/RecordStartConfirm", {"00:00:00.000"});
      }
    }
    if (p == "/RecordStop" && self->confirm_ != Confirm::kNever) {
      self->Reply("/RecordStopConfirm", {"10:00:05:00.000", kAppDocuments + "/scene_3/scene_3_iPhone.csv",
                                         kAppDocuments + "/scene_3/scene_3_iPhone.mov"});
    }
    if (p == "/Transport" && s.size() == 2) self->Send(s[0], s[1]);
    return 0;
  }
  void Reply(const char* path, const std::vector<std::string>& args) {
    std::lock_guard<std::mutex> lock(mu_);
    if (target_ == nullptr) return;
    lo_message m = lo_message_new();
    for (const auto& a : args) lo_message_add_string(m, a.c_str());
    lo_send_message_from(target_, lo_server_thread_get_server(server_), path, m);
    lo_message_free(m);
  }
  void ReplyBattery(float level) {
    std::lock_guard<std::mutex> lock(mu_);
    if (target_ == nullptr) return;
    lo_message m = lo_message_new();
    lo_message_add_float(m, level);
    lo_send_message_from(target_, lo_server_thread_get_server(server_), "/Battery", m);
    lo_message_free(m);
  }
  // Connects to "ip:port" and sends a big-endian size, then the file (half of it when cut).
  void Send(const std::string& where, const std::string& path) {
    std::string bytes;
    {
      std::lock_guard<std::mutex> lock(mu_);
      bytes = path.size() > 4 && path.substr(path.size() - 4) == ".csv" ? csv_ : mov_;
    }
    const bool cut = cut_next_.fetch_sub(1) > 0;
    ++transfers_;
    senders_.emplace_back([where, bytes, cut] {
      asio::io_context io;
      asio::ip::tcp::socket sock(io);
      const size_t colon = where.rfind(':');
      asio::error_code ec;
      sock.connect(asio::ip::tcp::endpoint(asio::ip::make_address(where.substr(0, colon)),
                                           static_cast<uint16_t>(std::stoi(where.substr(colon + 1)))), ec);
      if (ec) return;
      const uint32_t n = static_cast<uint32_t>(bytes.size());
      const unsigned char size[4] = {static_cast<unsigned char>(n >> 24), static_cast<unsigned char>(n >> 16),
                                     static_cast<unsigned char>(n >> 8), static_cast<unsigned char>(n)};
      asio::write(sock, asio::buffer(size, 4), ec);
      asio::write(sock, asio::buffer(bytes.data(), cut ? bytes.size() / 2 : bytes.size()), ec);
    });
  }

  lo_server_thread server_ = nullptr;
  std::mutex mu_;
  lo_address target_ = nullptr;
  std::atomic<Confirm> confirm_{Confirm::kAlways};
  std::atomic<bool> late_once_{false};
  std::atomic<float> battery_{0.81f};
  std::atomic<int> cut_next_{0};
  std::atomic<int> transfers_{0};
  std::string csv_, mov_;
  std::vector<std::string> received_;
  std::vector<std::thread> senders_;
};

inline LiveLinkPacket Packet(uint32_t frame) {
  LiveLinkPacket p;
  p.device_id = "4F2D0C1A-5B6E-4E7F-8A9B-0C1D2E3F4A5B";
  p.subject = "A";
  p.frame = frame;
  p.values.assign(kFaceValues, 0.f);
  for (size_t i = 0; i < kFaceValues; ++i) p.values[i] = static_cast<float>(i) / 100.f;
  return p;
}

// A blendshape CSV as the app records it, covering house frames [from, to) of a 30 fps house
// clock at 60 rows a second, every weight `value`.
inline std::string PhoneCsv(int64_t from, int64_t to, const char* value = "0.1") {
  std::string csv = "Timecode,BlendShapeCount";
  for (const char* n : kArkitBlendshapes) csv += std::string(",") + n;
  for (const char* n : kLiveLinkHeadColumns) csv += std::string(",") + n;
  csv += "\n";
  for (int64_t f = from * 2; f < to * 2; ++f) {
    const int64_t s = f / 60;
    csv += absl::StrFormat("%02d:%02d:%02d:%02d.000,61", s / 3600 % 24, s / 60 % 60, s % 60, f % 60);
    for (size_t i = 0; i < kFaceValues; ++i) csv += std::string(",") + value;
    csv += "\n";
  }
  return csv;
}

}  // namespace duet::testing
