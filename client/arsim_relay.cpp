// arsim-relay: fans one server's stream out to many viewers from another
// machine. The stream goes through ZeroMQ's own proxy (XSUB -> XPUB, which
// also carries the viewers' subscriptions upstream); commands, snapshot
// requests included, go through a ROUTER -> DEALER proxy to the server, so
// every client works against a relay as against the server.
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <iostream>
#include <thread>

#include "common.h"
#include "wire/serve_flags.h"

int main(int argc, char** argv) {
  CLI::App app{"arsim-relay: forwards an arsim-server's stream and commands to many clients"};
  arsim::client::ConnectFlags upstream;
  upstream.add_to(app);
  // Its own sockets: --listen-stream-port and --listen-command-port, as
  // --stream-port and --command-port name the server's.
  arsim::wire::ServeFlags serve;
  serve.add_to(app, "listen-", false);
  int hwm = 4;
  app.add_option("--send-hwm", hwm, "messages queued per viewer before it loses frames (default 4)");
  CLI11_PARSE(app, argc, argv);
  try {
    const auto up = upstream.options();
    zmq::context_t ctx(1);
    arsim::client::stop_on_signals();
    zmq::socket_t xsub(ctx, zmq::socket_type::xsub), xpub(ctx, zmq::socket_type::xpub);
    zmq::socket_t router(ctx, zmq::socket_type::router), dealer(ctx, zmq::socket_type::dealer);
    for (auto* s : {&xsub, &xpub, &router, &dealer}) s->set(zmq::sockopt::linger, 0);
    xpub.set(zmq::sockopt::sndhwm, hwm);
    if (!up.curve_key_file.empty() || !up.server_key_file.empty()) {
      const auto keys = arsim::wire::read_curve_keys(up.curve_key_file);
      const auto server = arsim::wire::read_curve_keys(up.server_key_file).public_key;
      arsim::wire::make_curve_client(xsub, keys, server);
      arsim::wire::make_curve_client(dealer, keys, server);
    }
    xsub.connect(up.stream_endpoint);
    dealer.connect(up.command_endpoint);
    // The endpoints as bound: port 0 binds any free one.
    const auto bind_socket = [](zmq::socket_t& s, const std::string& ep, const char* what) {
      try {
        s.bind(ep);
      } catch (const zmq::error_t& e) {
        throw std::runtime_error(std::string(what) + " " + ep + ": cannot bind: " + e.what());
      }
      return s.get(zmq::sockopt::last_endpoint);
    };
    const std::string s_ep = bind_socket(xpub, arsim::wire::bind_endpoint(serve.bind, serve.stream_port), "stream");
    const std::string c_ep = bind_socket(router, arsim::wire::bind_endpoint(serve.bind, serve.command_port), "command");
    spdlog::info("relaying {} -> {} and commands {} -> {}", up.stream_endpoint, s_ep, c_ep, up.command_endpoint);
    spdlog::info("{}", arsim::wire::listening_line(s_ep, c_ep));
    // Shutting the context down ends both proxies (not from the signal handler itself).
    std::thread watcher([&] {
      while (!arsim::client::g_stop.load()) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      ctx.shutdown();
    });
    std::thread commands([&] {
      try {
        zmq::proxy(router, dealer);
      } catch (const zmq::error_t&) {  // the context was shut down
      }
    });
    try {
      zmq::proxy(xsub, xpub);
    } catch (const zmq::error_t&) {
    }
    commands.join();
    arsim::client::g_stop.store(true);
    watcher.join();
    spdlog::info("relay stopped");
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "arsim-relay: " << e.what() << "\n";
    return 1;
  }
}
