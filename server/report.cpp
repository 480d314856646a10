#include "report.h"

#include <algorithm>
#include <cstdio>

#include "core/backend.h"
#include "process.h"

namespace arsim {

StageTimes all_stage_times(const RunResult& r) {
  StageTimes t;
  t.merge(r.source_times);
  if (r.fusion) t.merge(r.fusion->times());
  return t;
}

void print_timing_table(std::ostream& out, const StageTimes& times) {
  int width = 12;
  for (const auto& s : times.stages()) width = std::max(width, int(s.size()));
  char line[256];
  std::snprintf(line, sizeof line, "%-*s %8s %10s %10s %10s %10s\n", width, "stage", "frames", "median ms", "p95 ms",
                "p99 ms", "mean ms");
  out << line;
  for (const auto& s : times.stages()) {
    const StageSummary m = times.summary(s);
    std::snprintf(line, sizeof line, "%-*s %8zu %10.2f %10.2f %10.2f %10.2f\n", width, s.c_str(), m.count, m.median_ms,
                  m.p95_ms, m.p99_ms, m.mean_ms);
    out << line;
  }
}

nlohmann::json stats_json(const RunResult& r, const RunEvaluation& e, const nlohmann::json& config,
                          const StageTimes& pipeline_times) {
  using nlohmann::json;
  json j;
  j["source"] = r.source_description;
  j["backend"] = backend::name();
  j["device"] = backend::device_description();
  j["frames"] = {{"read", r.read},       {"processed", r.processed}, {"tracked", r.tracked},
                 {"lost", r.lost},       {"skipped", r.skipped},     {"resets", r.resets},
                 {"dropped", r.dropped},  {"dropped_by_capture", r.capture_dropped}};
  j["skipped_frames"] = r.skip_reasons;
  j["wall_seconds"] = r.wall_seconds;
  j["fps"] = r.wall_seconds > 0 ? r.read / r.wall_seconds : 0.0;
  j["processed_fps"] = r.wall_seconds > 0 ? r.processed / r.wall_seconds : 0.0;
  auto rows = [](const StageTimes& t) {
    json out = json::object();
    for (const auto& s : t.stages()) {
      const StageSummary m = t.summary(s);
      out[s] = {{"count", m.count},   {"median_ms", m.median_ms}, {"p95_ms", m.p95_ms},
                {"p99_ms", m.p99_ms}, {"mean_ms", m.mean_ms},     {"max_ms", m.max_ms}};
    }
    return out;
  };
  json stages = rows(all_stage_times(r));
  json latency = json::object();
  const json pipeline_rows = rows(pipeline_times);
  for (const auto& [stage, row] : pipeline_rows.items()) {
    // From a frame's capture: "latency.frame" (its stages done), ".state" and ".video" (published).
    if (stage.rfind("latency.", 0) == 0) latency[stage.substr(8)] = row;
    else stages[stage] = row;
  }
  j["stages"] = stages;
  j["latency"] = latency;
  json lost = json::array();
  for (const auto& f : r.lost_frames)
    lost.push_back(
        {{"index", f.index}, {"timestamp", f.timestamp}, {"reason", f.reason}, {"state", fusion::to_string(f.state)}});
  // Each stretch of lost frames and how it ended: the recovery a user sees.
  json episodes = json::array();
  int recovered = 0, longest = 0;
  for (const auto& e : r.lost_episodes) {
    episodes.push_back({{"first_index", e.first_index}, {"frames", e.frames}, {"recovered", e.recovered},
                        {"reset", e.reset}});
    recovered += e.recovered;
    longest = std::max(longest, e.frames);
  }
  j["tracking"] = {{"median_inlier_ratio", r.inlier_ratio.median()},
                   {"median_rmse_m", r.rmse_m.median()},
                   // How close the tracked frames came to the seen-through loss test.
                   {"max_seen_through_ratio", r.max_seen_through_ratio},
                   {"lost_frames", lost},
                   {"lost_episodes", episodes},
                   {"recoveries", recovered},
                   {"longest_lost_frames", longest}};
  if (e.ate)
    j["ate"] = {{"pairs", e.ate->pairs}, {"rmse_m", e.ate->rmse_m}, {"mean_m", e.ate->mean_m},
                {"median_m", e.ate->median_m}, {"max_m", e.ate->max_m}};
  if (e.surface)
    j["surface_error"] = {{"vertices", e.surface->vertices}, {"mean_m", e.surface->mean_m}, {"rms_m", e.surface->rms_m},
                          {"median_m", e.surface->median_m}, {"p95_m", e.surface->p95_m}};
  if (r.fusion) {
    const fusion::VolumeUse use = r.fusion->volume().use();
    j["volume"] = {{"kind", r.fusion->volume().kind()}, {"memory_bytes", r.fusion->volume().memory_bytes()}};
    if (use.block_capacity > 0)
      j["volume"].update({{"blocks", use.blocks},
                          {"block_capacity", use.block_capacity},
                          {"blocks_refused", use.blocks_refused},
                          {"overflow_entries", use.overflow_entries},
                          {"overflow_capacity", use.overflow_capacity}});
    // A tracking-only model (tracking.max_depth_m) is memory too.
    if (&r.fusion->tracking_model() != &r.fusion->volume())
      j["tracking_model"] = {{"max_depth_m", r.fusion->tracking_model().params().max_depth_m},
                             {"memory_bytes", r.fusion->tracking_model().memory_bytes()}};
  }
  // At the run's end, as the stats topic gives it over the run.
  const backend::MemoryUse memory = backend::memory_use();
  j["memory"] = {{"resident_bytes", resident_bytes()},
                 {"device_buffer_bytes", memory.buffer_bytes},
                 {"device_used_bytes", memory.device_used_bytes},
                 {"device_total_bytes", memory.device_total_bytes}};
  j["config"] = config;
  return j;
}

}  // namespace arsim
