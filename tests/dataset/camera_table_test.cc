#include "dataset/camera_table.h"

#include <gtest/gtest.h>

#include <cmath>

namespace dmask {
namespace {

Pix3dSample Sample(const std::string& category, double azimuth, double focal_px) {
  Pix3dSample sample;
  sample.category = category;
  sample.angles = {azimuth, 15.0, -2.0};
  sample.width = 640;
  sample.height = 480;
  sample.focal_px = focal_px;
  sample.cx = 320;
  sample.cy = 240;
  sample.bbox[0] = 100;
  sample.bbox[1] = 50;
  sample.bbox[2] = 420;  // 320 px wide: half the larger side
  sample.bbox[3] = 250;
  return sample;
}

TEST(CameraTableTest, WritesTheSamplesWithARealLensAndReadsThemBack) {
  std::vector<Pix3dSample> samples = {Sample("bed", 350.5, 600), Sample("sofa", 20.25, 500),
                                      Sample("bed", 10, 1e6)};  // a focal length of metres
  samples.push_back(Sample("desk", 0, 600));
  samples.back().width = 0;  // no camera
  const std::string tsv = CameraTableTsv(samples, "test.json");
  EXPECT_NE(tsv.find("2 kept; left out 1 without camera or box and 1 with a field of view"),
            std::string::npos)
      << tsv;
  const absl::StatusOr<std::vector<CameraRow>> rows = ParseCameraTable(tsv, "t.tsv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 2u);
  EXPECT_EQ((*rows)[0].category, "bed");
  EXPECT_DOUBLE_EQ((*rows)[0].azimuth_deg, 350.5);
  EXPECT_DOUBLE_EQ((*rows)[0].elevation_deg, 15);
  EXPECT_DOUBLE_EQ((*rows)[0].inplane_deg, -2);
  EXPECT_NEAR((*rows)[0].fov_deg, 2 * std::atan(320.0 / 600) * 180 / M_PI, 0.01);
  EXPECT_DOUBLE_EQ((*rows)[0].fill, 0.5);
  EXPECT_NEAR((*rows)[0].aspect, 640.0 / 480, 1e-4);
  EXPECT_EQ((*rows)[1].category, "sofa");
}

TEST(CameraTableTest, BadRowsAndEmptyTablesAreNamed) {
  const absl::StatusOr<std::vector<CameraRow>> short_row =
      ParseCameraTable("# header\nchair\t1\t2\t3\t50\t0.4\n", "t.tsv");
  ASSERT_FALSE(short_row.ok());
  EXPECT_NE(short_row.status().message().find("t.tsv:2"), std::string::npos);
  EXPECT_FALSE(ParseCameraTable("chair\t1\t2\t3\t50\t1.5\t1\n", "t.tsv").ok());  // fill > 1
  EXPECT_FALSE(ParseCameraTable("chair\tnan\t2\t3\t50\t0.5\t1\n", "t.tsv").ok());
  const absl::StatusOr<std::vector<CameraRow>> empty = ParseCameraTable("# only\n", "e.tsv");
  ASSERT_FALSE(empty.ok());
  EXPECT_NE(empty.status().message().find("e.tsv"), std::string::npos);
  EXPECT_FALSE(ReadCameraTable("/nonexistent/cameras.tsv").ok());
}

}  // namespace
}  // namespace dmask
