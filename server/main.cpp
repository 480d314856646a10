// arsim-server: the command line into the pipeline's configuration, and the
// pipeline run (server/pipeline.h).
#include <atomic>
#include <csignal>
#include <iostream>

#include "command_line.h"
#include "pipeline.h"
#include "process.h"

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop.store(true); }
}  // namespace

int main(int argc, char** argv) {
  arsim::bound_heap_growth();  // a server runs for hours
  arsim::PipelineConfig config;
  if (const auto status = arsim::parse_command_line(argc, argv, config)) return *status;
  try {
    arsim::Pipeline pipeline(std::move(config));
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);
    return pipeline.run(g_stop);
  } catch (const arsim::StartError& e) {
    std::cerr << "arsim-server: " << e.what() << "\n";
    return e.exit_status;
  }
}
