#include <gtest/gtest.h>

#include <cmath>

#include "media/image_io.h"
#include "io/ply.h"
#include "io/trajectory.h"
#include "test_util.h"

using namespace arsim;

TEST(Trajectory, TumFormatRoundTrip) {
  test::TempDir tmp;
  std::vector<io::StampedPose> in;
  for (int i = 0; i < 5; ++i) {
    io::StampedPose p;
    p.timestamp = 1311868164.363181 + i * 0.033;
    p.pose.R = test::rotation(Vec3{0.1f, 1.0f, 0.3f * i}, 0.2f * i);
    p.pose.t = Vec3{0.1f * i, -1.4f, 1.47f};
    in.push_back(p);
  }
  io::write_tum_trajectory(tmp.file("t.txt"), in);
  const auto out = io::read_tum_trajectory(tmp.file("t.txt"));
  ASSERT_EQ(out.size(), in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    EXPECT_NEAR(out[i].timestamp, in[i].timestamp, 1e-6);
    EXPECT_NEAR(norm(out[i].pose.t - in[i].pose.t), 0.0f, 1e-6f);
    for (int k = 0; k < 9; ++k) EXPECT_NEAR(out[i].pose.R.m[k], in[i].pose.R.m[k], 1e-6f);
  }
}

TEST(Trajectory, BadLinesAreRefusedWithTheirLineNumber) {
  test::TempDir tmp;
  test::write_text(tmp.file("bad.txt"), "# comment\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n");
  try {
    io::read_tum_trajectory(tmp.file("bad.txt"));
    FAIL() << "no error";
  } catch (const io::TrajectoryError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.txt:3"), std::string::npos) << e.what();
  }
  test::write_text(tmp.file("zero.txt"), "1.0 0 0 0 0 0 0 0\n");
  EXPECT_THROW(io::read_tum_trajectory(tmp.file("zero.txt")), io::TrajectoryError);
  EXPECT_THROW(io::read_tum_trajectory(tmp.file("missing.txt")), io::TrajectoryError);
}

TEST(Ply, RoundTripKeepsGeometryColourAndNormals) {
  test::TempDir tmp;
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 1, 0}, {1, 0, 0}};
  m.colors = {{255, 0, 0}, {0, 255, 0}, {0, 0, 255}, {9, 8, 7}};
  m.indices = {0, 1, 2, 0, 2, 3};
  io::write_ply(tmp.file("m.ply"), m);
  const std::string header = test::read_text(tmp.file("m.ply")).substr(0, 40);
  EXPECT_EQ(header.rfind("ply\nformat binary_little_endian 1.0", 0), 0u);
  const Mesh r = io::read_ply(tmp.file("m.ply"));
  ASSERT_EQ(r.positions.size(), 4u);
  EXPECT_EQ(r.indices, m.indices);
  EXPECT_EQ(r.colors[3].r, 9);
  EXPECT_EQ(r.colors[3].b, 7);
  EXPECT_EQ(r.normals[3].x, 1.0f);
  EXPECT_EQ(r.positions[3].z, 1.0f);
}

TEST(Ply, TruncatedFileIsRefused) {
  test::TempDir tmp;
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.indices = {0, 1, 2};
  io::write_ply(tmp.file("m.ply"), m);
  const std::string s = test::read_text(tmp.file("m.ply"));
  test::write_text(tmp.file("cut.ply"), s.substr(0, s.size() - 5));
  EXPECT_THROW(io::read_ply(tmp.file("cut.ply")), io::PlyError);
}

TEST(Png, SixteenBitDepthRoundTripInHostOrder) {
  test::TempDir tmp;
  std::vector<uint16_t> d(8 * 4);
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = uint16_t(i * 2047 + 3);
  io::write_png_gray16(tmp.file("d.png"), 8, 4, d.data());
  const io::Image img = io::read_png(tmp.file("d.png"));
  EXPECT_EQ(img.width, 8);
  EXPECT_EQ(img.height, 4);
  EXPECT_EQ(img.bit_depth, 16);
  EXPECT_EQ(img.channels, 1);
  EXPECT_EQ(img.data16, d);
}

TEST(Png, CorruptAndMissingFilesNameTheFile) {
  test::TempDir tmp;
  std::vector<uint8_t> rgb(16 * 16 * 3, 128);
  io::write_png_rgb8(tmp.file("ok.png"), 16, 16, rgb.data());
  const std::string s = test::read_text(tmp.file("ok.png"));
  test::write_text(tmp.file("cut.png"), s.substr(0, s.size() / 2));
  test::write_text(tmp.file("text.png"), "hello");
  for (const char* name : {"cut.png", "text.png", "none.png"}) {
    try {
      io::read_image(tmp.file(name));
      FAIL() << name << " read without error";
    } catch (const io::ImageError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}
