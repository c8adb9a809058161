#include "duetctl_channel.h"

#include <grpcpp/support/client_interceptor.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <vector>

namespace duet::ctl {
namespace {

bool ReadFile(const std::string& path, std::string* out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  std::ostringstream ss;
  ss << in.rdbuf();
  *out = ss.str();
  return true;
}

// Adds "authorization: Bearer <token>" to each call's initial metadata. gRPC's own call
// credentials are refused on a plain-text channel, where a loopback duetd with tokens still
// wants them.
class BearerInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit BearerInterceptor(const std::string* header) : header_(header) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_INITIAL_METADATA)) {
      methods->GetSendInitialMetadata()->insert({"authorization", *header_});
    }
    methods->Proceed();
  }

 private:
  const std::string* header_;
};

class BearerFactory final : public grpc::experimental::ClientInterceptorFactoryInterface {
 public:
  explicit BearerFactory(std::string token) : header_("Bearer " + std::move(token)) {}
  grpc::experimental::Interceptor* CreateClientInterceptor(grpc::experimental::ClientRpcInfo*) override {
    return new BearerInterceptor(&header_);
  }

 private:
  const std::string header_;  // lives as long as the channel, which owns the factory
};

std::string Trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ' || s.back() == '\t')) s.pop_back();
  size_t i = 0;
  while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
  return s.substr(i);
}

}  // namespace

std::shared_ptr<grpc::Channel> MakeChannel(const ChannelOptions& o, std::string* error) {
  std::shared_ptr<grpc::ChannelCredentials> creds;
  if (o.tls_ca.empty()) {
    if (!o.tls_cert.empty() || !o.tls_key.empty()) {
      *error = "--tls-cert and --tls-key need --tls-ca (the CA of duetd's certificate)";
      return nullptr;
    }
    creds = grpc::InsecureChannelCredentials();
  } else {
    grpc::SslCredentialsOptions ssl;
    if (!ReadFile(o.tls_ca, &ssl.pem_root_certs)) {
      *error = "cannot read --tls-ca " + o.tls_ca;
      return nullptr;
    }
    if (o.tls_cert.empty() != o.tls_key.empty()) {
      *error = "--tls-cert and --tls-key go together";
      return nullptr;
    }
    if (!o.tls_cert.empty() && (!ReadFile(o.tls_cert, &ssl.pem_cert_chain) || !ReadFile(o.tls_key, &ssl.pem_private_key))) {
      *error = "cannot read --tls-cert " + o.tls_cert + " or --tls-key " + o.tls_key;
      return nullptr;
    }
    creds = grpc::SslCredentials(ssl);
  }
  std::string token;
  if (!o.token_file.empty()) {
    if (!ReadFile(o.token_file, &token)) {
      *error = "cannot read --token-file " + o.token_file;
      return nullptr;
    }
    token = Trim(token.substr(0, token.find('\n')));
    if (token.empty()) {
      *error = "--token-file " + o.token_file + " has no token on its first line";
      return nullptr;
    }
  } else if (const char* env = std::getenv("DUET_TOKEN"); env != nullptr) {
    token = Trim(env);
  }
  grpc::ChannelArguments args;
  if (!o.tls_server_name.empty()) args.SetSslTargetNameOverride(o.tls_server_name);
  std::vector<std::unique_ptr<grpc::experimental::ClientInterceptorFactoryInterface>> interceptors;
  if (!token.empty()) interceptors.push_back(std::make_unique<BearerFactory>(token));
  return grpc::experimental::CreateCustomChannelWithInterceptors(o.server, creds, args, std::move(interceptors));
}

}  // namespace duet::ctl
