#include "midlevel/own_encoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "midlevel/encoder_training.h"
#include "midlevel/feature_extractor.h"
#include "tests/midlevel/midlevel_test_data.h"
#include "tests/support/test_support.h"
#include "util/file.h"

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

TEST(OwnEncoderTest, AnInterruptedRunResumesToTheSameEncoder) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  // Same file names in two folders: an archive names its file inside.
  ASSERT_TRUE(MakeDirectories(dir / "straight").ok());
  ASSERT_TRUE(MakeDirectories(dir / "resumed").ok());
  auto straight = TrainMidlevelEncoder(TinyTraining(dataset, dir / "straight/normal.pt"));
  ASSERT_TRUE(straight.ok()) << straight.status();
  EXPECT_FALSE(straight->resumed);
  MidlevelTrainingOptions options = TinyTraining(dataset, dir / "resumed/normal.pt");
  options.epochs = 1;
  ASSERT_TRUE(TrainMidlevelEncoder(options).ok());
  options.epochs = 3;  // the same command again, as after a kill at epoch 1
  auto resumed = TrainMidlevelEncoder(options);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(resumed->resumed);
  EXPECT_EQ(resumed->train_loss, straight->train_loss);
  EXPECT_EQ(resumed->validation_loss, straight->validation_loss);
  for (const char* file : {"normal.pt", "normal.pt.decoder", "normal.pt.json"}) {
    const std::string a = ReadFile(dir / (std::string("straight/") + file)).value();
    const std::string b = ReadFile(dir / (std::string("resumed/") + file)).value();
    EXPECT_TRUE(a == b) << file << " differs";
  }
  // Only the last epoch's checkpoint is kept.
  EXPECT_TRUE(FileExists(dir / "resumed/normal.pt.encoder-3"));
  EXPECT_FALSE(FileExists(dir / "resumed/normal.pt.encoder-1"));
  // A checkpoint past the epochs asked for is refused, naming it: its encoder is of 3 epochs.
  options.epochs = 2;
  auto shorter = TrainMidlevelEncoder(options);
  ASSERT_FALSE(shorter.ok());
  EXPECT_EQ(shorter.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(shorter.status().message().find("normal.pt.checkpoint.json is 3 epochs on"),
            std::string::npos);
  EXPECT_TRUE(ReadFile(dir / "resumed/normal.pt.json").value() ==
              ReadFile(dir / "straight/normal.pt.json").value());
  options.epochs = 3;
  // A damaged checkpoint is refused, naming it, and nothing is overwritten.
  const std::string checkpoint = dir / "resumed/normal.pt.checkpoint.json";
  const std::string saved = ReadFile(checkpoint).value();
  nlohmann::json damaged = nlohmann::json::parse(saved);
  damaged["train_loss"] = "three";
  ASSERT_TRUE(WriteFileAtomically(checkpoint, damaged.dump()).ok());
  auto damaged_run = TrainMidlevelEncoder(options);
  ASSERT_FALSE(damaged_run.ok());
  EXPECT_EQ(damaged_run.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(damaged_run.status().message().find("normal.pt.checkpoint.json"), std::string::npos);
  EXPECT_TRUE(ReadFile(dir / "resumed/normal.pt").value() ==
              ReadFile(dir / "straight/normal.pt").value());
  ASSERT_TRUE(WriteFileAtomically(checkpoint, saved).ok());
  // A checkpoint of other options is refused, naming it.
  options.learning_rate = 0.01;
  auto refused = TrainMidlevelEncoder(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("normal.pt.checkpoint.json"), std::string::npos);
}

TEST(OwnEncoderTest, ResidualBlocksKeepTheFeatureShapeAndOldConfigsLoad) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  MidlevelTrainingOptions options = TinyTraining(dataset, dir / "deep.pt");
  options.encoder.blocks = 3;
  options.epochs = 1;
  auto trained = TrainMidlevelEncoder(options);
  ASSERT_TRUE(trained.ok()) << trained.status();
  auto deep = FeatureExtractor::Create({"normal", dir / "deep.pt"});
  ASSERT_TRUE(deep.ok()) << deep.status();
  auto features = (*deep)->Extract(torch::zeros({2, 3, 32, 32}));
  ASSERT_TRUE(features.ok()) << features.status();
  EXPECT_EQ(features->sizes(), (std::vector<int64_t>{2, 8, 16, 16}));
  // A config of version 2 (before blocks) loads with none.
  options.encoder.blocks = 0;
  options.out = dir / "plain.pt";
  ASSERT_TRUE(TrainMidlevelEncoder(options).ok());
  nlohmann::json config = nlohmann::json::parse(ReadFile(dir / "plain.pt.json").value());
  config["version"] = 2;
  config.erase("blocks");
  ASSERT_TRUE(WriteFileAtomically(dir / "plain.pt.json", config.dump()).ok());
  OwnEncoderConfig loaded;
  ASSERT_TRUE(LoadOwnEncoder(dir / "plain.pt", &loaded).ok());
  EXPECT_EQ(loaded.blocks, 0);
  // Blocks do not load into a plain encoder's config.
  config["blocks"] = 2;
  config["version"] = 3;
  ASSERT_TRUE(WriteFileAtomically(dir / "plain.pt.json", config.dump()).ok());
  EXPECT_FALSE(LoadOwnEncoder(dir / "plain.pt", &loaded).ok());
}

TEST(OwnEncoderTest, AnObjectWeightAddsTheObjectsPixelsToTheLoss) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  MidlevelTrainingOptions options = TinyTraining(dataset, dir / "plain.pt");
  options.epochs = 1;
  auto plain = TrainMidlevelEncoder(options);
  ASSERT_TRUE(plain.ok()) << plain.status();
  options.out = dir / "object.pt";
  options.object_weight = 4;
  auto weighted = TrainMidlevelEncoder(options);
  ASSERT_TRUE(weighted.ok()) << weighted.status();
  // The same first weights and batches, plus a positive term: a larger loss.
  EXPECT_GT(weighted->train_loss[0], plain->train_loss[0]);
  EXPECT_TRUE(std::isfinite(weighted->validation_loss[0]));
  const nlohmann::json config = nlohmann::json::parse(ReadFile(dir / "object.pt.json").value());
  EXPECT_EQ(config.value("object_weight", 0.0), 4.0);
  EXPECT_FALSE(
      nlohmann::json::parse(ReadFile(dir / "plain.pt.json").value()).contains("object_weight"));
  // Resuming the weighted run with another weight is refused.
  options.object_weight = 2;
  auto other = TrainMidlevelEncoder(options);
  ASSERT_FALSE(other.ok());
  EXPECT_EQ(other.status().code(), absl::StatusCode::kFailedPrecondition);
  options.object_weight = -1;
  auto negative = TrainMidlevelEncoder(options);
  ASSERT_FALSE(negative.ok());
  EXPECT_NE(negative.status().message().find("object weight must be in"), std::string::npos);
}

TEST(OwnEncoderTest, MirroredNormalsAreFlippedWithTheirXNegated) {
  // One 3×1×2 normal map: left pixel (0.5, 0.2, 0.8), right pixel no hit.
  const torch::Tensor normals =
      torch::tensor({0.5f, -1.f, 0.2f, -1.f, 0.8f, -1.f}).view({1, 3, 1, 2});
  const torch::Tensor mirrored = MirrorProxyTargets("normal", normals);
  EXPECT_TRUE(torch::equal(mirrored,
                           torch::tensor({-1.f, -0.5f, -1.f, 0.2f, -1.f, 0.8f}).view({1, 3, 1, 2})))
      << mirrored;
  // Re-shading only flips.
  const torch::Tensor shading = torch::tensor({0.1f, 0.7f}).view({1, 1, 1, 2});
  EXPECT_TRUE(torch::equal(MirrorProxyTargets("reshading", shading), shading.flip({3})));
  // Twice is the identity.
  EXPECT_TRUE(torch::equal(MirrorProxyTargets("normal", mirrored), normals));
}

TEST(OwnEncoderTest, MirrorAugmentationIsDeterministicAndRecorded) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  for (const char* folder : {"a", "b", "resumed"}) ASSERT_TRUE(MakeDirectories(dir / folder).ok());
  MidlevelTrainingOptions options = TinyTraining(dataset, dir / "plain.pt");
  options.epochs = 2;
  auto plain = TrainMidlevelEncoder(options);
  ASSERT_TRUE(plain.ok()) << plain.status();
  options.mirror = true;
  options.out = dir / "a/normal.pt";
  auto first = TrainMidlevelEncoder(options);
  ASSERT_TRUE(first.ok()) << first.status();
  options.out = dir / "b/normal.pt";
  auto second = TrainMidlevelEncoder(options);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(first->train_loss, second->train_loss);
  // Same file names in two folders: an archive names its file inside.
  EXPECT_EQ(ReadFile(dir / "a/normal.pt").value(), ReadFile(dir / "b/normal.pt").value());
  // The same first weights and batches, some of them mirrored: other losses.
  EXPECT_NE(first->train_loss, plain->train_loss);
  // The draws are the epoch's: a run stopped after one epoch resumes to the same bytes.
  options.out = dir / "resumed/normal.pt";
  options.epochs = 1;
  ASSERT_TRUE(TrainMidlevelEncoder(options).ok());
  options.epochs = 2;
  auto resumed = TrainMidlevelEncoder(options);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(resumed->resumed);
  EXPECT_EQ(resumed->train_loss, first->train_loss);
  EXPECT_EQ(ReadFile(dir / "resumed/normal.pt").value(), ReadFile(dir / "a/normal.pt").value());
  EXPECT_TRUE(
      nlohmann::json::parse(ReadFile(dir / "a/normal.pt.json").value()).value("mirror", false));
  EXPECT_FALSE(nlohmann::json::parse(ReadFile(dir / "plain.pt.json").value()).contains("mirror"));
  // A plain run's checkpoint is not resumed with mirroring.
  options.out = dir / "plain.pt";
  options.epochs = 3;
  auto refused = TrainMidlevelEncoder(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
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
  options.encoder.input_size = 32;
  options.encoder.blocks = OwnEncoderConfig::kMaxBlocks + 1;
  auto bad_blocks = TrainMidlevelEncoder(options);
  ASSERT_FALSE(bad_blocks.ok());
  EXPECT_NE(bad_blocks.status().message().find("blocks must be in"), std::string::npos);
}

}  // namespace
}  // namespace dmask
