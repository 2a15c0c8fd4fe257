#include "dataset/view_prior.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

CameraRow Row(const std::string& category, double azimuth, double elevation) {
  CameraRow row;
  row.category = category;
  row.azimuth_deg = azimuth;
  row.elevation_deg = elevation;
  return row;
}

TEST(ViewPriorTest, FavoursTheViewsTheTablePhotographs) {
  // Wardrobes seen from the front (azimuth near 0) and a little above.
  std::vector<CameraRow> rows;
  rows.reserve(21);
  for (int i = 0; i < 20; ++i) rows.push_back(Row("wardrobe", i % 2 == 0 ? 5 : 355, 12));
  rows.push_back(Row("chair", 180, -5));
  const absl::StatusOr<ViewPrior> prior = ViewPrior::Create(rows);
  ASSERT_TRUE(prior.ok()) << prior.status();
  EXPECT_FALSE(prior->empty());
  EXPECT_EQ(prior->Counts().at("wardrobe"), 20);
  EXPECT_EQ(prior->Counts().at("chair"), 1);
  const double front = prior->LogRatio("wardrobe", 2, 15);
  const double back = prior->LogRatio("wardrobe", 182, 15);
  EXPECT_GT(front, back);
  EXPECT_LT(prior->LogRatio("wardrobe", 182, -60), 0);  // an empty bin of each
  // By its definition: 24 azimuth bins of 15°, 18 elevation bins of 10°, one
  // pseudo-count each; the front bin holds 10 rows, the elevation bin 20.
  EXPECT_NEAR(front, std::log(11.0 / 44 * 24) + std::log(21.0 / 38 * 18), 1e-12);
  EXPECT_NEAR(back, std::log(1.0 / 44 * 24) + std::log(21.0 / 38 * 18), 1e-12);
  // Azimuths wrap; a category without rows has no preference.
  EXPECT_DOUBLE_EQ(prior->LogRatio("wardrobe", 2 - 360, 15), front);
  EXPECT_DOUBLE_EQ(prior->LogRatio("wardrobe", 362, 15), front);
  EXPECT_EQ(prior->LogRatio("lamp", 0, 0), 0);
  EXPECT_EQ(ViewPrior().LogRatio("wardrobe", 0, 0), 0);
  EXPECT_TRUE(ViewPrior().empty());
}

TEST(ViewPriorTest, OptionsAndFilesAreChecked) {
  ViewPriorOptions options;
  options.azimuth_step = 7;  // does not divide 360
  EXPECT_FALSE(ViewPrior::Create({Row("bed", 0, 0)}, options).ok());
  options = ViewPriorOptions();
  options.elevation_step = 0;
  EXPECT_FALSE(options.Check().ok());
  options = ViewPriorOptions();
  options.pseudo_count = 0;
  EXPECT_FALSE(options.Check().ok());
  EXPECT_TRUE(ViewPriorOptions().Check().ok());

  testing::TempDir dir;
  const std::string path = dir / "cameras.tsv";
  std::ofstream(path) << "bed\t10\t20\t0\t50\t0.5\t1.3\nbed\t20\tx\t0\t50\t0.5\t1.3\n";
  const absl::StatusOr<ViewPrior> bad = ViewPrior::Read(path);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find(path + ":2"), std::string::npos) << bad.status();
  std::ofstream(path) << "bed\t10\t20\t0\t50\t0.5\t1.3\n";
  const absl::StatusOr<ViewPrior> good = ViewPrior::Read(path);
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_GT(good->LogRatio("bed", 14, 25), good->LogRatio("bed", 200, 25));
}

}  // namespace
}  // namespace dmask
