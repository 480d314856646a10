#include "wire/curve.h"

#include <spdlog/spdlog.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace arsim::wire {
namespace {

bool is_z85_key(const std::string& k) {
  if (k.size() != 40) return false;
  uint8_t raw[32];
  return zmq_z85_decode(raw, k.c_str()) != nullptr;
}

}  // namespace

CurveKeys generate_curve_keys() {
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0)
    throw std::runtime_error(std::string("CURVE key generation failed: ") + zmq_strerror(zmq_errno()) +
                             " (libzmq built without libsodium?)");
  return {pub, sec};
}

void write_curve_keys(const std::string& dir, const std::string& name, const CurveKeys& keys) {
  namespace fs = std::filesystem;
  if (name.empty() || name.find('/') != std::string::npos) throw std::runtime_error("key name '" + name + "': not a file name");
  fs::create_directories(dir);
  const std::string key_path = dir + "/" + name + ".key", pub_path = dir + "/" + name + ".pub";
  for (const auto& p : {key_path, pub_path})
    if (fs::exists(p)) throw std::runtime_error(p + ": exists already (not overwritten)");
  {
    std::ofstream f(key_path);
    if (!f) throw std::runtime_error(key_path + ": cannot write");
    ::chmod(key_path.c_str(), 0600);
    f << "# arsim CURVE key pair '" << name << "' (ZeroMQ Z85). Keep this file private.\n"
      << "public = " << keys.public_key << "\nsecret = " << keys.secret_key << "\n";
    if (!f) throw std::runtime_error(key_path + ": write failed");
  }
  std::ofstream f(pub_path);
  if (!f) throw std::runtime_error(pub_path + ": cannot write");
  f << "# arsim CURVE public key '" << name << "' (ZeroMQ Z85)\npublic = " << keys.public_key << "\n";
  if (!f) throw std::runtime_error(pub_path + ": write failed");
}

CurveKeys read_curve_keys(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open the key file");
  CurveKeys k;
  std::string line;
  int n = 0;
  while (std::getline(f, line)) {
    ++n;
    if (line.empty() || line[0] == '#') continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) throw std::runtime_error(path + ":" + std::to_string(n) + ": expected 'public = KEY' or 'secret = KEY'");
    auto trim = [](std::string s) {
      const auto b = s.find_first_not_of(" \t\r"), e = s.find_last_not_of(" \t\r");
      return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
    };
    const std::string key = trim(line.substr(0, eq)), value = trim(line.substr(eq + 1));
    if (key != "public" && key != "secret") throw std::runtime_error(path + ":" + std::to_string(n) + ": unknown entry '" + key + "'");
    if (!is_z85_key(value))
      throw std::runtime_error(path + ":" + std::to_string(n) + ": the " + key + " key is not 40 Z85 characters");
    (key == "public" ? k.public_key : k.secret_key) = value;
  }
  if (k.public_key.empty()) throw std::runtime_error(path + ": no public key");
  return k;
}

std::set<std::string> read_allowlist(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw std::runtime_error(dir + ": the allowlist is not a folder");
  std::set<std::string> keys;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".pub") keys.insert(read_curve_keys(e.path().string()).public_key);
  if (ec) throw std::runtime_error(dir + ": " + ec.message());
  return keys;
}

ZapHandler::ZapHandler(zmq::context_t& context, std::string allow_dir)
    : socket_(context, zmq::socket_type::rep), allow_dir_(std::move(allow_dir)) {
  read_allowlist(allow_dir_);  // a bad folder is refused at start, not at the first client
  socket_.set(zmq::sockopt::linger, 0);
  socket_.bind("inproc://zeromq.zap.01");
  thread_ = std::thread([this] { serve(); });
}

ZapHandler::~ZapHandler() {
  stop_.store(true);
  thread_.join();
}

void ZapHandler::serve() {
  zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
  while (!stop_.load()) {
    if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) == 0) continue;
    // RFC 27: version, request id, domain, address, identity, mechanism, credentials...
    std::vector<zmq::message_t> req;
    if (!zmq::recv_multipart(socket_, std::back_inserter(req))) continue;
    auto frame = [&](std::size_t i) { return i < req.size() ? req[i].to_string() : std::string(); };
    std::string status = "400", text = "unknown client key";
    if (req.size() >= 7 && frame(5) == "CURVE" && req[6].size() == 32) {
      char z85[41];
      zmq_z85_encode(z85, static_cast<const uint8_t*>(req[6].data()), 32);
      try {
        if (read_allowlist(allow_dir_).count(z85)) status = "200", text = "OK";
      } catch (const std::exception& e) {
        text = e.what();
        spdlog::error("ZAP: {}", e.what());
      }
      if (status == "200") ++admitted_;
      else {
        ++refused_;
        spdlog::warn("refused a client from {} with an unlisted CURVE key {}", frame(3), z85);
      }
    } else {
      ++refused_;
      text = "CURVE required";
    }
    std::array<zmq::const_buffer, 6> reply{zmq::str_buffer("1.0"), zmq::buffer(frame(1)), zmq::buffer(status),
                                           zmq::buffer(text),      zmq::str_buffer(""),   zmq::str_buffer("")};
    zmq::send_multipart(socket_, reply);
  }
}

void make_curve_server(zmq::socket_t& s, const CurveKeys& server) {
  if (server.secret_key.empty()) throw std::runtime_error("the server's CURVE key file has no secret key");
  s.set(zmq::sockopt::curve_server, 1);
  s.set(zmq::sockopt::curve_secretkey, server.secret_key);
  s.set(zmq::sockopt::zap_domain, "arsim");
}

void make_curve_client(zmq::socket_t& s, const CurveKeys& client, const std::string& server_public_key) {
  if (client.secret_key.empty()) throw std::runtime_error("the client's CURVE key file has no secret key");
  s.set(zmq::sockopt::curve_serverkey, server_public_key);
  s.set(zmq::sockopt::curve_publickey, client.public_key);
  s.set(zmq::sockopt::curve_secretkey, client.secret_key);
}

}  // namespace arsim::wire
