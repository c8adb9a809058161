// Access to the gRPC port over real TLS (a CA made in the test): tokens and roles, client
// certificates, plain text refused on a TLS port; take ids and paths that leave the root.

#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "daemon/config.h"
#include "daemon/core/manifest.h"
#include "daemon/service/server.h"
#include "duet/base/file.h"
#include "duet/v1/monitor.grpc.pb.h"
#include "duet/v1/studio.grpc.pb.h"
#include "tests/support/temp_dir.h"
#include "tests/support/test_ca.h"

namespace duet {
namespace {

namespace fs = std::filesystem;

class SecurityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ca_ = testing::MakeTestCa(dir_.path());
    ASSERT_TRUE(ca_.ok) << "openssl could not make the test CA";
    tokens_ = dir_.path() + "/tokens";
    for (auto [role, name, out] : {std::tuple{Role::kObserver, "screen", &observer_}, std::tuple{Role::kOperator, "op", &operator_},
                                  std::tuple{Role::kAdmin, "admin", &admin_}}) {
      auto t = MakeToken(role, name);
      ASSERT_TRUE(t.ok());
      ASSERT_TRUE(AppendTokenLine(tokens_, t->line).ok());
      *out = t->token;
    }
    auto config = ParseStudioConfig(R"({"actors": [
        {"name": "A", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48},
        {"name": "B", "color_width": 512, "color_height": 32, "depth_width": 64, "depth_height": 48}]})");
    ASSERT_TRUE(config.ok()) << config.status();
    config->root = dir_.path() + "/takes";
    auto studio = BuildStudio(*config, SystemClock::Get());
    ASSERT_TRUE(studio.ok()) << studio.status();
    studio_ = std::move(*studio);
    ASSERT_TRUE(studio_->Start().ok());
    ASSERT_TRUE(studio_->WaitForLock(5000).ok());
  }
  void TearDown() override {
    if (server_) server_->Shutdown(0);
    if (studio_) studio_->Shutdown();
  }
  void Serve(bool client_certificates) {
    ServerSecurity sec;
    sec.tls_cert = ca_.server_cert;
    sec.tls_key = ca_.server_key;
    if (client_certificates) sec.tls_client_ca = ca_.ca;
    auto policy = AccessPolicy::FromTokenFile(tokens_);
    ASSERT_TRUE(policy.ok()) << policy.status();
    sec.access = std::move(*policy);
    auto server = StudioServer::Start(studio_.get(), "127.0.0.1:0", nullptr, sec);
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = std::move(*server);
    ASSERT_TRUE(server_->tls());
  }
  std::shared_ptr<grpc::Channel> Tls(bool with_client_cert = false) const {
    grpc::SslCredentialsOptions o;
    o.pem_root_certs = ReadFileToString(ca_.ca).value();
    if (with_client_cert) {
      o.pem_cert_chain = ReadFileToString(ca_.client_cert).value();
      o.pem_private_key = ReadFileToString(ca_.client_key).value();
    }
    return grpc::CreateChannel(absl::StrCat("127.0.0.1:", server_->port()), grpc::SslCredentials(o));
  }
  // A call's context carrying `token` ("" for none).
  static std::unique_ptr<grpc::ClientContext> As(const std::string& token) {
    auto ctx = std::make_unique<grpc::ClientContext>();
    ctx->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    if (!token.empty()) ctx->AddMetadata("authorization", "Bearer " + token);
    return ctx;
  }
  grpc::StatusCode Arm(v1::Studio::Stub* stub, const std::string& token, const std::string& slate, bool overwrite,
                       int take = 0) {
    v1::ArmTakeRequest r;
    r.set_slate(slate);
    r.set_take_number(static_cast<uint32_t>(take));
    r.set_overwrite(overwrite);
    v1::Take out;
    return stub->ArmTake(As(token).get(), r, &out).error_code();
  }

  testing::TempDir dir_;
  testing::TestCa ca_;
  std::string tokens_, observer_, operator_, admin_;
  std::unique_ptr<Studio> studio_;
  std::unique_ptr<StudioServer> server_;
};

TEST_F(SecurityTest, NoTokenOrAWrongTokenIsUnauthenticatedOverTls) {
  Serve(false);
  auto stub = v1::Studio::NewStub(Tls());
  v1::StudioStatus st;
  EXPECT_EQ(stub->GetStatus(As("").get(), {}, &st).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(stub->GetStatus(As("duet_not-a-token").get(), {}, &st).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(stub->GetStatus(As(observer_ + "x").get(), {}, &st).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  grpc::Status ok = stub->GetStatus(As(observer_).get(), {}, &st);
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  // The live monitor asks as well.
  auto monitor = v1::Monitor::NewStub(Tls());
  auto ctx = As("");
  auto reader = monitor->WatchTimecode(ctx.get(), {});
  v1::TimecodeStatus tc;
  EXPECT_FALSE(reader->Read(&tc));
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST_F(SecurityTest, AnObserverWatchesButCannotStartATake) {
  Serve(false);
  auto stub = v1::Studio::NewStub(Tls());
  EXPECT_EQ(Arm(stub.get(), observer_, "scene", false), grpc::StatusCode::PERMISSION_DENIED);
  v1::Take out;
  v1::StartTakeRequest start;
  grpc::Status s = stub->StartTake(As(observer_).get(), start, &out);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_NE(s.error_message().find("needs operator"), std::string::npos) << s.error_message();
  v1::ListTakesResponse takes;
  EXPECT_TRUE(stub->ListTakes(As(observer_).get(), {}, &takes).ok());
  EXPECT_EQ(takes.takes_size(), 0);  // nothing was armed, no folder made
}

TEST_F(SecurityTest, AnOperatorRecordsButOnlyAnAdminOverwritesAndTheTakeSaysWho) {
  Serve(false);
  auto stub = v1::Studio::NewStub(Tls());
  ASSERT_EQ(Arm(stub.get(), operator_, "scene", false, 1), grpc::StatusCode::OK);
  v1::Take started, stopped;
  v1::StartTakeRequest start;
  start.set_lead_ms(300);
  ASSERT_TRUE(stub->StartTake(As(operator_).get(), start, &started).ok());
  v1::StopTakeRequest stop;
  stop.set_after_seconds(1.0);
  ASSERT_TRUE(stub->StopTake(As(operator_).get(), stop, &stopped).ok());
  auto done = studio_->WaitForTake(started.id(), 20000);
  ASSERT_TRUE(done.ok());
  ASSERT_EQ(done->state, TakeState::kComplete) << done->failure;
  const TakeManifest m = ReadManifest(done->path).value();
  ASSERT_EQ(m.history.size(), 3u);
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(m.history[i].who, "op");
    EXPECT_EQ(m.history[i].command, std::vector<std::string>({"arm", "start", "stop"})[i]);
    EXPECT_FALSE(m.history[i].utc.empty());
  }
  // The same take again, over the first: an admin's call.
  EXPECT_EQ(Arm(stub.get(), operator_, "scene", true, 1), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_TRUE(fs::exists(done->path + "/A/main.wav"));  // untouched
  ASSERT_EQ(Arm(stub.get(), admin_, "scene", true, 1), grpc::StatusCode::OK);
  const TakeManifest again = ReadManifest(done->path).value();
  ASSERT_EQ(again.history.size(), 1u);
  EXPECT_EQ(again.history[0].who, "admin");
  EXPECT_NE(again.history[0].detail.find("overwrite"), std::string::npos);
  v1::Take aborted;
  EXPECT_TRUE(stub->AbortTake(As(operator_).get(), {}, &aborted).ok());
}

TEST_F(SecurityTest, PlainTextIsRefusedOnATlsPortAndClientCertificatesAreChecked) {
  Serve(true);
  v1::StudioStatus st;
  auto plain = v1::Studio::NewStub(grpc::CreateChannel(absl::StrCat("127.0.0.1:", server_->port()),
                                                       grpc::InsecureChannelCredentials()));
  EXPECT_EQ(plain->GetStatus(As(observer_).get(), {}, &st).error_code(), grpc::StatusCode::UNAVAILABLE);
  // TLS without a client certificate, when the config names a client CA: no handshake.
  auto anonymous = v1::Studio::NewStub(Tls(false));
  EXPECT_EQ(anonymous->GetStatus(As(observer_).get(), {}, &st).error_code(), grpc::StatusCode::UNAVAILABLE);
  auto with_cert = v1::Studio::NewStub(Tls(true));
  grpc::Status s = with_cert->GetStatus(As(observer_).get(), {}, &st);
  EXPECT_TRUE(s.ok()) << s.error_message();
  // A certificate is not a token.
  EXPECT_EQ(with_cert->GetStatus(As("").get(), {}, &st).error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

TEST_F(SecurityTest, TlsFilesThatDoNotMatchAreRefusedByName) {
  ServerSecurity sec;
  sec.tls_cert = ca_.server_cert;
  sec.tls_key = ca_.client_key;  // another certificate's key
  EXPECT_NE(CheckTlsFiles(sec).message().find("tls.key"), std::string::npos);
  sec.tls_key = dir_.path() + "/none.key";
  EXPECT_NE(CheckTlsFiles(sec).message().find("tls.key"), std::string::npos);
  sec.tls_key = ca_.server_key;
  sec.tls_client_ca = ca_.server_key;  // not a certificate
  EXPECT_NE(CheckTlsFiles(sec).message().find("tls.client_ca"), std::string::npos);
  sec.tls_client_ca = ca_.ca;
  EXPECT_TRUE(CheckTlsFiles(sec).ok());
}

// Take ids and folders from the API resolve inside the root; a manifest's file names are checked
// before anything is opened. A FIFO outside the root and /dev/zero as bait: opening either for
// reading would hang the test.
TEST_F(SecurityTest, PathsOutsideTheRootAreRefusedAndNothingThereIsOpened) {
  Serve(false);
  auto stub = v1::Studio::NewStub(Tls());
  const std::string root = dir_.path() + "/takes";
  const std::string outside = dir_.path() + "/outside/2026-01-01/x_001";
  fs::create_directories(outside);
  ASSERT_EQ(::mkfifo((dir_.path() + "/outside/bait").c_str(), 0600), 0);
  TakeManifest m;
  m.id = "2026-01-01/x_001";
  m.state = "complete";
  m.start_timecode = "00:00:00:00";
  m.start_frame = 0;
  m.stop_frame = 30;
  StreamRecord s;
  s.name = "A/mic/main";
  s.kind = "audio";
  s.file = "../../../outside/bait";
  m.streams.push_back(s);
  ExportRecord e;
  e.kind = "audio";
  e.file = "/dev/zero";
  m.exports.push_back(e);
  PhoneRecord p;
  p.actor = "A";
  PhoneFileRecord pf;
  pf.file = "../../../../etc/passwd";
  p.files.push_back(pf);
  m.phones.push_back(p);
  ASSERT_TRUE(WriteManifest(outside, m).ok());
  const std::string inside = root + "/2026-01-02/evil_001";
  fs::create_directories(inside);
  m.id = "2026-01-02/evil_001";
  ASSERT_TRUE(WriteManifest(inside, m).ok());
  fs::create_directories(root + "/2026-01-01");
  fs::create_directory_symlink(outside, root + "/2026-01-01/link_001");

  v1::TakeDetail detail;
  v1::VerifyTakeResponse verified;
  for (const std::string& id : {outside, std::string("2026-01-02/../../outside/2026-01-01/x_001"), root + "/../outside/2026-01-01/x_001",
                                std::string("2026-01-01/link_001"), root + "/2026-01-01/link_001"}) {
    v1::GetTakeRequest g;
    g.set_id(id);
    EXPECT_EQ(stub->GetTake(As(observer_).get(), g, &detail).error_code(), grpc::StatusCode::INVALID_ARGUMENT) << id;
    v1::VerifyTakeRequest v;
    v.set_id(id);
    EXPECT_EQ(stub->VerifyTake(As(observer_).get(), v, &verified).error_code(), grpc::StatusCode::INVALID_ARGUMENT) << id;
  }
  // Inside the root, by id and by absolute path; its files named outside are problems, unopened.
  for (const std::string& id : {std::string("2026-01-02/evil_001"), inside}) {
    v1::VerifyTakeRequest v;
    v.set_id(id);
    grpc::Status st = stub->VerifyTake(As(observer_).get(), v, &verified);
    ASSERT_TRUE(st.ok()) << st.error_message();
    EXPECT_FALSE(verified.ok());
    int outside_named = 0;
    for (const std::string& problem : verified.problems()) outside_named += problem.find("not a path inside the bundle") != std::string::npos;
    EXPECT_EQ(outside_named, 3) << verified.DebugString();
  }
}

TEST(ListenRuleTest, PlainTextAndNoTokensOnlyOnLoopback) {
  for (const char* a : {"127.0.0.1:50051", "127.1.2.3:1", "localhost:50051", "[::1]:50051", "unix:/run/duet.sock"}) {
    EXPECT_TRUE(IsLoopbackAddress(a)) << a;
    EXPECT_TRUE(CheckListenRule("gRPC", a, false, false, false).ok()) << a;
  }
  for (const char* a : {"0.0.0.0:50051", "[::]:50051", "192.168.1.20:50051", "studio.local:50051", "10.0.0.1:0"}) {
    EXPECT_FALSE(IsLoopbackAddress(a)) << a;
    EXPECT_EQ(CheckListenRule("gRPC", a, false, true, false).code(), absl::StatusCode::kFailedPrecondition) << a;
    EXPECT_EQ(CheckListenRule("gRPC", a, true, false, false).code(), absl::StatusCode::kFailedPrecondition) << a;
    EXPECT_EQ(CheckListenRule("gRPC", a, false, false, true).code(), absl::StatusCode::kFailedPrecondition) << a;
    EXPECT_TRUE(CheckListenRule("gRPC", a, true, true, false).ok()) << a;
    EXPECT_TRUE(CheckListenRule("gRPC", a, false, true, true).ok()) << a;  // --insecure, said at start
  }
}

}  // namespace
}  // namespace duet
