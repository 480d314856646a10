#include "scene_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/image.h"
#include "render/shape_mesh.h"

namespace arsim {
namespace {

render::Mat3 to_render(const Mat3& R) {
  render::Mat3 m;
  for (int i = 0; i < 9; ++i) m[std::size_t(i)] = R.m[i];
  return m;
}

render::Vec3f to_render(Vec3 v) { return {v.x, v.y, v.z}; }

// Colours told apart at a glance, by object id.
render::Vec3f palette(int id) {
  static const render::Vec3f colors[] = {{0.90f, 0.45f, 0.15f}, {0.20f, 0.55f, 0.85f}, {0.35f, 0.75f, 0.30f},
                                         {0.85f, 0.75f, 0.20f}, {0.65f, 0.35f, 0.75f}, {0.85f, 0.30f, 0.35f}};
  return colors[std::size_t(id) % (sizeof colors / sizeof colors[0])];
}

std::array<uint8_t, 3> kind_color(uint32_t phase) {
  if (phase & solver::kPhaseFluid) return {60, 140, 230};
  if (phase & solver::kPhaseCloth) return {220, 60, 80};
  return {235, 140, 50};
}

}  // namespace

render::ShapeMesh shape_mesh(const solver::TriangleSurface& s) {
  // Also what lets a cloth's positions be handed to the compositor as they are.
  static_assert(sizeof(Vec3) == 3 * sizeof(float) && sizeof(std::array<int, 3>) == 3 * sizeof(uint32_t),
                "vertices and triangles are packed triples");
  return render::shape_mesh(&s.vertices.data()->x, s.vertices.size(),
                            reinterpret_cast<const uint32_t*>(s.triangles.data()), s.triangles.size(), s.smooth);
}

render::Environment capture_environment(const fusion::TsdfVolume& volume, Vec3 center, int size) {
  // OpenGL's cube-map faces (+x, -x, +y, -y, +z, -z): the world directions in
  // which a face's columns and rows grow, and the one it looks along. As a
  // camera (x right, y down, z forward) these are its axes.
  static const Vec3 axes[6][3] = {
      {{0, 0, -1}, {0, -1, 0}, {1, 0, 0}},  {{0, 0, 1}, {0, -1, 0}, {-1, 0, 0}},
      {{1, 0, 0}, {0, 0, 1}, {0, 1, 0}},    {{1, 0, 0}, {0, 0, -1}, {0, -1, 0}},
      {{1, 0, 0}, {0, -1, 0}, {0, 0, 1}},   {{-1, 0, 0}, {0, -1, 0}, {0, 0, -1}}};
  render::Environment env;
  env.size = size;
  const float half = 0.5f * float(size);
  const Intrinsics k{half, half, half - 0.5f, half - 0.5f, size, size};
  DeviceImage<Vec3> vertices(size, size), normals(size, size);
  DeviceImage<Rgb8> colors(size, size);
  std::vector<Vec3> v(std::size_t(size) * std::size_t(size));
  std::vector<Rgb8> c(v.size());
  for (int f = 0; f < 6; ++f) {
    Rigid3 pose;
    for (int col = 0; col < 3; ++col) {
      pose.R(0, col) = axes[f][col].x;
      pose.R(1, col) = axes[f][col].y;
      pose.R(2, col) = axes[f][col].z;
    }
    pose.t = center;
    volume.raycast(k, pose, vertices.view(), normals.view(), colors.view());
    vertices.buffer().download(v.data());
    colors.buffer().download(c.data());
    auto& face = env.faces[std::size_t(f)];
    face.resize(v.size() * 3);
    for (std::size_t i = 0; i < v.size(); ++i) {
      const bool hit = is_finite(v[i]);
      face[3 * i] = hit ? c[i].r : 140;
      face[3 * i + 1] = hit ? c[i].g : 150;
      face[3 * i + 2] = hit ? c[i].b : 165;
    }
  }
  return env;
}

SceneRenderer::SceneRenderer(int width, int height, SceneRenderSettings settings)
    : context_(width, height), compositor_(std::make_unique<render::Compositor>()), settings_(settings) {}

void SceneRenderer::gather_objects(const SimRunner& sim, render::RenderFrame& rf) {
  const solver::ParticleSolver& solver = sim.solver();
  solver.positions_and_phases(positions_, phases_);
  const float radius = solver.params().radius;
  fluid_.clear();
  spheres_.clear();
  sphere_colors_.clear();
  auto add_sphere = [&](std::size_t i) {
    spheres_.insert(spheres_.end(), {positions_[i].x, positions_[i].y, positions_[i].z});
    const auto c = kind_color(phases_[i]);
    sphere_colors_.insert(sphere_colors_.end(), c.begin(), c.end());
  };
  const auto& objects = solver.objects();
  if (settings_.particles_as_spheres) {
    for (std::size_t i = 0; i < positions_.size(); ++i)
      if (!(phases_[i] & solver::kPhaseRetired)) add_sphere(i);
  } else {
    // After a reset object ids start again: the shapes of the bodies before it go.
    for (auto it = shapes_.begin(); it != shapes_.end() && it->first.first != sim.generation();) {
      compositor_->remove_shape(it->second);
      it = shapes_.erase(it);
    }
    std::map<int, Rigid3> poses;
    for (const auto& [id, pose] : solver.rigid_poses()) poses[id] = pose;
    for (int id = 0; id < int(objects.size()); ++id) {
      const solver::ObjectInfo& o = objects[std::size_t(id)];
      if (o.removed) continue;
      if (o.kind == solver::ObjectKind::Rigid) {
        const solver::TriangleSurface* surface = sim.rigid_surface(id);
        if (!surface || surface->triangles.empty() || !poses.count(id)) {
          for (int i = o.first; i < o.first + o.count; ++i) add_sphere(std::size_t(i));
          continue;
        }
        auto key = std::make_pair(sim.generation(), id);
        auto it = shapes_.find(key);
        if (it == shapes_.end()) it = shapes_.emplace(key, compositor_->add_shape(shape_mesh(*surface))).first;
        const Rigid3& T = poses[id];
        rf.rigids.push_back({it->second, render::model_matrix(to_render(T.R), to_render(T.t)), palette(id)});
      } else if (o.kind == solver::ObjectKind::Cloth) {
        const auto [nu, nv] = sim.cloth_grid(id);
        if (nu < 2 || nv < 2 || nu * nv != o.count) continue;
        render::ClothDraw c;
        c.positions = &positions_[std::size_t(o.first)].x;  // packed x y z, as the compositor reads them
        c.nu = nu;
        c.nv = nv;
        c.front = palette(id);
        rf.cloths.push_back(c);
      }
    }
    Vec3 sum{0, 0, 0};
    for (std::size_t i = 0; i < positions_.size(); ++i) {
      if ((phases_[i] & solver::kPhaseRetired) || !(phases_[i] & solver::kPhaseFluid)) continue;
      fluid_.insert(fluid_.end(), {positions_[i].x, positions_[i].y, positions_[i].z});
      sum += positions_[i];
    }
    if (!fluid_.empty()) fluid_center_ = sum / float(fluid_.size() / 3);
    const float spacing = solver.fluid_spacing();
    rf.fluid = {fluid_.data(), int(fluid_.size() / 3), radius, spacing * spacing * spacing};
  }
  rf.spheres = {spheres_.data(), sphere_colors_.data(), int(spheres_.size() / 3), radius};
}

void SceneRenderer::refresh_environment(const fusion::TsdfVolume& volume, double time_s) {
  if (settings_.environment_size <= 0 || time_s - environment_time_ < settings_.environment_interval_s) return;
  const auto t0 = std::chrono::steady_clock::now();
  compositor_->set_environment(capture_environment(volume, fluid_center_, settings_.environment_size));
  environment_time_ = time_s;
  times_.add("render.environment", ms_since(t0));
}

void SceneRenderer::issue(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim) {
  const auto t0 = std::chrono::steady_clock::now();
  const Intrinsics& k = frame.intrinsics;
  if (k.width != width() || k.height != height())
    throw std::invalid_argument("renderer: frame " + std::to_string(frame.index) + " is " + std::to_string(k.width) +
                                " x " + std::to_string(k.height) + ", the video " + std::to_string(width()) + " x " +
                                std::to_string(height()));
  render::RenderFrame rf;
  rf.width = k.width;
  rf.height = k.height;
  rf.camera = render::pinhole_camera(to_render(fusion.pose().R), to_render(fusion.pose().t), k.fx, k.fy, k.cx, k.cy,
                                     k.width, k.height);
  fusion.occlusion_depth(depth_);
  rf.depth_m = depth_.data();
  const std::size_t n = std::size_t(k.width) * std::size_t(k.height);
  if (frame.color.size() == n) {
    rf.background_rgb = reinterpret_cast<const uint8_t*>(frame.color.data());
  } else {
    // A depth-only source: its depth, shaded (near is bright), is the picture.
    background_.resize(n * 3);
    for (std::size_t i = 0; i < n; ++i) {
      const float d = depth_[i];
      const uint8_t g = d > 0 ? uint8_t(std::clamp(255.0f - 50.0f * d, 40.0f, 255.0f)) : 0;
      background_[3 * i] = background_[3 * i + 1] = background_[3 * i + 2] = g;
    }
    rf.background_rgb = background_.data();
  }
  static_assert(sizeof(Rgb8) == 3, "colour images are packed RGB");
  if (sim) {
    gather_objects(*sim, rf);
    if (rf.fluid.count > 0) refresh_environment(fusion.volume(), frame.timestamp);
  }
  const double gather_ms = ms_since(t0);
  times_.add("render.gather", gather_ms);
  const auto t_draw = std::chrono::steady_clock::now();
  context_.bind();
  compositor_->render(rf);
  const double draw_ms = ms_since(t_draw);
  times_.add("render.draw", draw_ms);
  issued_ms_ = gather_ms + draw_ms;
}

void SceneRenderer::record_read(std::chrono::steady_clock::time_point read_started) {
  const double read_ms = ms_since(read_started);
  times_.add("render.read", read_ms);
  for (const auto& p : compositor_->pass_times()) times_.add("render." + p.name, p.ms);
  times_.add("render", issued_ms_ + read_ms);
}

const std::vector<uint8_t>& SceneRenderer::render(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion,
                                                  const SimRunner* sim) {
  if (context_.reads_in_flight() > 0) throw std::logic_error("renderer: render() while a draw() waits for picture()");
  issue(frame, fusion, sim);
  const auto t_read = std::chrono::steady_clock::now();
  context_.read_rgb(rgb_);
  record_read(t_read);
  return rgb_;
}

void SceneRenderer::draw(const source::RgbdFrame& frame, const fusion::KinectFusion& fusion, const SimRunner* sim) {
  if (context_.reads_in_flight() > 0) throw std::logic_error("renderer: draw() again before picture()");
  issue(frame, fusion, sim);
  context_.start_read();
}

const std::vector<uint8_t>& SceneRenderer::picture() {
  if (context_.reads_in_flight() == 0) throw std::logic_error("renderer: picture() without draw()");
  const auto t_read = std::chrono::steady_clock::now();
  context_.finish_read(rgb_);
  record_read(t_read);
  return rgb_;
}

}  // namespace arsim
