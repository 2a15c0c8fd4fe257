#include "index/descriptor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace dmask {
namespace {

// A centred square of side `side` in a 64×64 mask, as match rows.
std::vector<uint64_t> Square(int side) {
  std::vector<uint64_t> rows(64, 0);
  const int first = 32 - side / 2;
  for (int y = first; y < first + side; ++y) {
    for (int x = first; x < first + side; ++x) rows[y] |= uint64_t{1} << x;
  }
  return rows;
}

double Distance(const std::vector<float>& a, const std::vector<float>& b) {
  double sum = 0;
  for (size_t i = 0; i < a.size(); ++i) sum += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(sum);
}

std::vector<float> Describe(const std::vector<uint64_t>& rows, DescriptorKind kind) {
  DescriptorOptions options;
  options.kind = kind;
  options.pca_dims = 0;
  std::vector<float> out(static_cast<size_t>(options.raw_dims()));
  RawDescriptor(rows.data(), 64, options, out.data());
  return out;
}

TEST(DescriptorTest, AreaFractionsAndSignedDistancesOfASquare) {
  const auto area = Describe(Square(32), DescriptorKind::kArea);
  ASSERT_EQ(area.size(), 256u);
  EXPECT_FLOAT_EQ(area[8 * 16 + 8], 1.0f);  // inside
  EXPECT_FLOAT_EQ(area[0], 0.0f);           // outside
  const auto distance = Describe(Square(32), DescriptorKind::kDistance);
  EXPECT_FLOAT_EQ(distance[8 * 16 + 8], 1.0f);  // deep inside: clipped
  EXPECT_FLOAT_EQ(distance[0], -1.0f);          // far outside: clipped
}

TEST(DescriptorTest, DistanceDescriptorsMoveLessThanAreaOnesWhenABoundaryMoves) {
  // Relative to the gap between clearly different shapes, a 2-pixel boundary
  // shift moves the signed-distance descriptor less than the area one.
  for (const DescriptorKind kind : {DescriptorKind::kArea, DescriptorKind::kDistance}) {
    const double shift = Distance(Describe(Square(36), kind), Describe(Square(40), kind));
    const double different = Distance(Describe(Square(20), kind), Describe(Square(40), kind));
    EXPECT_GT(different, 2 * shift) << DescriptorKindName(kind);
  }
}

TEST(DescriptorTest, ProjectionKeepsTheDirectionsOfLargestVariance) {
  // Points spread along (1, 1, 0), a little along z: the first component is
  // that direction, the basis is orthonormal, the fit is deterministic.
  std::mt19937 random(3);
  std::normal_distribution<float> wide(0, 5), narrow(0, 0.1f);
  std::vector<float> data;
  for (int i = 0; i < 500; ++i) {
    const float t = wide(random);
    data.insert(data.end(), {t + 1, t - 2, narrow(random) + 3});
  }
  const Projection projection = Projection::Fit(data.data(), 500, 3, 2);
  EXPECT_NEAR(std::abs(projection.basis[0]), std::sqrt(0.5), 0.01);
  EXPECT_NEAR(std::abs(projection.basis[1]), std::sqrt(0.5), 0.01);
  EXPECT_NEAR(projection.basis[2], 0.0, 0.01);
  double dot = 0, norm = 0;
  for (int d = 0; d < 3; ++d) {
    dot += projection.basis[d] * projection.basis[3 + d];
    norm += projection.basis[3 + d] * projection.basis[3 + d];
  }
  EXPECT_NEAR(dot, 0.0, 1e-5);
  EXPECT_NEAR(norm, 1.0, 1e-5);
  const Projection again = Projection::Fit(data.data(), 500, 3, 2);
  EXPECT_EQ(projection.basis, again.basis);
  float out[2];
  projection.Apply(projection.mean.data(), out);
  EXPECT_FLOAT_EQ(out[0], 0.0f);
}

TEST(DescriptorTest, OptionsAndNamesAreChecked) {
  DescriptorOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.pca_dims = 300;
  EXPECT_FALSE(options.Check().ok());
  EXPECT_FALSE(ParseDescriptorKind("hog").ok());
  EXPECT_EQ(*ParseDescriptorKind("area"), DescriptorKind::kArea);
}

}  // namespace
}  // namespace dmask
