// arsim-bench-render: what the compositing renderer and the H.264 encoder cost
// per 640x480 frame, over the synthetic room's camera image and depth, for
// scenes of growing weight up to a 100,000-particle fluid on screen (the
// target on a GPU server: render <= 4 ms and encode <= 5 ms). Render
// is the wall time of one frame drawn and read back, "issued in" its part
// before the CPU waits for the GPU (uploads and GL calls); the passes are
// GPU times (timer queries), with the CPU time each took to issue beside
// them. Medians over the timed frames.
#include <CLI/CLI.hpp>
#include <epoxy/gl.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>

#include "core/stage_timer.h"
#include "render/compositor.h"
#include "render/gl_context.h"
#include "scene_renderer.h"
#include "solver/shapes.h"
#include "source/source.h"
#ifdef ARSIM_HAVE_VIDEO
#include "media/h264_encoder.h"
#endif

using namespace arsim;

namespace {

struct Workload {
  std::string name;
  int fluid = 0;       // particles in a block in front of the camera
  bool objects = false;  // four boxes and a 40x40 cloth
  bool spheres = false;  // the fluid drawn as debug spheres instead
  int thickness_downsample = render::FluidLook{}.thickness_downsample;
  bool other_color_upload = false;  // the colour image the way the compositor did not choose for this driver
  // Read back through a pixel buffer while the CPU encodes the frame before
  // (the picture leaves a frame later); render is then the time issuing the
  // frame and waiting for its pixels cost the CPU.
  bool read_behind = false;
  bool other_flush = false;  // passes submitted the other way than the compositor's default (flush_passes)
};

// How far a picture is from a reference, in 8-bit levels: the mean over
// every channel of every pixel, and the share of pixels off by more than 8.
struct Difference {
  double mean_levels = 0, share_over_8 = 0;
};
Difference difference(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b) {
  Difference d;
  std::size_t over = 0;
  for (std::size_t i = 0; i + 2 < a.size(); i += 3) {
    int worst = 0;
    for (int c = 0; c < 3; ++c) {
      const int e = std::abs(int(a[i + c]) - int(b[i + c]));
      d.mean_levels += e;
      worst = std::max(worst, e);
    }
    over += worst > 8;
  }
  d.mean_levels /= double(a.size());
  d.share_over_8 = double(over) / double(a.size() / 3);
  return d;
}

// A block of n fluid particles on a 1 cm lattice centred 1.3 m in front of
// the camera, rippling with the frame so that every picture differs.
std::vector<float> fluid_block(int n, int frame) {
  const int side = int(std::ceil(std::cbrt(double(n))));
  std::vector<float> p;
  p.reserve(std::size_t(n) * 3);
  const float s = 0.01f, half = 0.5f * s * float(side);
  for (int i = 0; i < n; ++i) {
    const int x = i % side, y = (i / side) % side, z = i / (side * side);
    const float wave = 0.01f * std::sin(0.3f * float(x) + 0.2f * float(frame));
    p.insert(p.end(), {float(x) * s - half, float(y) * s - half + wave, 1.3f + float(z) * s - half});
  }
  return p;
}

// The frame's camera image and depth from the camera's point of view, nothing virtual in it yet.
render::RenderFrame camera_view(const source::RgbdFrame& frame) {
  const Intrinsics& k = frame.intrinsics;
  render::RenderFrame rf;
  rf.width = k.width;
  rf.height = k.height;
  rf.camera = render::pinhole_camera({1, 0, 0, 0, 1, 0, 0, 0, 1}, {0, 0, 0}, k.fx, k.fy, k.cx, k.cy, k.width, k.height);
  rf.background_rgb = reinterpret_cast<const uint8_t*>(frame.color.data());
  rf.depth_m = frame.depth.data();
  return rf;
}

std::vector<float> cloth_sheet(int n, int frame) {
  std::vector<float> p;
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const float u = float(i) / float(n - 1), v = float(j) / float(n - 1);
      p.insert(p.end(), {-0.6f + 0.4f * u, 0.1f + 0.05f * std::sin(6.0f * u + 0.2f * float(frame)), 1.0f + 0.4f * v});
    }
  return p;
}

// What moving a frame's images between the CPU and the GPU costs, by the
// ways OpenGL offers (drivers differ in which they do without converting on
// the CPU): each the median wall time of a transfer and a glFinish, from an
// idle GPU.
nlohmann::json transfer_table(render::HeadlessContext& gl, const source::RgbdFrame& frame, int repeats,
                              std::ostringstream& md) {
  const int w = gl.width(), h = gl.height();
  const auto* rgb = reinterpret_cast<const uint8_t*>(frame.color.data());
  std::vector<uint8_t> rgba(std::size_t(w) * h * 4, 255);
  for (std::size_t i = 0; i < std::size_t(w) * h; ++i)
    for (int c = 0; c < 3; ++c) rgba[4 * i + c] = rgb[3 * i + c];
  const auto positions = fluid_block(100000, 0);
  auto median_ms = [&](auto&& transfer) {
    std::vector<double> ms;
    for (int i = 0; i < repeats; ++i) {
      glFinish();
      const auto t0 = std::chrono::steady_clock::now();
      transfer();
      glFinish();
      ms.push_back(ms_since(t0));
    }
    return median(ms);
  };
  auto texture = [](GLenum internal, GLenum format, GLenum type, int tw, int th) {
    GLuint t = 0;
    glGenTextures(1, &t);
    glBindTexture(GL_TEXTURE_2D, t);
    glTexImage2D(GL_TEXTURE_2D, 0, GLint(internal), tw, th, 0, format, type, nullptr);
    return t;
  };
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  nlohmann::json out;
  md << "\n| transfer (" << w << "x" << h << ") | ms |\n|---|---|\n";
  auto row = [&](const std::string& name, double ms) {
    out[name] = ms;
    char line[160];
    std::snprintf(line, sizeof line, "| %s | %.3f |\n", name.c_str(), ms);
    md << line;
  };
  const GLuint t_rgb = texture(GL_RGB8, GL_RGB, GL_UNSIGNED_BYTE, w, h);
  row("upload colour: RGB into an RGB8 texture", median_ms([&] {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RGB, GL_UNSIGNED_BYTE, rgb);
      }));
  const GLuint t_r8 = texture(GL_R8, GL_RED, GL_UNSIGNED_BYTE, 3 * w, h);
  row("upload colour: RGB bytes into an R8 texture 3x as wide", median_ms([&] {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, 3 * w, h, GL_RED, GL_UNSIGNED_BYTE, rgb);
      }));
  const GLuint t_rgba = texture(GL_RGBA8, GL_RGBA, GL_UNSIGNED_BYTE, w, h);
  row("upload colour: RGBA into an RGBA8 texture", median_ms([&] {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba.data());
      }));
  const GLuint t_depth = texture(GL_R32F, GL_RED, GL_FLOAT, w, h);
  row("upload depth: float into an R32F texture", median_ms([&] {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, w, h, GL_RED, GL_FLOAT, frame.depth.data());
      }));
  GLuint buffer = 0;
  glGenBuffers(1, &buffer);
  glBindBuffer(GL_ARRAY_BUFFER, buffer);
  row("upload 100,000 fluid positions (glBufferData)", median_ms([&] {
        glBufferData(GL_ARRAY_BUFFER, GLsizeiptr(positions.size() * sizeof(float)), positions.data(), GL_STREAM_DRAW);
      }));
  glDeleteBuffers(1, &buffer);
  for (GLuint t : {t_rgb, t_r8, t_rgba, t_depth}) glDeleteTextures(1, &t);
  std::vector<uint8_t> picture;
  row("read back: glReadPixels RGB, rows flipped on the CPU", median_ms([&] { gl.read_rgb(picture); }));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arsim-bench-render: ms per frame of the compositing renderer and the H.264 encoder"};
  int frames = 60, warmup = 5;
  double warmup_s = 1.0;
  std::string json_file, markdown_file, encoder_name = "auto";
  app.add_option("--frames", frames, "timed frames per workload")->check(CLI::PositiveNumber);
  app.add_option("--warmup", warmup, "frames drawn before timing each workload");
  app.add_option("--warmup-s", warmup_s, "seconds of 100k-fluid frames drawn before the first workload");
  app.add_option("--encoder", encoder_name, "auto, libx264 or h264_nvenc");
  app.add_option("--json", json_file, "write the results as JSON");
  app.add_option("--markdown", markdown_file, "write the table as Markdown");
  CLI11_PARSE(app, argc, argv);

  auto src = source::open_source("synthetic:room");
  const auto step = src->next();
  if (step.kind != source::SourceStep::Kind::Frame) {
    std::cerr << "arsim-bench-render: the synthetic room gave no frame\n";
    return 1;
  }
  const source::RgbdFrame& frame = step.frame;
  const Intrinsics k = frame.intrinsics;
  render::HeadlessContext gl(k.width, k.height);
  render::Compositor compositor;
  const std::string gl_name = gl.renderer();
  const int box = compositor.add_shape(shape_mesh(solver::box_surface({-0.05f, -0.05f, -0.05f}, {0.05f, 0.05f, 0.05f})));
#ifdef ARSIM_HAVE_VIDEO
  video::EncoderSettings es;
  es.encoder = encoder_name;
  video::H264Encoder encoder(k.width, k.height, es);
  const std::string encoder_label = encoder.name();
#else
  const std::string encoder_label = "none (built without FFmpeg)";
#endif
  std::cout << "renderer: " << gl_name << "; encoder: " << encoder_label << "; " << k.width << "x" << k.height << "\n";

  const render::ColorUpload chosen_upload = compositor.color_upload();
  const render::ColorUpload other_upload = chosen_upload == render::ColorUpload::packed_bytes
                                               ? render::ColorUpload::rgb_texture
                                               : render::ColorUpload::packed_bytes;
  const int thickness = render::FluidLook{}.thickness_downsample;
  const bool default_flush = compositor.flush_passes();
  const std::vector<Workload> workloads = {
      {"camera image only", 0, false, false},
      {std::string("camera image only, colour uploaded ") +
           (other_upload == render::ColorUpload::rgb_texture ? "as an RGB texture" : "as packed bytes"),
       0, false, false, thickness, true},
      {"4 boxes + cloth 40x40", 0, true, false},
      {"fluid 10,000", 10000, false, false},
      {"fluid 100,000", 100000, false, false},
      {"fluid 100,000, thickness at half resolution", 100000, false, false, 2},
      {"fluid 100,000, thickness at full resolution", 100000, false, false, 1},
      {"fluid 100,000, read back a frame behind (during the encoding of the one before)", 100000, false, false,
       thickness, false, true},
      {std::string("fluid 100,000, ") + (default_flush ? "passes left to the driver to submit" : "each pass flushed to the GPU as issued"),
       100000, false, false, thickness, false, false, true},
      {"fluid 100,000 as debug spheres", 100000, false, true}};
  nlohmann::json results = nlohmann::json::array();
  std::ostringstream md;
  md << "| workload | render ms | issued in ms | GPU passes ms | encode ms | kB/frame | vs full-resolution thickness | "
        "passes (GPU ms) | issued in, by pass (CPU ms) |\n|---|---|---|---|---|---|---|---|---|\n";
  std::vector<uint8_t> rgb, reference;
  {
    // An idle GPU (and CPU) runs at low clocks for a while: without this
    // warm-up the first rows measure the clocks, not the renderer.
    render::RenderFrame rf = camera_view(frame);
    const auto fluid = fluid_block(100000, 0);
    rf.fluid = {fluid.data(), 100000, 0.01f, 1e-6f};
    const auto t0 = std::chrono::steady_clock::now();
    while (ms_since(t0) < 1000.0 * warmup_s) {
      gl.bind();
      compositor.render(rf);
      gl.read_rgb(rgb);
    }
  }
  for (const Workload& w : workloads) {
    compositor.fluid_look().thickness_downsample = w.thickness_downsample;
    compositor.set_color_upload(w.other_color_upload ? other_upload : chosen_upload);
    compositor.set_flush_passes(w.other_flush ? !default_flush : default_flush);
    const bool sprites_fluid = w.fluid > 0 && !w.spheres;
    std::string versus = !sprites_fluid ? "n/a" : w.thickness_downsample == 1 ? "reference" : "";
    StageTimes t;
    std::map<std::string, std::vector<double>> passes, pass_issue;
    std::size_t bytes = 0;
    for (int f = 0; f < warmup + frames; ++f) {
      render::RenderFrame rf = camera_view(frame);
      const auto fluid = fluid_block(w.fluid, f);
      const auto sheet = cloth_sheet(40, f);
      std::vector<uint8_t> colors(fluid.size(), 200);
      // 1 cm particles on a 1 cm lattice, as the solver's defaults make them.
      if (w.spheres) rf.spheres = {fluid.data(), colors.data(), int(fluid.size() / 3), 0.01f};
      else rf.fluid = {fluid.data(), int(fluid.size() / 3), 0.01f, 1e-6f};
      if (w.objects) {
        for (int b = 0; b < 4; ++b) {
          const float a = 0.1f * float(f) + float(b);
          rf.rigids.push_back({box, render::model_matrix({std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)},
                                                         {0.3f - 0.15f * float(b), 0.2f, 1.2f}),
                               {0.9f, 0.4f, 0.1f}});
        }
        render::ClothDraw c;
        c.positions = sheet.data();
        c.nu = c.nv = 40;
        rf.cloths.push_back(c);
      }
#ifdef ARSIM_HAVE_VIDEO
      std::vector<video::EncodedPacket> packets;
      double encode_ms = 0;
      auto encode = [&](int frame_index) {
        const auto t1 = std::chrono::steady_clock::now();
        packets = encoder.encode(rgb.data(), double(frame_index) / 30.0);
        encode_ms = ms_since(t1);
      };
#endif
      const auto t0 = std::chrono::steady_clock::now();
      gl.bind();
      compositor.render(rf);
      if (w.read_behind) gl.start_read();
      const double issue_ms = ms_since(t0);
#ifdef ARSIM_HAVE_VIDEO
      // Reading behind: while the GPU draws and copies this frame, the CPU encodes the one before.
      if (w.read_behind && f > 0) encode(f - 1);
#endif
      const auto t_wait = std::chrono::steady_clock::now();
      if (w.read_behind) gl.finish_read(rgb);
      else gl.read_rgb(rgb);
      const double render_ms = issue_ms + ms_since(t_wait);
#ifdef ARSIM_HAVE_VIDEO
      if (!w.read_behind) encode(f);
#endif
      if (f < warmup) continue;
      t.add("render", render_ms);
      t.add("issue", issue_ms);  // the CPU's part: uploads and GL calls, before waiting for the GPU
      double gpu = 0, issued_in_passes = 0;
      for (const auto& p : compositor.pass_times()) {
        passes[p.name].push_back(p.ms);
        pass_issue[p.name].push_back(p.issue_ms);
        gpu += p.ms;
        issued_in_passes += p.issue_ms;
      }
      t.add("gpu", gpu);
      pass_issue["(between passes)"].push_back(issue_ms - issued_in_passes);
      if (f == warmup && sprites_fluid && w.thickness_downsample != 1) {
        // What drawing the thickness smaller costs in the picture: the same frame with it at full resolution.
        compositor.fluid_look().thickness_downsample = 1;
        compositor.render(rf);
        gl.read_rgb(reference);
        compositor.fluid_look().thickness_downsample = w.thickness_downsample;
        const Difference d = difference(rgb, reference);
        char text[96];
        std::snprintf(text, sizeof text, "%.2f levels mean, %.2f%% of pixels > 8", d.mean_levels, 100.0 * d.share_over_8);
        versus = text;
      }
#ifdef ARSIM_HAVE_VIDEO
      t.add("encode", encode_ms);
      for (const auto& p : packets) bytes += p.data.size();
#endif
    }
    nlohmann::json r = {{"workload", w.name}, {"render_ms", t.summary("render").median_ms},
                        {"issue_ms", t.summary("issue").median_ms}, {"gpu_ms", t.summary("gpu").median_ms},
                        {"frames", frames}, {"renderer", gl_name},
                        {"encoder", encoder_label}, {"thickness_downsample", w.thickness_downsample},
                        {"versus_full_resolution_thickness", versus}};
    // Each pass's median into the JSON under `key`, and as "name ms, ..." for the table.
    auto medians = [&r](const std::map<std::string, std::vector<double>>& by_pass, const char* key) {
      std::ostringstream text;
      for (const auto& [name, v] : by_pass) {
        r[key][name] = median(v);
        text << (text.tellp() > 0 ? ", " : "") << name << " " << std::fixed << std::setprecision(2) << median(v);
      }
      return text.str();
    };
    const std::string pass_text = medians(passes, "passes"), issue_text = medians(pass_issue, "passes_issued_in_ms");
    char line[1024];
#ifdef ARSIM_HAVE_VIDEO
    r["encode_ms"] = t.summary("encode").median_ms;
    r["kbytes_per_frame"] = double(bytes) / 1000.0 / double(frames);
    std::snprintf(line, sizeof line, "| %s | %.2f | %.2f | %.2f | %.2f | %.1f | %s | %s | %s |\n", w.name.c_str(),
                  t.summary("render").median_ms, t.summary("issue").median_ms, t.summary("gpu").median_ms,
                  t.summary("encode").median_ms, double(bytes) / 1000.0 / double(frames), versus.c_str(),
                  pass_text.c_str(), issue_text.c_str());
#else
    std::snprintf(line, sizeof line, "| %s | %.2f | %.2f | %.2f | n/a | n/a | %s | %s | %s |\n", w.name.c_str(),
                  t.summary("render").median_ms, t.summary("issue").median_ms, t.summary("gpu").median_ms,
                  versus.c_str(), pass_text.c_str(), issue_text.c_str());
#endif
    md << line;
    results.push_back(r);
  }
  const nlohmann::json transfers = transfer_table(gl, frame, std::max(frames, 20), md);
  std::cout << md.str();
  if (!markdown_file.empty()) std::ofstream(markdown_file) << md.str();
  if (!json_file.empty()) std::ofstream(json_file) << nlohmann::json{{"renderer", gl_name}, {"workloads", results}, {"transfers", transfers}}.dump(2) << "\n";
  return 0;
}
