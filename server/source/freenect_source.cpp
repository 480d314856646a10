#include "source/freenect_source.h"

#include <dlfcn.h>
#include <libfreenect.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <fstream>
#include <mutex>
#include <thread>

#include "source/file_source_util.h"
#include "source/kinect_depth_model.h"

namespace arsim::source {

namespace {

constexpr int kWidth = 640, kHeight = 480;

// The part of libfreenect's API the source uses, resolved at run time from
// whichever library (real or fakenect) the URI asks for.
struct FreenectApi {
  void* handle = nullptr;
  std::string path;
  int (*init)(freenect_context**, freenect_usb_context*) = nullptr;
  int (*shutdown)(freenect_context*) = nullptr;
  int (*num_devices)(freenect_context*) = nullptr;
  int (*open_device)(freenect_context*, freenect_device**, int) = nullptr;
  int (*close_device)(freenect_device*) = nullptr;
  void (*set_depth_callback)(freenect_device*, freenect_depth_cb) = nullptr;
  void (*set_video_callback)(freenect_device*, freenect_video_cb) = nullptr;
  int (*get_depth_mode_count)() = nullptr;
  freenect_frame_mode (*get_depth_mode)(int) = nullptr;
  freenect_frame_mode (*find_depth_mode)(freenect_resolution, freenect_depth_format) = nullptr;
  freenect_frame_mode (*find_video_mode)(freenect_resolution, freenect_video_format) = nullptr;
  int (*set_depth_mode)(freenect_device*, const freenect_frame_mode) = nullptr;
  int (*set_video_mode)(freenect_device*, const freenect_frame_mode) = nullptr;
  int (*start_depth)(freenect_device*) = nullptr;
  int (*start_video)(freenect_device*) = nullptr;
  int (*stop_depth)(freenect_device*) = nullptr;
  int (*stop_video)(freenect_device*) = nullptr;
  int (*process_events)(freenect_context*) = nullptr;

  // label: the source, which every message names first.
  static std::unique_ptr<FreenectApi> load(const std::string& label, const std::vector<std::string>& candidates) {
    auto api = std::make_unique<FreenectApi>();
    std::string errors;
    for (const auto& c : candidates) {
      // RTLD_LOCAL keeps the two libraries' identical symbol names apart.
      api->handle = ::dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL);
      if (api->handle) {
        api->path = c;
        break;
      }
      errors += std::string("\n  ") + ::dlerror();
    }
    if (!api->handle)
      throw SourceError(label + ": cannot load libfreenect (not installed? install libfreenect-dev, or pass "
                                "--freenect-lib):" + errors);
    auto sym = [&](auto& fn, const char* name) {
      fn = reinterpret_cast<std::decay_t<decltype(fn)>>(::dlsym(api->handle, name));
      if (!fn) throw SourceError(label + ": " + api->path + " is not libfreenect (missing symbol " + name + ")");
    };
    sym(api->init, "freenect_init");
    sym(api->shutdown, "freenect_shutdown");
    sym(api->num_devices, "freenect_num_devices");
    sym(api->open_device, "freenect_open_device");
    sym(api->close_device, "freenect_close_device");
    sym(api->set_depth_callback, "freenect_set_depth_callback");
    sym(api->set_video_callback, "freenect_set_video_callback");
    sym(api->get_depth_mode_count, "freenect_get_depth_mode_count");
    sym(api->get_depth_mode, "freenect_get_depth_mode");
    sym(api->find_depth_mode, "freenect_find_depth_mode");
    sym(api->find_video_mode, "freenect_find_video_mode");
    sym(api->set_depth_mode, "freenect_set_depth_mode");
    sym(api->set_video_mode, "freenect_set_video_mode");
    sym(api->start_depth, "freenect_start_depth");
    sym(api->start_video, "freenect_start_video");
    sym(api->stop_depth, "freenect_stop_depth");
    sym(api->stop_video, "freenect_stop_video");
    sym(api->process_events, "freenect_process_events");
    return api;
  }
  ~FreenectApi() {
    if (handle) ::dlclose(handle);
  }
};

struct CapturedFrame {
  bool end = false;
  std::string error;
  double timestamp = 0;
  std::vector<uint16_t> depth;
  std::vector<uint8_t> rgb;  // empty until the first colour frame
};

class FreenectSource final : public RgbdSource {
 public:
  FreenectSource(std::string label, bool live, std::vector<std::string> libs, std::string fakenect_dir,
                 const SourceOptions& o, KinectZeroPlane zp, int device_index, int expected_depth_frames,
                 std::vector<std::string> problems = {}, std::vector<std::string> temp_files = {})
      : label_(std::move(label)), live_(live), libs_(std::move(libs)), fakenect_dir_(std::move(fakenect_dir)),
        options_(o), model_(zp), device_index_(device_index), expected_(expected_depth_frames),
        problems_(std::move(problems)), temp_files_(std::move(temp_files)) {
    rgb_k_ = Intrinsics{525.0f, 525.0f, 319.5f, 239.5f, kWidth, kHeight};
    start();
  }
  ~FreenectSource() override {
    stop();
    // The private replay folder (last entry) and what it holds.
    for (const auto& f : temp_files_) ::remove(f.c_str());
  }

  std::string describe() const override {
    return label_ + " via " + api_->path + (registered_ ? " (depth registered by libfreenect)" :
                                                          " (raw 11-bit disparity, zero-plane model)");
  }
  Intrinsics intrinsics() const override {
    if (options_.intrinsics) return *options_.intrinsics;
    return registered_ ? rgb_k_ : model_.depth_intrinsics();
  }
  bool is_live() const override { return live_; }
  std::optional<int> frame_count() const override {
    return live_ ? std::nullopt : std::optional<int>(expected_);
  }

  SourceStep next() override {
    if (reported_problems_ < problems_.size()) return SourceStep::skipped(problems_[reported_problems_++]);
    CapturedFrame c;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return !queue_.empty() || stopping_; });
      if (queue_.empty()) return SourceStep::end();
      c = std::move(queue_.front());
      queue_.pop_front();
    }
    cv_.notify_all();
    if (c.end) {
      if (!c.error.empty()) throw SourceError(label_ + ": " + c.error);
      return SourceStep::end();
    }
    RgbdFrame f;
    f.index = index_++;
    f.timestamp = c.timestamp;
    f.intrinsics = intrinsics();
    const std::string what = label_ + " depth frame " + std::to_string(f.index);
    if (registered_) {
      f.depth.resize(c.depth.size());
      for (std::size_t i = 0; i < c.depth.size(); ++i) f.depth[i] = c.depth[i] * 0.001f;
      if (!c.rgb.empty()) {
        f.color.resize(c.rgb.size() / 3);
        std::memcpy(f.color.data(), c.rgb.data(), c.rgb.size());
      }
    } else {
      model_.convert(c.depth.data(), c.rgb.empty() ? nullptr : c.rgb.data(), rgb_k_, f.depth, f.color);
    }
    const std::string err = check_depth(f.depth, what, 1000.0);
    if (!err.empty()) return SourceStep::skipped(err);
    return SourceStep::of(std::move(f));
  }

  void rewind() override {
    if (live_) return;
    stop();
    queue_.clear();
    index_ = 0;
    reported_problems_ = 0;
    start();  // a fresh load of the library restarts its replay
  }

  void request_stop() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stopping_ = true;
    }
    cv_.notify_all();
  }

  uint64_t dropped_frames() const override { return dropped_.load(); }

 private:
  void start() {
    if (!fakenect_dir_.empty()) {
      ::setenv("FAKENECT_PATH", fakenect_dir_.c_str(), 1);
      ::setenv("FAKENECT_LOOP", "0", 1);  // newer fakenect loops by default
    }
    api_ = FreenectApi::load(label_, libs_);
    // freenect_init fails only where libusb cannot start.
    if (api_->init(&ctx_, nullptr) < 0)
      throw SourceError(label_ + ": freenect_init failed: cannot reach USB (libusb would not start; is /dev/bus/usb "
                                 "available here?)");
    const int n = api_->num_devices(ctx_);
    if (n <= device_index_) {
      api_->shutdown(ctx_);
      throw SourceError(label_ + ": no Kinect at index " + std::to_string(device_index_) + " (" + std::to_string(n) +
                        " found; is it plugged in and are the udev rules installed?)");
    }
    if (api_->open_device(ctx_, &dev_, device_index_) < 0) {
      api_->shutdown(ctx_);
      throw SourceError(label_ + ": cannot open Kinect " + std::to_string(device_index_) +
                        " (found, but its USB device would not open: in use by another program, or no permission; "
                        "are the udev rules installed?)");
    }
    // Prefer depth registered to colour in millimetres when the library
    // offers it; Debian's fakenect offers only raw 11-bit disparity.
    registered_ = false;
    for (int i = 0; i < api_->get_depth_mode_count(); ++i) {
      const freenect_frame_mode m = api_->get_depth_mode(i);
      if (m.is_valid && m.depth_format == FREENECT_DEPTH_REGISTERED && m.resolution == FREENECT_RESOLUTION_MEDIUM)
        registered_ = true;
    }
    const freenect_frame_mode dm = api_->find_depth_mode(
        FREENECT_RESOLUTION_MEDIUM, registered_ ? FREENECT_DEPTH_REGISTERED : FREENECT_DEPTH_11BIT);
    const freenect_frame_mode vm = api_->find_video_mode(FREENECT_RESOLUTION_MEDIUM, FREENECT_VIDEO_RGB);
    if (api_->set_depth_mode(dev_, dm) < 0 || api_->set_video_mode(dev_, vm) < 0)
      throw SourceError(label_ + ": cannot set 640x480 depth and RGB modes");
    api_->set_depth_callback(dev_, &FreenectSource::on_depth);
    api_->set_video_callback(dev_, &FreenectSource::on_video);
    if (api_->start_depth(dev_) < 0 || api_->start_video(dev_) < 0)
      throw SourceError(label_ + ": cannot start the depth and video streams");
    stopping_ = false;
    t0_ = std::chrono::steady_clock::now();
    thread_ = std::thread([this] { run(); });
  }

  void stop() {
    request_stop();
    if (thread_.joinable()) thread_.join();
    if (dev_) {
      api_->stop_depth(dev_);
      api_->stop_video(dev_);
      api_->close_device(dev_);
      dev_ = nullptr;
    }
    if (ctx_) {
      api_->shutdown(ctx_);
      ctx_ = nullptr;
    }
    api_.reset();
  }

  // The capture thread: libfreenect calls back from inside process_events.
  void run() {
    capturing_ = this;
    while (true) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (stopping_) break;
      }
      if (api_->process_events(ctx_) < 0) {
        push(CapturedFrame{true, live_ ? "freenect_process_events failed (device unplugged?)" : "", 0, {}, {}});
        break;
      }
    }
  }

  void push(CapturedFrame f) {
    std::unique_lock<std::mutex> lock(mutex_);
    if (live_) {
      // A live sensor must not stall: keep the newest frames, count the rest.
      while (queue_.size() >= 2) {
        queue_.pop_front();
        ++dropped_;
      }
    } else {
      // A recording is replayed losslessly: wait for the consumer.
      cv_.wait(lock, [&] { return queue_.size() < 2 || stopping_; });
      if (stopping_) return;
    }
    queue_.push_back(std::move(f));
    lock.unlock();
    cv_.notify_all();
  }

  static void on_depth(freenect_device*, void* data, uint32_t) {
    FreenectSource* self = capturing_;
    CapturedFrame f;
    f.timestamp = std::chrono::duration<double>(std::chrono::steady_clock::now() - self->t0_).count();
    const auto* px = static_cast<const uint16_t*>(data);
    f.depth.assign(px, px + kWidth * kHeight);
    f.rgb = self->latest_rgb_;
    self->push(std::move(f));
  }

  static void on_video(freenect_device*, void* data, uint32_t) {
    FreenectSource* self = capturing_;
    const auto* px = static_cast<const uint8_t*>(data);
    self->latest_rgb_.assign(px, px + kWidth * kHeight * 3);
  }

  // libfreenect calls back on the thread inside process_events: ours.
  static thread_local FreenectSource* capturing_;

  std::string label_;
  bool live_;
  std::vector<std::string> libs_;
  std::string fakenect_dir_;
  SourceOptions options_;
  KinectDepthModel model_;
  int device_index_;
  int expected_;
  std::vector<std::string> problems_;  // bad dump entries, reported as skipped frames first
  std::size_t reported_problems_ = 0;
  std::vector<std::string> temp_files_;
  Intrinsics rgb_k_;
  std::unique_ptr<FreenectApi> api_;
  freenect_context* ctx_ = nullptr;
  freenect_device* dev_ = nullptr;
  bool registered_ = false;
  std::thread thread_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<CapturedFrame> queue_;
  bool stopping_ = false;
  int index_ = 0;
  std::atomic<uint64_t> dropped_{0};  // written by the capture thread
  std::vector<uint8_t> latest_rgb_;  // touched only by the capture thread
  std::chrono::steady_clock::time_point t0_;
};

thread_local FreenectSource* FreenectSource::capturing_ = nullptr;

}  // namespace

std::vector<std::string> fakenect_library_candidates() {
  return {"/usr/lib/x86_64-linux-gnu/fakenect/libfreenect.so.0.5", "/usr/lib/x86_64-linux-gnu/fakenect/libfreenect.so",
          "/usr/lib/fakenect/libfreenect.so", "/usr/local/lib/fakenect/libfreenect.so"};
}

FakenectDumpCheck check_fakenect_dump(const std::string& dir) {
  const std::string index = join_path(dir, "INDEX.txt");
  std::ifstream f(index);
  if (!f) throw SourceError("fakenect:" + dir + ": cannot open " + index + " (not a fakenect-record dump)");
  FakenectDumpCheck out;
  std::string line;
  while (std::getline(f, line)) {
    if (line.empty()) continue;
    const std::string path = join_path(dir, line);
    const char type = line[0];
    struct stat st {};
    if (::stat(path.c_str(), &st) != 0) {
      out.problems.push_back(path + ": listed in INDEX.txt but missing");
      continue;
    }
    if (type == 'd' || type == 'r') {
      // "P5 640 480 65535\n" + 640*480*2 bytes, or "P6 640 480 255\n" + 640*480*3.
      const std::size_t payload = std::size_t(kWidth) * kHeight * (type == 'd' ? 2 : 3);
      std::ifstream img(path, std::ios::binary);
      std::string header;
      std::getline(img, header);
      const std::string magic = type == 'd' ? "P5" : "P6";
      if (header.rfind(magic, 0) != 0 || !img) {
        out.problems.push_back(path + ": corrupt frame (expected a " + magic + " header line)");
        continue;
      }
      const std::size_t have = std::size_t(st.st_size) - (header.size() + 1);
      if (have < payload) {
        out.problems.push_back(path + ": truncated frame (" + std::to_string(have) + " of " + std::to_string(payload) +
                               " bytes)");
        continue;
      }
      (type == 'd' ? out.depth_frames : out.color_frames)++;
    } else if (type != 'a') {
      out.problems.push_back(path + ": unknown entry type '" + std::string(1, type) + "'");
      continue;
    }
    out.good_lines.push_back(line);
  }
  return out;
}

std::unique_ptr<RgbdSource> open_kinect(int index, const SourceOptions& options) {
  std::vector<std::string> libs = options.freenect_library.empty()
                                      ? std::vector<std::string>{"libfreenect.so.0.5", "libfreenect.so"}
                                      : std::vector<std::string>{options.freenect_library};
  return std::make_unique<FreenectSource>("kinect:" + std::to_string(index), true, libs, "", options,
                                          KinectZeroPlane{}, index, 0);
}

std::unique_ptr<RgbdSource> open_fakenect(const std::string& dir, const SourceOptions& options) {
  if (!is_directory(dir)) throw SourceError("fakenect:" + dir + ": not a directory");
  FakenectDumpCheck check = check_fakenect_dump(dir);
  if (check.depth_frames == 0) throw SourceError("fakenect:" + dir + ": INDEX.txt lists no readable depth frames");
  std::string replay_dir = dir;
  std::vector<std::string> temp_files;
  if (!check.problems.empty()) {
    // Replay only the sound entries: a private folder with a filtered
    // INDEX.txt and links to the dump's files.
    char tmpl[] = "/tmp/arsim-fakenect-XXXXXX";
    if (!::mkdtemp(tmpl)) throw SourceError("fakenect:" + dir + ": cannot create a temporary folder");
    replay_dir = tmpl;
    std::ofstream idx(join_path(replay_dir, "INDEX.txt"));
    temp_files.push_back(join_path(replay_dir, "INDEX.txt"));
    for (const auto& l : check.good_lines) {
      idx << l << "\n";
      temp_files.push_back(join_path(replay_dir, l));
      const std::string target = join_path(dir, l);
      char real[4096];
      const std::string abs = ::realpath(target.c_str(), real) ? std::string(real) : target;
      if (::symlink(abs.c_str(), join_path(replay_dir, l).c_str()) != 0)
        throw SourceError("fakenect:" + dir + ": cannot link " + l + " into " + replay_dir);
    }
    temp_files.push_back(replay_dir);
  }
  KinectZeroPlane zp;
  read_fakenect_device_json(join_path(dir, "device.json"), zp);
  std::vector<std::string> libs = options.freenect_library.empty() ? fakenect_library_candidates()
                                                                   : std::vector<std::string>{options.freenect_library};
  return std::make_unique<FreenectSource>("fakenect:" + dir, false, libs, replay_dir, options, zp, 0,
                                          check.depth_frames, check.problems, temp_files);
}

}  // namespace arsim::source
