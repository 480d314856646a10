#pragma once
// arsim-server's command line: its flags over the --config file's settings,
// into the pipeline's configuration.
#include <optional>

#include "pipeline.h"

namespace arsim {

// Fills config from argv. Returns the exit status where the server should
// not run: 0 after --help or --print-config, 2 for a bad flag or setting
// (the message, naming it, already written to stderr).
std::optional<int> parse_command_line(int argc, char** argv, PipelineConfig& config);

}  // namespace arsim
