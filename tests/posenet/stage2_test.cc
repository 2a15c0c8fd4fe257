#include "posenet/stage2.h"

#include <gtest/gtest.h>

#include <random>

#include "cache/cache.h"
#include "midlevel/feature_file.h"
#include "posenet/evaluate.h"
#include "posenet/training.h"
#include "tests/posenet/pose_test_data.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

// Bars samples (tests/posenet/pose_test_data.h) whose features tell stage 1
// only the pair of azimuth bins ({0, 1}, {2, 3}, ...: channel a / 2) and the
// elevation bin (channel 9 + e), while their masks tell the bin exactly:
// stage 1 alone is right about half the time, stage 2 should settle the pair.
void WriteAmbiguousDataset(const TempDir& dir, int count) {
  auto samples = testing::WriteBarsDataset(dir / "data", count, 5);
  ASSERT_TRUE(samples.ok()) << samples.status();
  std::mt19937 random(5);
  std::normal_distribution<float> noise(0, 0.3f);
  FeatureFileHeader header;
  header.tasks = {"synthetic"};
  header.channels = 16;
  for (const testing::BarsSample& sample : *samples) header.images.push_back(sample.image);
  FeatureFileWriter writer;
  ASSERT_TRUE(writer.Open(dir / "data.features", header).ok());
  for (const testing::BarsSample& sample : *samples) {
    std::vector<float> values(header.record_floats());
    for (float& value : values) value = noise(random);
    for (int k = 0; k < 256; ++k) {
      values[static_cast<size_t>(sample.azimuth_bin / 2) * 256 + static_cast<size_t>(k)] += 1.0f;
      values[static_cast<size_t>(9 + sample.elevation_bin) * 256 + static_cast<size_t>(k)] += 1.0f;
    }
    ASSERT_TRUE(writer.Append(values.data()).ok());
  }
  ASSERT_TRUE(writer.Commit().ok());
  // A thin box as the bars model's mesh, for refinement.
  testing::WriteObj(testing::MakeBox({0.1f, 0.6f, 0.1f}), dir / "bar.obj");
  ASSERT_TRUE(testing::WriteBarsCache(dir / "data.dmask", dir / "bar.obj").ok());
}

Stage1TrainingOptions Stage1Options(const TempDir& dir) {
  Stage1TrainingOptions options;
  options.dataset = dir / "data";
  options.features = dir / "data.features";
  options.out = dir / "model";
  options.schedule.epochs = 4;
  options.schedule.learning_rate = 0.003;
  options.schedule.threads = 1;
  options.schedule.progress = false;
  options.schedule.seed = testing::TrainingSeed();
  return options;
}

Stage2TrainingOptions Stage2Options(const TempDir& dir, int epochs) {
  Stage2TrainingOptions options;
  options.dataset = dir / "data";
  options.features = dir / "data.features";
  options.cache = dir / "data.dmask";
  options.model = dir / "model";
  options.schedule.epochs = epochs;
  options.schedule.learning_rate = 0.003;
  options.schedule.threads = 1;
  options.schedule.progress = false;
  options.schedule.seed = testing::TrainingSeed();
  return options;
}

const PoseEvalSection& SectionNamed(const PoseEvaluation& evaluation, const std::string& name) {
  for (const PoseEvalSection& section : evaluation.sections) {
    if (section.name == name) return section;
  }
  ADD_FAILURE() << "no section " << name;
  return evaluation.sections.front();
}

TEST(Stage2Test, SettlesWhatStageOneCannotTellApart) {
  TempDir dir;
  WriteAmbiguousDataset(dir, 360);
  ASSERT_TRUE(TrainStage1(Stage1Options(dir)).ok());
  auto trained = TrainStage2(Stage2Options(dir, 4));
  ASSERT_TRUE(trained.ok()) << trained.status();
  ASSERT_EQ(trained->epochs.size(), 4u);

  PoseEvalOptions eval;
  eval.dataset = dir / "data";
  eval.features = dir / "data.features";
  eval.model = dir / "model";
  eval.cache = dir / "data.dmask";
  eval.threads = 1;
  for (const char* cad : {"annotated", "retrieved"}) {
    eval.cad = cad;
    auto evaluation = EvaluatePose(eval);
    ASSERT_TRUE(evaluation.ok()) << evaluation.status();
    // Stage 1 cannot tell the pairs apart, whatever it learns; stage 2 does.
    const double stage1 = SectionNamed(*evaluation, "stage1").top1.all.azimuth;
    const double two_stage = SectionNamed(*evaluation, "two_stage").top1.all.azimuth;
    const double accepted = SectionNamed(*evaluation, "two_stage_accepted").top1.all.azimuth;
    const std::string prefix = std::string(cad) + "_";
    testing::RecordFigure(prefix + "stage1", stage1);
    testing::RecordFigure(prefix + "two_stage_gain", two_stage - stage1);
    testing::RecordFigure(prefix + "accepted_gain", accepted - stage1);
    EXPECT_LT(stage1, 0.8) << cad;
    EXPECT_GT(two_stage, stage1 + 0.15) << cad;
    EXPECT_GT(accepted, stage1) << cad;
    // Retrieval alone reads the bar's width, so it knows the azimuth too.
    EXPECT_GT(SectionNamed(*evaluation, "retrieval").top1.all.azimuth, 0.9) << cad;
    EXPECT_EQ(evaluation->cad_agreement, 1.0);
    const nlohmann::json json = PoseEvaluationToJson(*evaluation);
    EXPECT_EQ(json.at("cad"), cad);
    EXPECT_EQ(json.at("two_stage").at("azimuth_confusion").size(), 9u);
    // Bin centres are at most half a bin plus the jitter from the truth.
    const ContinuousAccuracy& binned = SectionNamed(*evaluation, "two_stage").continuous.all;
    testing::RecordFigure(prefix + "median_error", binned.median_azimuth_error);
    testing::RecordFigure(prefix + "accuracy_30", binned.accuracy_30);
    EXPECT_EQ(binned.samples, 360);
    EXPECT_LT(binned.median_azimuth_error, 20.0);
    EXPECT_GT(binned.accuracy_30, 0.5);
  }

  // Test-time mirroring: stage 1 (and stage 2 after it) reads the mirrored
  // view too, and the report says so. (The bars are their own mirror, so the
  // copied records stand in for the mirrored crops' features.)
  ASSERT_TRUE(testing::CopyFeaturesAsMirrored(eval.features, dir / "mirrored.features").ok());
  eval.mirror = true;
  eval.mirror_features = dir / "mirrored.features";
  auto mirrored = EvaluatePose(eval);
  ASSERT_TRUE(mirrored.ok()) << mirrored.status();
  EXPECT_TRUE(mirrored->mirrored);
  EXPECT_TRUE(PoseEvaluationToJson(*mirrored).at("mirrored").get<bool>());
  EXPECT_EQ(SectionNamed(*mirrored, "two_stage").continuous.all.samples, 360);
  eval.mirror_features = eval.features;  // the plain crops are refused as their mirror
  auto refused = EvaluatePose(eval);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("is not of mirrored crops"), std::string::npos);
  eval.mirror_features.clear();  // mirroring features without their mirrors is refused
  auto without_mirrors = EvaluatePose(eval);
  ASSERT_FALSE(without_mirrors.ok());
  EXPECT_NE(without_mirrors.status().message().find("needs --mirror-features"), std::string::npos);
  eval.mirror = false;

  // Refinement renders the CAD model's mesh (a box, not the bars the masks
  // show, so only its bookkeeping is checked here; tests/pose/refine_test.cc
  // checks its answers).
  eval.refine = true;
  auto refined = EvaluatePose(eval);
  ASSERT_TRUE(refined.ok()) << refined.status();
  EXPECT_EQ(SectionNamed(*refined, "two_stage_refined").continuous.all.samples, 360);
  EXPECT_GT(refined->refine_renders, 10);
  const nlohmann::json json = PoseEvaluationToJson(*refined);
  EXPECT_TRUE(json.at("two_stage_refined").contains("continuous"));
  EXPECT_GT(json.at("refine").at("renders_per_sample"), 10);
  EXPECT_NE(PoseEvaluationToMarkdown(*refined).find("## two_stage_refined"), std::string::npos);
}

// With mask_side, stage 1 reads the object's mask beside the features, so it
// tells apart by the bar's width the pairs the features leave ambiguous; stage
// 2 trains and evaluates on such a stage 1 as on any other.
TEST(Stage2Test, AStageOneThatReadsTheMaskTellsThePairsApartItself) {
  TempDir dir;
  WriteAmbiguousDataset(dir, 360);
  Stage1TrainingOptions options = Stage1Options(dir);
  options.net.mask_side = 32;
  options.schedule.epochs = 8;
  options.schedule.decay_every = 100;  // no decay: every epoch at the full rate
  ASSERT_TRUE(TrainStage1(options).ok());
  PoseNetConfig config;
  auto net = LoadStage1(dir / "model", &config);
  ASSERT_TRUE(net.ok()) << net.status();
  EXPECT_EQ(config.mask_side, 32);
  // Without the masks it refuses, rather than guess.
  auto features_only = LoadPoseSamples(dir / "data", "", dir / "data.features", config.grid);
  ASSERT_TRUE(features_only.ok()) << features_only.status();
  auto refused = PredictStage1(*net, *features_only);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("reads the object's mask at 32x32"), std::string::npos);
  ASSERT_TRUE(TrainStage2(Stage2Options(dir, 2)).ok());

  PoseEvalOptions eval;
  eval.dataset = dir / "data";
  eval.features = dir / "data.features";
  eval.model = dir / "model";
  eval.cache = dir / "data.dmask";
  eval.cad = "annotated";
  eval.threads = 1;
  auto evaluation = EvaluatePose(eval);
  ASSERT_TRUE(evaluation.ok()) << evaluation.status();
  // Features alone stay under 0.8 (SettlesWhatStageOneCannotTellApart).
  const double stage1 = SectionNamed(*evaluation, "stage1").top1.all.azimuth;
  testing::RecordFigure("stage1_with_mask", stage1);
  EXPECT_GT(stage1, 0.85);
  EXPECT_GT(SectionNamed(*evaluation, "two_stage").top1.all.azimuth, 0.8);
}

TEST(Stage2Test, ResumesAndRefusesAStaleStageOne) {
  TempDir dir;
  WriteAmbiguousDataset(dir, 90);
  ASSERT_TRUE(TrainStage1(Stage1Options(dir)).ok());
  auto straight = TrainStage2(Stage2Options(dir, 2));
  ASSERT_TRUE(straight.ok()) << straight.status();
  const std::string straight_model = ReadFile(dir / "model/stage2.pt").value();
  ASSERT_EQ(std::system(("rm " + dir / "model/stage2.*").c_str()), 0);
  ASSERT_TRUE(TrainStage2(Stage2Options(dir, 1)).ok());
  auto resumed = TrainStage2(Stage2Options(dir, 2));
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_TRUE(resumed->resumed);
  EXPECT_EQ(ReadFile(dir / "model/stage2.pt").value(), straight_model);
  int candidates = 0;
  EXPECT_TRUE(LoadStage2(dir / "model", &candidates).ok());
  EXPECT_EQ(candidates, 3);

  // Stage 1 trained again (another seed): the old stage 2 is refused.
  ASSERT_EQ(std::system(("rm " + dir / "model/stage1.*").c_str()), 0);
  Stage1TrainingOptions other = Stage1Options(dir);
  other.schedule.seed = testing::TrainingSeed() + 1;
  ASSERT_TRUE(TrainStage1(other).ok());
  auto stale = LoadStage2(dir / "model", &candidates);
  ASSERT_FALSE(stale.ok());
  EXPECT_NE(stale.status().message().find("trained on another stage 1"), std::string::npos);

  Stage2TrainingOptions bad = Stage2Options(dir, 1);
  bad.cache = dir / "missing.dmask";
  auto no_cache = TrainStage2(bad);
  ASSERT_FALSE(no_cache.ok());
  EXPECT_NE(no_cache.status().message().find("missing.dmask"), std::string::npos);
}

}  // namespace
}  // namespace dmask
