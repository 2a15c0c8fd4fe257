#include "tests/midlevel/midlevel_test_data.h"

#include <gtest/gtest.h>

#include "synth/synth.h"
#include "util/file.h"

namespace dmask::testing {

std::string TinyDataset(const TempDir& dir) {
  EXPECT_TRUE(MakeDirectories(dir / "library/chair").ok());
  EXPECT_TRUE(MakeDirectories(dir / "library/table").ok());
  testing::WriteObj(testing::MakeSymmetricChair(), dir / "library/chair/a.obj");
  testing::WriteObj(testing::MakeBox({0.8f, 0.4f, 0.5f}), dir / "library/table/b.obj");
  SynthOptions synth;
  synth.libraries = {dir / "library"};
  synth.out = dir / "data";
  synth.images = 24;
  synth.image_size = 64;
  synth.supersampling = 1;
  synth.progress = false;
  EXPECT_TRUE(RunSynth(synth).ok());
  return synth.out;
}

MidlevelTrainingOptions TinyTraining(const std::string& dataset, const std::string& out) {
  MidlevelTrainingOptions options;
  options.encoder.task = "normal";
  options.encoder.input_size = 32;
  options.encoder.width = 4;
  options.dataset = dataset;
  options.out = out;
  options.epochs = 3;
  options.batch = 4;
  options.validation = 0.25;
  options.threads = 1;
  options.progress = false;
  options.seed = testing::TrainingSeed();
  return options;
}

}  // namespace dmask::testing
