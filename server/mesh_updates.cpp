#include "mesh_updates.h"

#include <chrono>
#include <cmath>
#include <functional>
#include <utility>

namespace arsim {
namespace {

template <class T>
void append_bytes(std::string& out, const T* data, std::size_t n) {
  out.append(reinterpret_cast<const char*>(data), n * sizeof(T));
}

}  // namespace

std::map<ChunkKey, v1::MeshChunk> mesh_chunks(const Mesh& mesh, float chunk_m) {
  std::map<ChunkKey, v1::MeshChunk> chunks;
  std::map<ChunkKey, std::map<uint32_t, uint32_t>> remap;
  const bool colours = mesh.colors.size() == mesh.positions.size();
  for (std::size_t t = 0; t + 2 < mesh.indices.size(); t += 3) {
    const uint32_t a = mesh.indices[t], b = mesh.indices[t + 1], c = mesh.indices[t + 2];
    const Vec3 centroid = (mesh.positions[a] + mesh.positions[b] + mesh.positions[c]) * (1.0f / 3.0f);
    const auto key = std::make_tuple(int(std::floor(centroid.x / chunk_m)), int(std::floor(centroid.y / chunk_m)),
                                     int(std::floor(centroid.z / chunk_m)));
    v1::MeshChunk& chunk = chunks[key];
    auto& ids = remap[key];
    if (chunk.vertices().empty() && ids.empty()) {
      chunk.set_x(std::get<0>(key));
      chunk.set_y(std::get<1>(key));
      chunk.set_z(std::get<2>(key));
    }
    for (uint32_t v : {a, b, c}) {
      auto [it, fresh] = ids.emplace(v, uint32_t(ids.size()));
      if (fresh) {
        const Vec3& p = mesh.positions[v];
        const float xyz[3] = {p.x, p.y, p.z};
        append_bytes(*chunk.mutable_vertices(), xyz, 3);
        const uint8_t rgb[3] = {colours ? mesh.colors[v].r : uint8_t(200), colours ? mesh.colors[v].g : uint8_t(200),
                                colours ? mesh.colors[v].b : uint8_t(200)};
        append_bytes(*chunk.mutable_colors(), rgb, 3);
      }
      append_bytes(*chunk.mutable_indices(), &it->second, 1);
    }
  }
  return chunks;
}

MeshUpdater::MeshUpdater(float chunk_m) : chunk_m_(chunk_m), worker_([this] { work(); }) {}

MeshUpdater::~MeshUpdater() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

bool MeshUpdater::busy() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return pending_ || working_;
}

void MeshUpdater::submit(Mesh mesh, double source_time) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_ = std::move(mesh);
    pending_time_ = source_time;
  }
  wake_.notify_one();
}

std::optional<v1::MeshUpdate> MeshUpdater::take() {
  std::lock_guard<std::mutex> lock(mutex_);
  return std::exchange(ready_, std::nullopt);
}

std::optional<v1::MeshUpdate> MeshUpdater::wait() {
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return !pending_ && !working_; });
  return std::exchange(ready_, std::nullopt);
}

StageTimes MeshUpdater::times() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return times_;
}

void MeshUpdater::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [&] { return stop_ || pending_; });
    if (stop_) return;
    Mesh mesh = std::move(*pending_);
    const double source_time = pending_time_;
    pending_.reset();
    working_ = true;
    lock.unlock();
    const auto t0 = std::chrono::steady_clock::now();
    v1::MeshUpdate update = update_for(mesh);
    update.set_source_time(source_time);
    const double ms = ms_since(t0);
    lock.lock();
    times_.add("stream.mesh_update", ms);
    if (update.chunks_size()) ready_ = std::move(update);
    working_ = false;
    done_.notify_all();
  }
}

v1::MeshUpdate MeshUpdater::update_for(const Mesh& mesh) {
  auto chunks = mesh_chunks(mesh, chunk_m_);
  v1::MeshUpdate u;
  std::map<ChunkKey, std::size_t> hashes;
  for (auto& [key, chunk] : chunks) {
    const std::size_t h = std::hash<std::string>{}(chunk.vertices()) ^ (std::hash<std::string>{}(chunk.indices()) * 31);
    hashes[key] = h;
    const auto it = hashes_.find(key);
    if (it == hashes_.end() || it->second != h) *u.add_chunks() = std::move(chunk);
  }
  for (const auto& [key, h] : hashes_)
    if (!hashes.count(key)) {  // lost its surface: an empty chunk says so
      auto* c = u.add_chunks();
      c->set_x(std::get<0>(key));
      c->set_y(std::get<1>(key));
      c->set_z(std::get<2>(key));
    }
  hashes_ = std::move(hashes);
  u.set_chunk_size(chunk_m_);
  return u;
}

}  // namespace arsim
