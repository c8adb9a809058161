#pragma once
// A certificate authority made for one test with the openssl command (Debian's openssl): its
// certificate, a server certificate for localhost and 127.0.0.1, and a client certificate, each
// with its key, as PEM files in a folder.

#include <cstdlib>
#include <fstream>
#include <string>

namespace duet::testing {

struct TestCa {
  std::string ca, server_cert, server_key, client_cert, client_key;
  bool ok = false;
};

inline TestCa MakeTestCa(const std::string& dir) {
  TestCa c;
  c.ca = dir + "/ca.pem";
  c.server_cert = dir + "/server.pem";
  c.server_key = dir + "/server.key";
  c.client_cert = dir + "/client.pem";
  c.client_key = dir + "/client.key";
  std::ofstream(dir + "/server.ext") << "subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n"
                                        "extendedKeyUsage=serverAuth\n";
  std::ofstream(dir + "/client.ext") << "basicConstraints=CA:FALSE\nextendedKeyUsage=clientAuth\n";
  const std::string q = " >/dev/null 2>&1";
  const std::string ec = " -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
  const std::string cmd =
      "cd '" + dir + "' && openssl req -x509" + ec + " -keyout ca.key -out ca.pem -days 2 -subj '/CN=Duet test CA'" + q +
      " && openssl req" + ec + " -keyout server.key -out server.csr -subj '/CN=localhost'" + q +
      " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2"
      " -extfile server.ext" + q +
      " && openssl req" + ec + " -keyout client.key -out client.csr -subj '/CN=console'" + q +
      " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem -days 2"
      " -extfile client.ext" + q;
  c.ok = std::system(cmd.c_str()) == 0;
  return c;
}

}  // namespace duet::testing
