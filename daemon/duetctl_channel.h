#pragma once
// duetctl's connection to duetd: plain text or TLS (--tls-ca, and a client certificate where
// duetd asks for one), and the bearer token (--token-file or DUET_TOKEN) sent with every call.

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

namespace duet::ctl {

struct ChannelOptions {
  std::string server;           // host:port
  std::string tls_ca;           // PEM file of the CA that signed duetd's certificate; "": plain text
  std::string tls_cert, tls_key;  // the console's own certificate, for a duetd with tls.client_ca
  std::string tls_server_name;  // the name duetd's certificate carries, when not the host's
  std::string token_file;       // first line: the token; "": DUET_TOKEN, if set
};

// The channel, or nullptr with `*error` saying which file could not be read.
std::shared_ptr<grpc::Channel> MakeChannel(const ChannelOptions& options, std::string* error);

}  // namespace duet::ctl
