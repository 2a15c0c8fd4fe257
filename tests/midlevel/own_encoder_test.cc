#include "midlevel/own_encoder.h"

#include <gtest/gtest.h>

#include "midlevel/encoder_training.h"
#include "midlevel/feature_extractor.h"
#include "tests/midlevel/midlevel_test_data.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;
using testing::TinyDataset;
using testing::TinyTraining;

TEST(OwnEncoderTest, TrainingIsDeterministicForASeedAndTheEncoderLoads) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  auto first = TrainMidlevelEncoder(TinyTraining(dataset, dir / "a.pt"));
  ASSERT_TRUE(first.ok()) << first.status();
  auto second = TrainMidlevelEncoder(TinyTraining(dataset, dir / "b.pt"));
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_EQ(first->train_loss.size(), 3u);
  EXPECT_EQ(first->train_loss, second->train_loss);
  EXPECT_EQ(first->validation_loss, second->validation_loss);
  EXPECT_GT(first->validation_images, 0);
  testing::RecordFigure("last_over_first_train_loss",
                        first->train_loss.back() / first->train_loss.front());
  EXPECT_LT(first->train_loss.back(), first->train_loss.front());  // it learns something
  // The saved encoder is a feature extractor like any other.
  auto extractor = FeatureExtractor::Create({"normal", dir / "a.pt", 32});
  ASSERT_TRUE(extractor.ok()) << extractor.status();
  auto features = (*extractor)->Extract(torch::zeros({2, 3, 32, 32}));
  ASSERT_TRUE(features.ok()) << features.status();
  EXPECT_EQ(features->sizes(), (std::vector<int64_t>{2, 8, 16, 16}));
  auto other = FeatureExtractor::Create({"normal", dir / "b.pt", 32});
  ASSERT_TRUE(other.ok());
  torch::manual_seed(5);
  const torch::Tensor crops = torch::rand({1, 3, 32, 32});
  EXPECT_TRUE(torch::equal(*(*extractor)->Extract(crops), *(*other)->Extract(crops)));
  // Without a size, an own encoder takes the one it was trained at.
  auto own_size = FeatureExtractor::Create({"normal", dir / "a.pt"});
  ASSERT_TRUE(own_size.ok()) << own_size.status();
  EXPECT_EQ((*own_size)->spec().input_size, 32);
  // The wrong crop size is refused by name.
  auto wrong = FeatureExtractor::Create({"normal", dir / "a.pt", 64});
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("takes 32×32 crops"), std::string::npos);
}

TEST(OwnEncoderTest, BadTrainingInputsGiveClearErrors) {
  TempDir dir;
  MidlevelTrainingOptions options = TinyTraining(dir / "nowhere", dir / "x.pt");
  EXPECT_FALSE(TrainMidlevelEncoder(options).ok());
  options.encoder.task = "curvature";
  auto bad_task = TrainMidlevelEncoder(options);
  ASSERT_FALSE(bad_task.ok());
  EXPECT_NE(bad_task.status().message().find("unknown 'curvature'; dmask trains normal, reshading"),
            std::string::npos);
  options.encoder.task = "normal";
  options.encoder.input_size = 48;
  EXPECT_FALSE(TrainMidlevelEncoder(options).ok());
}

}  // namespace
}  // namespace dmask
