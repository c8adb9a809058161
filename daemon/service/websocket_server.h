#pragma once
// A WebSocket server for one subprotocol: websocketpp on standalone Asio, on a thread of its own.
// It only moves frames; what they mean is the caller's (daemon/service/foxglove_bridge.h).
//
// websocketpp 0.8 does not compile as C++20, so its one translation unit is built as C++17 and
// this header holds nothing but the standard library.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace duet {

// A plain HTTP request (not a WebSocket upgrade) and its answer.
struct HttpRequest {
  std::string method;    // "GET", "POST", ...
  std::string resource;  // "/api/duet.v1.Studio/ArmTake?x=1"
  std::map<std::string, std::string> headers;  // the ones asked for in Handlers::http_headers, lowercase names
  std::string body;
  std::string remote;    // the client's address
};
struct HttpReply {
  int status = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

class WebSocketServer {
 public:
  using ClientId = uint64_t;
  // Called on the server's thread; they must not block.
  struct Handlers {
    std::function<void(ClientId)> on_open;
    std::function<void(ClientId)> on_close;
    std::function<void(ClientId, const std::string&)> on_text;
    // Plain HTTP requests (none: 426 for anything but an upgrade). The answer may come later,
    // from any thread, through the responder (once).
    std::function<void(const HttpRequest&, std::function<void(HttpReply)>)> on_http;
    std::vector<std::string> http_headers;  // which request headers on_http sees
    size_t max_http_body = 1 << 20;          // larger bodies are refused (413) before on_http
  };
  // Listens on host:port (0: a free port) and accepts only clients that offer `subprotocol`
  // (others get HTTP 400; "": no WebSocket at all). Null, with `*error` saying why, when it
  // cannot listen.
  static std::unique_ptr<WebSocketServer> Start(const std::string& host, uint16_t port, const std::string& subprotocol,
                                                Handlers handlers, std::string* error);
  // Closes every connection and joins the thread.
  virtual ~WebSocketServer() = default;

  virtual uint16_t port() const = 0;
  // Thread-safe. A frame for a client that has gone is dropped.
  virtual void SendText(ClientId client, const std::string& text) = 0;
  virtual void SendBinary(ClientId client, const std::string& bytes) = 0;
  // Bytes handed to a client's connection and not yet written to its socket; 0 for one gone.
  virtual size_t Buffered(ClientId client) const = 0;
  // Ends a connection with a close code (1008: policy violation) and reason.
  virtual void Close(ClientId client, uint16_t code, const std::string& reason) = 0;
};

}  // namespace duet
