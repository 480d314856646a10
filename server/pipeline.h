#pragma once
// arsim-server's frame loop, stage by stage: a frame is captured from the
// source, fused into the model (track, integrate, raycast), the clients'
// commands change the simulation, the solver steps against the fused room,
// the frame's state goes out on the stream, and the camera's picture is
// composited with the virtual objects and encoded.
#include <atomic>
#include <memory>
#include <stdexcept>
#include <string>

#include "config.h"
#include "fusion_runner.h"
#include "stream_session.h"

namespace arsim {

class SimRunner;
class VideoOutput;

// The composited video (--video, --stream-video).
struct VideoRequest {
  std::string file;     // fragmented MP4; "" for none
  bool stream = false;  // on the stream's video topic
  std::string encoder = "auto";
  int gop = 30;
  std::string read_behind = "auto";  // on, off or auto (on unless streamed)
  bool encode_thread = true;         // encode, write and publish on the encoder's own thread
  bool spheres = false;              // every particle as a sphere (debug view)
  bool wanted() const { return !file.empty() || stream; }
};

// What the run writes when it ends.
struct OutputFiles {
  std::string trajectory, groundtruth, mesh, stats;
};

// Everything the server runs with: the configuration file's settings and
// the run's own (what it serves, records, simulates and writes).
struct PipelineConfig {
  ServerConfig server;
  StreamSettings stream;
  VideoRequest video;
  std::string scene_file;  // "" : no scene file (a server that streams still simulates what clients spawn)
  std::string dump_dir;    // every frame's particles as PLY files
  bool solver_stage_times = false;
  bool quiet = false;  // no progress line
  OutputFiles outputs;
};

// A start that cannot go on: the message for the user and the exit status
// (2 for a bad setting, 1 for a source that will not open).
struct StartError : std::runtime_error {
  StartError(const std::string& what, int status) : std::runtime_error(what), exit_status(status) {}
  int exit_status;
};

class Pipeline {
 public:
  // Builds the stages and opens the source; throws StartError.
  explicit Pipeline(PipelineConfig config);
  ~Pipeline();

  // The frame loop, until the source ends, the frame count is reached or
  // stop is set; then the video and the stream are closed, the outputs
  // written and the summary printed. Returns the exit status.
  int run(const std::atomic<bool>& stop);

 private:
  struct VideoDeleter {
    void operator()(VideoOutput* video) const;  // where the type is complete (a build may have no video)
  };
  void open_video();
  void process(const source::RgbdFrame& frame, const fusion::FrameReport& report, const fusion::KinectFusion& fusion);
  void publish_state(const source::RgbdFrame& frame, const fusion::FrameReport& report,
                     const fusion::KinectFusion& fusion);
  void composite(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion);
  void print_progress(const RunProgress& progress);
  int close_outputs(const RunResult& result);
  int write_outputs(const RunResult& result);
  void print_summary(const RunResult& result) const;
  StageTimes pipeline_times() const;

  PipelineConfig config_;
  // Declared before the session, which holds pointers to them.
  std::unique_ptr<source::RgbdSource> source_;
  std::unique_ptr<SimRunner> sim_;
  std::unique_ptr<VideoOutput, VideoDeleter> video_;
  std::unique_ptr<StreamSession> session_;
  // Without a scene file nothing says which way is down: the first camera's
  // y axis (down in its image) is, for a camera held level.
  bool gravity_from_camera_ = false;
  StageTimes latency_;  // "latency.frame": from a frame's capture to its last stage done
  bool tty_ = false;
  int last_printed_ = 0;
};

}  // namespace arsim
