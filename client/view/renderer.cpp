#include "view/renderer.h"

#include <cmath>

#include "render/shape_mesh.h"

namespace arsim::view {
namespace {

render::Mat3 rotation(const v1::Quat& q) { return render::quaternion_rotation(q.x(), q.y(), q.z(), q.w()); }

}  // namespace

ViewCamera camera_view(const SceneState& s, int width, int height) {
  const auto& k = s.header().intrinsics();
  // The image is scaled to the output: the intrinsics scale with it.
  const float sx = k.width() > 0 ? float(width) / float(k.width()) : 1.0f;
  const float sy = k.height() > 0 ? float(height) / float(k.height()) : 1.0f;
  const bool known = k.fx() > 0 && k.fy() > 0;
  const float fx = known ? k.fx() * sx : 0.8f * float(width), fy = known ? k.fy() * sy : 0.8f * float(width);
  const float cx = known ? k.cx() * sx : 0.5f * float(width), cy = known ? k.cy() * sy : 0.5f * float(height);
  const auto& t = s.camera().translation();
  return render::pinhole_camera(rotation(s.camera().rotation()), {t.x(), t.y(), t.z()}, fx, fy, cx, cy, width, height);
}

ViewCamera orbit_view(const SceneState& s, float yaw, float pitch, float distance, int width, int height) {
  const auto& b = s.header().scene_bounds();
  const float c[3] = {0.5f * (b.min().x() + b.max().x()), 0.5f * (b.min().y() + b.max().y()),
                      0.5f * (b.min().z() + b.max().z())};
  // The camera's up (minus its y axis) is the scene's up; its forward, turned by yaw and pitch, the view's.
  const auto R = rotation(s.camera().rotation());
  const float up[3] = {-R[1], -R[4], -R[7]}, fwd[3] = {R[2], R[5], R[8]};
  const float side[3] = {up[1] * fwd[2] - up[2] * fwd[1], up[2] * fwd[0] - up[0] * fwd[2], up[0] * fwd[1] - up[1] * fwd[0]};
  float dir[3];
  for (int a = 0; a < 3; ++a)
    dir[a] = std::cos(pitch) * (std::cos(yaw) * fwd[a] + std::sin(yaw) * side[a]) - std::sin(pitch) * up[a];
  // A camera frame (x right, y down, z forward) looking along dir: x = down x z, y = z x x.
  const float z[3] = {dir[0], dir[1], dir[2]}, down[3] = {-up[0], -up[1], -up[2]};
  float x[3] = {down[1] * z[2] - down[2] * z[1], down[2] * z[0] - down[0] * z[2], down[0] * z[1] - down[1] * z[0]};
  const float xn = std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
  for (float& v : x) v = xn > 1e-6f ? v / xn : 0.0f;
  if (xn <= 1e-6f) x[0] = 1;  // looking straight up or down
  const float y[3] = {z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]};
  const render::Mat3 Rc = {x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]};
  const render::Vec3f t = {c[0] - distance * dir[0], c[1] - distance * dir[1], c[2] - distance * dir[2]};
  const float f = 0.5f * float(height) / std::tan(0.5f * 1.0f);  // 57 degrees vertical
  return render::pinhole_camera(Rc, t, f, f, 0.5f * float(width), 0.5f * float(height), width, height, 0.05f, 100.0f);
}

void Renderer::draw(const SceneState& s, const ViewCamera& cam, int width, int height) {
  render::RenderFrame f;
  f.width = width;
  f.height = height;
  f.camera = cam;
  f.scene_mesh = &s.mesh();
  const float radius = s.header().particle_radius() > 0 ? s.header().particle_radius() : 0.01f;
  if (spheres_only_) {
    const auto& pos = s.particle_positions();
    f.spheres = {pos.data(), s.particle_colors().data(), int(pos.size() / 3), radius};
    compositor_.render(f);
    return;
  }
  for (const auto& r : s.rigids()) {
    const ObjectSurface& sf = s.surfaces().at(r.object);
    auto it = shapes_.find(r.object);
    if (it == shapes_.end() || it->second.first != sf.version) {
      if (it != shapes_.end()) compositor_.remove_shape(it->second.second);
      const int shape = compositor_.add_shape(render::shape_mesh(sf.vertices.data(), sf.vertices.size() / 3,
                                                                 sf.triangles.data(), sf.triangles.size() / 3, sf.smooth));
      it = shapes_.insert_or_assign(r.object, std::make_pair(sf.version, shape)).first;
    }
    const auto c = SceneState::kind_color(v1::OBJECT_KIND_RIGID);
    f.rigids.push_back({it->second.second, r.model, {c[0] / 255.0f, c[1] / 255.0f, c[2] / 255.0f}});
  }
  for (const auto& c : s.cloths()) {
    render::ClothDraw d;
    d.positions = s.frame_positions().data() + 3 * std::size_t(c.first);
    d.nu = c.nu;
    d.nv = c.nv;
    f.cloths.push_back(d);
  }
  // Each fluid particle stands for a cube of the lattice's spacing (older servers: about a diameter).
  const float spacing = s.header().fluid_spacing() > 0 ? s.header().fluid_spacing() : 2 * radius;
  f.fluid = {s.fluid_positions().data(), int(s.fluid_positions().size() / 3), radius, spacing * spacing * spacing};
  f.spheres = {s.loose_positions().data(), s.loose_colors().data(), int(s.loose_positions().size() / 3), radius};
  compositor_.render(f);
}

void Renderer::draw_picture(const uint8_t* rgb, int pw, int ph, int width, int height) {
  render::RenderFrame f;
  f.width = width;
  f.height = height;
  f.camera = render::pinhole_camera({1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 0, 0}, 1, 1, 0, 0, width, height);
  f.background_rgb = rgb;
  f.background_width = pw;
  f.background_height = ph;
  compositor_.render(f);
}

}  // namespace arsim::view
