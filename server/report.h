#pragma once
// What a run reports: the per-stage timing table and the --stats JSON.
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>

#include "eval/ate.h"
#include "eval/surface_error.h"
#include "fusion_runner.h"

namespace arsim {

// All stages of a run: the source's and the pipeline's, in pipeline order.
StageTimes all_stage_times(const RunResult& r);

void print_timing_table(std::ostream& out, const StageTimes& times);

struct RunEvaluation {
  std::optional<eval::AteResult> ate;
  std::optional<eval::SurfaceError> surface;
};

// pipeline_times: the stages after fusion (solver, stream, video) and the
// latencies from capture ("latency.*"), kept apart in the JSON.
nlohmann::json stats_json(const RunResult& r, const RunEvaluation& e, const nlohmann::json& config,
                          const StageTimes& pipeline_times = {});

}  // namespace arsim
