#include "daemon/service/server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>

#include <arpa/inet.h>
#include <grpc/support/log.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <cerrno>
#include <cstring>
#include <memory>

#include "absl/strings/str_cat.h"
#include "duet/base/file.h"
#include "duet/base/unique_fd.h"
#include "spdlog/spdlog.h"

namespace duet {
namespace {

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};

absl::StatusOr<std::string> ReadPem(const std::string& key, const std::string& path) {
  auto text = ReadFileToString(path);
  if (!text.ok()) return absl::InvalidArgumentError(absl::StrCat(key, ": cannot read ", path));
  return *text;
}

std::unique_ptr<X509, X509Free> FirstCertificate(const std::string& pem) {
  std::unique_ptr<BIO, BioFree> bio(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())));
  return std::unique_ptr<X509, X509Free>(bio ? PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr) : nullptr);
}

void GrpcLog(gpr_log_func_args* args) {
  std::string line = args->message != nullptr ? args->message : "";
  if (const size_t nl = line.find('\n'); nl != std::string::npos) line.resize(nl);
  if (line.size() > 300) line = line.substr(0, 300) + "...";
  switch (args->severity) {
    case GPR_LOG_SEVERITY_ERROR: spdlog::warn("grpc: {}", line); break;
    case GPR_LOG_SEVERITY_INFO: spdlog::debug("grpc: {}", line); break;
    default: spdlog::trace("grpc: {}", line); break;
  }
}

}  // namespace

void RouteGrpcLogToSpdlog() {
  gpr_set_log_verbosity(GPR_LOG_SEVERITY_DEBUG);  // spdlog's level filters
  gpr_set_log_function(GrpcLog);
}

absl::Status CheckCanListen(const std::string& what, const std::string& address) {
  if (address.rfind("unix:", 0) == 0) return absl::OkStatus();
  std::string host, port;
  if (!address.empty() && address[0] == '[') {
    const size_t close = address.find("]:");
    if (close == std::string::npos) return absl::InvalidArgumentError(absl::StrCat(what, " address '", address, "': want [v6]:port"));
    host = address.substr(1, close - 1);
    port = address.substr(close + 2);
  } else {
    const size_t colon = address.rfind(':');
    if (colon == std::string::npos) return absl::InvalidArgumentError(absl::StrCat(what, " address '", address, "': want host:port"));
    host = address.substr(0, colon);
    port = address.substr(colon + 1);
  }
  if (port.empty() || port.find_first_not_of("0123456789") != std::string::npos || std::stol(port) > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(what, " address '", address, "': the port must be 0-65535"));
  }
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
  addrinfo* found = nullptr;
  if (int rc = ::getaddrinfo(host.empty() ? nullptr : host.c_str(), port.c_str(), &hints, &found); rc != 0) {
    return absl::InvalidArgumentError(absl::StrCat("cannot listen on ", address, " (", what, "): ", gai_strerror(rc)));
  }
  std::unique_ptr<addrinfo, decltype(&::freeaddrinfo)> list(found, &::freeaddrinfo);
  int err = 0;
  for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
    UniqueFd fd(::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol));
    if (!fd.valid()) {
      err = errno;
      continue;
    }
    const int one = 1;
    ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);  // as gRPC binds
    if (::bind(fd.get(), a->ai_addr, a->ai_addrlen) == 0) return absl::OkStatus();
    err = errno;
  }
  return absl::UnavailableError(absl::StrCat("cannot listen on ", address, " (", what, "): ", std::strerror(err)));
}

bool IsLoopbackAddress(const std::string& address) {
  if (address.rfind("unix:", 0) == 0) return true;  // a socket file: the file's permissions decide
  std::string host = address;
  if (!host.empty() && host[0] == '[') {
    const size_t close = host.find(']');
    host = close == std::string::npos ? "" : host.substr(1, close - 1);
  } else if (const size_t colon = host.rfind(':'); colon != std::string::npos) {
    host = host.substr(0, colon);
  }
  if (host == "localhost") return true;
  in_addr v4{};
  if (::inet_pton(AF_INET, host.c_str(), &v4) == 1) return (ntohl(v4.s_addr) >> 24) == 127;
  in6_addr v6{};
  if (::inet_pton(AF_INET6, host.c_str(), &v6) == 1) return IN6_IS_ADDR_LOOPBACK(&v6);
  return false;  // another name, or 0.0.0.0 / [::]: reachable from the network
}

absl::Status CheckListenRule(const std::string& what, const std::string& address, bool tls, bool tokens,
                             bool insecure) {
  if (IsLoopbackAddress(address)) return absl::OkStatus();
  if (!tokens) {
    return absl::FailedPreconditionError(absl::StrCat(
        what, " on ", address, " is reachable from the network: set auth.tokens (duetctl token new) or listen on 127.0.0.1"));
  }
  if (!tls && !insecure) {
    return absl::FailedPreconditionError(absl::StrCat(
        what, " on ", address, " without TLS would send tokens in the clear: set tls.cert and tls.key, or pass --insecure"));
  }
  return absl::OkStatus();
}

absl::Status CheckTlsFiles(const ServerSecurity& sec) {
  if (sec.tls_cert.empty()) return absl::OkStatus();
  auto cert_pem = ReadPem("tls.cert", sec.tls_cert);
  if (!cert_pem.ok()) return cert_pem.status();
  auto key_pem = ReadPem("tls.key", sec.tls_key);
  if (!key_pem.ok()) return key_pem.status();
  auto cert = FirstCertificate(*cert_pem);
  if (cert == nullptr) return absl::InvalidArgumentError(absl::StrCat("tls.cert: ", sec.tls_cert, " holds no PEM certificate"));
  std::unique_ptr<BIO, BioFree> bio(BIO_new_mem_buf(key_pem->data(), static_cast<int>(key_pem->size())));
  std::unique_ptr<EVP_PKEY, KeyFree> key(bio ? PEM_read_bio_PrivateKey(bio.get(), nullptr, nullptr, nullptr) : nullptr);
  if (key == nullptr) return absl::InvalidArgumentError(absl::StrCat("tls.key: ", sec.tls_key, " holds no PEM private key"));
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    return absl::InvalidArgumentError(absl::StrCat("tls.key: ", sec.tls_key, " is not the key of tls.cert ", sec.tls_cert));
  }
  if (!sec.tls_client_ca.empty()) {
    auto ca = ReadPem("tls.client_ca", sec.tls_client_ca);
    if (!ca.ok()) return ca.status();
    if (FirstCertificate(*ca) == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("tls.client_ca: ", sec.tls_client_ca, " holds no PEM certificate"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<StudioServer>> StudioServer::Start(Studio* studio, const std::string& address,
                                                                  PreviewWorker* previews, const ServerSecurity& security) {
  std::shared_ptr<grpc::ServerCredentials> creds = grpc::InsecureServerCredentials();
  if (!security.tls_cert.empty()) {
    if (absl::Status ok = CheckTlsFiles(security); !ok.ok()) return ok;
    grpc::SslServerCredentialsOptions tls(security.tls_client_ca.empty()
                                              ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
                                              : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
    pair.private_key = ReadFileToString(security.tls_key).value_or("");
    pair.cert_chain = ReadFileToString(security.tls_cert).value_or("");
    tls.pem_key_cert_pairs.push_back(std::move(pair));
    if (!security.tls_client_ca.empty()) tls.pem_root_certs = ReadFileToString(security.tls_client_ca).value_or("");
    creds = grpc::SslServerCredentials(tls);
  }
  const std::shared_ptr<const AccessPolicy> access =
      security.access != nullptr ? security.access : std::make_shared<const AccessPolicy>();
  std::unique_ptr<StudioServer> s(new StudioServer());
  s->tls_ = !security.tls_cert.empty();
  s->service_ = std::make_unique<StudioService>(studio, access);
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);  // a second duetd must not share the port
  builder.AddListeningPort(address, creds, &s->port_);
  builder.RegisterService(s->service_.get());
  s->monitor_ = std::make_unique<MonitorService>(studio, access);
  builder.RegisterService(s->monitor_.get());
  if (previews != nullptr) {
    s->generator_ = std::make_unique<GeneratorService>(studio, previews, access);
    builder.RegisterService(s->generator_.get());
  }
  s->server_ = builder.BuildAndStart();
  if (s->server_ == nullptr || s->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on ", address));
  }
  if (auto* health = s->server_->GetHealthCheckService()) {
    health->SetServingStatus(v1::Studio::service_full_name(), true);
    health->SetServingStatus(v1::Monitor::service_full_name(), true);
    if (previews != nullptr) health->SetServingStatus(v1::Generator::service_full_name(), previews->available());
  }
  return s;
}

StudioServer::~StudioServer() { Shutdown(0); }

void StudioServer::Shutdown(int grace_ms) {
  if (server_ == nullptr) return;
  if (auto* health = server_->GetHealthCheckService()) health->Shutdown();
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::milliseconds(grace_ms));
  server_.reset();
}

}  // namespace duet
