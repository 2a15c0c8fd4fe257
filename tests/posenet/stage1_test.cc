#include "posenet/stage1.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "midlevel/feature_file.h"
#include "posenet/accuracy.h"
#include "posenet/training.h"
#include "tests/posenet/pose_test_data.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

// A dataset of `count` annotations (no images: stage 1 reads features only)
// and a feature file whose 16 channels carry the pose, under noise: channel
// a is lit for azimuth bin a, channel 9 + e for elevation bin e. Beside it,
// mirrored.features: the same records as mirrored crops would give them,
// channel −a lit for azimuth bin a (a mirror shows azimuth a as −a).
void WritePoseDataset(const TempDir& dir, int count, int channels = 16) {
  std::mt19937 random(3);
  std::uniform_int_distribution<int> azimuth_bin(0, 8), elevation_bin(0, 4);
  std::uniform_real_distribution<double> jitter(-1, 1);
  std::normal_distribution<float> noise(0, 0.3f);
  nlohmann::json records = nlohmann::json::array();
  FeatureFileHeader header;
  header.tasks = {"synthetic"};
  header.channels = channels;
  std::vector<std::vector<float>> features, mirrored;
  for (int i = 0; i < count; ++i) {
    const int a = azimuth_bin(random), e = elevation_bin(random);
    // Elevations stay off the pole, where the azimuth stops being defined.
    const double azimuth = a * 40.0 + 15 * jitter(random);
    const double elevation = std::min(10 + 20 * e + 7 * jitter(random), 85.0);
    const std::string image = "img/chair/" + std::to_string(i) + ".png";
    records.push_back(testing::PoseRecord(image, "mask/chair/" + std::to_string(i) + ".png",
                                          "model/chair/a/model.obj", i % 3 == 0 ? "table" : "chair",
                                          azimuth, elevation));
    header.images.push_back(image);
    std::vector<float> record(header.record_floats());
    for (float& value : record) value = noise(random);
    std::vector<float> mirror = record;
    const auto light = [channels](std::vector<float>* values, int channel) {
      if (channel >= channels) return;
      for (size_t k = 0; k < 256; ++k) (*values)[static_cast<size_t>(channel) * 256 + k] += 0.8f;
    };
    light(&record, a);
    light(&mirror, (9 - a) % 9);
    light(&record, 9 + e);
    light(&mirror, 9 + e);
    features.push_back(record);
    mirrored.push_back(mirror);
  }
  testing::WriteFile(dir / "data/pix3d.json", records.dump());
  for (const bool mirror : {false, true}) {
    header.mirrored = mirror;
    FeatureFileWriter writer;
    ASSERT_TRUE(writer.Open(dir / (mirror ? "mirrored.features" : "data.features"), header).ok());
    for (const auto& record : mirror ? mirrored : features) {
      ASSERT_TRUE(writer.Append(record.data()).ok());
    }
    ASSERT_TRUE(writer.Commit().ok());
  }
}

// Stage 1's training loss (both heads' cross-entropy) over `samples`, in eval
// mode.
double Stage1Loss(Stage1Net& net, const PoseSamples& samples) {
  torch::NoGradGuard no_grad;
  net->eval();
  const Stage1Logits logits = net->forward(samples.features, {});
  return (torch::cross_entropy_loss(logits.azimuth, samples.azimuth) +
          torch::cross_entropy_loss(logits.elevation, samples.elevation))
      .item<double>();
}

// What training guarantees on data built to be easy, whatever the machine's
// rounding: the last epoch's training loss is under half an untrained
// network's loss (about ln 9 + ln 5 = 3.8, a uniform guess). Not the kept
// model's: that is the first epoch with the best validation accuracy, which
// on easy data can come early, before the loss has fallen far.
void ExpectFarBelowAnUntrainedLoss(const PoseNetConfig& config, const PoseTrainingSummary& trained,
                                   const PoseSamples& samples) {
  torch::manual_seed(testing::TrainingSeed() + 1000);
  Stage1Net untrained(config);
  const double start = Stage1Loss(untrained, samples), end = trained.epochs.back().train_loss;
  testing::RecordFigure("loss_over_untrained", end / start);
  EXPECT_LT(end, 0.5 * start);
}

Stage1TrainingOptions Options(const TempDir& dir, const std::string& out, int epochs) {
  Stage1TrainingOptions options;
  options.dataset = dir / "data";
  options.features = dir / "data.features";
  options.out = dir / out;
  options.schedule.epochs = epochs;
  options.schedule.patience = 10;
  options.schedule.threads = 1;
  options.schedule.progress = false;
  options.schedule.seed = testing::TrainingSeed();
  return options;
}

// 400 samples of the easy dataset, 6 epochs at 0.003: a run that must fit it.
Stage1TrainingOptions EasyRun(const TempDir& dir, const std::string& out) {
  EXPECT_TRUE(MakeDirectories(dir / "data").ok());
  WritePoseDataset(dir, 400);
  Stage1TrainingOptions options = Options(dir, out, 6);
  options.schedule.learning_rate = 0.003;
  return options;
}

TEST(Stage1Test, LearnsThePoseFromTheFeaturesDeterministically) {
  TempDir dir;
  Stage1TrainingOptions options = EasyRun(dir, "a");
  auto first = TrainStage1(options);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_GT(first->validation_samples, 20);
  ASSERT_EQ(first->epochs.size(), 6u);
  // Far above chance (1/9 and 1/5) on data built to be easy, with room to
  // spare for any seed and any machine's rounding (bench/RESULTS.md, "Tests on
  // any machine"); bench/ measures real accuracies.
  const PoseEpoch& best = first->epochs[static_cast<size_t>(first->best_epoch - 1)];
  testing::RecordFigure("validation_azimuth", best.validation_azimuth);
  testing::RecordFigure("validation_elevation", best.validation_elevation);
  EXPECT_GT(best.validation_azimuth, 0.6);
  EXPECT_GT(best.validation_elevation, 0.6);
  options.out = dir / "b";
  auto second = TrainStage1(options);
  ASSERT_TRUE(second.ok());
  for (size_t e = 0; e < 6; ++e) {
    EXPECT_EQ(first->epochs[e].train_loss, second->epochs[e].train_loss);
  }
  // The saved model scores the whole set like the training saw it.
  PoseNetConfig config;
  auto net = LoadStage1(dir / "a", &config);
  ASSERT_TRUE(net.ok()) << net.status();
  EXPECT_EQ(config.variant, "compact");
  auto samples = LoadPoseSamples(dir / "data", "", dir / "data.features", GridSpec());
  ASSERT_TRUE(samples.ok()) << samples.status();
  auto predictions = PredictStage1(*net, *samples);
  ASSERT_TRUE(predictions.ok()) << predictions.status();
  const PoseAccuracyReport top1 = ScoreStage1(*predictions, *samples);
  const PoseAccuracyReport top2 = ScoreStage1(*predictions, *samples, 2);
  testing::RecordFigure("azimuth", top1.all.azimuth);
  EXPECT_GT(top1.all.azimuth, 0.7);
  ExpectFarBelowAnUntrainedLoss(config, *first, *samples);
  EXPECT_GE(top2.all.azimuth, top1.all.azimuth);
  ASSERT_EQ(top1.per_category.size(), 2u);
  EXPECT_EQ(top1.per_category.at("table").samples + top1.per_category.at("chair").samples, 400);
  EXPECT_NEAR(top1.mean_azimuth,
              (top1.per_category.at("table").azimuth + top1.per_category.at("chair").azimuth) / 2,
              1e-12);
}

TEST(Stage1Test, AnInterruptedRunResumesToTheSameModel) {
  TempDir dir;
  ASSERT_TRUE(MakeDirectories(dir / "data").ok());
  WritePoseDataset(dir, 120);
  auto straight = TrainStage1(Options(dir, "straight", 4));
  ASSERT_TRUE(straight.ok()) << straight.status();
  ASSERT_TRUE(TrainStage1(Options(dir, "resumed", 2)).ok());
  auto resumed = TrainStage1(Options(dir, "resumed", 4));  // as after a kill at epoch 2
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(resumed->resumed);
  ASSERT_EQ(resumed->epochs.size(), 4u);
  for (size_t e = 0; e < 4; ++e) {
    EXPECT_EQ(straight->epochs[e].train_loss, resumed->epochs[e].train_loss) << e;
  }
  EXPECT_EQ(ReadFile(dir / "straight/stage1.pt").value(),
            ReadFile(dir / "resumed/stage1.pt").value());
  // Other options in the same folder are refused, naming it.
  Stage1TrainingOptions other = Options(dir, "resumed", 4);
  other.schedule.learning_rate = 0.01;
  auto refused = TrainStage1(other);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("other options"), std::string::npos);
}

// The scratch baseline reads the images: here each azimuth bin has its own
// colour, far from the others (red and blue in three steps each), which the
// encoder trained with stage 1 must pick up.
TEST(Stage1Test, RgbInputLearnsFromTheImagesMirrorsByFlippingThemAndTakesBlocks) {
  TempDir dir;
  for (const char* folder : {"data/img/chair", "data/mask/chair", "data/model/chair/a"}) {
    ASSERT_TRUE(MakeDirectories(dir / folder).ok());
  }
  testing::WriteFile(dir / "data/model/chair/a/model.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  nlohmann::json records = nlohmann::json::array();
  for (int i = 0; i < 180; ++i) {
    const int a = i % 9;
    const std::string image = "img/chair/" + std::to_string(i) + ".png";
    const std::string mask = "mask/chair/" + std::to_string(i) + ".png";
    const cv::Vec3b colour(static_cast<uint8_t>(10 + 120 * (a / 3)), 128,
                           static_cast<uint8_t>(10 + 120 * (a % 3)));
    ASSERT_TRUE(cv::imwrite(dir / "data/" + image, cv::Mat3b(48, 48, colour)));
    ASSERT_TRUE(cv::imwrite(dir / "data/" + mask, cv::Mat1b(48, 48, uint8_t{255})));
    records.push_back(
        testing::PoseRecord(image, mask, "model/chair/a/model.obj", "chair", a * 40.0, 30));
  }
  testing::WriteFile(dir / "data/pix3d.json", records.dump());
  Stage1TrainingOptions options = Options(dir, "rgb", 8);
  options.features.clear();
  options.net.input = "rgb";
  options.net.input_channels = 3;
  options.schedule.learning_rate = 0.003;
  options.schedule.decay_every = 100;  // no decay: every epoch at the full rate
  auto trained = TrainStage1(options);
  ASSERT_TRUE(trained.ok()) << trained.status();
  PoseNetConfig config;
  auto net = LoadStage1(dir / "rgb", &config);
  ASSERT_TRUE(net.ok()) << net.status();
  EXPECT_EQ(config.input, "rgb");
  auto samples = LoadStage1Samples(config, dir / "data", "", "", 1);
  ASSERT_TRUE(samples.ok()) << samples.status();
  EXPECT_EQ(samples->features.sizes(), (std::vector<int64_t>{180, 3, 64, 64}));
  // Far better than an untrained network and than chance (1/9).
  ExpectFarBelowAnUntrainedLoss(config, *trained, *samples);
  auto predictions = PredictStage1(*net, *samples);
  ASSERT_TRUE(predictions.ok()) << predictions.status();
  const double azimuth = ScoreStage1(*predictions, *samples).all.azimuth;
  testing::RecordFigure("azimuth", azimuth);
  EXPECT_GT(azimuth, 0.5);

  // Mirror augmentation flips the crops themselves. Each picture is its own
  // mirror, so a mirror's label contradicts its crop's for every bin but 0 and
  // the azimuth head cannot fit both: training ends at a higher loss.
  auto mirrored = MirroredStage1Samples(config, *samples, dir / "data", "", "");
  ASSERT_TRUE(mirrored.ok()) << mirrored.status();
  EXPECT_TRUE(mirrored->mirrored);
  EXPECT_TRUE(torch::equal(mirrored->features, samples->features.flip({3})));
  options.mirror = true;
  options.out = dir / "rgb-mirrored";
  auto augmented = TrainStage1(options);
  ASSERT_TRUE(augmented.ok()) << augmented.status();
  testing::RecordFigure("plain_loss", trained->epochs.back().train_loss);
  testing::RecordFigure("mirrored_loss", augmented->epochs.back().train_loss);
  // (Seeds 1-6: 0.31-0.69 higher; dropout makes the plain run's last loss vary.)
  EXPECT_GT(augmented->epochs.back().train_loss, trained->epochs.back().train_loss + 0.1);

  // Its encoder takes the normal encoder's residual blocks: they are trained
  // and kept in the model (one epoch: only the architecture is checked).
  Stage1TrainingOptions with_blocks = options;
  with_blocks.mirror = false;
  with_blocks.net.rgb_blocks = 2;
  with_blocks.schedule.epochs = 1;
  with_blocks.out = dir / "rgb-blocks";
  ASSERT_TRUE(TrainStage1(with_blocks).ok());
  PoseNetConfig blocks_config;
  auto blocks_net = LoadStage1(dir / "rgb-blocks", &blocks_config);
  ASSERT_TRUE(blocks_net.ok()) << blocks_net.status();
  EXPECT_EQ(blocks_config.rgb_blocks, 2);
  auto weights = [](auto& module) {
    int64_t count = 0;
    for (const torch::Tensor& p : module->parameters()) count += p.numel();
    return count;
  };
  EXPECT_GT(weights(*blocks_net), weights(*net));
  PoseNetConfig features_with_blocks = with_blocks.net;
  features_with_blocks.input = "features";
  features_with_blocks.input_channels = 16;
  const absl::Status refused = features_with_blocks.Check();
  EXPECT_NE(refused.message().find("rgb blocks are for rgb input"), std::string::npos) << refused;

  // RGB takes no feature files: not as its input, not as its mirrors.
  options.mirror_features = dir / "data.features";
  EXPECT_FALSE(TrainStage1(options).ok());
  options.mirror_features.clear();
  options.features = dir / "data.features";
  EXPECT_FALSE(TrainStage1(options).ok());
}

// Test-time mirroring (posenet/stage1.h): the mirrored view of the samples
// reads a feature file of mirrored crops and mirrors the masks; a file of
// mirrored crops is refused where the plain view is asked for (training).
TEST(Stage1Test, MirroredSamplesNeedMirroredFeaturesAndMirrorTheirMasks) {
  TempDir dir;
  for (const char* folder : {"data/img/chair", "data/mask/chair", "data/model/chair/a"}) {
    ASSERT_TRUE(MakeDirectories(dir / folder).ok());
  }
  testing::WriteFile(dir / "data/model/chair/a/model.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  WritePoseDataset(dir, 4);
  // An L (the left column and the bottom row): its mirror is another mask.
  cv::Mat1b mask(48, 48, uint8_t{0});
  mask(cv::Rect(0, 0, 12, 48)).setTo(255);
  mask(cv::Rect(0, 36, 48, 12)).setTo(255);
  for (int i = 0; i < 4; ++i) {
    const std::string name = "chair/" + std::to_string(i) + ".png";
    ASSERT_TRUE(cv::imwrite(dir / ("data/mask/" + name), mask));
    ASSERT_TRUE(cv::imwrite(dir / ("data/img/" + name), cv::Mat3b(48, 48, cv::Vec3b(90, 90, 90))));
  }
  PoseNetConfig config;
  config.mask_side = 32;
  auto plain = LoadStage1Samples(config, dir / "data", "", dir / "data.features", 1);
  ASSERT_TRUE(plain.ok()) << plain.status();
  auto mirrored =
      MirroredStage1Samples(config, *plain, dir / "data", "", dir / "mirrored.features");
  ASSERT_TRUE(mirrored.ok()) << mirrored.status();
  EXPECT_TRUE(torch::equal(mirrored->stage1_masks, plain->stage1_masks.flip({3})));
  EXPECT_FALSE(torch::equal(mirrored->stage1_masks, plain->stage1_masks));

  auto not_mirrored =
      MirroredStage1Samples(config, *plain, dir / "data", "", dir / "data.features");
  ASSERT_FALSE(not_mirrored.ok());
  EXPECT_NE(not_mirrored.status().message().find("data.features is not of mirrored crops"),
            std::string::npos);
  auto for_training = LoadStage1Samples(config, dir / "data", "", dir / "mirrored.features", 1);
  ASSERT_FALSE(for_training.ok());
  EXPECT_NE(for_training.status().message().find("mirrored.features is of mirrored crops"),
            std::string::npos);
}

TEST(Stage1Test, MirrorAugmentationTrainsOnTheMirrorsWithTheirAzimuthMirrored) {
  TempDir dir;
  Stage1TrainingOptions options = EasyRun(dir, "mirrored");
  options.mirror = true;
  options.mirror_features = dir / "mirrored.features";
  auto augmented = TrainStage1(options);
  ASSERT_TRUE(augmented.ok()) << augmented.status();
  const PoseEpoch& best = augmented->epochs[static_cast<size_t>(augmented->best_epoch - 1)];
  testing::RecordFigure("validation_azimuth", best.validation_azimuth);
  EXPECT_GT(best.validation_azimuth, 0.6);
  // Mirrors whose features show the crop's own azimuth contradict their
  // mirrored labels for every bin but 0: the azimuth head cannot fit them
  // (its loss stays near (8/9)·ln 2 on those), so training ends higher.
  ASSERT_TRUE(
      testing::CopyFeaturesAsMirrored(dir / "data.features", dir / "unmirrored.features").ok());
  options.out = dir / "contradicted";
  options.mirror_features = dir / "unmirrored.features";
  auto contradicted = TrainStage1(options);
  ASSERT_TRUE(contradicted.ok()) << contradicted.status();
  const double fitted = augmented->epochs.back().train_loss;
  const double unfit = contradicted->epochs.back().train_loss;
  testing::RecordFigure("augmented_loss", fitted);
  testing::RecordFigure("contradicted_loss", unfit);
  EXPECT_GT(unfit, fitted + 0.2);
  // A plain file is refused as the mirrors, naming it.
  options.out = dir / "refused";
  options.mirror_features = dir / "data.features";
  auto refused = TrainStage1(options);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("data.features is not of mirrored crops"),
            std::string::npos)
      << refused.status();
}

TEST(Stage1Test, MirroredAzimuthBinsAreMinusKModN) {
  EXPECT_TRUE(torch::equal(MirroredAzimuthBins(torch::arange(9), 9),
                           torch::tensor({0, 8, 7, 6, 5, 4, 3, 2, 1}, torch::kLong)));
  EXPECT_TRUE(torch::equal(MirroredAzimuthBins(MirroredAzimuthBins(torch::arange(24), 24), 24),
                           torch::arange(24)));
}

TEST(Stage1Test, AverageMirroredReadsTheMirrorsAzimuthBinKAsMinusK) {
  Stage1Predictions plain, mirrored;
  plain.azimuth = torch::zeros({2, 9});
  mirrored.azimuth = torch::zeros({2, 9});
  // Sample 0: bin 2 (80°) in the crop, bin 7 (280°, that is −80°) in its mirror: they agree.
  plain.azimuth[0][2] = 1;
  mirrored.azimuth[0][7] = 1;
  // Sample 1: the crop says bin 1, its mirror bin 1 too (−40° unmirrored): half each.
  plain.azimuth[1][1] = 1;
  mirrored.azimuth[1][1] = 1;
  plain.elevation = torch::tensor({{0.f, 1.f, 0.f, 0.f, 0.f}, {0.f, 0.f, 1.f, 0.f, 0.f}});
  mirrored.elevation = torch::tensor({{0.f, 0.f, 1.f, 0.f, 0.f}, {0.f, 0.f, 1.f, 0.f, 0.f}});
  const Stage1Predictions mean = AverageMirrored(plain, mirrored);
  EXPECT_FLOAT_EQ(mean.azimuth[0][2].item<float>(), 1.f);
  EXPECT_FLOAT_EQ(mean.azimuth[1][1].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(mean.azimuth[1][8].item<float>(), 0.5f);
  EXPECT_FLOAT_EQ(mean.azimuth.sum().item<float>(), 2.f);
  // Elevation is the plain mean: a mirror does not change it.
  EXPECT_TRUE(torch::equal(mean.elevation, 0.5 * (plain.elevation + mirrored.elevation)));
}

TEST(Stage1Test, BadInputsGiveClearErrors) {
  TempDir dir;
  ASSERT_TRUE(MakeDirectories(dir / "data").ok());
  WritePoseDataset(dir, 30, /*channels=*/8);
  Stage1TrainingOptions options = Options(dir, "m", 1);
  auto channels = TrainStage1(options);
  ASSERT_FALSE(channels.ok());
  EXPECT_NE(channels.status().message().find("holds 8 feature channels; the network takes 16"),
            std::string::npos);
  // An annotation without features is named.
  nlohmann::json records = nlohmann::json::parse(ReadFile(dir / "data/pix3d.json").value());
  records[0]["img"] = "img/chair/unknown.png";
  testing::WriteFile(dir / "data/pix3d.json", records.dump());
  options.net.input_channels = 8;
  auto missing = TrainStage1(options);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("has no features of img/chair/unknown.png"),
            std::string::npos);
  options.net.variant = "resnet";
  EXPECT_FALSE(TrainStage1(options).ok());
}

}  // namespace
}  // namespace dmask
