#pragma once
// What arsim-server puts on the stream: the header, a state frame per
// processed frame (camera pose, particles, rigid transforms, cloth meshes),
// the fused mesh in chunks when they change, the registry when it changes and
// stats once a second; and the commands it serves between frames. With a
// recording file, every published message is also written to it.
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "arsim.pb.h"
#include "commands.h"
#include "core/stage_timer.h"
#include "fusion/kinfu.h"
#include "mesh_updates.h"
#include "sim_runner.h"
#include "source/source.h"
#include "wire/recording.h"
#include "wire/stream_server.h"

namespace arsim {

struct StreamSettings {
  std::string bind_address = "127.0.0.1";
  int stream_port = 7700, command_port = 7701;  // 0: an ephemeral port (tests)
  v1::ParticleEncoding encoding = v1::PARTICLE_ENCODING_FIXED16;
  double mesh_interval_s = 2.0;  // wall seconds between mesh extractions; 0 = no mesh
  float mesh_chunk_m = 0.5f;
  double stats_interval_s = 1.0;
  std::string curve_key_file, allow_dir;  // CURVE with an allowlist: both or neither
  std::string record_file;                // "" = no recording
  bool serve = true;                      // false: record only, no sockets
};

class StreamSession {
 public:
  StreamSession(StreamSettings settings, const std::string& source_uri, SimRunner* sim);
  ~StreamSession();

  // Before the frame's physics: carries out the commands that came in
  // (spawns in camera coordinates are placed by the fusion's current pose).
  void serve_commands(const fusion::KinectFusion& fusion);
  // After it: publishes what the frame changed.
  void publish_frame(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion,
                     const fusion::FrameReport& report, const StageTimes& times);
  // One encoded picture on the video topic (H.264, Annex B); capture_ns is
  // when its camera frame was captured (RgbdFrame::received_unix_ns). The
  // one call that may come from another thread (the video's encoder).
  void publish_video(const std::vector<uint8_t>& annexb, bool keyframe, double source_time, uint64_t capture_ns,
                     int width, int height);
  // What a client's request_keyframe does (the video's encoder starts a GOP).
  void set_keyframe_handler(std::function<void()> handler);
  // More stage timings for the stats (the video's render and encode stages);
  // they must outlive the session.
  void add_stage_times(const StageTimes* times) { extra_times_.push_back(times); }
  // Where the stats find the source's dropped frames.
  void set_source(const source::RgbdSource* src) { source_ = src; }
  // Final stats, then the recording is closed.
  void finish(const StageTimes& times);

  const wire::StreamServer* server() const { return server_.get(); }
  wire::StreamCounters counters() const;
  // Time the pipeline spends on the stream: "stream.frame" each frame (the
  // state, and the mesh extraction and stats when due), "stream.mesh" the
  // extractions, "stream.mesh_update" the updater's work on each mesh (off
  // the frame's thread); and the latencies from a frame's capture to its
  // state published ("latency.state") and to its video packet published
  // ("latency.video").
  StageTimes times() const;
  uint64_t commands_served() const { return served_; }
  uint64_t commands_refused() const { return refused_; }

 private:
  void publish(wire::Topic topic, std::string payload);
  void publish_header(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion);
  void publish_registry_if_changed();
  // Publishes what the updater finished, and when due extracts the next mesh for it.
  void update_mesh(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion);
  void publish_mesh(v1::MeshUpdate update);
  void publish_stats(double source_time, const StageTimes& times);
  // Calls visit with each of this session's timing tables: its own, the mesh
  // updater's and the video's (under the video's lock).
  template <class Visit>
  void visit_times(Visit&& visit) const;

  StreamSettings settings_;
  std::string source_uri_;
  SimRunner* sim_;
  const source::RgbdSource* source_ = nullptr;
  std::unique_ptr<wire::StreamServer> server_;
  std::unique_ptr<wire::StreamRecorder> recorder_;
  std::unique_ptr<CommandExecutor> commands_;
  uint64_t session_id_;
  std::function<void()> keyframe_handler_;
  std::vector<const StageTimes*> extra_times_;
  std::mutex publish_mutex_;
  mutable std::mutex video_mutex_;  // the video's sequence and latencies
  uint64_t video_seq_ = 0;
  StageTimes video_times_;
  uint64_t frame_seq_ = 0, mesh_seq_ = 0, registry_seq_ = 0, stats_seq_ = 0;
  std::string last_registry_;
  fusion::VolumeUse volume_use_;  // as the last frame left it, for the stats
  std::unique_ptr<MeshUpdater> mesh_updater_;  // null: no mesh on the stream
  std::chrono::steady_clock::time_point last_mesh_, last_stats_;
  bool header_sent_ = false;
  uint64_t served_ = 0, refused_ = 0;
  uint64_t frames_read_ = 0, tracked_ = 0, lost_ = 0;
  double last_source_time_ = 0;
  // Kept between frames: a million particles' worth is not reallocated each time.
  std::vector<Vec3> positions_;  // FLOAT32: the positions and phases as they are
  std::vector<uint32_t> phases_;
  std::vector<uint16_t> steps_;  // FIXED16: the positions quantised on the device
  StageTimes times_;
};

}  // namespace arsim
