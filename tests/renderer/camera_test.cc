#include "renderer/camera.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "renderer/mask.h"

namespace dmask {
namespace {

TEST(CameraTest, SpecFrameIsOrthonormalAndLooksAtTheOrigin) {
  for (const double azimuth : {0.0, 37.0, 90.0, 181.0, 359.0}) {
    for (const double elevation : {-10.0, 0.0, 45.0, 90.0}) {
      const CameraFrame camera = CameraFrame::Spec(azimuth, elevation, 2.5, 13.0);
      EXPECT_NEAR(camera.position.norm(), 2.5, 1e-12);
      EXPECT_NEAR((camera.forward + camera.position / 2.5).norm(), 0, 1e-12);
      EXPECT_NEAR(camera.up.norm(), 1, 1e-12);
      EXPECT_NEAR(camera.right.norm(), 1, 1e-12);
      EXPECT_NEAR(camera.up.dot(camera.forward), 0, 1e-12);
      EXPECT_NEAR(camera.right.dot(camera.up), 0, 1e-12);
      EXPECT_NEAR((camera.forward.cross(camera.up) - camera.right).norm(), 0, 1e-12);
    }
  }
}

TEST(CameraTest, AzimuthZeroLooksAtTheFrontWithPlusXOnTheLeft) {
  const CameraFrame front = CameraFrame::Spec(0, 0, 2.5);
  EXPECT_NEAR((front.position - Eigen::Vector3d(0, 0, -2.5)).norm(), 0, 1e-12);
  EXPECT_NEAR((front.right - Eigen::Vector3d(-1, 0, 0)).norm(), 0, 1e-12);  // +x is image-left
  EXPECT_NEAR((front.up - Eigen::Vector3d(0, 1, 0)).norm(), 0, 1e-12);
  // Azimuth grows from the front toward the object's left side (+x).
  EXPECT_GT(CameraFrame::Spec(90, 0, 2.5).position.x(), 2.4);
  EXPECT_GT(CameraFrame::Spec(0, 60, 2.5).position.y(), 2.0);
}

TEST(GridSpecTest, BinsAndCentresFollowTheSpec) {
  const GridSpec grid;  // 9 x 5
  EXPECT_DOUBLE_EQ(grid.AzimuthCenter(0), 0);
  EXPECT_DOUBLE_EQ(grid.AzimuthCenter(8), 320);
  EXPECT_EQ(grid.AzimuthBin(0), 0);
  EXPECT_EQ(grid.AzimuthBin(19.9), 0);
  EXPECT_EQ(grid.AzimuthBin(20.1), 1);
  EXPECT_EQ(grid.AzimuthBin(340.1), 0);  // bin 0 wraps around 0
  EXPECT_EQ(grid.AzimuthBin(-10), 0);
  EXPECT_EQ(grid.AzimuthBin(339.9), 8);
  EXPECT_DOUBLE_EQ(grid.ElevationCenter(0), 10);
  EXPECT_DOUBLE_EQ(grid.ElevationCenter(4), 90);
  EXPECT_EQ(grid.ElevationBin(-5), 0);
  EXPECT_EQ(grid.ElevationBin(19.99), 0);
  EXPECT_EQ(grid.ElevationBin(20), 1);
  EXPECT_EQ(grid.ElevationBin(99.9), 4);
  EXPECT_EQ(grid.ElevationBin(100), 4);
  EXPECT_EQ(grid.ElevationBin(140), 4);
  EXPECT_EQ(grid.ViewIndex(2, 3), 13);
  GridSpec thirteen{13, 7};
  EXPECT_EQ(thirteen.AzimuthBin(360.0 / 13 * 12), 12);
  EXPECT_FALSE(GridSpec({0, 5}).Check().ok());
}

TEST(GridSpecTest, OverlapRuleOfTheSpec) {
  const GridSpec nine;
  EXPECT_NEAR(nine.AzimuthOverlap(), 2.5, 1e-12);
  EXPECT_NEAR(GridSpec({5, 5}).AzimuthOverlap(), 9.0, 1e-12);
  EXPECT_NEAR(GridSpec({13, 5}).AzimuthOverlap(), 1.1538, 1e-4);
  EXPECT_TRUE(nine.AzimuthCorrect(21, 0));  // within 2.5 of the 20-degree border
  EXPECT_TRUE(nine.AzimuthCorrect(21, 1));
  EXPECT_FALSE(nine.AzimuthCorrect(23, 0));
  EXPECT_TRUE(nine.AzimuthCorrect(23, 1));
  EXPECT_TRUE(nine.AzimuthCorrect(358, 0));  // wraps
  EXPECT_TRUE(nine.AzimuthCorrect(338, 0));
  EXPECT_FALSE(nine.AzimuthCorrect(337, 0));
  EXPECT_FALSE(nine.AzimuthCorrect(180, 0));
}

TEST(CameraTest, AnglesFromExtrinsicsInvertTheSpecCamera) {
  for (const double azimuth : {0.0, 30.0, 145.0, 300.0}) {
    for (const double elevation : {-5.0, 15.0, 60.0}) {
      const CameraFrame camera = CameraFrame::Spec(azimuth, elevation, 2.0, 7.0);
      Eigen::Matrix3d rotation;  // rows: camera axes (x right, y down, z forward)
      rotation.row(0) = camera.right;
      rotation.row(1) = -camera.up;
      rotation.row(2) = camera.forward;
      const Eigen::Vector3d translation = -rotation * camera.position;
      const ViewAngles angles = AnglesFromExtrinsics(rotation, translation);
      EXPECT_NEAR(angles.azimuth_deg, azimuth, 1e-9);
      EXPECT_NEAR(angles.elevation_deg, elevation, 1e-9);
    }
  }
}

TEST(CameraTest, Pix3dExtrinsicsRoundTripWithTheInplaneAngle) {
  // The front view is R = I in Pix3D's camera (x left, y up, z forward).
  const Extrinsics front = ExtrinsicsFromCamera(CameraFrame::Spec(0, 0, 2.5));
  EXPECT_TRUE(front.rotation.isApprox(Eigen::Matrix3d::Identity(), 1e-12));
  EXPECT_TRUE(front.translation.isApprox(Eigen::Vector3d(0, 0, 2.5), 1e-12));
  for (const double azimuth : {0.0, 40.0, 200.0}) {
    for (const double inplane : {-30.0, 0.0, 12.5, 170.0}) {
      const CameraFrame camera = CameraFrame::Spec(azimuth, 25.0, 3.0, inplane);
      const Extrinsics extrinsics = ExtrinsicsFromCamera(camera);
      const ViewAngles angles = AnglesFromExtrinsics(extrinsics.rotation, extrinsics.translation);
      EXPECT_NEAR(angles.azimuth_deg, azimuth, 1e-9);
      EXPECT_NEAR(angles.elevation_deg, 25.0, 1e-9);
      EXPECT_NEAR(angles.inplane_deg, inplane, 1e-9);
      const CameraFrame back = CameraFromExtrinsics(extrinsics);
      EXPECT_TRUE(back.position.isApprox(camera.position, 1e-12));
      EXPECT_TRUE(back.right.isApprox(camera.right, 1e-12));
      EXPECT_TRUE(back.up.isApprox(camera.up, 1e-12));
    }
  }
}

TEST(CameraTest, Pix3dIntrinsicsProjectLikeMeshRcnn) {
  // A point left of the axis (x > 0 in Pix3D's camera) lands left of cx.
  const Intrinsics k = IntrinsicsFromPix3d(100, 50, 40, 100, 80);
  const CameraFrame camera = CameraFromExtrinsics(Extrinsics());
  const Eigen::Vector3d point(0.2, 0.1, 1.0);  // object = camera coordinates here
  // Pixel (u, v) looks along forward + ((u − cx)/f)·right + ((cy − v)/f)·up.
  const double u = k.cx + k.fx * point.dot(camera.right) / point.z();
  const double v = k.cy - k.fy * point.dot(camera.up) / point.z();
  EXPECT_NEAR(u, 50 - 100 * 0.2, 1e-12);
  EXPECT_NEAR(v, 40 - 100 * 0.1, 1e-12);
}

TEST(MaskTest, PackAndUnpackRoundTripMostSignificantBitFirst) {
  cv::Mat1b image(10, 10, uint8_t{0});
  image(0, 0) = 255;
  image(9, 9) = 7;
  image(3, 4) = 1;
  std::vector<uint8_t> packed(PackedMaskBytes(10));
  ASSERT_EQ(packed.size(), 13u);
  PackMask(image, packed.data());
  EXPECT_EQ(packed[0], 0x80);
  EXPECT_TRUE(MaskBit(packed.data(), 10, 3, 4));
  EXPECT_TRUE(MaskBit(packed.data(), 10, 9, 9));
  EXPECT_FALSE(MaskBit(packed.data(), 10, 4, 3));
  const cv::Mat1b back = UnpackMask(packed.data(), 10);
  EXPECT_EQ(cv::countNonZero(back), 3);
  EXPECT_EQ(back(9, 9), 255);
}

}  // namespace
}  // namespace dmask
