#pragma once
// What the command-line tests share: programs run in the background (and the
// ports they say they bound), and the small synthetic room with a scene of
// fluid and a box that they run on.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <optional>
#include <regex>
#include <string>
#include <thread>

#include "test_util.h"
#include "wait_until.h"
#include "wire/stream_client.h"

extern char** environ;

namespace arsim::test {

using namespace std::chrono_literals;

// A program running in the background, its output in a file; killed (SIGKILL) if still running at the end.
class Background {
 public:
  Background(const std::string& command, const std::string& log) : log_(log) {
    const std::string sh = "exec " + command + " >" + log + " 2>&1";
    const char* argv[] = {"/bin/sh", "-c", sh.c_str(), nullptr};
    if (posix_spawn(&pid_, "/bin/sh", nullptr, nullptr, const_cast<char**>(argv), environ) != 0) pid_ = -1;
  }
  ~Background() {
    if (pid_ > 0 && !exited_) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  // Exit status after `sig` (or after it ends by itself when sig is 0), -1 if killed by a signal.
  int stop(int sig, std::chrono::seconds limit = 60s) {
    if (sig && !exited()) ::kill(pid_, sig);
    if (!wait_until([&] { return exited(); }, limit, 20ms)) return -2;
    return WIFEXITED(status_) ? WEXITSTATUS(status_) : -1;
  }
  // Whether it has ended (it is reaped here: stop() then gives its status).
  bool exited() {
    if (!exited_ && pid_ > 0 && ::waitpid(pid_, &status_, WNOHANG) == pid_) exited_ = true;
    return exited_ || pid_ <= 0;
  }
  std::string output() const { return test::read_text(log_); }
  pid_t pid() const { return pid_; }  // the program's own (the shell execs it)

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  int status_ = 0;
  std::string log_;
};

// Where a server listens, as it says once bound (wire::listening_line):
// "stream: tcp://HOST:PORT (commands on PORT)".
struct Listening {
  std::string host;
  int stream_port = 0, command_port = 0;

  // The clients' flags for it.
  std::string connect() const {
    return "--connect " + host + ":" + std::to_string(stream_port) + " --command-port " + std::to_string(command_port);
  }
  wire::ClientOptions options() const {
    wire::ClientOptions o;
    o.stream_endpoint = "tcp://" + host + ":" + std::to_string(stream_port);
    o.command_endpoint = "tcp://" + host + ":" + std::to_string(command_port);
    return o;
  }
};

inline std::optional<Listening> parse_listening(const std::string& output) {
  static const std::regex line(R"(stream: tcp://(\S+):(\d+) \(commands on (\d+)\))");
  std::smatch m;
  if (!std::regex_search(output, m, line)) return std::nullopt;
  return Listening{m[1], std::stoi(m[2]), std::stoi(m[3])};
}

// Waits for a program started with port 0 to print the ports it bound; none
// if it ends without printing them or the time runs out.
inline std::optional<Listening> wait_for_listening(Background& program, std::chrono::seconds limit) {
  std::optional<Listening> found;
  wait_until([&] { return (found = parse_listening(program.output())) || program.exited(); }, limit, 20ms);
  if (!found) found = parse_listening(program.output());  // printed just before it ended
  return found;
}

// Waits for a server to answer a snapshot request (its network thread serves it at once).
inline bool answers_snapshots(zmq::context_t& ctx, const wire::ClientOptions& at, std::chrono::seconds limit) {
  wire::CommandClient c(ctx, at);
  v1::Command snap;
  snap.mutable_snapshot();
  return wait_until(
      [&] {
        try {
          return c.request(snap, 500).ok();
        } catch (const std::runtime_error&) {
          return false;
        }
      },
      limit, 0ms);
}

// The ports a server started with port 0 bound (ADD_FAILURE with its output
// if it printed none in time), and a snapshot answered there.
inline std::optional<Listening> wait_for_server(zmq::context_t& ctx, Background& program, std::chrono::seconds limit) {
  const auto l = wait_for_listening(program, limit);
  if (!l) {
    ADD_FAILURE() << "no bound ports printed:\n" << program.output();
    return std::nullopt;
  }
  if (!answers_snapshots(ctx, l->options(), limit)) {
    ADD_FAILURE() << "no snapshot from " << l->connect() << ":\n" << program.output();
    return std::nullopt;
  }
  return l;
}

inline const char* kSmallRoom = "--source synthetic:room --volume-dims 128 --voxel-size 0.03 --volume-center 0,0,1.6 --quiet";

// A block of fluid and a box in the first camera's frame (y down), inside the
// room; weightless, they stay where they are (for pictures of them).
inline std::string write_scene(const test::TempDir& tmp, bool weightless = false) {
  test::write_text(tmp.file("scene.json"), std::string(R"({
    "solver": {"gravity": [0, )") + (weightless ? "0" : "9.81") + R"(, 0], "capacity": 20000, "radius": 0.02},
    "objects": [
      {"type": "fluid_block", "min": [-0.1, -0.2, 1.2], "max": [0.1, 0.0, 1.4]},
      {"type": "rigid", "shape": "box", "half_extents": [0.05, 0.05, 0.05], "position": [0.2, -0.3, 1.3]}
    ]})");
  return tmp.file("scene.json");
}

}  // namespace arsim::test
