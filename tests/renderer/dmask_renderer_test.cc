#include "renderer/dmask_renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "renderer/mask.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::MakeBox;
using testing::MakeIcosphere;
using testing::MakeSymmetricChair;

// Normalizes like import does.
TriangleMesh Normalized(TriangleMesh mesh) {
  ApplyNormalization(ComputeNormalization(mesh), &mesh);
  return mesh;
}

cv::Mat1b Render(const TriangleMesh& mesh, double azimuth, double elevation,
                 const DMaskOptions& options = {}) {
  auto caster = RayCaster::Create(mesh);
  EXPECT_TRUE(caster.ok()) << caster.status();
  DMaskRenderer renderer(options);
  std::vector<uint8_t> packed(options.mask_bytes());
  renderer.RenderView(**caster, mesh, azimuth, elevation, packed.data());
  return UnpackMask(packed.data(), options.mask_size);
}

// Area of the convex polygon `polygon` inside the unit pixel [x, x+1]×[y, y+1].
double CoverageOfPixel(const std::vector<cv::Point2d>& polygon, int x, int y) {
  std::vector<cv::Point2d> clipped = polygon;
  auto clip = [&clipped](auto inside, auto intersect) {
    std::vector<cv::Point2d> out;
    for (size_t i = 0; i < clipped.size(); ++i) {
      const cv::Point2d& a = clipped[i];
      const cv::Point2d& b = clipped[(i + 1) % clipped.size()];
      const bool a_in = inside(a), b_in = inside(b);
      if (a_in) out.push_back(a);
      if (a_in != b_in) out.push_back(intersect(a, b));
    }
    clipped = out;
  };
  const double bounds[4] = {double(x), double(x + 1), double(y), double(y + 1)};
  for (int side = 0; side < 4 && !clipped.empty(); ++side) {
    const bool is_x = side < 2;
    const double limit = bounds[side];
    const bool keep_greater = side % 2 == 0;
    clip(
        [&](const cv::Point2d& p) {
          const double v = is_x ? p.x : p.y;
          return keep_greater ? v >= limit : v <= limit;
        },
        [&](const cv::Point2d& a, const cv::Point2d& b) {
          const double t = is_x ? (limit - a.x) / (b.x - a.x) : (limit - a.y) / (b.y - a.y);
          return a + t * (b - a);
        });
  }
  double area = 0;
  for (size_t i = 0; i < clipped.size(); ++i) {
    const cv::Point2d& a = clipped[i];
    const cv::Point2d& b = clipped[(i + 1) % clipped.size()];
    area += a.x * b.y - b.x * a.y;
  }
  return std::abs(area) / 2;
}

// The spec's D-mask of a convex mesh, derived independently of the renderer:
// the filled convex hull of the projected vertices, cropped and resampled by
// exact pixel coverage. Also returns the hull in mask pixels.
cv::Mat1b ExpectedConvexMask(const TriangleMesh& mesh, double azimuth, double elevation,
                             const DMaskOptions& options, std::vector<cv::Point2f>* hull_pixels) {
  const CameraFrame camera = CameraFrame::Spec(azimuth, elevation, options.distance);
  std::vector<cv::Point2d> projected;
  for (const auto& vertex : mesh.vertices) {
    const Eigen::Vector3d q = vertex.cast<double>() - camera.position;
    const double z = q.dot(camera.forward);
    projected.emplace_back(q.dot(camera.right) / z, q.dot(camera.up) / z);
  }
  double x_low = 1e9, x_high = -1e9, y_low = 1e9, y_high = -1e9;
  for (const auto& p : projected) {
    x_low = std::min(x_low, p.x);
    x_high = std::max(x_high, p.x);
    y_low = std::min(y_low, p.y);
    y_high = std::max(y_high, p.y);
  }
  const double side = std::max(x_high - x_low, y_high - y_low);
  const double left = (x_low + x_high) / 2 - side / 2;
  const double top = (y_low + y_high) / 2 + side / 2;
  const int size = options.mask_size;
  std::vector<cv::Point2f> in_pixels;
  in_pixels.reserve(projected.size());
  for (const auto& p : projected) {
    in_pixels.emplace_back(static_cast<float>((p.x - left) / side * size),
                           static_cast<float>((top - p.y) / side * size));
  }
  cv::convexHull(in_pixels, *hull_pixels);
  const std::vector<cv::Point2d> polygon(hull_pixels->begin(), hull_pixels->end());
  cv::Mat1b expected(size, size, uint8_t{0});
  for (int row = 0; row < size; ++row) {
    for (int column = 0; column < size; ++column) {
      if (CoverageOfPixel(polygon, column, row) >= 0.5) expected(row, column) = 255;
    }
  }
  return expected;
}

// Every pixel where `actual` and `expected` differ lies within a pixel of the
// hull's border; returns how many differ.
int CheckAgainstHull(const cv::Mat1b& actual, const cv::Mat1b& expected,
                     const std::vector<cv::Point2f>& hull, const std::string& where) {
  int differing = 0;
  for (int row = 0; row < actual.rows; ++row) {
    for (int column = 0; column < actual.cols; ++column) {
      if (actual(row, column) == expected(row, column)) continue;
      ++differing;
      const double distance =
          std::abs(cv::pointPolygonTest(hull, cv::Point2f(column + 0.5f, row + 0.5f), true));
      EXPECT_LE(distance, 1.0) << where << ": pixel (" << column << ", " << row
                               << ") differs far from the border";
    }
  }
  return differing;
}

TEST(DMaskRendererTest, CubeSeenHeadOnFillsTheSquareCrop) {
  const TriangleMesh cube = Normalized(MakeBox({1, 1, 1}));
  const cv::Mat1b mask = Render(cube, 0, 0);
  EXPECT_EQ(cv::countNonZero(mask), 128 * 128);
}

TEST(DMaskRendererTest, CubeSeenHeadOnIsASquareOfTheExpectedSizeUncropped) {
  const TriangleMesh cube = Normalized(MakeBox({1, 1, 1}));
  auto caster = RayCaster::Create(cube);
  ASSERT_TRUE(caster.ok());
  const Intrinsics intrinsics = Intrinsics::FromVerticalFov(60, 200, 200);
  auto images = (*caster)->Render(CameraFrame::Spec(0, 0, 2.5), intrinsics, true);
  ASSERT_TRUE(images.ok()) << images.status();
  // Front face at z = -h, h = 1/sqrt(3); its half-width on the image plane
  // is h / (d - h), in pixels times fx.
  const double h = 1 / std::sqrt(3.0);
  const double half_width = h / (2.5 - h) * intrinsics.fx;
  const cv::Rect box = cv::boundingRect(images->silhouette);
  EXPECT_NEAR(box.width, 2 * half_width, 1.5);
  EXPECT_NEAR(box.height, 2 * half_width, 1.5);
  EXPECT_NEAR(box.x + box.width / 2.0, 100, 1.0);
  EXPECT_NEAR(cv::countNonZero(images->silhouette), box.area(), 2 * (box.width + box.height));
  // The front face is flat: depth d - h everywhere, normal toward the camera.
  const cv::Point centre(100, 100);
  EXPECT_NEAR(images->depth(centre), 2.5 - h, 1e-4);
  EXPECT_NEAR(images->normals(centre)[2], -1.0, 1e-5);
}

TEST(DMaskRendererTest, InPlaneAngleTurnsTheImageAboutItsCentre) {
  // A box wide in x: seen head-on it is wide; turned 90 degrees in plane, tall.
  const TriangleMesh box = Normalized(MakeBox({1.0f, 0.25f, 0.25f}));
  auto caster = RayCaster::Create(box);
  ASSERT_TRUE(caster.ok());
  const Intrinsics intrinsics = Intrinsics::FromVerticalFov(60, 160, 160);
  auto level = (*caster)->Render(CameraFrame::Spec(0, 0, 2.5, 0), intrinsics, false);
  auto turned = (*caster)->Render(CameraFrame::Spec(0, 0, 2.5, 90), intrinsics, false);
  ASSERT_TRUE(level.ok() && turned.ok());
  const cv::Rect a = cv::boundingRect(level->silhouette);
  const cv::Rect b = cv::boundingRect(turned->silhouette);
  EXPECT_GT(a.width, 3 * a.height);
  EXPECT_NEAR(b.width, a.height, 1);
  EXPECT_NEAR(b.height, a.width, 1);
  cv::Mat1b rotated;
  cv::rotate(level->silhouette, rotated, cv::ROTATE_90_CLOCKWISE);
  EXPECT_LE(cv::countNonZero(rotated != turned->silhouette), 2 * a.width);
  EXPECT_FALSE((*caster)->Render(CameraFrame::Spec(0, 0, 2.5), Intrinsics{}, false).ok());
}

TEST(DMaskRendererTest, AWindowRendersThePartOfTheViewItCovers) {
  const TriangleMesh chair = Normalized(MakeSymmetricChair());
  auto caster = RayCaster::Create(chair);
  ASSERT_TRUE(caster.ok());
  DMaskOptions options;
  options.mask_size = 64;
  DMaskRenderer renderer(options);
  renderer.Prepare(chair);
  const CameraFrame camera = CameraFrame::Spec(35, 20, 4.0, 5);
  std::vector<uint8_t> full(options.mask_bytes()), window(options.mask_bytes());
  renderer.RenderFrom(**caster, camera, full.data());
  const DMaskRenderer::ImageBox box = renderer.ProjectedBox(camera);
  const double side = std::max(box.x_high - box.x_low, box.y_high - box.y_low);
  const double left = 0.5 * (box.x_low + box.x_high - side);
  const double top = 0.5 * (box.y_low + box.y_high + side);
  // RenderFrom is the window on the centred square.
  renderer.RenderWindow(**caster, camera, left, top, side, window.data());
  EXPECT_EQ(full, window);
  // Half a square to the right: the view's right half, the rest empty.
  renderer.RenderWindow(**caster, camera, left + 0.5 * side, top, side, window.data());
  const cv::Mat1b whole = UnpackMask(full.data(), 64), shifted = UnpackMask(window.data(), 64);
  EXPECT_EQ(cv::countNonZero(shifted.colRange(32, 64)), 0);
  const int differ = cv::countNonZero(shifted.colRange(0, 32) != whole.colRange(32, 64));
  EXPECT_LE(differ, 8) << "of " << cv::countNonZero(whole.colRange(32, 64));
  EXPECT_GT(cv::countNonZero(shifted), 100);
}

TEST(DMaskRendererTest, SphereGivesADiscAtEveryView) {
  const TriangleMesh sphere = Normalized(MakeIcosphere(5));
  DMaskOptions options;
  const cv::Point2f centre(64, 64);
  for (int a = 0; a < options.grid.azimuth_bins; ++a) {
    for (int e = 0; e < options.grid.elevation_bins; ++e) {
      const cv::Mat1b mask =
          Render(sphere, options.grid.AzimuthCenter(a), options.grid.ElevationCenter(e));
      for (int row = 0; row < 128; ++row) {
        for (int column = 0; column < 128; ++column) {
          const double r = cv::norm(cv::Point2f(column + 0.5f, row + 0.5f) - centre);
          if (r < 63) {
            ASSERT_EQ(mask(row, column), 255) << "hole at " << column << "," << row;
          }
          if (r > 65) {
            ASSERT_EQ(mask(row, column), 0) << "outside at " << column << "," << row;
          }
        }
      }
    }
  }
}

TEST(DMaskRendererTest, ConvexMeshesMatchTheFilledHullOfTheirProjectedVertices) {
  std::mt19937 random(7);
  std::uniform_real_distribution<float> extent(0.05f, 1.0f);
  std::uniform_real_distribution<double> azimuth(0, 360), elevation(-20, 95), distance(1.5, 6);
  std::uniform_real_distribution<float> angle(0, 2 * M_PI);
  DMaskOptions options;
  int differing = 0;
  int pixels = 0;
  for (int trial = 0; trial < 24; ++trial) {
    TriangleMesh box = MakeBox({extent(random), extent(random), extent(random)});
    const Eigen::Matrix3f rotation = (Eigen::AngleAxisf(angle(random), Eigen::Vector3f::UnitX()) *
                                      Eigen::AngleAxisf(angle(random), Eigen::Vector3f::UnitY()))
                                         .toRotationMatrix();
    for (auto& vertex : box.vertices) vertex = rotation * vertex;
    box = Normalized(box);
    options.distance = distance(random);
    const double az = azimuth(random), el = elevation(random);
    std::vector<cv::Point2f> hull;
    const cv::Mat1b expected = ExpectedConvexMask(box, az, el, options, &hull);
    const cv::Mat1b actual = Render(box, az, el, options);
    differing += CheckAgainstHull(actual, expected, hull, "trial " + std::to_string(trial));
    pixels += 128 * 128;
  }
  // Border pixels are estimated from 16 samples; almost all agree exactly.
  EXPECT_LT(differing, pixels / 1000);
}

TEST(DMaskRendererTest, MirrorSymmetricModelGivesMirroredMasksAtOppositeAzimuths) {
  const TriangleMesh chair = Normalized(MakeSymmetricChair());
  for (const double azimuth : {20.0, 40.0, 75.0, 120.0, 160.0}) {
    for (const double elevation : {10.0, 30.0, 50.0}) {
      const cv::Mat1b left = Render(chair, azimuth, elevation);
      const cv::Mat1b right = Render(chair, 360 - azimuth, elevation);
      cv::Mat1b mirrored;
      cv::flip(right, mirrored, 1);
      EXPECT_LE(cv::countNonZero(left != mirrored), 4)
          << "azimuth " << azimuth << " elevation " << elevation;
      EXPECT_GT(cv::countNonZero(left != right), 50) << "the test model is not asymmetric enough";
    }
  }
}

TEST(DMaskRendererTest, AdaptiveSamplingAgreesWithFullSupersampling) {
  // Reference: every pixel sampled 8x8 (a 1024-pixel render box-filtered).
  const TriangleMesh chair = Normalized(MakeSymmetricChair());
  DMaskOptions big;
  big.mask_size = 1024;
  big.supersampling = 1;
  for (const double azimuth : {0.0, 35.0, 200.0}) {
    const cv::Mat1b fine = Render(chair, azimuth, 25, big);
    cv::Mat1f coverage;
    cv::resize(cv::Mat1f(fine / 255), coverage, cv::Size(128, 128), 0, 0, cv::INTER_AREA);
    const cv::Mat1b reference = coverage >= 0.5f;
    const cv::Mat1b actual = Render(chair, azimuth, 25);
    EXPECT_LE(cv::countNonZero(reference != actual), 40) << "azimuth " << azimuth;
  }
}

TEST(DMaskRendererTest, EveryRequiredBinCountRendersCentredMasks) {
  const TriangleMesh chair = Normalized(MakeSymmetricChair());
  for (const int azimuth_bins : {5, 9, 13}) {
    for (const int elevation_bins : {3, 5, 7}) {
      DMaskOptions options;
      options.grid.azimuth_bins = azimuth_bins;
      options.grid.elevation_bins = elevation_bins;
      options.mask_size = 64;
      std::vector<uint8_t> grid;
      ASSERT_TRUE(RenderDMaskGrid(chair, options, 2, &grid).ok());
      ASSERT_EQ(grid.size(), options.grid_bytes());
      for (int view = 0; view < options.grid.views(); ++view) {
        const cv::Mat1b mask = UnpackMask(grid.data() + view * options.mask_bytes(), 64);
        const cv::Rect box = cv::boundingRect(mask);
        // Tight and centred: the long side spans the mask, the short one is centred.
        EXPECT_TRUE(box.width == 64 || box.height == 64) << view;
        EXPECT_NEAR(box.x + box.width / 2.0, 32, 1.0) << view;
        EXPECT_NEAR(box.y + box.height / 2.0, 32, 1.0) << view;
      }
    }
  }
}

TEST(DMaskRendererTest, ParallelGridEqualsSerialViews) {
  const TriangleMesh chair = Normalized(MakeSymmetricChair());
  DMaskOptions options;
  std::vector<uint8_t> parallel;
  ASSERT_TRUE(RenderDMaskGrid(chair, options, 2, &parallel).ok());
  auto caster = RayCaster::Create(chair);
  ASSERT_TRUE(caster.ok());
  DMaskRenderer renderer(options);
  std::vector<uint8_t> serial(options.grid_bytes());
  renderer.RenderGrid(**caster, chair, serial.data());
  EXPECT_EQ(parallel, serial);
}

TEST(DMaskOptionsTest, RejectsBadValuesWithTheirName) {
  DMaskOptions options;
  options.distance = 0.5;
  EXPECT_NE(options.Check().message().find("distance"), std::string::npos);
  options = DMaskOptions();
  options.mask_size = 4;
  EXPECT_NE(options.Check().message().find("mask size"), std::string::npos);
  options = DMaskOptions();
  options.grid.azimuth_bins = 0;
  EXPECT_NE(options.Check().message().find("azimuth"), std::string::npos);
}

}  // namespace
}  // namespace dmask
