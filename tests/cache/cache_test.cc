#include "cache/cache.h"

#include <gtest/gtest.h>

#include <random>

#include "cache/journal.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

DMaskOptions SmallOptions() {
  DMaskOptions options;
  options.grid.azimuth_bins = 3;
  options.grid.elevation_bins = 2;
  options.mask_size = 16;
  return options;
}

CachedModel Model(const std::string& id, const std::string& category) {
  CachedModel model;
  model.id = id;
  model.category = category;
  model.name = id + " name";
  model.source_path = "/library/" + id + ".obj";
  model.source_hash = Hash128{std::hash<std::string>()(id), 7};
  model.stats.triangles = 12;
  model.stats.input_faces = 14;
  model.stats.dropped_degenerate = 2;
  model.normalization.center = Eigen::Vector3d(1, 2, 3);
  model.normalization.scale = 0.5;
  return model;
}

std::vector<uint8_t> RandomGrid(const DMaskOptions& options, int seed) {
  std::mt19937 random(seed);
  std::vector<uint8_t> grid(options.grid_bytes());
  for (uint8_t& byte : grid) byte = static_cast<uint8_t>(random());
  return grid;
}

std::string WriteSmallCache(const std::string& path, const std::vector<std::string>& ids) {
  CacheWriter writer(SmallOptions());
  for (size_t i = 0; i < ids.size(); ++i) {
    EXPECT_TRUE(writer.Add(Model(ids[i], "chair"), RandomGrid(SmallOptions(), int(i))).ok());
  }
  auto content = writer.Write(path);
  EXPECT_TRUE(content.ok()) << content.status();
  return *ReadFile(path);
}

TEST(CacheTest, RoundTripKeepsEveryFieldAndMask) {
  TempDir dir;
  const DMaskOptions options = SmallOptions();
  CacheWriter writer(options);
  ASSERT_TRUE(writer.Add(Model("b", "table"), RandomGrid(options, 2)).ok());
  ASSERT_TRUE(writer.Add(Model("a", "chair"), RandomGrid(options, 1)).ok());
  EXPECT_FALSE(writer.Add(Model("a", "chair"), RandomGrid(options, 1)).ok());   // duplicate
  EXPECT_FALSE(writer.Add(Model("c", "chair"), std::vector<uint8_t>(3)).ok());  // wrong size
  auto content = writer.Write(dir / "cache.dmask");
  ASSERT_TRUE(content.ok()) << content.status();

  auto reader = CacheReader::Open(dir / "cache.dmask");
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_EQ((*reader)->content_hash(), *content);
  EXPECT_TRUE(SameRenderOptions((*reader)->options(), options));
  ASSERT_EQ((*reader)->model_count(), 2);
  EXPECT_EQ((*reader)->model(0).id, "a");  // sorted by id
  const CachedModel& b = (*reader)->model(*(*reader)->Find("b"));
  EXPECT_EQ(b.category, "table");
  EXPECT_EQ(b.name, "b name");
  EXPECT_EQ(b.source_path, "/library/b.obj");
  EXPECT_EQ(b.source_hash, Model("b", "").source_hash);
  EXPECT_EQ(b.stats.dropped_degenerate, 2);
  EXPECT_EQ(b.normalization.center, Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE((*reader)->Find("zzz").has_value());
  const std::vector<uint8_t> expected = RandomGrid(options, 2);
  for (int view = 0; view < options.grid.views(); ++view) {
    auto mask = (*reader)->Mask(*(*reader)->Find("b"), view);
    ASSERT_TRUE(mask.ok());
    EXPECT_EQ(
        0, std::memcmp(*mask, expected.data() + view * options.mask_bytes(), options.mask_bytes()));
  }
  EXPECT_FALSE((*reader)->Mask(0, options.grid.views()).ok());
  EXPECT_FALSE((*reader)->Mask(5, 0).ok());
  EXPECT_TRUE((*reader)->Verify().ok());
}

TEST(CacheTest, SameModelsInAnyOrderGiveTheSameBytes) {
  TempDir dir;
  const std::string forward = WriteSmallCache(dir / "f.dmask", {"x", "y", "z"});
  CacheWriter writer(SmallOptions());
  ASSERT_TRUE(writer.Add(Model("z", "chair"), RandomGrid(SmallOptions(), 2)).ok());
  ASSERT_TRUE(writer.Add(Model("x", "chair"), RandomGrid(SmallOptions(), 0)).ok());
  ASSERT_TRUE(writer.Add(Model("y", "chair"), RandomGrid(SmallOptions(), 1)).ok());
  ASSERT_TRUE(writer.Write(dir / "r.dmask").ok());
  EXPECT_TRUE(*ReadFile(dir / "r.dmask") == forward);
}

TEST(CacheTest, EveryFlippedByteIsDetected) {
  TempDir dir;
  const std::string original = WriteSmallCache(dir / "good.dmask", {"one", "two"});
  const std::string path = dir / "flipped.dmask";
  for (size_t offset = 0; offset < original.size(); ++offset) {
    std::string damaged = original;
    damaged[offset] = static_cast<char>(damaged[offset] ^ 0x10);
    testing::WriteFile(path, damaged);
    auto reader = CacheReader::Open(path);
    if (!reader.ok()) {
      EXPECT_NE(std::string(reader.status().message()).find(path), std::string::npos);
      continue;
    }
    EXPECT_FALSE((*reader)->Verify().ok()) << "flip at byte " << offset << " went unnoticed";
  }
}

TEST(CacheTest, DamagedMaskIsReportedWithItsRecord) {
  TempDir dir;
  const std::string original = WriteSmallCache(dir / "good.dmask", {"one", "two"});
  const DMaskOptions options = SmallOptions();
  std::string damaged = original;
  // The last byte of the file is in model 1 ("two"), last view.
  damaged.back() = static_cast<char>(damaged.back() ^ 1);
  testing::WriteFile(dir / "bad.dmask", damaged);
  auto reader = CacheReader::Open(dir / "bad.dmask");
  ASSERT_TRUE(reader.ok()) << reader.status();
  EXPECT_TRUE((*reader)->Mask(0, 0).ok());
  auto mask = (*reader)->Mask(1, options.grid.views() - 1);
  ASSERT_FALSE(mask.ok());
  EXPECT_EQ(mask.status().code(), absl::StatusCode::kDataLoss);
  const std::string message(mask.status().message());
  EXPECT_NE(message.find("'two'"), std::string::npos) << message;
  EXPECT_NE(message.find("view 5"), std::string::npos) << message;
  std::vector<std::string> problems;
  EXPECT_FALSE((*reader)->Verify(&problems).ok());
  EXPECT_GE(problems.size(), 1u);
}

TEST(CacheTest, TruncatedFilesAreRefused) {
  TempDir dir;
  const std::string original = WriteSmallCache(dir / "good.dmask", {"one", "two"});
  for (size_t length : {size_t{0}, size_t{10}, size_t{255}, size_t{256}, size_t{700},
                        original.size() / 2, original.size() - 1}) {
    testing::WriteFile(dir / "short.dmask", original.substr(0, length));
    auto reader = CacheReader::Open(dir / "short.dmask");
    ASSERT_FALSE(reader.ok()) << length;
    EXPECT_NE(std::string(reader.status().message()).find("truncated"), std::string::npos)
        << reader.status();
  }
}

TEST(CacheTest, NotACacheIsSaidSo) {
  TempDir dir;
  testing::WriteFile(dir / "text.dmask", std::string(300, 'x'));
  auto reader = CacheReader::Open(dir / "text.dmask");
  ASSERT_FALSE(reader.ok());
  EXPECT_NE(std::string(reader.status().message()).find("not a dmask cache"), std::string::npos);
  EXPECT_EQ(CacheReader::Open(dir / "missing.dmask").status().code(), absl::StatusCode::kNotFound);
}

TEST(JournalTest, KeepsFinishedRecordsAndDropsATornOne) {
  TempDir dir;
  const DMaskOptions options = SmallOptions();
  {
    JournalWriter journal;
    ASSERT_TRUE(journal.Open(dir / "j.partial", options).ok());
    ASSERT_TRUE(journal.Append(Model("a", "chair"), RandomGrid(options, 1)).ok());
    ASSERT_TRUE(journal.Append(Model("b", "sofa"), RandomGrid(options, 2)).ok());
  }
  std::string bytes = *ReadFile(dir / "j.partial");
  testing::WriteFile(dir / "j.partial", bytes.substr(0, bytes.size() - 5));
  const std::vector<JournalEntry> entries = ReadJournal(dir / "j.partial", options);
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0].model.id, "a");
  EXPECT_EQ(entries[0].grid, RandomGrid(options, 1));
  EXPECT_EQ(entries[0].model.source_hash, Model("a", "").source_hash);
  DMaskOptions other = options;
  other.mask_size = 32;
  EXPECT_TRUE(ReadJournal(dir / "j.partial", other).empty());
}

}  // namespace
}  // namespace dmask
