#include "renderer/scene_renderer.h"

#include <gtest/gtest.h>

#include "renderer/raycaster.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::MakeBox;

// A red box (label 1) standing on a grey floor (label 0), seen from the front
// and above, lit from above and to the left.
struct BoxOnFloor {
  BoxOnFloor() {
    SceneMesh floor;
    floor.mesh = MakeBox({5, 0.01f, 5}, {0, -0.51f, 0});
    floor.materials.push_back({Eigen::Vector3f::Constant(0.5f), nullptr, 1});
    floor.label = 0;
    SceneMesh box;
    box.mesh = MakeBox({0.5f, 0.5f, 0.5f});
    box.materials.push_back({Eigen::Vector3f(0.8f, 0.1f, 0.1f), nullptr, 1});
    box.label = 1;
    auto created = SceneRenderer::Create({floor, box});
    EXPECT_TRUE(created.ok()) << created.status();
    renderer = *std::move(created);
    camera = CameraFrame::Spec(0, 30, 4);
    intrinsics = Intrinsics::FromVerticalFov(40, 96, 96);
    light.position = Eigen::Vector3d(2, 4, 0);
    light.colour = Eigen::Vector3f::Constant(1);
  }
  std::unique_ptr<SceneRenderer> renderer;
  CameraFrame camera;
  Intrinsics intrinsics;
  PointLight light;
};

TEST(SceneRendererTest, LabelsMatchTheRayCastersSilhouette) {
  BoxOnFloor scene;
  ShadingOptions options;
  auto images = scene.renderer->Render(scene.camera, scene.intrinsics, {scene.light}, options);
  ASSERT_TRUE(images.ok()) << images.status();
  auto caster = RayCaster::Create(MakeBox({0.5f, 0.5f, 0.5f}));
  ASSERT_TRUE(caster.ok());
  auto silhouette = (*caster)->Render(scene.camera, scene.intrinsics, false);
  ASSERT_TRUE(silhouette.ok());
  // Same central rays: the box's pixels are exactly the silhouette's.
  EXPECT_EQ(cv::countNonZero((images->labels == 1) != silhouette->silhouette), 0);
  EXPECT_GT(cv::countNonZero(images->labels == 0), 0);  // the floor around it
  // Normals face the camera (z > 0); the box's top points up in the image.
  const cv::Vec3f top = images->normals(30, 48);
  ASSERT_EQ(images->labels(30, 48), 1);
  EXPECT_GT(top[2], 0);
  EXPECT_GT(top[1], 0.5f);
  // Re-shading: the cosine to the camera, 1 at most.
  EXPECT_GT(images->reshading(48, 48), 0.4f);
  EXPECT_LE(images->reshading(48, 48), 1.0f);
  EXPECT_GT(images->depth(48, 48), 2.0f);
}

TEST(SceneRendererTest, TheBoxCastsAShadowAndMaterialsColourIt) {
  BoxOnFloor scene;
  ShadingOptions lit;
  lit.ambient = Eigen::Vector3f::Constant(0.1f);
  ShadingOptions unshadowed = lit;
  unshadowed.shadows = false;
  auto with = scene.renderer->Render(scene.camera, scene.intrinsics, {scene.light}, lit);
  auto without = scene.renderer->Render(scene.camera, scene.intrinsics, {scene.light}, unshadowed);
  ASSERT_TRUE(with.ok() && without.ok());
  // Some floor pixels lie in the box's shadow.
  int darker = 0;
  for (int r = 0; r < 96; ++r) {
    for (int c = 0; c < 96; ++c) {
      if (with->labels(r, c) != 0) continue;
      if (with->colour(r, c)[0] < 0.5f * without->colour(r, c)[0]) ++darker;
    }
  }
  EXPECT_GT(darker, 50);
  const cv::Vec3f box = with->colour(48, 48);
  EXPECT_GT(box[0], 3 * box[1]);  // red
  ShadingOptions bad;
  bad.supersampling = 0;
  EXPECT_FALSE(scene.renderer->Render(scene.camera, scene.intrinsics, {}, bad).ok());
}

}  // namespace
}  // namespace dmask
