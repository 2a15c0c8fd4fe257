// EstimatePose on the real server over loopback: a tiny pose model trained
// here on the shipped encoders' features of generated "bars" photographs.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numeric>
#include <opencv2/imgcodecs.hpp>

#include "client/dmask_client.h"
#include "pose/refine.h"
#include "posenet/pose_estimator.h"
#include "server/dmask_server.h"
#include "tests/posenet/pose_test_data.h"
#include "tests/server/pose_server_fixture.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

std::string Png(const cv::Mat& image) {
  std::vector<uint8_t> bytes;
  cv::imencode(".png", image, bytes);
  return std::string(bytes.begin(), bytes.end());
}

class PoseServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = testing::SharedPoseServerFixture();
    if (!root_.empty()) return;
    dir_ = new TempDir();
    root_ = *dir_ / "fixture";
    const absl::Status built = testing::BuildPoseServerFixture(root_);
    ASSERT_TRUE(built.ok()) << built;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Path(const std::string& name) { return root_ + "/" + name; }

  std::unique_ptr<DMaskServer> Start(bool with_model, int max_batch = 64,
                                     const std::string& cache = "bars.dmask",
                                     bool mirror = PoseModelOptions().mirror) {
    ServerOptions options;
    options.cache_path = Path(cache);
    options.listen = "127.0.0.1:0";
    options.worker_threads = 1;
    options.max_pose_batch = max_batch;
    std::unique_ptr<PoseEstimator> pose;
    if (with_model) {
      PoseModelOptions pose_options;
      pose_options.threads = options.worker_threads;
      pose_options.mirror = mirror;
      auto loaded = PoseEstimator::Load(Path("model"), pose_options);
      EXPECT_TRUE(loaded.ok()) << loaded.status();
      if (!loaded.ok()) return nullptr;
      pose = std::move(loaded).value();
    }
    auto server = DMaskServer::Start(options, std::move(pose));
    EXPECT_TRUE(server.ok()) << server.status();
    return server.ok() ? std::move(server).value() : nullptr;
  }

  static std::unique_ptr<DMaskClient> Connect(const DMaskServer& server) {
    ClientOptions options;
    options.server = "127.0.0.1:" + std::to_string(server.port());
    options.deadline_seconds = 30;
    return std::move(DMaskClient::Connect(options)).value();
  }

  // A photograph of azimuth bin 4's bar.
  static v1::EstimatePoseRequest Query() {
    v1::EstimatePoseRequest request;
    request.set_image(Png(cv::Mat3b(96, 96, cv::Vec3b(90, 90, 90))));
    request.mutable_mask()->set_png(Png(testing::CenteredBar(96, 64, testing::BarWidth(4))));
    request.set_dmask_encoding(v1::PNG);
    return request;
  }

  static std::string root_;  // the fixture's folder
  static TempDir* dir_;      // when this process built it
};

std::string PoseServerTest::root_;
TempDir* PoseServerTest::dir_ = nullptr;

TEST_F(PoseServerTest, AnswersWithTheBinsAndWhatLedThere) {
  auto server = Start(true);
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  auto info = client->GetServerInfo();
  ASSERT_TRUE(info.ok()) << info.status();
  EXPECT_EQ(info->pose_model(), Path("model"));

  auto estimate = client->EstimatePose(Query());
  ASSERT_TRUE(estimate.ok()) << estimate.status();
  GridSpec grid;
  EXPECT_GE(estimate->bin().azimuth(), 0);
  EXPECT_LT(estimate->bin().azimuth(), grid.azimuth_bins);
  EXPECT_GE(estimate->bin().elevation(), 0);
  EXPECT_LT(estimate->bin().elevation(), grid.elevation_bins);
  EXPECT_DOUBLE_EQ(estimate->azimuth_deg(), grid.AzimuthCenter(estimate->bin().azimuth()));
  ASSERT_EQ(estimate->azimuth_probabilities_size(), grid.azimuth_bins);
  ASSERT_EQ(estimate->elevation_probabilities_size(), grid.elevation_bins);
  EXPECT_NEAR(std::accumulate(estimate->azimuth_probabilities().begin(),
                              estimate->azimuth_probabilities().end(), 0.0),
              1.0, 1e-4);
  ASSERT_EQ(estimate->candidates_size(), 3);
  EXPECT_GE(estimate->candidates(0).probability(), estimate->candidates(1).probability());
  bool answer_is_a_candidate = false;
  for (const v1::PoseCandidate& candidate : estimate->candidates()) {
    EXPECT_GE(candidate.score(), 0);
    EXPECT_LE(candidate.score(), 1);
    answer_is_a_candidate |= candidate.azimuth_bin() == estimate->bin().azimuth();
  }
  EXPECT_TRUE(answer_is_a_candidate);
  EXPECT_EQ(estimate->cad_id(), testing::kBarsModel);
  EXPECT_EQ(estimate->category(), "chair");
  EXPECT_TRUE(estimate->cad_retrieved());
  EXPECT_GT(estimate->retrieval_score(), 0.5);
  EXPECT_EQ(estimate->dmask().bin().azimuth(), estimate->bin().azimuth());
  const std::string& png = estimate->dmask().data();
  const cv::Mat dmask =
      cv::imdecode(std::vector<uint8_t>(png.begin(), png.end()), cv::IMREAD_GRAYSCALE);
  ASSERT_EQ(dmask.size(), cv::Size(testing::kBarsMaskSize, testing::kBarsMaskSize));
  EXPECT_GT(cv::countNonZero(dmask), 0);

  // A named CAD model skips retrieval; the batch form answers each query as
  // the single form does.
  v1::EstimatePoseRequest named = Query();
  named.set_cad_id(testing::kBarsModel);
  named.mutable_box()->set_x(0);
  named.mutable_box()->set_y(0);
  named.mutable_box()->set_width(96);
  named.mutable_box()->set_height(96);
  auto given = client->EstimatePose(named);
  ASSERT_TRUE(given.ok()) << given.status();
  EXPECT_FALSE(given->cad_retrieved());
  v1::EstimatePosesRequest batch;
  *batch.add_queries() = Query();
  *batch.add_queries() = named;
  auto both = client->EstimatePoses(batch);
  ASSERT_TRUE(both.ok()) << both.status();
  ASSERT_EQ(both->estimates_size(), 2);
  EXPECT_EQ(both->estimates(0).bin().azimuth(), estimate->bin().azimuth());
  EXPECT_EQ(both->estimates(1).bin().azimuth(), given->bin().azimuth());
  EXPECT_NEAR(both->estimates(0).candidates(0).score(), estimate->candidates(0).score(), 1e-5);
}

// A query whose crop is not its own mirror image: a lit left side, and an
// L-shaped mask off the centre.
v1::EstimatePoseRequest LopsidedQuery(bool mirrored) {
  cv::Mat3b image(96, 96, cv::Vec3b(60, 60, 60));
  for (int x = 0; x < 96; ++x) image.col(x).setTo(cv::Vec3b(200 - 2 * x, 120, 40 + x));
  cv::Mat1b mask(96, 96, uint8_t{0});
  mask(cv::Rect(20, 14, 14, 66)).setTo(255);
  mask(cv::Rect(20, 66, 44, 14)).setTo(255);
  if (mirrored) {
    cv::flip(image, image, 1);
    cv::flip(mask, mask, 1);
  }
  v1::EstimatePoseRequest request;
  request.set_image(Png(image));
  request.mutable_mask()->set_png(Png(mask));
  request.set_cad_id(testing::kBarsModel);
  return request;
}

TEST_F(PoseServerTest, ServedStage1IsTheMeanOverTheCropAndItsMirror) {
  auto mirroring = Start(true);
  auto plain = Start(true, 64, "bars.dmask", /*mirror=*/false);
  ASSERT_NE(mirroring, nullptr);
  ASSERT_NE(plain, nullptr);
  auto served = Connect(*mirroring)->EstimatePose(LopsidedQuery(false));
  auto alone = Connect(*plain)->EstimatePose(LopsidedQuery(false));
  auto of_mirror = Connect(*plain)->EstimatePose(LopsidedQuery(true));
  ASSERT_TRUE(served.ok()) << served.status();
  ASSERT_TRUE(alone.ok()) << alone.status();
  ASSERT_TRUE(of_mirror.ok()) << of_mirror.status();
  // The mirror shows azimuth bin k as bin -k; elevation as it is. The crops
  // of the mirrored image are the crops mirrored (the resampling is
  // symmetric), so only float rounding separates the two sides.
  const int bins = served->azimuth_probabilities_size();
  ASSERT_EQ(bins, GridSpec().azimuth_bins);
  double asymmetry = 0;
  for (int k = 0; k < bins; ++k) {
    const double mirror_k = of_mirror->azimuth_probabilities((bins - k) % bins);
    EXPECT_NEAR(served->azimuth_probabilities(k),
                0.5 * (alone->azimuth_probabilities(k) + mirror_k), 1e-4)
        << "bin " << k;
    asymmetry = std::max(asymmetry, std::abs(alone->azimuth_probabilities(k) - mirror_k));
  }
  for (int e = 0; e < served->elevation_probabilities_size(); ++e) {
    EXPECT_NEAR(served->elevation_probabilities(e),
                0.5 * (alone->elevation_probabilities(e) + of_mirror->elevation_probabilities(e)),
                1e-4)
        << "elevation bin " << e;
  }
  // The network is not mirror-equivariant, so the two views disagree by far
  // more than the tolerance: a server that did not mirror would fail above.
  testing::RecordFigure("mirror_asymmetry", asymmetry);
  EXPECT_GT(asymmetry, 1e-3);
}

TEST_F(PoseServerTest, RefinesWhenAskedWithTheCadModelsMesh) {
  auto server = Start(true);
  ASSERT_NE(server, nullptr);
  v1::EstimatePoseRequest query = Query();
  query.set_refine(true);
  auto estimate = Connect(*server)->EstimatePose(query);
  ASSERT_TRUE(estimate.ok()) << estimate.status();
  ASSERT_TRUE(estimate->has_refined());
  RefineOptions window;
  EXPECT_LE(AzimuthDistance(estimate->refined().azimuth_deg(), estimate->azimuth_deg()),
            window.azimuth_window);
  EXPECT_LE(std::abs(estimate->refined().elevation_deg() - estimate->elevation_deg()),
            window.elevation_window);
  // The fixture's model is barely trained, so its bins vary with the seed; at
  // any of them the best view of the thin box in the window overlaps the bar
  // by 0.41 or more (bench/RESULTS.md, "Tests on any machine").
  testing::RecordFigure("refined_iou", estimate->refined().iou());
  EXPECT_GT(estimate->refined().iou(), 0.3);
  EXPECT_LE(estimate->refined().iou(), 1.0);
  auto plain = Connect(*server)->EstimatePose(Query());
  ASSERT_TRUE(plain.ok());
  EXPECT_FALSE(plain->has_refined());

  // A cache whose model has no source to render from answers the bins but
  // refuses to refine, saying why.
  auto no_mesh = Start(true, 64, "no_mesh.dmask");
  ASSERT_NE(no_mesh, nullptr);
  EXPECT_TRUE(Connect(*no_mesh)->EstimatePose(Query()).ok());
  const auto refused = Connect(*no_mesh)->EstimatePose(query);
  EXPECT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("refinement"), std::string::npos) << refused.status();
}

TEST_F(PoseServerTest, WithoutAnImageTheMaskAloneGivesThePoseWithOrWithoutAPoseModel) {
  v1::EstimatePoseRequest mask_only = Query();
  mask_only.clear_image();
  mask_only.set_refine(true);
  auto plain = Start(false);
  ASSERT_NE(plain, nullptr);
  auto estimate = Connect(*plain)->EstimatePose(mask_only);
  ASSERT_TRUE(estimate.ok()) << estimate.status();
  EXPECT_EQ(estimate->method(), "mask");
  EXPECT_EQ(estimate->cad_id(), testing::kBarsModel);
  EXPECT_EQ(estimate->instance(), "model/chair/a");  // its Pix3D instance folder
  EXPECT_TRUE(estimate->cad_retrieved());
  EXPECT_GT(estimate->retrieval_score(), 0.5);
  EXPECT_EQ(estimate->azimuth_probabilities_size(), 0);
  EXPECT_EQ(estimate->candidates_size(), 0);
  EXPECT_EQ(estimate->dmask().bin().azimuth(), estimate->bin().azimuth());
  ASSERT_TRUE(estimate->has_refined());
  EXPECT_GT(estimate->refined().iou(), 0.3);  // the thin box's best view of the bar: 0.415
  EXPECT_EQ(estimate->ranked_size(), 0);      // the cache's only chair: no runners-up to rerank

  // In a batch beside a query with an image, each goes to its own estimator.
  auto server = Start(true);
  ASSERT_NE(server, nullptr);
  v1::EstimatePosesRequest batch;
  *batch.add_queries() = Query();
  *batch.add_queries() = mask_only;
  auto both = Connect(*server)->EstimatePoses(batch);
  ASSERT_TRUE(both.ok()) << both.status();
  ASSERT_EQ(both->estimates_size(), 2);
  EXPECT_EQ(both->estimates(0).method(), "two-stage");
  EXPECT_EQ(both->estimates(0).candidates_size(), 3);
  EXPECT_EQ(both->estimates(1).method(), "mask");
  EXPECT_EQ(both->estimates(1).bin().azimuth(), estimate->bin().azimuth());
  EXPECT_NEAR(both->estimates(1).refined().azimuth_deg(), estimate->refined().azimuth_deg(), 1e-9);
}

TEST_F(PoseServerTest, BadQueriesAreInvalidArgumentsNamingWhatIsWrong) {
  auto server = Start(true, /*max_batch=*/2);
  ASSERT_NE(server, nullptr);
  auto client = Connect(*server);
  const auto expect = [](const absl::Status& status, absl::StatusCode code,
                         const std::string& words) {
    EXPECT_EQ(status.code(), code) << status;
    EXPECT_NE(status.message().find(words), std::string::npos) << status;
  };
  v1::EstimatePoseRequest empty = Query();
  empty.mutable_mask()->set_png(Png(cv::Mat1b(96, 96, uint8_t{0})));
  expect(client->EstimatePose(empty).status(), absl::StatusCode::kInvalidArgument,
         "the mask is empty");
  v1::EstimatePoseRequest small = Query();
  small.mutable_mask()->set_png(Png(testing::CenteredBar(50, 30, 20)));
  expect(client->EstimatePose(small).status(), absl::StatusCode::kInvalidArgument,
         "the mask is 50x50, the image 96x96");
  v1::EstimatePoseRequest not_a_number = Query();
  not_a_number.mutable_box()->set_x(std::numeric_limits<double>::quiet_NaN());
  not_a_number.mutable_box()->set_width(10);
  not_a_number.mutable_box()->set_height(10);
  expect(client->EstimatePose(not_a_number).status(), absl::StatusCode::kInvalidArgument,
         "the box is not finite");
  v1::EstimatePoseRequest no_width = Query();
  no_width.mutable_box()->set_height(10);
  expect(client->EstimatePose(no_width).status(), absl::StatusCode::kInvalidArgument,
         "box: width and height");
  v1::EstimatePoseRequest unknown = Query();
  unknown.set_cad_id("model/chair/nothing/model.obj");
  expect(client->EstimatePose(unknown).status(), absl::StatusCode::kInvalidArgument,
         "'model/chair/nothing/model.obj' is not in the cache");
  v1::EstimatePoseRequest garbage = Query();
  garbage.set_image("not an image");
  expect(client->EstimatePose(garbage).status(), absl::StatusCode::kInvalidArgument,
         "cannot decode 'image'");
  v1::EstimatePoseRequest other_category = Query();
  other_category.set_category("sofa");
  expect(client->EstimatePose(other_category).status(), absl::StatusCode::kInvalidArgument, "sofa");

  v1::EstimatePosesRequest batch;
  *batch.add_queries() = Query();
  *batch.add_queries() = empty;
  expect(client->EstimatePoses(batch).status(), absl::StatusCode::kInvalidArgument,
         "queries[1]: the mask is empty");
  v1::EstimatePosesRequest bad_field;
  *bad_field.add_queries() = garbage;
  expect(client->EstimatePoses(bad_field).status(), absl::StatusCode::kInvalidArgument,
         "queries[0].image");
  *batch.add_queries() = Query();
  expect(client->EstimatePoses(batch).status(), absl::StatusCode::kResourceExhausted,
         "3 are over the limit of 2");

  auto plain = Start(false);
  ASSERT_NE(plain, nullptr);
  expect(Connect(*plain)->EstimatePose(Query()).status(), absl::StatusCode::kFailedPrecondition,
         "no pose model");

  // Without an image: a pose from the mask alone, which takes no box.
  v1::EstimatePoseRequest boxed = Query();
  boxed.clear_image();
  boxed.mutable_box()->set_width(10);
  boxed.mutable_box()->set_height(10);
  expect(client->EstimatePose(boxed).status(), absl::StatusCode::kInvalidArgument,
         "box: only with an image");
  v1::EstimatePosesRequest mixed;
  *mixed.add_queries() = Query();
  *mixed.add_queries() = empty;
  mixed.mutable_queries(1)->clear_image();
  expect(client->EstimatePoses(mixed).status(), absl::StatusCode::kInvalidArgument,
         "queries[1]: mask is empty");
}

}  // namespace
}  // namespace dmask
