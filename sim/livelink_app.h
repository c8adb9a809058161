#pragma once
// Live Link Face as Duet meets it over the network, simulated: an OSC server (liblo) that
// answers the way the app does (/OSCSetSendTarget, /BatteryQuery, /RecordStart, /RecordStop,
// /Transport), records the blendshape CSV of what it streamed between a start and a stop, and
// hands files over /Transport (TCP: a big-endian size, then the bytes). The simulated studio's
// phone (sim_phone.cc) streams through it; the phone tests use it as the app, with its faults:
// confirms late or never, transfers cut short, files of their own.

#include <lo/lo.h>

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "duet/drivers/device.h"  // Rational

namespace duet::sim {

// Where the app's sandbox keeps its Documents, as its confirms name paths.
inline const std::string kAppDocuments = "/var/mobile/Containers/Data/Application/4B1C2D3E-0000-4000-8000-00000000F00D/Documents";

// "hh:mm:ss:ff.mmm", the app's timecode of frame `frame` (since midnight) at `rate` (frames
// labelled at the rate's nominal whole count).
std::string LiveLinkTimecode(int64_t frame, Rational rate);

class LiveLinkFaceApp {
 public:
  enum class Confirm { kAlways, kLate, kNever };
  LiveLinkFaceApp();
  ~LiveLinkFaceApp();
  LiveLinkFaceApp(const LiveLinkFaceApp&) = delete;
  LiveLinkFaceApp& operator=(const LiveLinkFaceApp&) = delete;

  int port() const;  // its OSC listener's
  void set_confirm(Confirm c) { confirm_ = c; }
  void set_battery(float level) { battery_ = level; }
  // The next `n` transfers send half their file and hang up.
  void set_cut_transfers(int n) { cut_next_ = n; }
  // Files of the caller's instead of the recorded ones: every stop names them (scene_3) and
  // /Transport sends them.
  void set_files(std::string csv, std::string mov);
  // One frame the app streamed: a row of the CSV while it records.
  void Frame(int64_t frame, Rational rate, const std::vector<float>& values);
  int transfers() const { return transfers_; }
  std::vector<std::string> received();  // the OSC paths it was sent, in order

 private:
  static int OnOsc(const char* path, const char* types, lo_arg** argv, int argc, lo_message, void* user);
  void Reply(const char* path, const std::vector<std::string>& args);
  void ReplyBattery(float level);
  void Send(const std::string& where, const std::string& path);

  lo_server_thread server_ = nullptr;
  std::mutex mu_;
  lo_address target_ = nullptr;
  std::atomic<Confirm> confirm_{Confirm::kAlways};
  std::atomic<bool> late_once_{false};
  std::atomic<float> battery_{0.81f};
  std::atomic<int> cut_next_{0};
  std::atomic<int> transfers_{0};
  bool fixed_files_ = false;
  std::string csv_, mov_;            // what /Transport sends
  std::string recording_csv_;        // the take being recorded (rows appended)
  bool recording_ = false;
  std::string slate_ = "take";
  int take_ = 1;
  std::string last_timecode_ = "00:00:00:00.000";
  std::string csv_path_;             // the last recorded take's, on the phone
  std::vector<std::string> received_;
  std::vector<std::thread> senders_;
};

}  // namespace duet::sim
