#include "daemon/service/foxglove_bridge.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/escaping.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "daemon/core/foxglove_convert.h"
#include "daemon/service/websocket_server.h"
#include "foxglove/CompressedImage.pb.h"
#include "foxglove/FrameTransforms.pb.h"
#include "foxglove/RawAudio.pb.h"
#include "foxglove/RawImage.pb.h"
#include "nlohmann/json.hpp"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

constexpr char kSubprotocol[] = "foxglove.websocket.v1";

enum class Source { kColor, kDepth, kAudio, kMocap, kTimecode, kMeters, kHealth };

struct Channel {
  uint32_t id = 0;
  std::string topic, encoding, schema_name, schema;
  Source source = Source::kColor;
  std::string actor;  // per-actor channels
};

// A message for one channel, encoded once, with its house time.
struct Outgoing {
  uint32_t channel = 0;
  uint64_t time_ns = 0;
  std::shared_ptr<const std::string> payload;
};

void PutLe(std::string* out, uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

std::string Base64Schema(const google::protobuf::Descriptor* d) { return absl::Base64Escape(DescriptorSet(d)); }

// A JSON Schema for a JSON channel: what Foxglove shows for its fields.
std::string JsonSchema(const nlohmann::json& properties) {
  return nlohmann::json{{"type", "object"}, {"properties", properties}}.dump();
}

class BridgeImpl final : public FoxgloveBridge {
 public:
  BridgeImpl(Studio* studio, FoxgloveOptions options) : studio_(studio), monitor_(studio->monitor()), options_(options) {
    BuildChannels();
  }

  absl::Status Listen(const std::string& host, uint16_t port) {
    WebSocketServer::Handlers h;
    h.on_open = [this](WebSocketServer::ClientId c) { Opened(c); };
    h.on_close = [this](WebSocketServer::ClientId c) {
      std::lock_guard<std::mutex> lock(mu_);
      clients_.erase(c);
    };
    h.on_text = [this](WebSocketServer::ClientId c, const std::string& text) { Received(c, text); };
    std::string error;
    ws_ = WebSocketServer::Start(host, port, kSubprotocol, std::move(h), &error);
    if (ws_ == nullptr) return absl::UnavailableError(absl::StrCat("foxglove: ", error));
    thread_ = std::thread([this] { Run(); });
    return absl::OkStatus();
  }

  ~BridgeImpl() override {
    {
      std::lock_guard<std::mutex> lock(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
    ws_.reset();  // closes the connections; no handler runs after this
    for (auto& [actor, sub] : face_subs_) monitor_->face(actor)->Unsubscribe(sub);
    if (audio_sub_) monitor_->audio().Unsubscribe(audio_sub_);
    if (mocap_sub_) monitor_->mocap().Unsubscribe(mocap_sub_);
    if (timecode_sub_) monitor_->timecode().Unsubscribe(timecode_sub_);
    if (meters_sub_) monitor_->meters().Unsubscribe(meters_sub_);
  }

  uint16_t port() const override { return ws_->port(); }
  size_t clients() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return clients_.size();
  }
  uint64_t closed_slow() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return closed_slow_;
  }

 private:
  struct Client {
    std::map<uint32_t, uint32_t> subscriptions;  // subscription id -> channel id
    std::deque<std::string> queue;              // framed Message Data, oldest first
    uint64_t dropped = 0;
    MonoNs overflowing_since = 0;               // first drop since the queue was last empty
    bool closing = false;
  };

  void BuildChannels() {
    uint32_t next = 1;
    auto add = [&](std::string topic, std::string encoding, std::string schema_name, std::string schema, Source s,
                   std::string actor = "") {
      channels_.push_back({next++, std::move(topic), std::move(encoding), std::move(schema_name), std::move(schema), s,
                           std::move(actor)});
    };
    std::vector<std::string> audio_actors;
    for (Device* d : studio_->devices()) {
      for (const StreamDescriptor& s : d->info().streams) {
        if (s.kind == StreamKind::kAudio && std::find(audio_actors.begin(), audio_actors.end(), s.actor) == audio_actors.end()) {
          audio_actors.push_back(s.actor);
        }
      }
    }
    std::vector<std::string> actors = monitor_->face_actors();
    for (const std::string& a : audio_actors) {
      if (std::find(actors.begin(), actors.end(), a) == actors.end()) actors.push_back(a);
    }
    std::sort(actors.begin(), actors.end());
    for (const std::string& a : actors) {
      bool color = false, depth = false;
      for (Device* d : studio_->devices()) {
        for (const StreamDescriptor& s : d->info().streams) {
          if (s.actor != a) continue;
          color = color || (s.kind == StreamKind::kColor && s.format == "jpeg");
          depth = depth || s.kind == StreamKind::kDepth;
        }
      }
      if (color) {
        add(absl::StrCat("/", a, "/face"), "protobuf", "foxglove.CompressedImage",
            Base64Schema(foxglove::CompressedImage::descriptor()), Source::kColor, a);
      }
      if (depth) {
        add(absl::StrCat("/", a, "/depth"), "protobuf", "foxglove.RawImage", Base64Schema(foxglove::RawImage::descriptor()),
            Source::kDepth, a);
      }
      if (std::find(audio_actors.begin(), audio_actors.end(), a) != audio_actors.end()) {
        add(absl::StrCat("/", a, "/audio"), "protobuf", "foxglove.RawAudio", Base64Schema(foxglove::RawAudio::descriptor()),
            Source::kAudio, a);
      }
    }
    if (monitor_->has_mocap()) {
      add("/mocap", "protobuf", "foxglove.FrameTransforms", Base64Schema(foxglove::FrameTransforms::descriptor()),
          Source::kMocap);
    }
    add("/timecode", "json", "duet.TimecodeStatus",
        JsonSchema({{"timecode", {{"type", "string"}}},
                    {"frame", {{"type", "integer"}}},
                    {"lock", {{"type", "string"}}},
                    {"drift_ppm", {{"type", "number"}}},
                    {"source", {{"type", "string"}}},
                    {"source_level_dbfs", {{"type", "number"}}}}),
        Source::kTimecode);
    add("/meters", "json", "duet.Meters",
        JsonSchema({{"actor", {{"type", "string"}}}, {"timecode", {{"type", "string"}}}, {"mics", {{"type", "array"}}}}),
        Source::kMeters);
    add("/health", "json", "duet.Health",
        JsonSchema({{"devices", {{"type", "array"}}},
                    {"take", {{"type", "object"}}},
                    {"disk_free_bytes", {{"type", "integer"}}},
                    {"foxglove", {{"type", "object"}}}}),
        Source::kHealth);
  }

  const Channel* FindChannel(uint32_t id) const {
    for (const Channel& c : channels_) {
      if (c.id == id) return &c;
    }
    return nullptr;
  }

  // On the server's thread.
  void Opened(WebSocketServer::ClientId c) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      clients_[c] = Client{};
    }
    nlohmann::json info = {{"op", "serverInfo"},
                           {"name", "duetd"},
                           {"capabilities", {"time"}},
                           {"supportedEncodings", nlohmann::json::array()},
                           {"metadata", {{"house_rate", studio_->house().rate().ToString()}}},
                           {"sessionId", absl::StrCat(session_)}};
    ws_->SendText(c, info.dump());
    nlohmann::json channels = nlohmann::json::array();
    for (const Channel& ch : channels_) {
      channels.push_back({{"id", ch.id},
                          {"topic", ch.topic},
                          {"encoding", ch.encoding},
                          {"schemaName", ch.schema_name},
                          {"schema", ch.schema}});
    }
    ws_->SendText(c, nlohmann::json{{"op", "advertise"}, {"channels", channels}}.dump());
  }

  void Status(WebSocketServer::ClientId c, int level, const std::string& message) {
    ws_->SendText(c, nlohmann::json{{"op", "status"}, {"level", level}, {"message", message}}.dump());
  }

  // On the server's thread: what a client asks. Only subscriptions mean anything here.
  void Received(WebSocketServer::ClientId c, const std::string& text) {
    const nlohmann::json m = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (!m.is_object() || !m.contains("op") || !m["op"].is_string()) {
      Status(c, 2, "not a JSON object with an \"op\"");
      return;
    }
    const std::string op = m["op"];
    std::vector<std::string> problems;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = clients_.find(c);
      if (it == clients_.end()) return;
      Client& client = it->second;
      if (op == "subscribe" && m.contains("subscriptions") && m["subscriptions"].is_array()) {
        for (const auto& s : m["subscriptions"]) {
          if (!s.is_object() || !s.contains("id") || !s.contains("channelId") || !s["id"].is_number_unsigned() ||
              !s["channelId"].is_number_unsigned()) {
            problems.push_back("a subscription needs an unsigned \"id\" and \"channelId\"");
            continue;
          }
          const auto id = s["id"].get<uint32_t>();
          const auto channel = s["channelId"].get<uint32_t>();
          if (FindChannel(channel) == nullptr) {
            problems.push_back(absl::StrCat("no channel ", channel));
          } else if (client.subscriptions.count(id) > 0) {
            problems.push_back(absl::StrCat("subscription id ", id, " is in use"));
          } else {
            client.subscriptions[id] = channel;
          }
        }
      } else if (op == "unsubscribe" && m.contains("subscriptionIds") && m["subscriptionIds"].is_array()) {
        for (const auto& id : m["subscriptionIds"]) {
          if (id.is_number_unsigned()) client.subscriptions.erase(id.get<uint32_t>());
        }
      } else if (op == "subscribe" || op == "unsubscribe") {
        problems.push_back(absl::StrCat("malformed ", op));
      } else {
        problems.push_back(absl::StrCat("\"", op, "\" is not supported: this server is read-only"));
      }
    }
    for (const std::string& p : problems) Status(c, 1, p);
  }

  // Which sources some client is subscribed to, and per actor for the face hubs.
  struct Needs {
    std::map<std::string, bool> face;  // actor -> color or depth wanted
    bool audio = false, mocap = false, timecode = false, meters = false, health = false;
  };
  Needs NeedsLocked() const {
    Needs n;
    for (const auto& [id, client] : clients_) {
      for (const auto& [sub, channel] : client.subscriptions) {
        const Channel* ch = FindChannel(channel);
        switch (ch->source) {
          case Source::kColor:
          case Source::kDepth: n.face[ch->actor] = true; break;
          case Source::kAudio: n.audio = true; break;
          case Source::kMocap: n.mocap = true; break;
          case Source::kTimecode: n.timecode = true; break;
          case Source::kMeters: n.meters = true; break;
          case Source::kHealth: n.health = true; break;
        }
      }
    }
    return n;
  }

  template <typename T>
  void Hold(FanOut<T>& hub, bool needed, std::shared_ptr<typename FanOut<T>::Subscription>* sub) {
    if (needed && *sub == nullptr) *sub = hub.Subscribe(options_.queue);
    if (!needed && *sub != nullptr) {
      hub.Unsubscribe(*sub);
      sub->reset();
    }
  }

  uint64_t HouseNs(double position) const {
    const FrameRate& r = studio_->house().rate();
    const double day = static_cast<double>(r.frames_per_day());
    const double p = std::fmod(std::fmod(position, day) + day, day);
    return static_cast<uint64_t>(std::llround(p * 1e9 * r.den() / r.num()));
  }
  uint64_t HouseNsAt(MonoNs t) const {
    const auto pos = studio_->house().FrameAt(t);
    return pos ? HouseNs(*pos) : 0;
  }
  uint32_t ChannelOf(Source s, const std::string& actor = "") const {
    for (const Channel& c : channels_) {
      if (c.source == s && c.actor == actor) return c.id;
    }
    return 0;
  }
  static std::shared_ptr<const std::string> Payload(const google::protobuf::Message& m) {
    return std::make_shared<const std::string>(m.SerializeAsString());
  }
  static std::shared_ptr<const std::string> Payload(const nlohmann::json& j) {
    return std::make_shared<const std::string>(j.dump());
  }
  std::string Label(std::optional<int64_t> frame) const {
    if (!frame) return "";
    const FrameRate& r = studio_->house().rate();
    const int64_t day = r.frames_per_day();
    return Timecode::OfFrameCount(((*frame % day) + day) % day, r).ToString();
  }

  // A channel's message times never go back in send order (Foxglove's clients expect it): the
  // meters of two actors share a channel, and their capture times interleave by a period. A time
  // half a day behind the last is midnight's wrap, not a step back.
  void KeepTimesMonotonic(std::vector<Outgoing>* out) {
    const uint64_t half_day = static_cast<uint64_t>(43'200) * kNsPerSecond;
    for (Outgoing& o : *out) {
      uint64_t& last = last_time_ns_[o.channel];
      if (o.time_ns < last && last - o.time_ns < half_day) o.time_ns = last;
      last = o.time_ns;
    }
  }

  // Everything the held hubs have, encoded once.
  std::vector<Outgoing> Collect(const Needs& needs, MonoNs now) {
    std::vector<Outgoing> out;
    for (const std::string& actor : monitor_->face_actors()) {
      auto it = needs.face.find(actor);
      Hold(*monitor_->face(actor), it != needs.face.end(), &face_subs_[actor]);
      auto& sub = face_subs_[actor];
      if (sub == nullptr) continue;
      while (auto item = sub->Pop(nullptr)) {
        const FaceUpdate& u = **item;
        const uint64_t t = HouseNsAt(u.capture_ns);
        if (u.kind == FaceUpdate::Kind::kColor) {
          foxglove::CompressedImage m;
          FillImageHeader(t, actor + "/color", "jpeg", &m);
          m.set_data(u.image.jpeg);
          if (u.house_frame) m.set_house_frame(*u.house_frame);
          m.set_stream_frame(u.stream_frame);
          out.push_back({ChannelOf(Source::kColor, actor), t, Payload(m)});
        } else if (u.kind == FaceUpdate::Kind::kDepth) {
          foxglove::RawImage m;
          FillDepthHeader(t, actor + "/depth", u.image.width, u.image.height, "16UC1", &m);
          m.set_data(u.image.depth16);
          if (u.house_frame) m.set_house_frame(*u.house_frame);
          m.set_stream_frame(u.stream_frame);
          out.push_back({ChannelOf(Source::kDepth, actor), t, Payload(m)});
        }
      }
    }
    Hold(monitor_->audio(), needs.audio, &audio_sub_);
    if (audio_sub_ != nullptr) {
      while (auto a = audio_sub_->Pop(nullptr)) {
        if (!a->live || !a->house_position) continue;
        const uint32_t channel = ChannelOf(Source::kAudio, a->actor);
        if (channel == 0) continue;
        foxglove::RawAudio m;
        const uint64_t t = HouseNs(*a->house_position);
        SetTimestamp(m.mutable_timestamp(), t);
        std::string* data = m.mutable_data();
        data->reserve(a->pcm.size() * 2);
        for (int16_t s : a->pcm) PutLe(data, static_cast<uint16_t>(s), 2);
        m.set_format("pcm-s16");
        m.set_sample_rate(LiveMonitor::kListenRate);
        m.set_number_of_channels(1);
        m.set_house_frame_position(*a->house_position);
        m.set_mic(a->mic);
        out.push_back({channel, t, Payload(m)});
      }
    }
    if (monitor_->has_mocap()) {
      Hold(monitor_->mocap(), needs.mocap, &mocap_sub_);
      if (mocap_sub_ != nullptr) {
        while (auto u = mocap_sub_->Pop(nullptr)) {
          foxglove::FrameTransforms m;
          const uint64_t t = HouseNsAt(u->capture_ns);
          FillFrameTransforms(u->objects, t, &m);
          out.push_back({ChannelOf(Source::kMocap), t, Payload(m)});
        }
      }
    }
    Hold(monitor_->timecode(), needs.timecode, &timecode_sub_);
    if (timecode_sub_ != nullptr) {
      while (auto u = timecode_sub_->Pop(nullptr)) {
        nlohmann::json j = {{"timecode", Label(u->house_frame)},
                            {"frame", u->house_frame ? *u->house_frame : -1},
                            {"lock", LockStateName(u->lock)},
                            {"drift_ppm", u->drift_ppm},
                            {"source", u->source},
                            {"source_level_dbfs", u->source_level_dbfs ? nlohmann::json(*u->source_level_dbfs) : nlohmann::json()}};
        out.push_back({ChannelOf(Source::kTimecode), HouseNsAt(u->capture_ns), Payload(j)});
      }
    }
    Hold(monitor_->meters(), needs.meters, &meters_sub_);
    if (meters_sub_ != nullptr) {
      while (auto u = meters_sub_->Pop(nullptr)) {
        nlohmann::json mics = nlohmann::json::array();
        for (const MicMeterReading& r : u->mics) {
          mics.push_back({{"mic", r.mic}, {"peak_dbfs", r.peak_dbfs}, {"rms_dbfs", r.rms_dbfs}, {"clips", r.clips}, {"live", r.live}});
        }
        out.push_back({ChannelOf(Source::kMeters), HouseNsAt(u->capture_ns),
                       Payload(nlohmann::json{{"actor", u->actor}, {"timecode", Label(u->house_frame)}, {"mics", mics}})});
      }
    }
    if (needs.health && now >= next_health_ns_) {
      next_health_ns_ = now + kNsPerSecond;
      const StudioSnapshot snap = studio_->Snapshot();
      nlohmann::json devices = nlohmann::json::array();
      for (const DeviceStatus& d : snap.devices) {
        devices.push_back({{"id", d.info.id}, {"state", d.lost ? "lost" : d.degraded ? "degraded" : "ok"}, {"detail", d.detail}});
      }
      nlohmann::json take = nlohmann::json::object();
      if (snap.current_take) {
        take = {{"id", snap.current_take->id}, {"state", TakeStateName(snap.current_take->state)}};
      }
      nlohmann::json foxglove;
      {
        std::lock_guard<std::mutex> lock(mu_);
        foxglove = {{"clients", clients_.size()}, {"closed_slow", closed_slow_}};
      }
      out.push_back({ChannelOf(Source::kHealth), HouseNsAt(now),
                     Payload(nlohmann::json{{"devices", devices},
                                            {"take", take},
                                            {"disk_free_bytes", snap.disk_free_bytes},
                                            {"foxglove", foxglove}})});
    }
    return out;
  }

  void Run() {
    MonoNs next_time_ns = 0;
    std::unique_lock<std::mutex> lock(mu_);
    while (!stopping_) {
      cv_.wait_for(lock, std::chrono::milliseconds(10));
      if (stopping_) break;
      const Needs needs = NeedsLocked();
      lock.unlock();
      const MonoNs now = SystemClock::Get()->Now();
      std::vector<Outgoing> out = Collect(needs, now);
      KeepTimesMonotonic(&out);
      std::string time_frame;
      if (now >= next_time_ns) {
        // The clock every message time is on: house time since midnight.
        next_time_ns = now + 100 * kNsPerMs;
        if (const uint64_t t = HouseNsAt(now); t != 0) {
          time_frame.push_back(0x02);
          PutLe(&time_frame, t, 8);
        }
      }
      lock.lock();
      Deliver(out, time_frame, now);
    }
  }

  void Deliver(const std::vector<Outgoing>& out, const std::string& time_frame, MonoNs now) {
    for (auto& [id, client] : clients_) {
      if (client.closing) continue;
      for (const Outgoing& o : out) {
        for (const auto& [sub, channel] : client.subscriptions) {
          if (channel != o.channel) continue;
          std::string frame;
          frame.reserve(13 + o.payload->size());
          frame.push_back(0x01);
          PutLe(&frame, sub, 4);
          PutLe(&frame, o.time_ns, 8);
          frame.append(*o.payload);
          if (client.queue.size() >= options_.queue) {
            client.queue.pop_front();
            ++client.dropped;
            if (client.overflowing_since == 0) client.overflowing_since = now;
          }
          client.queue.push_back(std::move(frame));
        }
      }
      if (client.overflowing_since != 0 && now - client.overflowing_since > options_.slow_limit_ns) {
        client.closing = true;
        client.queue.clear();
        ++closed_slow_;
        spdlog::warn("foxglove: closing client {}: too slow ({} messages dropped)", id, client.dropped);
        ws_->Close(id, 1008, absl::StrCat("too slow: ", client.dropped, " messages dropped"));
        continue;
      }
      if (!time_frame.empty()) ws_->SendBinary(id, time_frame);
      while (!client.queue.empty() && ws_->Buffered(id) < options_.max_buffered_bytes) {
        ws_->SendBinary(id, client.queue.front());
        client.queue.pop_front();
      }
      if (client.queue.empty()) client.overflowing_since = 0;
    }
  }

  Studio* const studio_;
  LiveMonitor* const monitor_;
  const FoxgloveOptions options_;
  const uint64_t session_ = static_cast<uint64_t>(SystemClock::Get()->Now());
  std::vector<Channel> channels_;
  std::unique_ptr<WebSocketServer> ws_;

  // The bridge thread's own.
  std::map<std::string, std::shared_ptr<FanOut<FaceItem>::Subscription>> face_subs_;
  std::shared_ptr<FanOut<AudioChunk>::Subscription> audio_sub_;
  std::shared_ptr<FanOut<MocapUpdate>::Subscription> mocap_sub_;
  std::shared_ptr<FanOut<TimecodeUpdate>::Subscription> timecode_sub_;
  std::shared_ptr<FanOut<MeterUpdate>::Subscription> meters_sub_;
  MonoNs next_health_ns_ = 0;
  std::map<uint32_t, uint64_t> last_time_ns_;  // per channel, the last message time sent (Run's thread)

  mutable std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
  std::map<WebSocketServer::ClientId, Client> clients_;
  uint64_t closed_slow_ = 0;
  std::thread thread_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<FoxgloveBridge>> FoxgloveBridge::Start(Studio* studio, const std::string& address,
                                                                       FoxgloveOptions options) {
  if (studio->monitor() == nullptr) return absl::FailedPreconditionError("foxglove: the studio has not started");
  const size_t colon = address.rfind(':');
  int port = -1;
  if (colon == std::string::npos || colon == 0 || !absl::SimpleAtoi(address.substr(colon + 1), &port) || port < 0 ||
      port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat("--foxglove: \"", address, "\" is not host:port"));
  }
  std::string host = address.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
  auto bridge = std::make_unique<BridgeImpl>(studio, options);
  if (absl::Status s = bridge->Listen(host, static_cast<uint16_t>(port)); !s.ok()) return s;
  return bridge;
}

}  // namespace duet
