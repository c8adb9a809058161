// Built as C++17 (see the header). No absl, no project headers: the standard library,
// websocketpp and Asio only.
#include "daemon/service/websocket_server.h"

#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include <algorithm>
#include <map>
#include <mutex>
#include <thread>

namespace duet {
namespace {

using WsServer = websocketpp::server<websocketpp::config::asio>;

class WebSocketServerImpl final : public WebSocketServer {
 public:
  WebSocketServerImpl(std::string subprotocol, Handlers handlers)
      : subprotocol_(std::move(subprotocol)), handlers_(std::move(handlers)) {}

  bool Listen(const std::string& host, uint16_t port, std::string* error) {
    server_.clear_access_channels(websocketpp::log::alevel::all);
    server_.clear_error_channels(websocketpp::log::elevel::all);  // a client gone is not news
    server_.init_asio();
    server_.set_reuse_addr(true);
    server_.set_validate_handler([this](websocketpp::connection_hdl h) { return Validate(h); });
    server_.set_max_http_body_size(handlers_.max_http_body);
    server_.set_http_handler([this](websocketpp::connection_hdl h) { Http(h); });
    server_.set_open_handler([this](websocketpp::connection_hdl h) { Opened(h); });
    server_.set_close_handler([this](websocketpp::connection_hdl h) { Closed(h); });
    server_.set_fail_handler([this](websocketpp::connection_hdl h) { Closed(h); });
    server_.set_message_handler([this](websocketpp::connection_hdl h, WsServer::message_ptr m) {
      if (m->get_opcode() != websocketpp::frame::opcode::text) return;
      const ClientId id = IdOf(h);
      if (id != 0 && handlers_.on_text) handlers_.on_text(id, m->get_payload());
    });
    asio::error_code ec;
    const asio::ip::address address = asio::ip::make_address(host, ec);
    if (ec) {
      *error = "not an IP address: \"" + host + "\"";
      return false;
    }
    server_.listen(asio::ip::tcp::endpoint(address, port), ec);
    if (ec) {
      *error = "cannot listen on " + host + ":" + std::to_string(port) + ": " + ec.message();
      return false;
    }
    server_.start_accept(ec);
    if (ec) {
      *error = "cannot accept on " + host + ":" + std::to_string(port) + ": " + ec.message();
      return false;
    }
    const auto local = server_.get_local_endpoint(ec);
    port_ = ec ? port : local.port();
    thread_ = std::thread([this] { server_.run(); });
    return true;
  }

  ~WebSocketServerImpl() override {
    {
      // No deferred HTTP answer is posted to the loop from here on.
      std::lock_guard<std::mutex> lock(life_->mu);
      life_->alive = false;
    }
    asio::error_code ec;
    server_.stop_listening(ec);
    std::map<ClientId, websocketpp::connection_hdl> clients;
    {
      std::lock_guard<std::mutex> lock(mu_);
      clients = clients_;
    }
    for (auto& [id, h] : clients) server_.close(h, websocketpp::close::status::going_away, "duetd stops", ec);
    // Give the closing handshakes a moment, then stop the loop whatever is left.
    std::thread stopper([this] {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
      server_.stop();
    });
    if (thread_.joinable()) thread_.join();
    stopper.join();
  }

  uint16_t port() const override { return port_; }

  void SendText(ClientId client, const std::string& text) override { Send(client, text, websocketpp::frame::opcode::text); }
  void SendBinary(ClientId client, const std::string& bytes) override {
    Send(client, bytes, websocketpp::frame::opcode::binary);
  }
  size_t Buffered(ClientId client) const override {
    auto con = Connection(client);
    return con ? con->get_buffered_amount() : 0;
  }
  void Close(ClientId client, uint16_t code, const std::string& reason) override {
    auto con = Connection(client);
    if (!con) return;
    asio::error_code ec;
    con->close(code, reason, ec);
  }

 private:
  void Http(websocketpp::connection_hdl h) {
    asio::error_code ec;
    auto con = server_.get_con_from_hdl(h, ec);
    if (ec) return;
    if (!handlers_.on_http) {
      con->set_status(websocketpp::http::status_code::upgrade_required);
      con->set_body("WebSocket only\n");
      return;
    }
    HttpRequest req;
    const auto& r = con->get_request();
    req.method = r.get_method();
    req.resource = con->get_resource();
    req.body = r.get_body();
    for (const std::string& name : handlers_.http_headers) {
      const std::string& v = r.get_header(name);
      if (!v.empty()) req.headers[name] = v;
    }
    req.remote = con->get_remote_endpoint();
    if (con->defer_http_response()) return;
    auto* server = &server_;
    handlers_.on_http(req, [server, con, life = life_](HttpReply reply) {
      // Back on the server's thread, whichever thread answered; dropped once the server goes.
      std::lock_guard<std::mutex> lock(life->mu);
      if (!life->alive) return;
      asio::post(server->get_io_service(), [con, reply = std::move(reply)] {
        con->set_status(static_cast<websocketpp::http::status_code::value>(reply.status));
        con->replace_header("Content-Type", reply.content_type);
        for (const auto& [k, v] : reply.headers) con->replace_header(k, v);
        con->set_body(reply.body);
        asio::error_code e;
        con->send_http_response(e);
      });
    });
  }
  bool Validate(websocketpp::connection_hdl h) {
    asio::error_code ec;
    auto con = server_.get_con_from_hdl(h, ec);
    if (ec) return false;
    if (subprotocol_.empty()) {
      con->set_status(websocketpp::http::status_code::bad_request);
      con->set_body("no WebSocket here\n");
      return false;
    }
    const auto& offered = con->get_requested_subprotocols();
    if (std::find(offered.begin(), offered.end(), subprotocol_) == offered.end()) {
      con->set_status(websocketpp::http::status_code::bad_request);
      con->set_body("this server speaks the " + subprotocol_ + " WebSocket subprotocol only\n");
      return false;
    }
    con->select_subprotocol(subprotocol_, ec);
    return !ec;
  }
  void Opened(websocketpp::connection_hdl h) {
    ClientId id = 0;
    {
      std::lock_guard<std::mutex> lock(mu_);
      id = ++next_id_;
      clients_[id] = h;
      ids_[h] = id;
    }
    if (handlers_.on_open) handlers_.on_open(id);
  }
  void Closed(websocketpp::connection_hdl h) {
    ClientId id = 0;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = ids_.find(h);
      if (it == ids_.end()) return;
      id = it->second;
      ids_.erase(it);
      clients_.erase(id);
    }
    if (handlers_.on_close) handlers_.on_close(id);
  }
  ClientId IdOf(websocketpp::connection_hdl h) const {
    std::lock_guard<std::mutex> lock(mu_);
    auto it = ids_.find(h);
    return it == ids_.end() ? 0 : it->second;
  }
  WsServer::connection_ptr Connection(ClientId client) const {
    websocketpp::connection_hdl h;
    {
      std::lock_guard<std::mutex> lock(mu_);
      auto it = clients_.find(client);
      if (it == clients_.end()) return nullptr;
      h = it->second;
    }
    asio::error_code ec;
    auto con = const_cast<WsServer&>(server_).get_con_from_hdl(h, ec);
    return ec ? nullptr : con;
  }
  void Send(ClientId client, const std::string& payload, websocketpp::frame::opcode::value op) {
    auto con = Connection(client);
    if (!con) return;
    // websocketpp's send is thread-safe: it queues under the connection's lock and writes on
    // the server's thread.
    (void)con->send(payload, op);
  }

  struct Life {
    std::mutex mu;
    bool alive = true;
  };
  const std::shared_ptr<Life> life_ = std::make_shared<Life>();
  const std::string subprotocol_;
  const Handlers handlers_;
  WsServer server_;
  uint16_t port_ = 0;
  std::thread thread_;
  mutable std::mutex mu_;
  ClientId next_id_ = 0;
  std::map<ClientId, websocketpp::connection_hdl> clients_;
  std::map<websocketpp::connection_hdl, ClientId, std::owner_less<websocketpp::connection_hdl>> ids_;
};

}  // namespace

std::unique_ptr<WebSocketServer> WebSocketServer::Start(const std::string& host, uint16_t port,
                                                        const std::string& subprotocol, Handlers handlers,
                                                        std::string* error) {
  auto server = std::make_unique<WebSocketServerImpl>(subprotocol, std::move(handlers));
  if (!server->Listen(host, port, error)) return nullptr;
  return server;
}

}  // namespace duet
