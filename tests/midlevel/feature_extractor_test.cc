#include "midlevel/feature_extractor.h"

#include <gtest/gtest.h>
#include <torch/script.h>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

// A TorchScript module with `forward` as given, saved to `path`: stand-ins
// that honour (or break) the Taskonomy encoders' contract.
std::string SaveModule(const std::string& path, const std::string& forward) {
  torch::jit::Module module("Encoder");
  module.define(forward);
  module.save(path);
  return path;
}

// 3×S×S → 8×16×16 in [−1, 1]: pooled colours and their products.
constexpr char kGoodEncoder[] = R"(
def forward(self, x):
    p = torch.adaptive_avg_pool2d(x, [16, 16])
    return torch.tanh(torch.cat([p, p * p, p[:, 0:1] * p[:, 1:2], p[:, 1:2] - p[:, 2:3]], 1))
)";

TEST(FeatureExtractorTest, TorchScriptEncoderHonoursTheContract) {
  TempDir dir;
  EncoderSpec spec{"normal", SaveModule(dir / "good.pt", kGoodEncoder), 64};
  auto extractor = FeatureExtractor::Create(spec);
  ASSERT_TRUE(extractor.ok()) << extractor.status();
  torch::manual_seed(3);
  const torch::Tensor crops = torch::rand({3, 3, 64, 64}) * 2 - 1;
  auto features = (*extractor)->Extract(crops);
  ASSERT_TRUE(features.ok()) << features.status();
  EXPECT_EQ(features->sizes(), (std::vector<int64_t>{3, 8, 16, 16}));
  EXPECT_LE(features->abs().max().item<float>(), 1.0f);
  // A batch gives each crop's own result.
  for (int64_t i = 0; i < 3; ++i) {
    auto single = (*extractor)->Extract(crops.slice(0, i, i + 1));
    ASSERT_TRUE(single.ok());
    EXPECT_TRUE(torch::allclose(*single, features->slice(0, i, i + 1), 1e-5, 1e-6));
  }
  // Inputs of another size are refused with the expected one named.
  auto wrong = (*extractor)->Extract(torch::zeros({1, 3, 32, 32}));
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("N×3×64×64"), std::string::npos) << wrong.status();
}

TEST(FeatureExtractorTest, BadEncoderFilesGiveClearErrors) {
  TempDir dir;
  struct Case {
    std::string name, forward, expected;
  };
  const std::vector<Case> cases = {
      {"seven.pt", R"(
def forward(self, x):
    return torch.adaptive_avg_pool2d(x, [16, 16]).repeat(1, 3, 1, 1)[:, 0:7]
)",
       "output shape is [1, 7, 16, 16], expected [1, 8, 16, 16]"},
      {"double.pt", R"(
def forward(self, x):
    return torch.zeros([x.size(0), 8, 16, 16]).double()
)",
       "dtype is Double, expected float32"},
      {"tuple.pt", R"(
def forward(self, x):
    return (x, x)
)",
       "not a tensor"},
      {"nan.pt", R"(
def forward(self, x):
    return torch.zeros([x.size(0), 8, 16, 16]) / 0.0
)",
       "NaN"},
  };
  for (const Case& c : cases) {
    EncoderSpec spec{"reshading", SaveModule(dir / c.name, c.forward), 32};
    auto extractor = FeatureExtractor::Create(spec);
    ASSERT_FALSE(extractor.ok()) << c.name;
    EXPECT_NE(extractor.status().message().find(c.expected), std::string::npos)
        << c.name << ": " << extractor.status();
    EXPECT_NE(extractor.status().message().find(c.name), std::string::npos) << extractor.status();
  }
  auto missing = FeatureExtractor::Create({"normal", dir / "nowhere.pt", 32});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("does not exist"), std::string::npos);
  testing::WriteFile(dir / "garbage.pt", "this is not a zip archive");
  auto garbage = FeatureExtractor::Create({"normal", dir / "garbage.pt", 32});
  ASSERT_FALSE(garbage.ok());
  EXPECT_NE(garbage.status().message().find("not a TorchScript module"), std::string::npos)
      << garbage.status();
  EXPECT_FALSE(ParseEncoderFlag("normal").ok());
  auto flag = ParseEncoderFlag("normal=/x/enc.pt");
  ASSERT_TRUE(flag.ok());
  EXPECT_EQ(flag->task, "normal");
  EXPECT_EQ(flag->path, "/x/enc.pt");
}

}  // namespace
}  // namespace dmask
