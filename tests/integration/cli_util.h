#pragma once
// What the command-line tests share: programs run in the background, and the
// small synthetic room with a scene of fluid and a box that they run on.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <string>
#include <thread>

#include "test_util.h"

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
    if (sig) ::kill(pid_, sig);
    const auto end = std::chrono::steady_clock::now() + limit;
    int status = 0;
    while (std::chrono::steady_clock::now() < end) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      std::this_thread::sleep_for(20ms);
    }
    return -2;
  }
  std::string output() const { return test::read_text(log_); }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  std::string log_;
};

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
