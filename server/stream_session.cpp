#include "stream_session.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <random>

#include "arsim_version.h"
#include "core/backend.h"
#include "io/trajectory.h"
#include "process.h"
#include "wire/particle_codec.h"

namespace arsim {
namespace {

using wire::Topic;

void set_vec3(v1::Vec3* out, Vec3 v) {
  out->set_x(v.x);
  out->set_y(v.y);
  out->set_z(v.z);
}

void set_pose(v1::Pose* out, const Rigid3& T) {
  set_vec3(out->mutable_translation(), T.t);
  const Vec4 q = io::quaternion_from_rotation(T.R);
  auto* r = out->mutable_rotation();
  r->set_x(q.x);
  r->set_y(q.y);
  r->set_z(q.z);
  r->set_w(q.w);
}

v1::ObjectKind kind_of_phase(uint32_t ph) {
  if (ph & solver::kPhaseFluid) return v1::OBJECT_KIND_FLUID;
  if (ph & solver::kPhaseCloth) return v1::OBJECT_KIND_CLOTH;
  if (ph & solver::kPhaseRigid) return v1::OBJECT_KIND_RIGID;
  return v1::OBJECT_KIND_UNSPECIFIED;
}

}  // namespace

StreamSession::StreamSession(StreamSettings settings, const std::string& source_uri, SimRunner* sim)
    : settings_(std::move(settings)), source_uri_(source_uri), sim_(sim) {
  std::random_device rd;
  session_id_ = (uint64_t(rd()) << 32) | rd();
  if (settings_.serve) {
    wire::StreamServerOptions o;
    o.stream_endpoint = wire::bind_endpoint(settings_.bind_address, settings_.stream_port);
    o.command_endpoint = wire::bind_endpoint(settings_.bind_address, settings_.command_port);
    o.curve_key_file = settings_.curve_key_file;
    o.allow_dir = settings_.allow_dir;
    server_ = std::make_unique<wire::StreamServer>(o);
    spdlog::info("{}{}", wire::listening_line(server_->stream_endpoint(), server_->command_endpoint()),
                 o.curve_key_file.empty() ? "" : " (CURVE, clients from " + o.allow_dir + "; add --key and --server-key)");
  }
  if (!settings_.record_file.empty()) {
    recorder_ = std::make_unique<wire::StreamRecorder>(settings_.record_file);
    spdlog::info("recording the stream to {}", settings_.record_file);
  }
  if (settings_.mesh_interval_s > 0) mesh_updater_ = std::make_unique<MeshUpdater>(settings_.mesh_chunk_m);
  last_mesh_ = last_stats_ = std::chrono::steady_clock::now();
}

StreamSession::~StreamSession() = default;

wire::StreamCounters StreamSession::counters() const {
  wire::StreamCounters c = server_ ? server_->counters() : wire::StreamCounters{};
  if (recorder_ && recorder_->dropped()) c.dropped["recording"] = recorder_->dropped();
  return c;
}

void StreamSession::publish(Topic topic, std::string payload) {
  // The video comes from its encoder's thread: one message at a time, so the
  // recording's log times follow its order.
  std::lock_guard<std::mutex> lock(publish_mutex_);
  if (recorder_) recorder_->write(topic, server_ ? payload : std::move(payload), wire::unix_time_ns());
  if (server_) server_->publish(topic, std::move(payload));
}

void StreamSession::set_keyframe_handler(std::function<void()> handler) {
  keyframe_handler_ = std::move(handler);
  if (commands_) commands_->set_keyframe_handler(keyframe_handler_);
}

void StreamSession::publish_video(const std::vector<uint8_t>& annexb, bool keyframe, double source_time,
                                  uint64_t capture_ns, int width, int height) {
  std::lock_guard<std::mutex> lock(video_mutex_);
  v1::VideoPacket v;
  v.set_sequence(++video_seq_);
  v.set_source_time(source_time);
  v.set_codec("h264");
  v.set_width(width);
  v.set_height(height);
  v.set_keyframe(keyframe);
  v.set_data(annexb.data(), annexb.size());
  v.set_capture_time_ns(capture_ns);
  const uint64_t published = wire::unix_time_ns();
  v.set_publish_time_ns(published);
  publish(Topic::Video, v.SerializeAsString());
  if (capture_ns && published > capture_ns) video_times_.add("latency.video", double(published - capture_ns) * 1e-6);
}

void StreamSession::serve_commands(const fusion::KinectFusion& fusion) {
  if (!server_) return;
  if (sim_ && !commands_) {
    commands_ = std::make_unique<CommandExecutor>(*sim_, fusion.volume().bounds());
    if (keyframe_handler_) commands_->set_keyframe_handler(keyframe_handler_);
  }
  const Rigid3& camera_to_world = fusion.pose();
  for (auto& pc : server_->take_commands()) {
    v1::Reply r;
    if (!sim_) {
      r.set_request_id(pc.command.request_id());
      r.mutable_error()->set_message("this server runs no simulation");
    } else {
      r = commands_->execute(pc.command, camera_to_world);
    }
    if (r.ok()) ++served_;
    else {
      ++refused_;
      spdlog::warn("command refused: {}", r.error().message());
    }
    server_->reply(pc, r);
  }
}

void StreamSession::publish_header(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion) {
  v1::StreamHeader h;
  h.set_protocol_major(wire::kProtocolMajor);
  h.set_protocol_minor(wire::kProtocolMinor);
  h.set_server_version("arsim-server " ARSIM_VERSION);
  h.set_length_unit("m");
  h.set_time_unit("s");
  auto* k = h.mutable_intrinsics();
  k->set_fx(frame.intrinsics.fx);
  k->set_fy(frame.intrinsics.fy);
  k->set_cx(frame.intrinsics.cx);
  k->set_cy(frame.intrinsics.cy);
  k->set_width(frame.intrinsics.width);
  k->set_height(frame.intrinsics.height);
  const fusion::Box b = fusion.volume().bounds();
  set_vec3(h.mutable_scene_bounds()->mutable_min(), b.min);
  set_vec3(h.mutable_scene_bounds()->mutable_max(), b.max);
  h.set_source(source_uri_);
  h.set_particle_radius(sim_ ? sim_->solver().params().radius : 0.0f);
  h.set_fluid_spacing(sim_ ? sim_->solver().fluid_spacing() : 0.0f);
  h.set_session_id(session_id_);
  h.set_world_frame("the fused model's frame: the first camera's (x right, y down, z forward) unless the source's "
                    "ground truth placed it");
  publish(Topic::Header, h.SerializeAsString());
  header_sent_ = true;
}

void StreamSession::publish_registry_if_changed() {
  if (!sim_) return;
  // Compared without the surfaces, which come only with a new object (and
  // would be serialised every frame otherwise); they go out with the change.
  std::string bytes = object_registry(*sim_, 0).SerializeAsString();
  if (bytes == last_registry_) return;
  last_registry_ = std::move(bytes);
  v1::ObjectRegistry reg = object_registry(*sim_, ++registry_seq_, true);
  publish(Topic::Objects, reg.SerializeAsString());
}

void StreamSession::update_mesh(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion) {
  if (!mesh_updater_) return;
  if (auto update = mesh_updater_->take()) publish_mesh(std::move(*update));
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_mesh_).count() < settings_.mesh_interval_s || mesh_updater_->busy())
    return;
  last_mesh_ = now;
  // The extraction reads the volume, which the next frame's fusion writes:
  // it stays on the frame's thread; the rest is the updater's.
  Mesh mesh = fusion.volume().extract_mesh();
  times_.add("stream.mesh", ms_since(now));
  mesh_updater_->submit(std::move(mesh), frame.timestamp);
}

void StreamSession::publish_mesh(v1::MeshUpdate update) {
  update.set_sequence(++mesh_seq_);
  publish(Topic::Mesh, update.SerializeAsString());
}

template <class Visit>
void StreamSession::visit_times(Visit&& visit) const {
  visit(times_);
  if (mesh_updater_) visit(mesh_updater_->times());  // a copy: the worker's
  std::lock_guard<std::mutex> lock(video_mutex_);
  visit(video_times_);
}

StageTimes StreamSession::times() const {
  StageTimes all;
  visit_times([&](const StageTimes& t) { all.merge(t); });
  return all;
}

void StreamSession::publish_stats(double source_time, const StageTimes& times) {
  v1::Stats st;
  st.set_sequence(++stats_seq_);
  st.set_source_time(source_time);
  auto add = [&](const std::string& name, const StageTimes& t, const std::string& stage) {
    const StageSummary s = t.summary(stage);
    if (!s.count) return;
    auto* x = st.add_stages();
    x->set_name(name);
    x->set_median_ms(s.median_ms);
    x->set_p95_ms(s.p95_ms);
    x->set_last_ms(t.last(stage));
  };
  for (const auto& stage : times.stages()) add(stage, times, stage);
  // This session's stages, read where they are kept (times() would copy
  // every sample once a second).
  visit_times([&](const StageTimes& t) {
    for (const auto& stage : t.stages()) add(stage, t, stage);
  });
  for (const StageTimes* extra : extra_times_)
    for (const auto& stage : extra->stages()) add(stage, *extra, stage);
  if (sim_) {
    const auto& solver_stats = sim_->solver().last_stats();
    for (const auto& stage : sim_->times().stages()) {
      add(stage, sim_->times(), stage);
      const std::string prefix = "solver.";
      if (stage.rfind(prefix, 0) == 0) st.mutable_stages(st.stages_size() - 1)->set_launches(solver_stats.launches(stage.substr(prefix.size())));
    }
    st.set_particles(uint32_t(solver_stats.particles));
    st.set_awake_particles(uint32_t(solver_stats.awake_particles));
  }
  st.set_frames_read(frames_read_);
  st.set_frames_tracked(tracked_);
  st.set_frames_lost(lost_);
  const wire::StreamCounters c = counters();
  for (const auto& [k, v] : c.dropped) (*st.mutable_dropped())[k] = v;
  if (source_ && source_->dropped_frames()) (*st.mutable_dropped())["capture"] = source_->dropped_frames();
  st.set_commands_served(served_);
  st.set_commands_refused(refused_ + c.malformed + c.busy);
  const backend::MemoryUse memory = backend::memory_use();
  st.set_resident_bytes(resident_bytes());
  st.set_device_buffer_bytes(memory.buffer_bytes);
  st.set_device_used_bytes(memory.device_used_bytes);
  st.set_device_total_bytes(memory.device_total_bytes);
  st.set_volume_blocks(volume_use_.blocks);
  st.set_volume_block_capacity(volume_use_.block_capacity);
  st.set_volume_blocks_refused(volume_use_.blocks_refused);
  publish(Topic::Stats, st.SerializeAsString());
}

void StreamSession::publish_frame(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion,
                                  const fusion::FrameReport& report, const StageTimes& times) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!header_sent_) publish_header(frame, fusion);
  ++frames_read_;
  const bool ok = report.state == fusion::TrackState::First || report.state == fusion::TrackState::Tracked;
  ok ? ++tracked_ : ++lost_;
  last_source_time_ = frame.timestamp;
  publish_registry_if_changed();

  v1::Frame f;
  f.set_sequence(++frame_seq_);
  f.set_source_time(frame.timestamp);
  f.set_capture_time_ns(frame.received_unix_ns);
  set_pose(f.mutable_camera(), report.pose);
  f.set_tracking_ok(ok);
  if (sim_) {
    const solver::ParticleSolver& s = sim_->solver();
    f.set_sim_time(s.time());
    auto* particles = f.mutable_particles();
    const fusion::Box b = fusion.volume().bounds();
    wire::Box box;
    for (int a = 0; a < 3; ++a) box.min[a] = (&b.min.x)[a], box.max[a] = (&b.max.x)[a];
    wire::RunBuilder runs;
    if (settings_.encoding == v1::PARTICLE_ENCODING_FLOAT32) {
      s.positions_and_phases(positions_, phases_);
      const std::size_t n = positions_.size();
      for (std::size_t i = 0; i < n; ++i) {
        const uint32_t ph = phases_[i];
        runs.add(solver::phase_object(ph), kind_of_phase(ph), (ph & solver::kPhaseRetired) != 0);
      }
      static_assert(sizeof(Vec3) == 12, "Vec3 is three packed floats");
      wire::encode_positions(reinterpret_cast<const float*>(positions_.data()), n, nullptr, settings_.encoding, box,
                             *particles);
    } else {
      // Fixed point is made on the device: 6 bytes a particle and the runs
      // cross to the host, not every particle's position and phase.
      Vec3 lo, hi;
      const bool any = s.live_bounds(lo, hi);
      const float inf = std::numeric_limits<float>::infinity();
      const float live_min[3] = {any ? lo.x : inf, any ? lo.y : inf, any ? lo.z : inf};
      const float live_max[3] = {any ? hi.x : -inf, any ? hi.y : -inf, any ? hi.z : -inf};
      const wire::Box q = wire::fixed16_box(box, live_min, live_max);
      float scale[3];
      wire::fixed16_scales(q, scale);
      s.quantised_positions(Vec3{q.min[0], q.min[1], q.min[2]}, Vec3{scale[0], scale[1], scale[2]}, steps_);
      for (const solver::ParticleRun& r : s.particle_runs())
        runs.add(solver::phase_object(r.label), kind_of_phase(r.label), (r.label & solver::kPhaseRetired) != 0,
                 uint32_t(r.count));
      wire::encode_fixed16(steps_.data(), steps_.size() / 3, q, settings_.encoding, *particles);
    }
    runs.finish(*particles);
    const auto& objects = s.objects();
    for (const auto& [id, pose] : s.rigid_poses()) {
      if (objects[std::size_t(id)].removed) continue;
      auto* r = f.add_rigids();
      r->set_object_id(uint32_t(id));
      set_pose(r->mutable_pose(), pose);
    }
    for (std::size_t id = 0; id < objects.size(); ++id) {
      const auto& o = objects[id];
      if (o.removed || o.kind != solver::ObjectKind::Cloth) continue;
      const auto [nu, nv] = sim_->cloth_grid(int(id));
      auto* c = f.add_cloths();
      c->set_object_id(uint32_t(id));
      c->set_first_particle(uint32_t(o.first));
      c->set_nu(uint32_t(nu));
      c->set_nv(uint32_t(nv));
    }
  }
  const uint64_t published = wire::unix_time_ns();
  f.set_publish_time_ns(published);
  publish(Topic::State, f.SerializeAsString());
  if (frame.received_unix_ns && published > frame.received_unix_ns)
    times_.add("latency.state", double(published - frame.received_unix_ns) * 1e-6);

  update_mesh(frame, fusion);
  volume_use_ = fusion.volume().use();
  const auto now = std::chrono::steady_clock::now();
  if (std::chrono::duration<double>(now - last_stats_).count() >= settings_.stats_interval_s) {
    last_stats_ = now;
    publish_stats(frame.timestamp, times);
  }
  times_.add("stream.frame", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
}

void StreamSession::finish(const StageTimes& times) {
  // The mesh in hand still goes out (and into the recording).
  if (mesh_updater_)
    if (auto update = mesh_updater_->wait()) publish_mesh(std::move(*update));
  if (header_sent_) publish_stats(last_source_time_, times);
  if (recorder_) {
    recorder_->close();
    spdlog::info("recording: {} messages in {}{}", recorder_->written(), recorder_->path(),
                 recorder_->dropped() ? fmt::format(" ({} dropped)", recorder_->dropped()) : "");
  }
}

}  // namespace arsim
