#pragma once
// The stream's mesh updates: the fused mesh cut into chunks, and of those only
// the ones that changed since the last update (plus an empty chunk for each
// that lost its surface). Cutting, comparing and serialising a room's mesh is
// host work that would hold up the frame it falls on, so it runs on a thread
// of its own: the frame thread hands over a mesh and publishes the update a
// later frame finds done.
#include <condition_variable>
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <tuple>

#include "arsim.pb.h"
#include "core/stage_timer.h"
#include "fusion/mesh.h"

namespace arsim {

using ChunkKey = std::tuple<int, int, int>;

// The chunks of a mesh: each triangle goes to the chunk holding its centroid
// (the chunk keeps its own copies of the vertices it uses).
std::map<ChunkKey, v1::MeshChunk> mesh_chunks(const Mesh& mesh, float chunk_m);

class MeshUpdater {
 public:
  explicit MeshUpdater(float chunk_m);
  ~MeshUpdater();
  MeshUpdater(const MeshUpdater&) = delete;
  MeshUpdater& operator=(const MeshUpdater&) = delete;

  // Whether a mesh handed over is still being turned into its update (the
  // next one waits: the frame thread does not extract a mesh it cannot hand over).
  bool busy() const;
  // Hands over a mesh extracted at source_time; only when !busy().
  void submit(Mesh mesh, double source_time);
  // The finished update of the last mesh handed over, once; nothing while it
  // is not done or when nothing changed. The caller sets its sequence.
  std::optional<v1::MeshUpdate> take();
  // As take(), after waiting for the mesh in hand (the session's end).
  std::optional<v1::MeshUpdate> wait();
  // The worker's time a mesh ("stream.mesh_update"); read on the frame thread.
  StageTimes times() const;

 private:
  void work();
  v1::MeshUpdate update_for(const Mesh& mesh);

  const float chunk_m_;
  mutable std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::optional<Mesh> pending_;  // handed over, not yet started
  double pending_time_ = 0;
  bool working_ = false, stop_ = false;
  std::optional<v1::MeshUpdate> ready_;
  StageTimes times_;
  std::map<ChunkKey, std::size_t> hashes_;  // what clients hold; the worker's alone
  std::thread worker_;
};

}  // namespace arsim
