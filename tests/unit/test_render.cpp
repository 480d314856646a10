// The compositing renderer on Mesa's software OpenGL: occlusion of virtual
// objects by measured depth, Beer-Lambert attenuation through fluid, rigid
// bodies at their simulated pose, two-sided cloth, and passes that run only
// when needed. References are computed here from the same camera model
// (analytic projections), and each picture is written to the test's output
// folder to look at.
#include <gtest/gtest.h>

#include <epoxy/gl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numeric>

#include "media/image_io.h"
#include "render/compositor.h"
#include "render/gl_context.h"
#include "scene_renderer.h"
#include "solver/shapes.h"
#include "solver/solver.h"

using namespace arsim;

namespace {

constexpr int W = 320, H = 240;
constexpr float FX = 280, FY = 280, CX = 160, CY = 120;

render::ViewCamera identity_camera() {
  return render::pinhole_camera({1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 0, 0}, FX, FY, CX, CY, W, H);
}

struct Fixture {
  render::HeadlessContext gl{W, H};
  render::Compositor compositor;
  std::vector<uint8_t> background = std::vector<uint8_t>(std::size_t(W) * H * 3, 128);
  std::vector<float> depth = std::vector<float>(std::size_t(W) * H, 0.0f);

  render::RenderFrame frame() {
    render::RenderFrame f;
    f.width = W;
    f.height = H;
    f.camera = identity_camera();
    f.background_rgb = background.data();
    f.depth_m = depth.data();
    return f;
  }
  double draw_ms = 0.0;  // the last draw's wall time, from render() to the picture read back
  std::vector<uint8_t> draw(const render::RenderFrame& f, const std::string& name) {
    gl.bind();
    const auto t0 = std::chrono::steady_clock::now();
    compositor.render(f);
    auto rgb = gl.read_rgb();
    draw_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const std::string dir = ::testing::TempDir() + "/arsim_render";
    std::filesystem::create_directories(dir);
    io::write_png_rgb8(dir + "/" + name + ".png", W, H, rgb.data());
    return rgb;
  }
};

// Pixels that differ from the uniform background by more than a little.
std::vector<bool> changed(const std::vector<uint8_t>& rgb, uint8_t bg) {
  std::vector<bool> m(std::size_t(W) * H);
  for (std::size_t i = 0; i < m.size(); ++i) {
    int d = 0;
    for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(int(rgb[3 * i + std::size_t(c)]) - int(bg)));
    m[i] = d > 20;
  }
  return m;
}

std::size_t count(const std::vector<bool>& m) { return std::size_t(std::count(m.begin(), m.end(), true)); }

double iou(const std::vector<bool>& a, const std::vector<bool>& b) {
  std::size_t inter = 0, uni = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    inter += a[i] && b[i];
    uni += a[i] || b[i];
  }
  return uni ? double(inter) / double(uni) : 1.0;
}

// The silhouette of a sphere of radius r at distance d straight ahead: a
// disc of fx r / sqrt(d^2 - r^2) pixels around the principal point.
std::vector<bool> sphere_reference(float r, float d) {
  const float R = FX * r / std::sqrt(d * d - r * r);
  std::vector<bool> m(std::size_t(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const float du = float(u) + 0.5f - CX, dv = float(v) + 0.5f - CY;
      m[std::size_t(v) * W + std::size_t(u)] = du * du + dv * dv <= R * R;
    }
  return m;
}

render::RigidDraw sphere_at(int shape, float z) {
  render::RigidDraw r;
  r.shape = shape;
  r.model = render::model_matrix({1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 0, z});
  r.color = {0.9f, 0.2f, 0.1f};
  return r;
}

}  // namespace

TEST(Render, AVirtualSphereBehindARealWallIsHiddenAndInFrontOfItIsSeen) {
  Fixture fx;
  std::fill(fx.depth.begin(), fx.depth.end(), 2.0f);  // a wall 2 m ahead, as the sensor measured it
  const int sphere = fx.compositor.add_shape(shape_mesh(solver::sphere_surface({0, 0, 0}, 0.2f, 32)));
  auto f = fx.frame();
  f.rigids = {sphere_at(sphere, 3.0f)};
  EXPECT_EQ(count(changed(fx.draw(f, "sphere_behind_wall"), 128)), 0u) << "a sphere 1 m behind the wall shows";

  f.rigids = {sphere_at(sphere, 1.0f)};
  const auto seen = changed(fx.draw(f, "sphere_before_wall"), 128);
  const auto ref = sphere_reference(0.2f, 1.0f);
  EXPECT_GT(iou(seen, ref), 0.96) << count(seen) << " pixels seen, " << count(ref) << " expected";
}

TEST(Render, WhereTheWallEndsTheSphereShowsAndWhereItStandsItIsHidden) {
  Fixture fx;
  // A wall 1.5 m ahead over the left half; nothing measured on the right (holes occlude nothing).
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W / 2; ++u) fx.depth[std::size_t(v) * W + std::size_t(u)] = 1.5f;
  const int sphere = fx.compositor.add_shape(shape_mesh(solver::sphere_surface({0, 0, 0}, 0.3f, 32)));
  auto f = fx.frame();
  f.rigids = {sphere_at(sphere, 2.0f)};
  const auto seen = changed(fx.draw(f, "sphere_half_hidden"), 128);
  auto ref = sphere_reference(0.3f, 2.0f);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W / 2; ++u) ref[std::size_t(v) * W + std::size_t(u)] = false;
  EXPECT_GT(count(ref), 2000u);
  EXPECT_GT(iou(seen, ref), 0.95) << count(seen) << " pixels seen, " << count(ref) << " expected";
}

TEST(Render, DebugSpheresAreHiddenByTheWallToo) {
  Fixture fx;
  std::fill(fx.depth.begin(), fx.depth.end(), 2.0f);
  const std::vector<float> pos = {0, 0, 2.5f, 0.1f, 0, 1.0f};  // one behind, one in front
  const std::vector<uint8_t> col = {250, 20, 20, 250, 20, 20};
  auto f = fx.frame();
  f.spheres = {pos.data(), col.data(), 2, 0.03f};
  const auto seen = changed(fx.draw(f, "spheres_and_wall"), 128);
  // Only the near sphere, around its projection at u = 160 + 28 = 188.
  std::size_t left = 0, right = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      if (seen[std::size_t(v) * W + std::size_t(u)]) (u < 174 ? left : right)++;
  EXPECT_EQ(left, 0u);
  const double disc = 3.14159 * std::pow(FX * 0.03 / 1.0, 2);
  EXPECT_NEAR(double(right), disc, 0.15 * disc);
}

// Fluid in front of a uniform background, seen through: each channel keeps
// exp(-absorption * thickness) of the background (Beer-Lambert).
TEST(Render, FluidThicknessDarkensTheBackgroundByBeerLambert) {
  Fixture fx;
  std::fill(fx.background.begin(), fx.background.end(), 200);
  auto& look = fx.compositor.fluid_look();
  look.absorption = {10.0f, 5.0f, 2.5f};
  look.color = {0, 0, 0};
  look.reflection = 0;
  look.refraction = 0;
  const float r = 0.01f, s = 0.02f;
  auto slab = [&](int layers) {
    std::vector<float> p;
    for (int k = 0; k < layers; ++k)
      for (int j = -15; j <= 15; ++j)
        for (int i = -15; i <= 15; ++i) p.insert(p.end(), {float(i) * s, float(j) * s, 1.0f + float(k) * s});
    return p;
  };
  // Drawn at the frame's resolution, at half and at a quarter of it (the default), the thickness is the same.
  for (int downsample : {1, 2, 4}) {
    SCOPED_TRACE("thickness drawn at 1/" + std::to_string(downsample));
    look.thickness_downsample = downsample;
    std::vector<double> measured;
    for (int layers : {4, 8}) {
      const auto p = slab(layers);
      auto f = fx.frame();
      std::fill(fx.depth.begin(), fx.depth.end(), 0.0f);
      f.fluid = {p.data(), int(p.size() / 3), r, s * s * s};
      const auto rgb = fx.draw(f, "fluid_slab_" + std::to_string(layers));
      // The thickness each channel implies over the middle of the slab.
      for (int c = 0; c < 3; ++c) {
        std::vector<double> t;
        for (int v = H / 2 - 20; v < H / 2 + 20; ++v)
          for (int u = W / 2 - 20; u < W / 2 + 20; ++u) {
            const uint8_t level = rgb[(std::size_t(v) * W + std::size_t(u)) * 3 + std::size_t(c)];
            const double kept = std::max(1.0, double(level)) / 200.0;
            t.push_back(-std::log(kept) / double(look.absorption[std::size_t(c)]));
          }
        std::nth_element(t.begin(), t.begin() + std::ptrdiff_t(t.size() / 2), t.end());
        const double expected = double(layers) * s;
        EXPECT_NEAR(t[t.size() / 2], expected, 0.15 * expected) << layers << " layers, channel " << c;
        if (c == 1) measured.push_back(t[t.size() / 2]);
      }
    }
    EXPECT_NEAR(measured[1] / measured[0], 2.0, 0.25);
  }
}

TEST(Render, ARigidBoxIsDrawnAtItsSimulatedPose) {
  solver::SolverParams params;
  params.gravity = {0, 0, 0};
  solver::ParticleSolver sim(params, 10000);
  solver::RigidDesc box;
  box.name = "box";
  box.local_points = solver::box_points({0.1f, 0.06f, 0.04f}, 2 * params.radius);
  box.surface = solver::particle_box_surface(box.local_points, params.radius);
  box.pose.t = {0, 0, 1.2f};
  box.velocity = {0.15f, -0.05f, 0};
  box.angular_velocity = {1.5f, 2.5f, 0.8f};
  const int id = sim.add_rigid(box);
  for (int i = 0; i < 30; ++i) sim.step(1.0f / 60.0f);
  const Rigid3 T = sim.rigid_pose(id);
  // It has turned and moved: drawing it at its initial pose would not pass.
  EXPECT_LT(T.R(0, 0) + T.R(1, 1) + T.R(2, 2), 2.8f);
  EXPECT_GT(T.t.x, 0.05f);

  Fixture fx;
  const int shape = fx.compositor.add_shape(shape_mesh(box.surface));
  auto f = fx.frame();
  render::Mat3 R;
  for (int i = 0; i < 9; ++i) R[std::size_t(i)] = T.R.m[i];
  f.rigids = {{shape, render::model_matrix(R, {T.t.x, T.t.y, T.t.z}), {0.9f, 0.3f, 0.1f}}};
  const auto seen = changed(fx.draw(f, "box_at_pose"), 128);

  // Reference: the convex hull of the projected corners.
  std::vector<std::array<float, 2>> corners;
  for (const Vec3& c : box.surface.vertices) {
    const Vec3 w = T * c;
    corners.push_back({FX * w.x / w.z + CX, FY * w.y / w.z + CY});
  }
  std::sort(corners.begin(), corners.end());
  auto cross = [](const std::array<float, 2>& o, const std::array<float, 2>& a, const std::array<float, 2>& b) {
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
  };
  std::vector<std::array<float, 2>> hull;
  for (int pass = 0; pass < 2; ++pass) {
    const std::size_t start = hull.size();
    for (const auto& p : corners) {
      while (hull.size() >= start + 2 && cross(hull[hull.size() - 2], hull.back(), p) <= 0) hull.pop_back();
      hull.push_back(p);
    }
    hull.pop_back();
    std::reverse(corners.begin(), corners.end());
  }
  std::vector<bool> ref(std::size_t(W) * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const std::array<float, 2> p{float(u) + 0.5f, float(v) + 0.5f};
      bool inside = true;
      for (std::size_t k = 0; k < hull.size(); ++k) inside = inside && cross(hull[k], hull[(k + 1) % hull.size()], p) >= 0;
      ref[std::size_t(v) * W + std::size_t(u)] = inside;
    }
  EXPECT_GT(count(ref), 800u);
  EXPECT_GT(iou(seen, ref), 0.95) << count(seen) << " pixels seen, " << count(ref) << " expected";
}

TEST(Render, ClothShowsItsFrontFromOneSideAndItsBackFromTheOther) {
  Fixture fx;
  const int n = 11;
  std::vector<float> sheet;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) sheet.insert(sheet.end(), {-0.3f + 0.06f * float(i), -0.3f + 0.06f * float(j), 1.5f});
  auto f = fx.frame();
  render::ClothDraw c;
  c.positions = sheet.data();
  c.nu = c.nv = n;
  c.front = {0.9f, 0.1f, 0.1f};
  c.back = {0.1f, 0.1f, 0.9f};
  f.cloths = {c};
  const auto a = fx.draw(f, "cloth_side_a");
  // The same sheet with its grid mirrored: its winding, so its front, turns around.
  std::vector<float> mirrored(sheet.size());
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k)
        mirrored[std::size_t(3 * (j * n + i) + k)] = sheet[std::size_t(3 * (j * n + (n - 1 - i)) + k)];
  f.cloths[0].positions = mirrored.data();
  const auto b = fx.draw(f, "cloth_side_b");
  const std::size_t mid = (std::size_t(H / 2) * W + W / 2) * 3;
  const bool a_red = a[mid] > a[mid + 2], b_red = b[mid] > b[mid + 2];
  EXPECT_NE(a_red, b_red) << "both sides drawn in one colour";
  EXPECT_GT(std::max(a[mid], a[mid + 2]), 100);
}

TEST(Render, OnlyThePassesTheFrameNeedsRun) {
  Fixture fx;
  // The passes run one after another, all of them between the start of
  // render() and the picture read back: their times, on the GPU and on the
  // CPU that issues them, add up to no more than that.
  auto names = [&] {
    std::vector<std::string> n;
    double gpu_ms = 0.0, issue_ms = 0.0;
    for (const auto& p : fx.compositor.pass_times()) {
      n.push_back(p.name);
      EXPECT_TRUE(std::isfinite(p.ms)) << p.name;
      EXPECT_GT(p.issue_ms, 0.0) << p.name;
      gpu_ms += p.ms;
      issue_ms += p.issue_ms;
    }
    EXPECT_LE(gpu_ms, fx.draw_ms);
    EXPECT_LE(issue_ms, fx.draw_ms);
    return n;
  };
  auto f = fx.frame();
  fx.draw(f, "passes_empty");
  EXPECT_EQ(names(), (std::vector<std::string>{"background", "present"}));
  const std::vector<float> p = {0, 0, 1.0f, 0.02f, 0, 1.0f};
  f.fluid = {p.data(), 2, 0.01f, 0.0f};
  fx.draw(f, "passes_fluid");
  EXPECT_EQ(names(), (std::vector<std::string>{"background", "fluid_depth", "fluid_thickness", "fluid_smooth",
                                               "fluid_composite"}));
  fx.compositor.fluid_look().smoothing_iterations = 0;
  fx.draw(f, "passes_fluid_unsmoothed");
  EXPECT_EQ(names(), (std::vector<std::string>{"background", "fluid_depth", "fluid_thickness", "fluid_composite"}));
}

TEST(Render, BadInputIsRefusedWithWhatIsWrong) {
  Fixture fx;
  auto f = fx.frame();
  f.rigids = {render::RigidDraw{7}};
  try {
    fx.compositor.render(f);
    FAIL() << "an unknown shape was drawn";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("shape 7"), std::string::npos) << e.what();
  }
  render::ShapeMesh bad;
  bad.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  bad.normals = bad.positions;
  bad.indices = {0, 1, 3};
  EXPECT_THROW(fx.compositor.add_shape(bad), std::invalid_argument);
  f.rigids.clear();
  f.width = 0;
  EXPECT_THROW(fx.compositor.render(f), std::invalid_argument);
  render::Environment env;
  env.size = 4;
  EXPECT_THROW(fx.compositor.set_environment(env), std::invalid_argument);  // faces missing
}

// The EGL device platform is how a GPU server without an X server reaches
// NVIDIA's driver; Mesa offers it too, so it is checked here with a picture.
TEST(Render, TheEglDevicePlatformGivesAContextAndABadChoiceIsNamed) {
  struct Platform {
    explicit Platform(const char* value) { setenv("ARSIM_EGL_PLATFORM", value, 1); }
    ~Platform() { unsetenv("ARSIM_EGL_PLATFORM"); }
  };
  {
    Platform device("device");
    render::HeadlessContext gl{8, 8};
    gl.bind();
    glClearColor(1.0f, 0.5f, 0.0f, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    const auto rgb = gl.read_rgb();
    ASSERT_EQ(rgb.size(), 8u * 8u * 3u);
    EXPECT_EQ(rgb[0], 255);
    EXPECT_NEAR(rgb[1], 128, 1);
    EXPECT_EQ(rgb[2], 0);
  }
  Platform bogus("wayland");
  try {
    render::HeadlessContext gl{8, 8};
    FAIL() << "an unknown EGL platform was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("ARSIM_EGL_PLATFORM is 'wayland'"), std::string::npos) << e.what();
  }
}

// Either way of uploading the colour image gives the same picture: the
// background comes through exactly, each pixel in its place (top row first,
// R G B), where each pixel differs from its neighbours.
TEST(Render, EitherColourUploadGivesTheSamePicture) {
  Fixture fx;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      uint8_t* p = &fx.background[3 * (std::size_t(y) * W + std::size_t(x))];
      p[0] = uint8_t(x);
      p[1] = uint8_t(y);
      p[2] = uint8_t(x * 7 + y * 3);
    }
  for (render::ColorUpload c : {render::ColorUpload::rgb_texture, render::ColorUpload::packed_bytes}) {
    fx.compositor.set_color_upload(c);
    EXPECT_EQ(fx.draw(fx.frame(), "upload_" + std::to_string(int(c))), fx.background) << "upload " << int(c);
  }
}

// A camera image of another size than the frame is stretched over it with
// bilinear filtering (the viewer draws decoded video of any size).
TEST(Render, ABackgroundOfAnotherSizeIsStretchedBilinearly) {
  Fixture fx;
  // 2 x 1: black on the left, white on the right.
  const std::vector<uint8_t> image = {0, 0, 0, 255, 255, 255};
  render::RenderFrame f = fx.frame();
  f.background_rgb = image.data();
  f.background_width = 2;
  f.background_height = 1;
  f.depth_m = nullptr;
  for (render::ColorUpload c : {render::ColorUpload::rgb_texture, render::ColorUpload::packed_bytes}) {
    SCOPED_TRACE("upload " + std::to_string(int(c)));
    fx.compositor.set_color_upload(c);
    const auto rgb = fx.draw(f, "stretched_background_" + std::to_string(int(c)));
    auto level = [&](int x, int y) { return int(rgb[3 * (std::size_t(y) * W + std::size_t(x))]); };
    // Texel centres at a quarter and three quarters of the width; linear between them.
    EXPECT_EQ(level(0, H / 2), 0);
    EXPECT_EQ(level(W / 4 - 1, H / 2), 0);
    EXPECT_EQ(level(W - 1, H / 2), 255);
    EXPECT_NEAR(level(W / 2, H / 2), 128, 2);
    EXPECT_NEAR(level(3 * W / 8, H / 2), 64, 2);
    for (int x = 1; x < W; ++x) EXPECT_GE(level(x, 0), level(x - 1, 0)) << "x " << x;
  }
}

// A wall at 1.5 m over the left half of the picture, and a block of fluid
// 2 m away straddling its edge (particles 2 cm apart, drawn 1 cm in radius).
std::vector<float> wall_and_fluid_block(Fixture& fx) {
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W / 2; ++u) fx.depth[std::size_t(v) * W + std::size_t(u)] = 1.5f;
  std::vector<float> p;
  const float s = 0.02f;
  for (int k = 0; k < 4; ++k)
    for (int j = -10; j <= 10; ++j)
      for (int i = -10; i <= 10; ++i) p.insert(p.end(), {float(i) * s, float(j) * s, 2.0f + float(k) * s});
  return p;
}

// Fluid behind the real wall is hidden where the wall stands and seen where
// the sensor measured nothing: the fluid's depth test starts from the scene's.
TEST(Render, FluidBehindAWallIsHiddenWhereTheWallStands) {
  Fixture fx;
  const auto p = wall_and_fluid_block(fx);
  auto f = fx.frame();
  f.fluid = {p.data(), int(p.size() / 3), 0.01f, 0.02f * 0.02f * 0.02f};
  const auto seen = changed(fx.draw(f, "fluid_half_hidden"), 128);
  // The block spans u = 160 -+ 28 px at 2 m; the wall covers u < 160.
  std::size_t left = 0, right = 0;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      if (seen[std::size_t(v) * W + std::size_t(u)]) (u < W / 2 ? left : right)++;
  EXPECT_EQ(left, 0u) << "fluid shows through the wall";
  EXPECT_GT(right, 1000u) << "the fluid beside the wall is not drawn";
}

// Handing each pass to the GPU as it is issued (the default) changes when
// the GPU works, not what it draws: the same picture either way.
TEST(Render, FlushingEachPassGivesTheSamePicture) {
  Fixture fx;
  const auto p = wall_and_fluid_block(fx);
  auto f = fx.frame();
  f.fluid = {p.data(), int(p.size() / 3), 0.01f, 0.02f * 0.02f * 0.02f};
  EXPECT_TRUE(fx.compositor.flush_passes());
  const auto flushed = fx.draw(f, "fluid_flushed");
  fx.compositor.set_flush_passes(false);
  const auto unflushed = fx.draw(f, "fluid_unflushed");
  EXPECT_GT(count(changed(flushed, 128)), 1000u) << "no fluid drawn";
  EXPECT_EQ(flushed, unflushed);
}

// Reading back without waiting gives the pictures that read_rgb() does, in
// the order they were drawn, with two in flight; out of turn it is refused.
TEST(Render, ReadsInFlightGiveTheFramesInTheOrderDrawn) {
  Fixture fx;
  auto f = fx.frame();
  f.depth_m = nullptr;
  std::vector<std::vector<uint8_t>> expected;
  for (uint8_t level : {40, 90, 200}) {
    std::fill(fx.background.begin(), fx.background.end(), level);
    fx.background[0] = 255;  // the top-left pixel, to see the rows' order
    expected.push_back(fx.draw(f, "in_flight_" + std::to_string(level)));
  }
  std::vector<uint8_t> got;
  EXPECT_THROW(fx.gl.finish_read(got), std::logic_error);
  int drawn = 0;
  auto draw_and_start = [&] {
    const uint8_t levels[] = {40, 90, 200};
    std::fill(fx.background.begin(), fx.background.end(), levels[drawn++]);
    fx.background[0] = 255;
    fx.gl.bind();
    fx.compositor.render(f);
    fx.gl.start_read();
  };
  draw_and_start();
  draw_and_start();
  EXPECT_EQ(fx.gl.reads_in_flight(), 2);
  EXPECT_THROW(fx.gl.start_read(), std::logic_error);
  fx.gl.finish_read(got);
  EXPECT_EQ(got, expected[0]);
  draw_and_start();
  fx.gl.finish_read(got);
  EXPECT_EQ(got, expected[1]);
  fx.gl.finish_read(got);
  EXPECT_EQ(got, expected[2]);
  EXPECT_EQ(fx.gl.reads_in_flight(), 0);
  EXPECT_EQ(got[0], 255);
  EXPECT_EQ(got[3], 200);
}
