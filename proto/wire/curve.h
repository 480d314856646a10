#pragma once
// CURVE security for the stream (ZeroMQ's RFC 26 with libsodium): key files
// and a ZAP handler (RFC 27) that admits only the clients whose public keys
// are listed. Without ZAP, CURVE encrypts but lets any client in.
//
// Key files are text: "public = <40 Z85 characters>" and, in NAME.key only,
// "secret = <...>". NAME.pub holds the public half to hand out; an allowlist
// is a folder of the admitted clients' .pub files.
#include <atomic>
#include <cstdint>
#include <set>
#include <string>
#include <thread>

#include <zmq.hpp>
#include <zmq_addon.hpp>

namespace arsim::wire {

struct CurveKeys {
  std::string public_key;  // Z85, 40 characters
  std::string secret_key;  // Z85; empty when read from a .pub file
};

CurveKeys generate_curve_keys();
// Writes DIR/NAME.key (owner-only) and DIR/NAME.pub; refuses to overwrite.
void write_curve_keys(const std::string& dir, const std::string& name, const CurveKeys& keys);
// Reads a .key or .pub file; throws std::runtime_error naming the file and the problem.
CurveKeys read_curve_keys(const std::string& path);
// The public keys of every *.pub file in dir.
std::set<std::string> read_allowlist(const std::string& dir);

// Answers ZAP requests for every CURVE socket of `context`: a client whose
// public key has a .pub file in allow_dir (re-read on each connection, so a
// key added or removed takes effect without a restart) is admitted.
class ZapHandler {
 public:
  ZapHandler(zmq::context_t& context, std::string allow_dir);
  ~ZapHandler();
  ZapHandler(const ZapHandler&) = delete;
  ZapHandler& operator=(const ZapHandler&) = delete;
  uint64_t admitted() const { return admitted_.load(); }
  uint64_t refused() const { return refused_.load(); }

 private:
  void serve();
  zmq::socket_t socket_;
  std::string allow_dir_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> admitted_{0}, refused_{0};
  std::thread thread_;
};

// Socket options for each side (CURVE must be set before bind/connect).
void make_curve_server(zmq::socket_t& s, const CurveKeys& server);
void make_curve_client(zmq::socket_t& s, const CurveKeys& client, const std::string& server_public_key);

}  // namespace arsim::wire
