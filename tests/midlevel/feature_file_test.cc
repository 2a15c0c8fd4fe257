#include "midlevel/feature_file.h"

#include <gtest/gtest.h>
#include <torch/script.h>

#include <fstream>

#include "midlevel/compute_features.h"
#include "synth/synth.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

FeatureFileHeader SmallHeader(int records) {
  FeatureFileHeader header;
  header.tasks = {"normal", "reshading"};
  header.channels = 16;
  header.side = 16;
  header.source = "test";
  for (int i = 0; i < records; ++i) header.images.push_back("img/chair/" + std::to_string(i));
  return header;
}

std::vector<float> Record(const FeatureFileHeader& header, int seed) {
  std::vector<float> record(header.record_floats());
  for (size_t k = 0; k < record.size(); ++k) record[k] = static_cast<float>(seed * 1000 + k);
  return record;
}

TEST(FeatureFileTest, RoundTripAndRandomAccess) {
  TempDir dir;
  const FeatureFileHeader header = SmallHeader(5);
  FeatureFileWriter writer;
  ASSERT_TRUE(writer.Open(dir / "f.bin", header).ok());
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(writer.Append(Record(header, i).data()).ok());
  ASSERT_TRUE(writer.Commit().ok());
  auto file = FeatureFile::Open(dir / "f.bin");
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(file->size(), 5u);
  EXPECT_EQ(file->header().tasks, header.tasks);
  EXPECT_EQ(file->header().images[3], "img/chair/3");
  std::vector<float> out(header.record_floats());
  for (const int i : {4, 0, 2}) {
    ASSERT_TRUE(file->Read(static_cast<size_t>(i), out.data()).ok());
    EXPECT_EQ(out, Record(header, i));
  }
  EXPECT_FALSE(file->Read(5, out.data()).ok());
  EXPECT_TRUE(file->Verify().ok());
  // An unfinished writer leaves no file.
  FeatureFileWriter partial;
  ASSERT_TRUE(partial.Open(dir / "g.bin", header).ok());
  ASSERT_TRUE(partial.Append(Record(header, 0).data()).ok());
  EXPECT_FALSE(partial.Commit().ok());
}

TEST(FeatureFileTest, DamageIsFoundAndNamed) {
  TempDir dir;
  const FeatureFileHeader header = SmallHeader(3);
  FeatureFileWriter writer;
  ASSERT_TRUE(writer.Open(dir / "f.bin", header).ok());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(writer.Append(Record(header, i).data()).ok());
  ASSERT_TRUE(writer.Commit().ok());
  std::string bytes = *ReadFile(dir / "f.bin");
  const size_t record_bytes = header.record_floats() * sizeof(float) + 8;
  // A flipped bit in record 1.
  std::string damaged = bytes;
  damaged[bytes.size() - record_bytes - 100] ^= 0x10;
  testing::WriteFile(dir / "d.bin", damaged);
  auto file = FeatureFile::Open(dir / "d.bin");
  ASSERT_TRUE(file.ok()) << file.status();
  std::vector<float> out(header.record_floats());
  EXPECT_TRUE(file->Read(0, out.data()).ok());
  const absl::Status read = file->Read(1, out.data());
  EXPECT_EQ(read.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(read.message().find("record 1 (img/chair/1)"), std::string::npos) << read;
  EXPECT_FALSE(file->Verify().ok());
  // Truncated, and a damaged header.
  testing::WriteFile(dir / "t.bin", bytes.substr(0, bytes.size() - 10));
  EXPECT_EQ(FeatureFile::Open(dir / "t.bin").status().code(), absl::StatusCode::kDataLoss);
  damaged = bytes;
  damaged[20] ^= 0x01;
  testing::WriteFile(dir / "h.bin", damaged);
  auto header_damaged = FeatureFile::Open(dir / "h.bin");
  ASSERT_FALSE(header_damaged.ok());
  EXPECT_NE(header_damaged.status().message().find("header"), std::string::npos);
  testing::WriteFile(dir / "n.bin", "not a feature file at all");
  EXPECT_FALSE(FeatureFile::Open(dir / "n.bin").ok());
}

TEST(ComputeFeaturesTest, EveryImageOfADatasetThroughTheEncoders) {
  TempDir dir;
  ASSERT_TRUE(MakeDirectories(dir / "library/chair").ok());
  testing::WriteObj(testing::MakeSymmetricChair(), dir / "library/chair/a.obj");
  SynthOptions synth;
  synth.libraries = {dir / "library"};
  synth.out = dir / "data";
  synth.images = 5;
  synth.image_size = 64;
  synth.supersampling = 1;
  synth.progress = false;
  ASSERT_TRUE(RunSynth(synth).ok());
  // Two stand-in encoders that honour the contract.
  for (const char* task : {"normal", "reshading"}) {
    torch::jit::Module module("Encoder");
    module.define(std::string(R"(
def forward(self, x):
    p = torch.adaptive_avg_pool2d(x, [16, 16])
    return torch.tanh(torch.cat([p, p, p[:, 0:2]], 1) * )") +
                  (std::string(task) == "normal" ? "1.0" : "-2.0") + ")\n");
    module.save(dir / (std::string(task) + ".pt"));
  }
  FeatureComputeOptions options;
  options.encoders = {{"normal", dir / "normal.pt", 64}, {"reshading", dir / "reshading.pt", 64}};
  options.batch = 2;  // batches of 2, 2, 1
  options.progress = false;
  auto summary = ComputeFeatures(dir / "data", options, dir / "features.bin");
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_EQ(summary->images, 5);
  EXPECT_EQ(summary->channels, 16);
  auto file = FeatureFile::Open(dir / "features.bin");
  ASSERT_TRUE(file.ok()) << file.status();
  ASSERT_EQ(file->size(), 5u);
  EXPECT_EQ(file->header().tasks, (std::vector<std::string>{"normal", "reshading"}));
  EXPECT_EQ(file->header().encoders[1]["hash"].get<std::string>().size(), 32u);
  std::vector<float> record(file->header().record_floats());
  ASSERT_TRUE(file->Read(4, record.data()).ok());
  // Channels 8..15 are the second encoder: −2× the first's input, so of the
  // opposite sign wherever the first is not zero.
  int opposite = 0, nonzero = 0;
  constexpr size_t kChannels8 = 8 * 256;
  for (size_t k = 0; k < kChannels8; ++k) {
    if (std::abs(record[k]) < 1e-3f) continue;
    ++nonzero;
    if (record[k] * record[k + kChannels8] < 0) ++opposite;
  }
  EXPECT_GT(nonzero, 100);
  EXPECT_EQ(opposite, nonzero);
  EXPECT_FALSE(file->header().mirrored);
  // --mirror: the encoders see each crop mirrored left-right. The stand-ins
  // pool, which commutes with the mirror: each feature row comes reversed.
  options.mirror = true;
  ASSERT_TRUE(ComputeFeatures(dir / "data", options, dir / "mirrored.bin").ok());
  auto mirrored_file = FeatureFile::Open(dir / "mirrored.bin");
  ASSERT_TRUE(mirrored_file.ok()) << mirrored_file.status();
  EXPECT_TRUE(mirrored_file->header().mirrored);
  std::vector<float> mirrored(record.size());
  ASSERT_TRUE(mirrored_file->Read(4, mirrored.data()).ok());
  int reversed = 0;
  for (size_t row = 0; row < record.size() / 16; ++row) {
    for (size_t x = 0; x < 16; ++x) {
      reversed += std::abs(mirrored[row * 16 + x] - record[row * 16 + 15 - x]) < 1e-5f;
    }
  }
  EXPECT_EQ(reversed, static_cast<int>(record.size()));
  EXPECT_NE(mirrored, record);
  options.mirror = false;
  // A bad encoder stops it before anything is written.
  options.encoders[1].path = dir / "missing.pt";
  auto failed = ComputeFeatures(dir / "data", options, dir / "other.bin");
  ASSERT_FALSE(failed.ok());
  EXPECT_NE(failed.status().message().find("missing.pt"), std::string::npos);
  EXPECT_FALSE(FileExists(dir / "other.bin"));
}

}  // namespace
}  // namespace dmask
