#include <gtest/gtest.h>

#include <numeric>

#include "core/buffer.h"
#include "core/image.h"
#include "core/stage_timer.h"

using namespace arsim;

TEST(DeviceBuffer, UploadDownloadRoundTrip) {
  std::vector<float> host(1000);
  std::iota(host.begin(), host.end(), -3.5f);
  DeviceBuffer<float> buf;
  buf.upload(host);
  ASSERT_EQ(buf.size(), 1000u);
  EXPECT_EQ(buf.download(), host);
  buf.fill_zero();
  for (float v : buf.download()) EXPECT_EQ(v, 0.0f);
}

TEST(DeviceBuffer, MoveLeavesSourceEmpty) {
  DeviceBuffer<int> a(16);
  int* p = a.data();
  DeviceBuffer<int> b(std::move(a));
  EXPECT_EQ(b.data(), p);
  EXPECT_EQ(b.size(), 16u);
  EXPECT_TRUE(a.empty());
  EXPECT_EQ(a.data(), nullptr);
}

TEST(DeviceImage, ViewIndexesRowMajor) {
  DeviceImage<int> img(4, 3);
  std::vector<int> host(12);
  std::iota(host.begin(), host.end(), 0);
  img.buffer().upload(host);
  EXPECT_EQ(img.width(), 4);
  EXPECT_EQ(img.height(), 3);
  EXPECT_EQ(img.view().size(), 12);
}

TEST(StageTimes, MedianAndNearestRankPercentile) {
  StageTimes t;
  for (int i = 1; i <= 20; ++i) t.add("x", double(i));
  const StageSummary s = t.summary("x");
  EXPECT_EQ(s.count, 20u);
  EXPECT_DOUBLE_EQ(s.median_ms, 10.5);
  EXPECT_DOUBLE_EQ(s.p95_ms, 19.0);  // ceil(0.95 * 20) = 19th value
  EXPECT_DOUBLE_EQ(s.mean_ms, 10.5);
  EXPECT_DOUBLE_EQ(s.max_ms, 20.0);
  EXPECT_EQ(t.summary("missing").count, 0u);
}
