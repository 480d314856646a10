// arsim-view: shows a server's (or a playback's) scene from another machine:
// the fused mesh with its colours and the virtual objects' particles, from
// the server's camera or an orbit camera of its own; or, with --video, the
// server's composited video decoded. --headless draws the same pictures
// without a window and writes them as PNG files. --latency-csv writes, for
// each decoded picture, when its camera frame was captured and when it was
// decoded here (one clock: a viewer on the server's machine, or clocks kept
// in step).
#include <epoxy/gl.h>
#include <GLFW/glfw3.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>

#include "common.h"
#include "media/image_io.h"
#include "render/gl_context.h"
#include "view/renderer.h"
#include "view/scene_state.h"
#ifdef ARSIM_VIEW_VIDEO
#include "media/h264_decoder.h"
#endif

namespace {

using namespace arsim;

struct ViewFlags {
  std::string mode = "camera";
  float yaw = 0.6f, pitch = 0.5f, distance = 3.0f;
  bool spheres = false;  // every particle a sphere (debug), instead of meshes, sheets and fluid
};

view::ViewCamera camera_for(const view::SceneState& s, const ViewFlags& v, int w, int h) {
  return v.mode == "camera" ? view::camera_view(s, w, h) : view::orbit_view(s, v.yaw, v.pitch, v.distance, w, h);
}

// The server's video, decoded as it arrives (--video).
struct VideoFeed {
#ifdef ARSIM_VIEW_VIDEO
  video::H264Decoder decoder;
  video::DecodedPicture picture;
#endif
  bool has_picture = false;
  std::ofstream latency;  // --latency-csv: sequence, capture and decode times of each picture
};

// Applies one received message; returns true for something new to draw (a
// state frame, or with a video feed a decoded picture).
bool apply(view::SceneState& s, const wire::Received& m, VideoFeed* feed) {
  switch (m.topic) {
#ifdef ARSIM_VIEW_VIDEO
    case wire::Topic::Video: {
      if (!feed) return false;
      v1::VideoPacket p;
      if (!p.ParseFromString(m.payload)) throw std::runtime_error("a video message does not parse as arsim.v1.VideoPacket");
      if (p.codec() != "h264") throw std::runtime_error("video codec '" + p.codec() + "' is not one this viewer decodes");
      if (!feed->decoder.decode(p.data(), p.keyframe(), feed->picture)) return false;
      feed->has_picture = true;
      if (feed->latency.is_open() && p.capture_time_ns())
        feed->latency << p.sequence() << ',' << p.capture_time_ns() << ',' << p.publish_time_ns() << ','
                      << wire::unix_time_ns() << '\n' << std::flush;
      return true;
    }
#endif
    case wire::Topic::State: {
      if (feed) return false;
      v1::Frame f;
      if (!f.ParseFromString(m.payload)) throw std::runtime_error("a state message does not parse as arsim.v1.Frame");
      s.apply(f);
      return true;
    }
    case wire::Topic::Mesh: {
      v1::MeshUpdate u;
      if (!u.ParseFromString(m.payload)) throw std::runtime_error("a mesh message does not parse as arsim.v1.MeshUpdate");
      s.apply(u);
      return false;
    }
    case wire::Topic::Objects: {
      v1::ObjectRegistry r;
      if (!r.ParseFromString(m.payload)) throw std::runtime_error("an objects message does not parse as arsim.v1.ObjectRegistry");
      s.apply(r);
      return false;
    }
    case wire::Topic::Header: {
      v1::StreamHeader h;
      if (h.ParseFromString(m.payload)) s.apply(h);
      return false;
    }
    default: return false;
  }
}

std::string frame_file(const std::string& dir, int n) {
  char name[64];
  std::snprintf(name, sizeof name, "/frame_%06d.png", n);
  return dir + name;
}

// Draws the video's last picture or the scene.
void draw(view::Renderer& renderer, const view::SceneState& scene, const VideoFeed* feed, const ViewFlags& v, int w, int h) {
#ifdef ARSIM_VIEW_VIDEO
  if (feed) {
    if (feed->has_picture)
      renderer.draw_picture(feed->picture.rgb.data(), feed->picture.width, feed->picture.height, w, h);
    return;
  }
#endif
  renderer.draw(scene, camera_for(scene, v, w, h), w, h);
}

int run_headless(wire::StreamClient& stream, view::SceneState& scene, VideoFeed* feed, const ViewFlags& v, int w,
                 int h, int frames, const std::string& save_dir, int timeout_ms) {
  render::HeadlessContext gl(w, h);
  view::Renderer renderer(v.spheres);
  spdlog::info("headless on {}", gl.renderer());
  int saved = 0;
  while (frames <= 0 || saved < frames) {
    auto m = stream.receive(timeout_ms);
    if (!m) {
      std::cerr << "arsim-view: no frame within " << timeout_ms << " ms\n";
      return 1;
    }
    if (!apply(scene, *m, feed)) continue;
    gl.bind();
    draw(renderer, scene, feed, v, w, h);
    if (!save_dir.empty()) io::write_png_rgb8(frame_file(save_dir, saved), w, h, gl.read_rgb().data());
    ++saved;
  }
  if (feed)
    std::cout << "drew " << saved << " decoded video pictures" << (save_dir.empty() ? "" : " into " + save_dir) << "\n";
  else
    std::cout << "drew " << saved << " frames (" << scene.mesh_triangles() << " mesh triangles, "
              << scene.particle_positions().size() / 3 << " particles in the last)"
              << (save_dir.empty() ? "" : " into " + save_dir) << "\n";
  return 0;
}

struct WindowInput {
  ViewFlags* view;
  double last_x = 0, last_y = 0;
  bool dragging = false;
};

int run_window(wire::StreamClient& stream, view::SceneState& scene, VideoFeed* feed, ViewFlags& v, int w, int h,
               int frames, const std::string& save_dir) {
  if (!glfwInit()) throw std::runtime_error("GLFW could not start (no display? use --headless)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GL_TRUE);
  GLFWwindow* window = glfwCreateWindow(w, h, "arsim-view", nullptr, nullptr);
  if (!window) {
    glfwTerminate();
    throw std::runtime_error("GLFW could not open an OpenGL 3.3 window");
  }
  glfwMakeContextCurrent(window);
  glfwSwapInterval(1);
  WindowInput input{&v};
  glfwSetWindowUserPointer(window, &input);
  glfwSetMouseButtonCallback(window, [](GLFWwindow* win, int button, int action, int) {
    auto* in = static_cast<WindowInput*>(glfwGetWindowUserPointer(win));
    if (button == GLFW_MOUSE_BUTTON_LEFT) {
      in->dragging = action == GLFW_PRESS;
      glfwGetCursorPos(win, &in->last_x, &in->last_y);
      if (in->dragging) in->view->mode = "orbit";
    }
  });
  glfwSetCursorPosCallback(window, [](GLFWwindow* win, double x, double y) {
    auto* in = static_cast<WindowInput*>(glfwGetWindowUserPointer(win));
    if (!in->dragging) return;
    in->view->yaw += float(x - in->last_x) * 0.01f;
    in->view->pitch = std::clamp(in->view->pitch + float(y - in->last_y) * 0.01f, -1.5f, 1.5f);
    in->last_x = x, in->last_y = y;
  });
  glfwSetScrollCallback(window, [](GLFWwindow* win, double, double dy) {
    auto* in = static_cast<WindowInput*>(glfwGetWindowUserPointer(win));
    in->view->distance = std::clamp(in->view->distance * float(std::pow(0.9, dy)), 0.2f, 50.0f);
    in->view->mode = "orbit";
  });
  glfwSetKeyCallback(window, [](GLFWwindow* win, int key, int, int action, int) {
    auto* in = static_cast<WindowInput*>(glfwGetWindowUserPointer(win));
    if (action != GLFW_PRESS) return;
    if (key == GLFW_KEY_C) in->view->mode = in->view->mode == "camera" ? "orbit" : "camera";
    if (key == GLFW_KEY_ESCAPE || key == GLFW_KEY_Q) glfwSetWindowShouldClose(win, 1);
  });
  std::cout << "drag: orbit, scroll: zoom, C: server camera / orbit, Esc: quit\n";
  {
    view::Renderer renderer(v.spheres);
    int saved = 0, shown = 0;
    while (!glfwWindowShouldClose(window) && (frames <= 0 || shown < frames)) {
      bool new_frame = false;
      for (int i = 0; i < 64; ++i) {  // everything that has arrived; a short wait when nothing has
        auto m = stream.receive(i == 0 ? 5 : 0);
        if (!m) break;
        new_frame = apply(scene, *m, feed) || new_frame;
      }
      shown += new_frame;
      int fw, fh;
      glfwGetFramebufferSize(window, &fw, &fh);
      glBindFramebuffer(GL_FRAMEBUFFER, 0);
      draw(renderer, scene, feed, v, fw, fh);
      if (new_frame && !save_dir.empty()) {
        std::vector<uint8_t> rgb(std::size_t(fw) * fh * 3), flipped(rgb.size());
        glPixelStorei(GL_PACK_ALIGNMENT, 1);
        glReadPixels(0, 0, fw, fh, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());
        for (int y = 0; y < fh; ++y)
          std::copy_n(&rgb[std::size_t(fh - 1 - y) * fw * 3], std::size_t(fw) * 3, &flipped[std::size_t(y) * fw * 3]);
        io::write_png_rgb8(frame_file(save_dir, saved++), fw, fh, flipped.data());
      }
      glfwSwapBuffers(window);
      glfwPollEvents();
    }
  }
  glfwDestroyWindow(window);
  glfwTerminate();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"arsim-view: watch an arsim-server's scene (fused mesh and virtual objects) from anywhere"};
  arsim::client::ConnectFlags connect;
  connect.add_to(app);
  bool headless = false, video = false;
  int frames = 0;
  std::string save_dir, latency_csv, size = "640x480";
  ViewFlags v;
  app.add_flag("--headless", headless, "no window: draw offscreen (EGL) and exit after --frames");
  app.add_option("--frames", frames, "frames (state, or pictures with --video) to draw, then exit (0 = until closed)");
  app.add_option("--save", save_dir, "write each drawn frame as DIR/frame_NNNNNN.png");
  app.add_option("--view", v.mode, "camera (the server's camera) or orbit")->check(CLI::IsMember({"camera", "orbit"}));
  app.add_option("--size", size, "image size WIDTHxHEIGHT (default 640x480)");
  app.add_option("--yaw", v.yaw, "orbit: radians about the scene's up axis");
  app.add_option("--pitch", v.pitch, "orbit: radians down from level");
  app.add_option("--distance", v.distance, "orbit: metres from the scene's centre");
  app.add_flag("--video", video, "show the server's decoded video (arsim-server --stream-video) instead of the state");
  app.add_option("--latency-csv", latency_csv,
                 "--video: write sequence,capture_ns,publish_ns,decoded_ns for each decoded picture (unix times)");
  app.add_flag("--spheres", v.spheres, "draw every particle as a sphere (debug) instead of meshes, sheets and fluid");
  CLI11_PARSE(app, argc, argv);
  int w = 0, h = 0;
  if (std::sscanf(size.c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16 || w > 8192 || h > 8192) {
    std::cerr << "arsim-view: --size: expected WIDTHxHEIGHT, e.g. 640x480\n";
    return 2;
  }
#ifndef ARSIM_VIEW_VIDEO
  if (video) {
    std::cerr << "arsim-view: --video: this build has no H.264 decoder (it needs FFmpeg's libavcodec at build time)\n";
    return 2;
  }
#endif
  if (!latency_csv.empty() && !video) {
    std::cerr << "arsim-view: --latency-csv: only with --video (it times the decoded pictures)\n";
    return 2;
  }
  if (headless && frames <= 0) {
    std::cerr << "arsim-view: --headless needs --frames N\n";
    return 2;
  }
  try {
    if (!save_dir.empty()) std::filesystem::create_directories(save_dir);
    zmq::context_t ctx(1);
    const auto options = connect.options();
    wire::CommandClient commands(ctx, options);
    const std::vector<wire::Topic> topics = video ? std::vector<wire::Topic>{wire::Topic::Header, wire::Topic::Video}
                                                  : std::vector<wire::Topic>{wire::Topic::Header, wire::Topic::State, wire::Topic::Mesh,
                                                                            wire::Topic::Objects};
    wire::StreamClient stream(ctx, options, topics);
    view::SceneState scene;
    scene.apply(stream.join(commands, connect.timeout_ms));
    std::unique_ptr<VideoFeed> feed;
    if (video) {
      feed = std::make_unique<VideoFeed>();
      if (!latency_csv.empty()) {
        feed->latency.open(latency_csv);
        if (!feed->latency) throw std::runtime_error("--latency-csv: cannot write " + latency_csv);
        feed->latency << "sequence,capture_ns,publish_ns,decoded_ns\n";
      }
      // Joined mid-GOP: ask for a keyframe to start decoding at.
      v1::Command key;
      key.mutable_request_keyframe();
      const v1::Reply r = commands.request(key, connect.timeout_ms);
      if (!r.ok()) throw std::runtime_error("the server sends no video: " + r.error().message());
    }
    spdlog::info("joined {}: {} mesh triangles, source {}", options.stream_endpoint, scene.mesh_triangles(),
                 scene.header().source());
    if (v.mode == "orbit" && !app.count("--distance")) {
      const auto& b = scene.header().scene_bounds();
      const float dx = b.max().x() - b.min().x(), dy = b.max().y() - b.min().y(), dz = b.max().z() - b.min().z();
      if (dx > 0) v.distance = 0.9f * std::sqrt(dx * dx + dy * dy + dz * dz);
    }
    return headless ? run_headless(stream, scene, feed.get(), v, w, h, frames, save_dir, connect.timeout_ms)
                    : run_window(stream, scene, feed.get(), v, w, h, frames, save_dir);
  } catch (const std::exception& e) {
    std::cerr << "arsim-view: " << e.what() << "\n";
    return 1;
  }
}
