// The console's HTTP side of duetd (`--http`): every unary RPC of duet.v1, found in the service
// descriptors (so a new RPC cannot be left out), answers through the JSON bridge as it does over
// gRPC; the roles are the API's; the page's files come with headers that forbid inline script and
// framing; hostile requests (a path out of the page folder, a body too large, a stream as POST)
// are refused.

#include <arpa/inet.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/generic/generic_stub.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <condition_variable>
#include <mutex>
#include <set>
#include <string>

#include "absl/strings/str_cat.h"
#include "daemon/service/console.h"
#include "duet/v1/studio.grpc.pb.h"
#include "nlohmann/json.hpp"
#include "tests/support/daemon_fixture.h"

namespace duet {
namespace {

namespace pb = google::protobuf;

struct HttpAnswer {
  int status = 0;
  std::string head, body;
};

// One HTTP/1.1 request on a fresh connection, read to its close.
HttpAnswer Http(int port, const std::string& method, const std::string& path, const std::string& body = "",
                const std::string& extra_headers = "Content-Type: application/json\r\n") {
  HttpAnswer a;
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return a;
  }
  const std::string req = absl::StrCat(method, " ", path, " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n", extra_headers,
                                       "Content-Length: ", body.size(), "\r\n\r\n", body);
  (void)!::write(fd, req.data(), req.size());
  std::string got;
  char buf[65536];
  for (ssize_t n; (n = ::read(fd, buf, sizeof buf)) > 0;) got.append(buf, static_cast<size_t>(n));
  ::close(fd);
  const size_t end = got.find("\r\n\r\n");
  if (got.size() < 12 || end == std::string::npos) return a;
  a.status = std::stoi(got.substr(9, 3));
  a.head = got.substr(0, end);
  a.body = got.substr(end + 4);
  return a;
}

class ConsoleTest : public testing::DaemonFixture {
 protected:
  // A second duetd, like the first but with the console on: same config, its own root.
  std::unique_ptr<testing::Child> StartConsole(const std::vector<std::string>& extra = {}) {
    grpc_port_ = testing::FreePort();
    http_port_ = testing::FreePort();
    std::vector<std::string> argv = {testing::kDuetd, "--listen", absl::StrCat("127.0.0.1:", grpc_port_), "--root",
                                     dir_.File("console-takes"), "--http", absl::StrCat("127.0.0.1:", http_port_)};
    argv.insert(argv.end(), extra.begin(), extra.end());
    auto d = std::make_unique<testing::Child>(argv, dir_.File("console.log"));
    for (int i = 0; i < 150; ++i) {
      if (Http(http_port_, "GET", "/").status == 200) return d;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    ADD_FAILURE() << "duetd's console did not answer: " << ReadFileToString(dir_.File("console.log")).value_or("");
    return d;
  }
  int grpc_port_ = 0, http_port_ = 0;
};

TEST_F(ConsoleTest, EveryUnaryRpcAnswersThroughTheBridgeAsOverGrpc) {
  auto plain = StartDaemon();
  auto console = StartConsole();
  auto channel = grpc::CreateChannel(Addr(), grpc::InsecureChannelCredentials());
  grpc::GenericStub stub(channel);
  // Answers that depend on nothing but the (equal, fresh) studios' state.
  const std::set<std::string> same_body = {"ListTakes", "ListShots", "GetCoverage", "GetSession"};
  int unary = 0;
  for (const char* name : {"duet.v1.Studio", "duet.v1.Monitor", "duet.v1.Generator"}) {
    const pb::ServiceDescriptor* svc = pb::DescriptorPool::generated_pool()->FindServiceByName(name);
    ASSERT_NE(svc, nullptr) << name;
    for (int i = 0; i < svc->method_count(); ++i) {
      const pb::MethodDescriptor* m = svc->method(i);
      const std::string path = absl::StrCat("/api/", svc->full_name(), "/", m->name());
      const HttpAnswer h = Http(http_port_, "POST", path, "{}");
      const auto j = nlohmann::json::parse(h.body, nullptr, false);
      ASSERT_FALSE(j.is_discarded()) << path << ": " << h.body;
      if (m->server_streaming() || m->client_streaming()) {
        EXPECT_EQ(h.status, 400) << path;  // not a POST: the WebSocket's
        continue;
      }
      ++unary;
      // The same empty request over gRPC, to the other studio.
      grpc::ClientContext ctx;
      ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
      grpc::ByteBuffer request, response;
      grpc::Slice empty("");
      request = grpc::ByteBuffer(&empty, 1);
      std::mutex mu;
      std::condition_variable cv;
      bool done = false;
      grpc::Status status;
      stub.UnaryCall(&ctx, absl::StrCat("/", svc->full_name(), "/", m->name()), grpc::StubOptions(), &request, &response,
                     [&](grpc::Status s) {
                       std::lock_guard<std::mutex> lock(mu);
                       status = s;
                       done = true;
                       cv.notify_all();
                     });
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return done; });
      }
      EXPECT_EQ(h.status, HttpStatusOf(status.error_code())) << path << ": bridge " << h.body << " gRPC " << status.error_message();
      if (!status.ok()) {
        EXPECT_EQ(j.value("code", -1), static_cast<int>(status.error_code())) << path;
        continue;
      }
      if (!same_body.count(m->name())) continue;
      std::unique_ptr<pb::Message> out(pb::MessageFactory::generated_factory()->GetPrototype(m->output_type())->New());
      std::vector<grpc::Slice> slices;
      ASSERT_TRUE(response.Dump(&slices).ok());
      std::string bytes;
      for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
      ASSERT_TRUE(out->ParseFromString(bytes)) << path;
      std::string grpc_json;
      pb::util::JsonPrintOptions print;
      print.always_print_primitive_fields = true;
      ASSERT_TRUE(pb::util::MessageToJsonString(*out, &grpc_json, print).ok());
      EXPECT_EQ(j, nlohmann::json::parse(grpc_json)) << path;
    }
  }
  EXPECT_GT(unary, 20);
}

TEST_F(ConsoleTest, RolesAreTheApisAndHostileRequestsAreRefused) {
  const std::string tokens = dir_.File("tokens");
  auto token = [&](const char* role) {
    auto r = testing::RunSplit(absl::StrCat(testing::kDuetctl, " --json token new --role ", role, " --file ", tokens, " --name ", role));
    EXPECT_EQ(r.exit_code, 0) << r.err;
    return nlohmann::json::parse(r.out)["token"].get<std::string>();
  };
  const std::string observer = token("observer"), op = token("operator");
  auto console = StartConsole({"--config", Config(absl::StrCat(R"({"auth": {"tokens": ")", tokens, R"("}})"))});
  const auto bearer = [](const std::string& t) { return absl::StrCat("Content-Type: application/json\r\nAuthorization: Bearer ", t, "\r\n"); };
  // No token, a wrong one: UNAUTHENTICATED. An observer reads but may not arm: PERMISSION_DENIED.
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/GetStatus", "{}").status, 401);
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/GetStatus", "{}", bearer("not-a-token")).status, 401);
  const HttpAnswer status = Http(http_port_, "POST", "/api/duet.v1.Studio/GetStatus", "{}", bearer(observer));
  EXPECT_EQ(status.status, 200);
  EXPECT_EQ(nlohmann::json::parse(status.body)["callerRole"], "observer") << status.body;  // the page greys its commands
  const HttpAnswer forged = Http(http_port_, "POST", "/api/duet.v1.Studio/ArmTake", R"({"slate": "sneaky"})", bearer(observer));
  EXPECT_EQ(forged.status, 403);
  EXPECT_EQ(nlohmann::json::parse(forged.body)["status"], "PERMISSION_DENIED") << forged.body;
  const HttpAnswer armed = Http(http_port_, "POST", "/api/duet.v1.Studio/ArmTake", R"({"slate": "console", "requestId": "r1"})", bearer(op));
  ASSERT_EQ(armed.status, 200) << armed.body;
  EXPECT_EQ(nlohmann::json::parse(armed.body)["state"], "TAKE_STATE_ARMED");
  // A retry with the same request id answers what the first did, and arms nothing more.
  const HttpAnswer again = Http(http_port_, "POST", "/api/duet.v1.Studio/ArmTake", R"({"slate": "console", "requestId": "r1"})", bearer(op));
  EXPECT_EQ(again.status, 200) << again.body;
  EXPECT_EQ(nlohmann::json::parse(again.body)["id"], nlohmann::json::parse(armed.body)["id"]);
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/AbortTake", "{}", bearer(op)).status, 200);

  // The page: no inline script, no framing; nothing outside its folder; the API as JSON only.
  const HttpAnswer page = Http(http_port_, "GET", "/");
  EXPECT_EQ(page.status, 200);
  EXPECT_NE(page.head.find("Content-Security-Policy: default-src 'self'; script-src 'self'"), std::string::npos) << page.head;
  EXPECT_NE(page.head.find("frame-ancestors 'none'"), std::string::npos);
  EXPECT_NE(page.head.find("X-Frame-Options: DENY"), std::string::npos);
  EXPECT_EQ(page.body.find("<script>"), std::string::npos) << "inline script in index.html";
  EXPECT_EQ(Http(http_port_, "GET", "/app.js").status, 200);
  for (const char* bad : {"/../daemon/duetd_main.cc", "/.hidden", "/a/%2e%2e/b", "/x//y"}) {
    EXPECT_EQ(Http(http_port_, "GET", bad).status, 404) << bad;
  }
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/GetStatus", "{}", "Content-Type: text/plain\r\n").status, 400);
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/NoSuchRpc", "{}", bearer(op)).status, 501);
  EXPECT_EQ(Http(http_port_, "GET", "/api/duet.v1.Studio/GetStatus").status, 405);
  EXPECT_EQ(Http(http_port_, "DELETE", "/index.html").status, 405);
  EXPECT_EQ(Http(http_port_, "POST", "/api/grpc.health.v1.Health/Check", "{}", bearer(op)).status, 501);
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/ArmTake", "{not json", bearer(op)).status, 400);
  EXPECT_EQ(Http(http_port_, "POST", "/api/duet.v1.Studio/ListTakes", std::string(2 << 20, ' '), bearer(op)).status, 413);
}

}  // namespace
}  // namespace duet
