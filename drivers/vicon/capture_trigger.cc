// The Vicon capture trigger's XML, parsed with expat, and its UDP endpoint.

#include <expat.h>

#include <algorithm>
#include <array>
#include <deque>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "asio.hpp"
#include "duet/drivers/vicon_trigger.h"
#include "duet/drivers/replay.h"
#include "duet/devicelog/v1/devicelog.pb.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

constexpr size_t kMaxDatagram = 1400;

struct ParseState {
  XML_Parser parser = nullptr;
  int depth = 0;
  std::string root;
  std::map<std::string, std::string> values;  // child element -> its VALUE
  std::string result;
  bool has_result = false;
  std::string error;
};

void Fail(ParseState* s, std::string why) {
  if (s->error.empty()) s->error = std::move(why);
  XML_StopParser(s->parser, XML_FALSE);
}

void OnStart(void* data, const XML_Char* name, const XML_Char** attrs) {
  auto* s = static_cast<ParseState*>(data);
  ++s->depth;
  if (s->depth == 1) {
    s->root = name;
    for (int i = 0; attrs[i] != nullptr; i += 2) {
      if (std::string(attrs[i]) == "RESULT") {
        s->result = attrs[i + 1];
        s->has_result = true;
      }
    }
    return;
  }
  if (s->depth > 2) return Fail(s, absl::StrCat("element ", name, " nested in ", s->root, "'s children"));
  for (int i = 0; attrs[i] != nullptr; i += 2) {
    if (std::string(attrs[i]) == "VALUE") s->values[name] = attrs[i + 1];
  }
}

void OnEnd(void* data, const XML_Char*) { --static_cast<ParseState*>(data)->depth; }

void OnText(void* data, const XML_Char* text, int len) {
  auto* s = static_cast<ParseState*>(data);
  for (int i = 0; i < len; ++i) {
    if (!absl::ascii_isspace(static_cast<unsigned char>(text[i]))) return Fail(s, "text outside VALUE attributes");
  }
}

// No DTDs and no entities: a trigger needs neither, and they are how XML parsers are attacked.
void OnDoctype(void* data, const XML_Char*, const XML_Char*, const XML_Char*, int) {
  Fail(static_cast<ParseState*>(data), "a DOCTYPE is not allowed");
}
void OnEntity(void* data, const XML_Char*, int, const XML_Char*, int, const XML_Char*, const XML_Char*, const XML_Char*,
              const XML_Char*) {
  Fail(static_cast<ParseState*>(data), "an entity declaration is not allowed");
}

std::string Escape(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default:
        // XML 1.0 has no way to carry control characters other than tab, CR and LF.
        if (static_cast<unsigned char>(c) < 0x20 && c != '\t' && c != '\n' && c != '\r') {
          out += ' ';
        } else {
          out += c;
        }
    }
  }
  return out;
}

}  // namespace

const char* ViconTriggerTypeName(ViconTrigger::Type type) {
  switch (type) {
    case ViconTrigger::Type::kStart: return "CaptureStart";
    case ViconTrigger::Type::kStop: return "CaptureStop";
    case ViconTrigger::Type::kComplete: return "CaptureComplete";
  }
  return "?";
}

absl::StatusOr<ViconTrigger> ParseViconTrigger(std::string_view datagram) {
  while (!datagram.empty() && (datagram.back() == '\0' || absl::ascii_isspace(static_cast<unsigned char>(datagram.back())))) {
    datagram.remove_suffix(1);
  }
  if (datagram.empty()) return absl::InvalidArgumentError("Vicon trigger: empty datagram");
  if (datagram.size() > 65507) return absl::InvalidArgumentError("Vicon trigger: datagram too large");
  if (datagram.find('\0') != std::string_view::npos) return absl::InvalidArgumentError("Vicon trigger: a NUL inside the XML");
  ParseState s;
  s.parser = XML_ParserCreate("UTF-8");
  if (s.parser == nullptr) return absl::ResourceExhaustedError("XML_ParserCreate");
  XML_SetUserData(s.parser, &s);
  XML_SetElementHandler(s.parser, OnStart, OnEnd);
  XML_SetCharacterDataHandler(s.parser, OnText);
  XML_SetStartDoctypeDeclHandler(s.parser, OnDoctype);
  XML_SetEntityDeclHandler(s.parser, OnEntity);
  const XML_Status rc = XML_Parse(s.parser, datagram.data(), static_cast<int>(datagram.size()), XML_TRUE);
  const std::string xml_error = rc == XML_STATUS_ERROR ? XML_ErrorString(XML_GetErrorCode(s.parser)) : "";
  const auto line = XML_GetCurrentLineNumber(s.parser);
  XML_ParserFree(s.parser);
  if (!s.error.empty()) return absl::InvalidArgumentError(absl::StrCat("Vicon trigger: ", s.error));
  if (rc != XML_STATUS_OK) return absl::InvalidArgumentError(absl::StrCat("Vicon trigger: XML: ", xml_error, " (line ", line, ")"));
  ViconTrigger t;
  if (s.root == "CaptureStart") {
    t.type = ViconTrigger::Type::kStart;
  } else if (s.root == "CaptureStop") {
    t.type = ViconTrigger::Type::kStop;
  } else if (s.root == "CaptureComplete") {
    t.type = ViconTrigger::Type::kComplete;
  } else {
    return absl::InvalidArgumentError(absl::StrCat("Vicon trigger: unknown root element <", s.root, ">"));
  }
  auto get = [&](const char* k) { return s.values.count(k) ? s.values[k] : std::string(); };
  t.name = get("Name");
  t.notes = get("Notes");
  t.description = get("Description");
  t.database_path = get("DatabasePath");
  t.timecode = get("TimeCode");
  if (!s.values.count("PacketID") || !absl::SimpleAtoi(s.values["PacketID"], &t.packet_id)) {
    return absl::InvalidArgumentError(absl::StrCat("Vicon trigger: ", s.root, " without a numeric PacketID"));
  }
  if (s.values.count("Delay") && (!absl::SimpleAtoi(s.values["Delay"], &t.delay_ms) || t.delay_ms < 0 || t.delay_ms > 60000)) {
    return absl::InvalidArgumentError(absl::StrCat("Vicon trigger: Delay \"", s.values["Delay"], "\" is not 0-60000 ms"));
  }
  if (t.type == ViconTrigger::Type::kStop) {
    if (!s.has_result) return absl::InvalidArgumentError("Vicon trigger: CaptureStop without RESULT");
    t.result = s.result;
  }
  return t;
}

absl::StatusOr<std::string> FormatViconTrigger(const ViconTrigger& t) {
  const char* root = ViconTriggerTypeName(t.type);
  std::string x = R"(<?xml version="1.0" encoding="UTF-8" standalone="no" ?>)";
  absl::StrAppend(&x, "<", root);
  if (t.type == ViconTrigger::Type::kStop) absl::StrAppend(&x, " RESULT=\"", Escape(t.result.empty() ? "SUCCESS" : t.result), "\"");
  x += ">";
  auto child = [&](const char* name, const std::string& value) { absl::StrAppend(&x, "<", name, " VALUE=\"", Escape(value), "\"/>"); };
  child("Name", t.name);
  if (t.type == ViconTrigger::Type::kStart) {
    child("Notes", t.notes);
    child("Description", t.description);
  }
  child("DatabasePath", t.database_path);
  if (!t.timecode.empty()) child("TimeCode", t.timecode);
  child("Delay", absl::StrCat(t.delay_ms));
  child("PacketID", absl::StrCat(t.packet_id));
  absl::StrAppend(&x, "</", root, ">");
  x.push_back('\0');
  if (x.size() > kMaxDatagram) {
    return absl::InvalidArgumentError(absl::StrCat(root, " would be ", x.size(), " bytes; a trigger must fit one packet (", kMaxDatagram, ")"));
  }
  return x;
}

absl::StatusOr<std::pair<std::string, uint16_t>> ParseHostPort(const std::string& s, bool allow_zero) {
  const size_t colon = s.rfind(':');
  int port = -1;
  if (colon == std::string::npos || colon == 0 || !absl::SimpleAtoi(s.substr(colon + 1), &port) || port < (allow_zero ? 0 : 1) ||
      port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat("\"", s, "\" is not host:port"));
  }
  return std::make_pair(s.substr(0, colon), static_cast<uint16_t>(port));
}

namespace {

class EndpointImpl final : public ViconTriggerEndpoint {
 public:
  EndpointImpl(const Clock* clock, Callback cb, SeamLog* log)
      : socket_(io_), clock_(clock), cb_(std::move(cb)), log_(log != nullptr ? log : NullSeamLog()) {
    std::random_device rd;
    next_id_ = static_cast<int64_t>(rd() % 1'000'000) + 1;
  }
  ~EndpointImpl() override {
    feeder_.Stop();
    io_.stop();
    if (thread_.joinable()) thread_.join();
  }

  absl::Status Open(const std::vector<std::string>& send_to, const std::string& listen) {
    asio::error_code ec;
    for (const std::string& peer : send_to) {
      auto hp = ParseHostPort(peer, false);
      if (!hp.ok()) return hp.status();
      asio::ip::udp::resolver resolver(io_);
      auto results = resolver.resolve(asio::ip::udp::v4(), hp->first, std::to_string(hp->second), ec);
      if (ec || results.empty()) return absl::InvalidArgumentError(absl::StrCat("Vicon trigger peer ", peer, ": ", ec.message()));
      peers_.push_back(results.begin()->endpoint());
    }
    asio::ip::udp::endpoint bind_at(asio::ip::udp::v4(), 0);
    if (!listen.empty()) {
      auto hp = ParseHostPort(listen, true);
      if (!hp.ok()) return hp.status();
      const auto addr = asio::ip::make_address(hp->first, ec);
      if (ec) return absl::InvalidArgumentError(absl::StrCat("Vicon trigger listen address ", listen, ": ", ec.message()));
      bind_at = asio::ip::udp::endpoint(addr, hp->second);
    }
    socket_.open(bind_at.protocol(), ec);
    if (!ec) socket_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) socket_.set_option(asio::socket_base::broadcast(true), ec);
    if (!ec) socket_.bind(bind_at, ec);
    if (ec) return absl::UnavailableError(absl::StrCat("Vicon trigger bind ", listen, ": ", ec.message()));
    port_ = socket_.local_endpoint().port();
    listening_ = !listen.empty();
    Receive();
    thread_ = std::thread([this] { io_.run(); });
    return absl::OkStatus();
  }

  // Replay: the logged datagrams, each at its arrival, through the same parsing; nothing is
  // bound and nothing is sent (Send formats and counts, a replay must not trigger a real Vicon).
  void StartReplay(const DeviceReplay* replay) {
    replaying_ = true;
    listening_ = true;
    feeder_.Start(clock_, replay, [this](const ReplayRecord& r) {
      devicelog::v1::Datagram d;
      if (!ParseRecord(r, &d)) return;
      if (log_->enabled()) {
        devicelog::v1::Datagram head = d;
        head.clear_payload();
        RecordSeam(log_, r.arrival_ns, 0, head, std::make_shared<const std::string>(d.payload()));
      }
      OnDatagram(d.payload(), d.source(), r.arrival_ns);
    });
  }
  void StopReplay() { feeder_.Stop(); }

  absl::StatusOr<int64_t> Send(ViconTrigger t, const std::string& except) override {
    std::lock_guard<std::mutex> lock(send_mu_);
    t.packet_id = next_id_++;
    auto bytes = FormatViconTrigger(t);
    if (!bytes.ok()) return bytes.status();
    if (replaying_) {
      std::lock_guard<std::mutex> slock(mu_);
      ++stats_.sent;
      return t.packet_id;
    }
    int ok = 0;
    std::string last_error;
    for (const auto& peer : peers_) {
      if (!except.empty() && Name(peer) == except) continue;
      asio::error_code ec;
      socket_.send_to(asio::buffer(*bytes), peer, 0, ec);
      std::lock_guard<std::mutex> slock(mu_);
      if (ec) {
        ++stats_.send_errors;
        last_error = absl::StrCat(Name(peer), ": ", ec.message());
      } else {
        ++stats_.sent;
        ++ok;
      }
    }
    if (ok == 0 && !last_error.empty()) return absl::UnavailableError(absl::StrCat("Vicon trigger not sent: ", last_error));
    return t.packet_id;
  }

  uint16_t listen_port() const override { return listening_ ? port_ : 0; }
  ViconTriggerStats stats() const override {
    std::lock_guard<std::mutex> lock(mu_);
    return stats_;
  }

 private:
  static std::string Name(const asio::ip::udp::endpoint& e) { return absl::StrCat(e.address().to_string(), ":", e.port()); }

  void Receive() {
    socket_.async_receive_from(asio::buffer(buf_), from_, [this](const asio::error_code& ec, size_t n) {
      if (ec == asio::error::operation_aborted) return;
      if (!ec && listening_) {
        const MonoNs now = clock_->Now();
        if (log_->enabled()) {
          devicelog::v1::Datagram d;
          d.set_source(Name(from_));
          d.set_local(absl::StrCat("udp:", port_));
          RecordSeam(log_, now, 0, d, std::make_shared<const std::string>(buf_.data(), n));
        }
        OnDatagram(std::string_view(buf_.data(), n), Name(from_), now);
      }
      Receive();
    });
  }

  void OnDatagram(std::string_view bytes, const std::string& source, MonoNs now) {
    auto t = ParseViconTrigger(bytes);
    {
      std::lock_guard<std::mutex> lock(mu_);
      ++stats_.received;
      if (!t.ok()) {
        ++stats_.malformed;
        spdlog::warn("Vicon trigger from {}: {}", source, std::string(t.status().message()));
        return;
      }
      // The same packet may arrive over several interfaces: a PacketID is acted on once.
      if (std::find(recent_.begin(), recent_.end(), t->packet_id) != recent_.end()) {
        ++stats_.duplicates;
        return;
      }
      recent_.push_back(t->packet_id);
      if (recent_.size() > 64) recent_.pop_front();
    }
    spdlog::info("Vicon trigger from {}: {} \"{}\" packet {} delay {} ms", source, ViconTriggerTypeName(t->type), t->name,
                 t->packet_id, t->delay_ms);
    cb_(*t, source, now);
  }

  asio::io_context io_;
  asio::ip::udp::socket socket_;
  asio::ip::udp::endpoint from_;
  std::array<char, 65536> buf_{};
  std::vector<asio::ip::udp::endpoint> peers_;
  const Clock* clock_;
  Callback cb_;
  SeamLog* const log_;
  uint16_t port_ = 0;
  bool listening_ = false;
  std::thread thread_;
  std::mutex send_mu_;
  int64_t next_id_ = 1;
  mutable std::mutex mu_;
  ViconTriggerStats stats_;
  std::deque<int64_t> recent_;
  bool replaying_ = false;
  ReplayFeeder feeder_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<ViconTriggerEndpoint>> ViconTriggerEndpoint::Start(const std::vector<std::string>& send_to,
                                                                                 const std::string& listen,
                                                                                 const Clock* clock, Callback callback,
                                                                                 SeamLog* log, const DeviceReplay* replay) {
  auto e = std::make_unique<EndpointImpl>(clock, std::move(callback), log);
  if (replay != nullptr) {
    e->StartReplay(replay);
    return e;
  }
  if (absl::Status s = e->Open(send_to, listen); !s.ok()) return s;
  return e;
}

}  // namespace duet
