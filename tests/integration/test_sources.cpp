// Every RGB-D source on real recordings, and every input error with its message.
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "media/image_io.h"
#include "source/capture.h"
#include "source/freenect_source.h"
#include "source/seven_scenes_source.h"
#include "source/source.h"
#include "test_util.h"

using namespace arsim;
using namespace arsim::source;
using Kind = SourceStep::Kind;

namespace {

std::string open_error(const std::string& uri, const SourceOptions& options = {}) {
  try {
    open_source(uri, options);
  } catch (const SourceError& e) {
    return e.what();
  }
  return "";
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

void write_depth(const std::string& path, uint16_t value, int w = 640, int h = 480) {
  std::vector<uint16_t> d(w * h, value);
  io::write_png_gray16(path, w, h, d.data());
}

void write_rgb(const std::string& path) {
  std::vector<uint8_t> c(640 * 480 * 3, 90);
  io::write_png_rgb8(path, 640, 480, c.data());
}

}  // namespace

TEST(Sources, UnknownSchemesAndMissingFoldersAreNamed) {
  EXPECT_TRUE(contains(open_error("webcam:0"), "unknown scheme 'webcam'"));
  EXPECT_TRUE(contains(open_error("tum:/no/such/dir"), "tum:/no/such/dir: not a directory"));
  EXPECT_TRUE(contains(open_error("7scenes:/no/such/dir"), "not a directory"));
  EXPECT_TRUE(contains(open_error("fakenect:/no/such/dir"), "not a directory"));
  EXPECT_TRUE(contains(open_error("synthetic:attic"), "no built-in scene of that name (known: room)"));
  EXPECT_TRUE(contains(open_error("kinect:x"), "kinect index must be a non-negative integer"));
  EXPECT_TRUE(contains(open_error("tum"), "expected SCHEME:ARGUMENT"));
}

// Every way kinect:N fails to open names the source and why. Without a Kinect
// plugged in (a test machine), libfreenect finds none, or cannot reach USB at
// all; which one depends on the machine, and either says so.
TEST(Sources, KinectWithoutADeviceSaysSo) {
  const std::string e = open_error("kinect:0");
  EXPECT_TRUE(contains(e, "kinect:0: ")) << e;
  EXPECT_TRUE(contains(e, "no Kinect at index 0 (0 found") || contains(e, "cannot reach USB")) << e;
  const std::string third = open_error("kinect:2");
  EXPECT_TRUE(contains(third, "kinect:2: no Kinect at index 2 (") || contains(third, "kinect:2: freenect_init failed"))
      << third;
}

TEST(Sources, KinectWithoutTheLibrarySaysSo) {
  SourceOptions o;
  o.freenect_library = "/no/such/libfreenect.so";
  const std::string missing = open_error("kinect:0", o);
  EXPECT_TRUE(contains(missing, "kinect:0: cannot load libfreenect (not installed?")) << missing;
  EXPECT_TRUE(contains(missing, "/no/such/libfreenect.so")) << missing;  // dlopen's own reason
  // A library that is not libfreenect at all.
  o.freenect_library = "libc.so.6";
  const std::string wrong = open_error("kinect:0", o);
  EXPECT_TRUE(contains(wrong, "kinect:0: libc.so.6 is not libfreenect (missing symbol freenect_init)")) << wrong;
}

TEST(TumSource, ReadsTheFr2DeskSubset) {
  ARSIM_REQUIRE_DATASET(dir, "tum_fr2_desk_50");
  auto src = open_source("tum:" + dir);
  EXPECT_EQ(src->frame_count(), 50);
  const Intrinsics k = src->intrinsics();
  EXPECT_FLOAT_EQ(k.fx, 520.9f);  // fr2 guessed from the folder name
  EXPECT_FALSE(src->is_live());
  EXPECT_EQ(src->ground_truth().size(), 50u);
  int frames = 0;
  for (SourceStep s = src->next(); s.kind != Kind::End; s = src->next()) {
    ASSERT_EQ(s.kind, Kind::Frame) << s.reason;
    EXPECT_EQ(s.frame.depth.size(), 640u * 480u);
    EXPECT_EQ(s.frame.color.size(), 640u * 480u);
    EXPECT_TRUE(s.frame.ground_truth.has_value());
    ++frames;
  }
  EXPECT_EQ(frames, 50);
  src->rewind();
  EXPECT_EQ(src->next().frame.index, 0);
}

TEST(TumSource, BadFramesAreSkippedWithTheirFileNamed) {
  test::TempDir tmp;
  std::filesystem::create_directories(tmp.file("depth"));
  std::filesystem::create_directories(tmp.file("rgb"));
  std::string depth_txt = "# depth maps\n", rgb_txt = "# color images\n";
  const char* names[] = {"ok", "missing", "corrupt", "eightbit", "empty", "scale"};
  for (int i = 0; i < 6; ++i) {
    const std::string t = std::to_string(10 + i) + ".0";
    depth_txt += t + " depth/" + names[i] + ".png\n";
    rgb_txt += t + " rgb/" + names[i] + ".png\n";
    write_rgb(tmp.file(std::string("rgb/") + names[i] + ".png"));
  }
  test::write_text(tmp.file("depth.txt"), depth_txt);
  test::write_text(tmp.file("rgb.txt"), rgb_txt);
  write_depth(tmp.file("depth/ok.png"), 7500);  // 1.5 m
  write_depth(tmp.file("depth/corrupt.png"), 7500);
  const std::string png = test::read_text(tmp.file("depth/corrupt.png"));
  test::write_text(tmp.file("depth/corrupt.png"), png.substr(0, png.size() / 3));
  std::vector<uint8_t> gray(640 * 480 * 3, 50);
  io::write_png_rgb8(tmp.file("depth/eightbit.png"), 640, 480, gray.data());
  write_depth(tmp.file("depth/empty.png"), 0);
  write_depth(tmp.file("depth/scale.png"), 150);  // 3 cm at 5000 units/m: a wrong scale

  auto src = open_source("tum:" + tmp.path());
  SourceStep s = src->next();
  ASSERT_EQ(s.kind, Kind::Frame) << s.reason;
  EXPECT_NEAR(s.frame.depth[1000], 1.5f, 1e-6f);
  const char* expected[] = {"missing.png: cannot open", "corrupt.png: corrupt PNG", "eightbit.png: wrong depth format",
                            "empty.png: no valid depth pixels", "scale.png: depth scale looks wrong"};
  for (const char* e : expected) {
    s = src->next();
    ASSERT_EQ(s.kind, Kind::Skipped) << e;
    EXPECT_TRUE(contains(s.reason, e)) << s.reason;
  }
  EXPECT_EQ(src->next().kind, Kind::End);
}

TEST(TumSource, MissingIndexFilesAreNamed) {
  test::TempDir tmp;
  EXPECT_TRUE(contains(open_error("tum:" + tmp.path()), "depth.txt: cannot open"));
  test::write_text(tmp.file("depth.txt"), "1.0 depth/a.png\n");
  test::write_text(tmp.file("rgb.txt"), "# nothing\n");
  EXPECT_TRUE(contains(open_error("tum:" + tmp.path()), "rgb.txt: lists no frames"));
  test::write_text(tmp.file("rgb.txt"), "1.0\n");
  EXPECT_TRUE(contains(open_error("tum:" + tmp.path()), "rgb.txt:1: expected 'timestamp filename'"));
}

TEST(SevenScenesSource, ReadsTheRedKitchenSubset) {
  ARSIM_REQUIRE_DATASET(dir, "7scenes_redkitchen_0000_0299");
  auto src = open_source("7scenes:" + dir);
  EXPECT_EQ(src->frame_count(), 300);
  EXPECT_FLOAT_EQ(src->intrinsics().fx, 585.0f);
  const auto gt = src->ground_truth();
  ASSERT_EQ(gt.size(), 300u);
  const Rigid3 p0 = read_seven_scenes_pose(dir + "/frame-000000.pose.txt");
  EXPECT_NEAR(p0.t.x, -0.3404563f, 1e-6f);
  SourceStep s = src->next();
  ASSERT_EQ(s.kind, Kind::Frame) << s.reason;
  EXPECT_NEAR(s.frame.timestamp, 0.0, 1e-12);
  int valid = 0;
  for (float d : s.frame.depth) valid += d > 0;
  EXPECT_GT(valid, 200000);  // 65535 and 0 are invalid, the rest millimetres
  EXPECT_EQ(src->next().frame.timestamp, 1.0 / 30.0);
}

TEST(SevenScenesSource, BadFilesAreNamed) {
  test::TempDir tmp;
  EXPECT_TRUE(contains(open_error("7scenes:" + tmp.path()), "no frame-NNNNNN.depth.png files"));
  write_depth(tmp.file("frame-000000.depth.png"), 1500);
  write_rgb(tmp.file("frame-000000.color.jpg"));  // a PNG under a .jpg name is read by its signature
  test::write_text(tmp.file("frame-000000.pose.txt"), "1 0 0 0\n0 1 0 0\n0 0 1\n");
  write_depth(tmp.file("frame-000001.depth.png"), 65535);
  auto src = open_source("7scenes:" + tmp.path());
  SourceStep s = src->next();
  ASSERT_EQ(s.kind, Kind::Skipped);
  EXPECT_TRUE(contains(s.reason, "frame-000000.pose.txt: expected 16 finite numbers")) << s.reason;
  s = src->next();
  ASSERT_EQ(s.kind, Kind::Skipped);
  EXPECT_TRUE(contains(s.reason, "frame-000001.depth.png: no valid depth pixels")) << s.reason;
}

TEST(FakenectSource, ReplaysEveryDepthFrameThroughLibfreenect) {
  ARSIM_REQUIRE_DATASET(dir, "fakenect_planes");
  bool have_lib = false;
  for (const auto& p : fakenect_library_candidates()) have_lib |= ::access(p.c_str(), R_OK) == 0;
  if (!have_lib) GTEST_SKIP() << "libfreenect's fakenect library is not installed (deploy/setup.sh installs it)";
  auto src = open_source("fakenect:" + dir);
  EXPECT_EQ(src->frame_count(), 36);
  EXPECT_TRUE(contains(src->describe(), "fakenect/libfreenect"));
  int frames = 0, with_color = 0;
  for (SourceStep s = src->next(); s.kind != Kind::End; s = src->next()) {
    ASSERT_EQ(s.kind, Kind::Frame) << s.reason;
    std::vector<float> d = s.frame.depth;
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    EXPECT_GT(d[d.size() / 2], 0.5f);  // whiteboard and walls about 1-3 m away
    EXPECT_LT(d[d.size() / 2], 4.0f);
    with_color += !s.frame.color.empty();
    ++frames;
  }
  EXPECT_EQ(frames, 36);
  EXPECT_GE(with_color, 35);  // the first depth frame may arrive before any colour
}

TEST(FakenectSource, DamagedDumpIsReplayedWithoutItsBadEntries) {
  ARSIM_REQUIRE_DATASET(dir, "fakenect_planes");
  bool have_lib = false;
  for (const auto& p : fakenect_library_candidates()) have_lib |= ::access(p.c_str(), R_OK) == 0;
  if (!have_lib) GTEST_SKIP() << "libfreenect's fakenect library is not installed";
  // A dump of the first entries with one depth frame missing and one cut short.
  test::TempDir tmp;
  const std::string index = test::read_text(dir + "/INDEX.txt");
  std::istringstream lines(index);
  std::string line, kept;
  int depth_seen = 0;
  while (std::getline(lines, line) && depth_seen < 6) {
    if (line.empty()) continue;
    if (line[0] == 'd') ++depth_seen;
    kept += line + "\n";
    if (line[0] == 'd' && depth_seen == 2) continue;  // listed but absent
    if (line[0] == 'd' && depth_seen == 4) {
      const std::string data = test::read_text(dir + "/" + line);
      test::write_text(tmp.file(line), data.substr(0, data.size() / 2));
      continue;
    }
    std::filesystem::create_symlink(std::filesystem::absolute(dir + "/" + line), tmp.file(line));
  }
  test::write_text(tmp.file("INDEX.txt"), kept);
  auto src = open_source("fakenect:" + tmp.path());
  int frames = 0;
  std::vector<std::string> skipped;
  for (SourceStep s = src->next(); s.kind != Kind::End; s = src->next()) {
    if (s.kind == Kind::Skipped) skipped.push_back(s.reason);
    else ++frames;
  }
  EXPECT_EQ(frames, 4);
  ASSERT_EQ(skipped.size(), 2u);
  EXPECT_TRUE(contains(skipped[0], "listed in INDEX.txt but missing")) << skipped[0];
  EXPECT_TRUE(contains(skipped[1], "truncated frame")) << skipped[1];
}

TEST(FakenectSource, NotADumpIsNamed) {
  test::TempDir tmp;
  EXPECT_TRUE(contains(open_error("fakenect:" + tmp.path()), "INDEX.txt (not a fakenect-record dump)"));
}

TEST(SyntheticSource, KnowsItsTrajectoryAndLength) {
  SourceOptions o;
  o.synthetic_frames = 3;
  auto src = open_source("synthetic:room", o);
  EXPECT_EQ(src->frame_count(), 3);
  const auto gt = src->ground_truth();
  ASSERT_EQ(gt.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    SourceStep s = src->next();
    ASSERT_EQ(s.kind, Kind::Frame);
    ASSERT_TRUE(s.frame.ground_truth);
    EXPECT_EQ(norm(s.frame.ground_truth->t - gt[i].pose.t), 0.0f);
    EXPECT_NEAR(s.frame.timestamp, i / 30.0, 1e-12);
  }
  EXPECT_EQ(src->next().kind, Kind::End);
}

// Capture apart from processing: a source three times faster than its reader
// (the synthetic room replayed at its 30 Hz) hands the reader the newest
// frame, never a queue of old ones.
TEST(CapturedSource, AReaderSlowerThanThePaceGetsTheNewestFrameAndTheRestAreCountedDropped) {
  constexpr int kFrames = 45;
  SourceOptions o;
  o.synthetic_frames = kFrames;
  o.intrinsics = Intrinsics{131.25f, 131.25f, 79.5f, 59.5f, 160, 120};  // rendered well within its 33 ms
  CapturedSource src(open_source("synthetic:room", o));
  int read = 0, first_index = -1, last_index = -1;
  uint64_t first_stamp = 0, last_stamp = 0;
  double oldest_ms = 0;
  for (SourceStep s; (s = src.next()).kind != Kind::End;) {
    ASSERT_EQ(s.kind, Kind::Frame);
    oldest_ms = std::max(oldest_ms, double(unix_now_ns() - s.frame.received_unix_ns) * 1e-6);
    EXPECT_GT(s.frame.index, last_index);
    if (first_index < 0) first_index = s.frame.index, first_stamp = s.frame.received_unix_ns;
    last_index = s.frame.index, last_stamp = s.frame.received_unix_ns;
    ++read;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the busy pipeline
  }
  EXPECT_EQ(read + int(src.dropped_frames()), kFrames);
  EXPECT_EQ(last_index, kFrames - 1);  // the last frame is not lost to the end
  // About two frames of three are replaced while the reader sleeps.
  EXPECT_GE(int(src.dropped_frames()), kFrames / 2);
  // The frame taken waited at most until the next would have replaced it:
  // one period of the capture (30 Hz, or the time a frame takes to render
  // where that is longer), where a queue would hand over frames a second old.
  const double period_ms = double(last_stamp - first_stamp) * 1e-6 / std::max(1, last_index - first_index);
  std::printf("%d of %d frames read, %d dropped; the oldest taken %.1f ms after its capture (period %.1f ms)\n", read,
              kFrames, int(src.dropped_frames()), oldest_ms, period_ms);
  EXPECT_LE(oldest_ms, 2 * std::max(period_ms, 1000.0 / 30)) << "capture period " << period_ms << " ms";
  src.rewind();
  EXPECT_EQ(src.next().frame.index, 0);
}
