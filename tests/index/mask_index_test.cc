#include "index/mask_index.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include "cache/precompute.h"
#include "index/exact_retrieval.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

class MaskIndexTest : public ::testing::Test {
 protected:
  void SetUp() override {
    library_ = dir_ / "library";
    ::mkdir(library_.c_str(), 0755);
    ::mkdir((library_ + "/table").c_str(), 0755);
    ::mkdir((library_ + "/chair").c_str(), 0755);
    for (int i = 0; i < 4; ++i) {
      testing::WriteObj(testing::MakeBox({1.0f, 0.1f + 0.15f * i, 0.6f}),
                        library_ + "/table/box" + std::to_string(i) + ".obj");
    }
    testing::WriteObj(testing::MakeSymmetricChair(), library_ + "/chair/chair.obj");
    options_.progress = false;
    options_.dmask.mask_size = 64;
    ASSERT_TRUE(Precompute({library_}, cache_path(), options_).ok());
    auto cache = CacheReader::Open(cache_path());
    ASSERT_TRUE(cache.ok());
    cache_ = std::move(cache).value();
  }
  std::string cache_path() const { return dir_ / "cache.dmask"; }

  TempDir dir_;
  std::string library_;
  PrecomputeOptions options_;
  std::unique_ptr<CacheReader> cache_;
};

TEST_F(MaskIndexTest, EveryGalleryMaskFindsItselfFirstLikeTheExactSearch) {
  const std::string path = DefaultIndexPath(cache_path());
  ASSERT_TRUE(MaskIndex::Build(*cache_, path, MaskIndexOptions(), 2).ok());
  auto index = MaskIndex::Load(path, *cache_, MaskIndexOptions());
  ASSERT_TRUE(index.ok()) << index.status();
  EXPECT_EQ((*index)->size(), cache_->model_count() * 45);
  for (int64_t model = 0; model < cache_->model_count(); ++model) {
    for (const int view : {0, 13, 44}) {
      RetrievalRequest request;
      request.packed_query = *cache_->Mask(model, view);
      request.top_k = 3;
      auto indexed = (*index)->Retrieve(request);
      auto exact = RetrieveExact(*cache_, request, TemplateMatchOptions(), 2);
      ASSERT_TRUE(indexed.ok() && exact.ok());
      // Boxes seen from straight above look alike, so several models may
      // score 1: the index must agree with the exact search, ties included.
      EXPECT_EQ(indexed->hits[0].score, exact->hits[0].score);
      EXPECT_EQ(indexed->per_model[0].model_id, exact->per_model[0].model_id);
      EXPECT_NEAR(indexed->hits[0].score, 1.0f, 1e-5);
    }
  }
  // Categories filter, unknown ones list the known.
  RetrievalRequest request;
  request.packed_query = *cache_->Mask(0, 0);
  request.category = "table";
  auto tables = (*index)->Retrieve(request);
  ASSERT_TRUE(tables.ok());
  for (const auto& hit : tables->hits) EXPECT_EQ(hit.category, "table");
  request.category = "bed";
  auto unknown = (*index)->Retrieve(request);
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(std::string(unknown.status().message()).find("chair, table"), std::string::npos);
}

TEST_F(MaskIndexTest, AnIndexOfAnotherCacheIsRefused) {
  const std::string path = DefaultIndexPath(cache_path());
  ASSERT_TRUE(MaskIndex::Build(*cache_, path, MaskIndexOptions(), 2).ok());
  // The library changes and the cache is rebuilt: the index no longer fits.
  testing::WriteObj(testing::MakeBox({0.2f, 1.0f, 0.2f}), library_ + "/table/box0.obj");
  cache_.reset();
  ASSERT_TRUE(Precompute({library_}, cache_path(), options_).ok());
  auto cache = CacheReader::Open(cache_path());
  ASSERT_TRUE(cache.ok());
  auto stale = MaskIndex::Load(path, **cache, MaskIndexOptions());
  ASSERT_FALSE(stale.ok());
  EXPECT_EQ(stale.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(std::string(stale.status().message()).find("built from another cache"),
            std::string::npos)
      << stale.status();
}

TEST_F(MaskIndexTest, DamagedIndexFilesAreRefused) {
  const std::string path = dir_ / "x.index";
  ASSERT_TRUE(MaskIndex::Build(*cache_, path, MaskIndexOptions(), 1).ok());
  const std::string good = *ReadFile(path);
  for (const size_t offset :
       {size_t{3}, size_t{20}, size_t{60}, good.size() / 2, good.size() - 1}) {
    std::string bad = good;
    bad[offset] = static_cast<char>(bad[offset] ^ 0x40);
    testing::WriteFile(path, bad);
    EXPECT_FALSE(MaskIndex::Load(path, *cache_, MaskIndexOptions()).ok()) << offset;
  }
  testing::WriteFile(path, good.substr(0, good.size() - 4));
  EXPECT_FALSE(MaskIndex::Load(path, *cache_, MaskIndexOptions()).ok());
}

}  // namespace
}  // namespace dmask
