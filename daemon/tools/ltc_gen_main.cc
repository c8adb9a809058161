// duet ltc-gen: LTC from libltc to a WAV file or an ALSA playback PCM, for tests and for checking
// a studio's wiring (play it into the interface input the house config names, then watch
// `duetctl status` lock). Usage:
//   duet ltc-gen --rate 29.97df [--start 10:00:00;00] [--seconds 60] (--out ltc.wav | --pcm hw:1,0)
//                [--sample-rate 48000] [--level -18] [--ppm 0] [--channel 0 --channels 2]

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <vector>

#include "CLI/CLI.hpp"
#include "daemon/bundle/bwf.h"
#include "duet/drivers/alsa_pcm.h"
#include "duet/drivers/timecode_parsers.h"
#include "duet/base/log_to_stderr.h"

int main(int argc, char** argv) {
  duet::LogToStderr();
  std::string rate_text = "30", start, out, pcm;
  double seconds = 60, level = -18, ppm = 0;
  int sample_rate = 48000, channel = 0, channels = 1;
  CLI::App app{"duet ltc-gen - write SMPTE LTC to a WAV file or an ALSA playback PCM"};
  app.add_option("--rate", rate_text, "frame rate: 23.976, 24, 25, 29.97df, 29.97ndf, 30")->capture_default_str();
  app.add_option("--start", start, "first timecode label (default: the time of day)");
  app.add_option("--seconds", seconds, "how long; with --pcm, 0 runs until killed")->capture_default_str();
  app.add_option("--out", out, "WAV file (24-bit)");
  app.add_option("--pcm", pcm, "ALSA playback PCM");
  app.add_option("--sample-rate", sample_rate, "samples per second")->capture_default_str();
  app.add_option("--level", level, "dBFS (LTC is usually sent at line level, about -18 dBFS)")->capture_default_str();
  app.add_option("--ppm", ppm, "run the generator's clock this far off the sample clock")->capture_default_str();
  app.add_option("--channel", channel, "0-based output channel carrying LTC")->capture_default_str();
  app.add_option("--channels", channels, "channels written (the others silent)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  auto fail = [](const std::string& why) {
    std::fprintf(stderr, "duet ltc-gen: %s\n", why.c_str());
    return 2;
  };
  if (out.empty() == pcm.empty()) return fail("give one of --out FILE or --pcm NAME");
  if (channels < 1 || channel < 0 || channel >= channels) return fail("--channel must be below --channels");
  if (sample_rate < 8000 || sample_rate > 192000) return fail("--sample-rate must be 8000-192000");
  if (seconds < 0 || (seconds == 0 && !out.empty())) return fail("--seconds must be positive for a file");
  auto rate = duet::FrameRate::Parse(rate_text);
  if (!rate.ok()) return fail(std::string(rate.status().message()));
  int64_t first = 0;
  if (start.empty()) {
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    localtime_r(&now, &tm);
    first = static_cast<int64_t>(static_cast<__int128>(tm.tm_hour * 3600 + tm.tm_min * 60 + tm.tm_sec) * rate->num() / rate->den());
  } else {
    auto tc = duet::Timecode::Parse(start, *rate);
    if (!tc.ok()) return fail(std::string(tc.status().message()));
    first = tc->frames();
  }
  duet::LtcEncoder encoder(sample_rate / (1 + ppm * 1e-6), *rate, level);
  if (auto s = encoder.SetFrame(first); !s.ok()) return fail(std::string(s.message()));
  const int64_t total = static_cast<int64_t>(seconds * sample_rate);
  std::vector<float> mono;
  if (!out.empty()) {
    while (static_cast<int64_t>(mono.size()) < total) encoder.EncodeFrame(&mono);
    mono.resize(static_cast<size_t>(total));
    std::vector<int32_t> interleaved(static_cast<size_t>(total) * static_cast<size_t>(channels), 0);
    for (int64_t i = 0; i < total; ++i) {
      const double v = std::clamp(static_cast<double>(mono[static_cast<size_t>(i)]), -1.0, 1.0);
      interleaved[static_cast<size_t>(i * channels + channel)] = static_cast<int32_t>(std::lrint(v * 2147483647.0));
    }
    if (auto s = duet::WriteWav(out, sample_rate, channels, interleaved, nullptr); !s.ok()) return fail(std::string(s.message()));
    std::printf("%s: %s from %s, %.1f s\n", out.c_str(), rate->ToString().c_str(),
                duet::Timecode::FromFrames(first, *rate)->ToString().c_str(), seconds);
    return 0;
  }
  auto play = duet::PcmPlayback::Open(pcm, channels, sample_rate);
  if (!play.ok()) return fail(std::string(play.status().message()));
  std::fprintf(stderr, "duet ltc-gen: %s from %s to %s\n", rate->ToString().c_str(),
               duet::Timecode::FromFrames(first, *rate)->ToString().c_str(), pcm.c_str());
  int64_t written = 0;
  std::vector<float> frame_out;
  while (seconds == 0 || written < total) {
    mono.clear();
    encoder.EncodeFrame(&mono);
    frame_out.assign(mono.size() * static_cast<size_t>(channels), 0.0f);
    for (size_t i = 0; i < mono.size(); ++i) frame_out[i * static_cast<size_t>(channels) + static_cast<size_t>(channel)] = mono[i];
    if (auto s = (*play)->Write(frame_out.data(), static_cast<int64_t>(mono.size())); !s.ok()) return fail(std::string(s.message()));
    written += static_cast<int64_t>(mono.size());
  }
  return 0;
}
