#include "sim/livelink_app.h"

#include <array>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "asio.hpp"
#include "duet/base/arkit.h"
#include "duet/drivers/livelink.h"

namespace duet::sim {

std::string LiveLinkTimecode(int64_t frame, Rational rate) {
  const int64_t fps = std::max<int64_t>(1, std::llround(static_cast<double>(rate.num) / static_cast<double>(rate.den)));
  const int64_t s = frame / fps;
  return absl::StrFormat("%02d:%02d:%02d:%02d.000", s / 3600 % 24, s / 60 % 60, s % 60, frame % fps);
}

LiveLinkFaceApp::LiveLinkFaceApp() {
  server_ = lo_server_thread_new(nullptr, nullptr);
  lo_server_thread_add_method(server_, nullptr, nullptr, &LiveLinkFaceApp::OnOsc, this);
  lo_server_thread_start(server_);
}

LiveLinkFaceApp::~LiveLinkFaceApp() {
  lo_server_thread_stop(server_);
  lo_server_thread_free(server_);
  for (auto& t : senders_) t.join();
  if (target_ != nullptr) lo_address_free(target_);
}

int LiveLinkFaceApp::port() const { return lo_server_thread_get_port(server_); }

void LiveLinkFaceApp::set_files(std::string csv, std::string mov) {
  std::lock_guard<std::mutex> lock(mu_);
  fixed_files_ = true;
  csv_ = std::move(csv);
  mov_ = std::move(mov);
}

std::vector<std::string> LiveLinkFaceApp::received() {
  std::lock_guard<std::mutex> lock(mu_);
  return received_;
}

void LiveLinkFaceApp::Frame(int64_t frame, Rational rate, const std::vector<float>& values) {
  std::lock_guard<std::mutex> lock(mu_);
  last_timecode_ = LiveLinkTimecode(frame, rate);
  if (!recording_) return;
  // The CSV's columns are ARKit's blendshapes in the file's order, then the head and eyes.
  auto weights = FaceWeightsFromLiveLink(values);
  if (!weights.ok()) return;
  std::string row = absl::StrCat(last_timecode_, ",", kFaceValues);
  for (float w : *weights) absl::StrAppend(&row, ",", absl::StrFormat("%.6f", w));
  absl::StrAppend(&recording_csv_, row, "\n");
}

int LiveLinkFaceApp::OnOsc(const char* path, const char* types, lo_arg** argv, int argc, lo_message, void* user) {
  auto* self = static_cast<LiveLinkFaceApp*>(user);
  const std::string p = path;
  std::vector<std::string> s;
  for (int i = 0; i < argc; ++i) {
    if (types[i] == 's') s.emplace_back(&argv[i]->s);
  }
  std::string start_tc, stop_tc, csv_path, mov_path;
  {
    std::lock_guard<std::mutex> lock(self->mu_);
    self->received_.push_back(p);
    if (p == "/OSCSetSendTarget" && argc == 2 && types[1] == 'i') {
      if (self->target_ != nullptr) lo_address_free(self->target_);
      self->target_ = lo_address_new(s[0].c_str(), std::to_string(argv[1]->i).c_str());
    }
    if (p == "/Slate" && !s.empty()) self->slate_ = s[0];
    if (p == "/Take" && argc == 1 && types[0] == 'i') self->take_ = argv[0]->i;
    if (p == "/RecordStart" && !self->recording_) {
      self->recording_ = true;
      self->recording_csv_ = "Timecode,BlendShapeCount";
      for (const char* n : kArkitBlendshapes) absl::StrAppend(&self->recording_csv_, ",", n);
      for (const char* n : kLiveLinkHeadColumns) absl::StrAppend(&self->recording_csv_, ",", n);
      self->recording_csv_ += "\n";
    }
    start_tc = self->fixed_files_ ? "00:00:00.000" : self->last_timecode_;
    if (p == "/RecordStop") {
      if (self->recording_) {
        self->recording_ = false;
        const std::string name = absl::StrCat(self->slate_, "_", self->take_);
        self->csv_path_ = absl::StrCat(kAppDocuments, "/", name, "/", name, "_iPhone.csv");
        if (!self->fixed_files_) self->csv_ = std::move(self->recording_csv_);
      }
      if (self->fixed_files_) {
        stop_tc = "10:00:05:00.000";
        csv_path = kAppDocuments + "/scene_3/scene_3_iPhone.csv";
        mov_path = kAppDocuments + "/scene_3/scene_3_iPhone.mov";
      } else {
        // The simulated phone films nothing: no reference video to hand over.
        stop_tc = self->last_timecode_;
        csv_path = self->csv_path_;
      }
    }
  }
  if (p == "/OSCSetSendTarget") self->Reply("/OSCSetSendTargetConfirm", {});
  if (p == "/BatteryQuery") self->ReplyBattery(self->battery_);
  if (p == "/RecordStart" && self->confirm_ != Confirm::kNever) {
    // Late: past the first try's timeout, so the retry's confirm is the one that counts.
    if (self->confirm_ != Confirm::kLate || self->late_once_.exchange(true)) self->Reply("/RecordStartConfirm", {start_tc});
  }
  if (p == "/RecordStop" && self->confirm_ != Confirm::kNever) self->Reply("/RecordStopConfirm", {stop_tc, csv_path, mov_path});
  if (p == "/Transport" && s.size() == 2) self->Send(s[0], s[1]);
  return 0;
}

void LiveLinkFaceApp::Reply(const char* path, const std::vector<std::string>& args) {
  std::lock_guard<std::mutex> lock(mu_);
  if (target_ == nullptr) return;
  lo_message m = lo_message_new();
  for (const auto& a : args) lo_message_add_string(m, a.c_str());
  lo_send_message_from(target_, lo_server_thread_get_server(server_), path, m);
  lo_message_free(m);
}

void LiveLinkFaceApp::ReplyBattery(float level) {
  std::lock_guard<std::mutex> lock(mu_);
  if (target_ == nullptr) return;
  lo_message m = lo_message_new();
  lo_message_add_float(m, level);
  lo_send_message_from(target_, lo_server_thread_get_server(server_), "/Battery", m);
  lo_message_free(m);
}

void LiveLinkFaceApp::Send(const std::string& where, const std::string& path) {
  std::string bytes;
  {
    std::lock_guard<std::mutex> lock(mu_);
    bytes = path.size() > 4 && path.substr(path.size() - 4) == ".csv" ? csv_ : mov_;
  }
  const bool cut = cut_next_.fetch_sub(1) > 0;
  ++transfers_;
  std::lock_guard<std::mutex> lock(mu_);
  senders_.emplace_back([where, bytes = std::move(bytes), cut] {
    asio::io_context io;
    asio::ip::tcp::socket sock(io);
    const size_t colon = where.rfind(':');
    if (colon == std::string::npos) return;
    asio::error_code ec;
    const auto address = asio::ip::make_address(where.substr(0, colon), ec);
    if (ec) return;
    sock.connect(asio::ip::tcp::endpoint(address, static_cast<uint16_t>(std::stoi(where.substr(colon + 1)))), ec);
    if (ec) return;
    const auto n = static_cast<uint32_t>(bytes.size());
    const unsigned char size[4] = {static_cast<unsigned char>(n >> 24), static_cast<unsigned char>(n >> 16),
                                   static_cast<unsigned char>(n >> 8), static_cast<unsigned char>(n)};
    asio::write(sock, asio::buffer(size, 4), ec);
    asio::write(sock, asio::buffer(bytes.data(), cut ? bytes.size() / 2 : bytes.size()), ec);
  });
}

}  // namespace duet::sim
