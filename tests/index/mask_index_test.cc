#include "index/mask_index.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "cache/precompute.h"
#include "index/exact_retrieval.h"
#include "renderer/mask.h"
#include "tests/support/test_library.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

class MaskIndexTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::vector<testing::LibraryModel> models = {
        {"chair/chair.obj", testing::MakeSymmetricChair()}};
    for (int i = 0; i < 4; ++i) {
      models.push_back({"table/box" + std::to_string(i) + ".obj",
                        testing::MakeBox({1.0f, 0.1f + 0.15f * i, 0.6f})});
    }
    library_ = testing::WriteLibrary(dir_ / "library", models);
    options_.progress = false;
    options_.dmask.mask_size = 64;
    auto cache = testing::PrecomputeAndOpen({library_}, cache_path(), options_);
    ASSERT_TRUE(cache.ok()) << cache.status();
    cache_ = std::move(cache).value();
  }
  std::string cache_path() const { return dir_ / "cache.dmask"; }

  std::unique_ptr<MaskIndex> BuildIndex(const MaskIndexOptions& options) {
    auto gallery = GalleryFromCache(*cache_, options.matching.match_size, 2);
    EXPECT_TRUE(gallery.ok()) << gallery.status();
    auto index = MaskIndex::Create(std::move(gallery).value(), options, 2);
    EXPECT_TRUE(index.ok()) << index.status();
    return index.ok() ? std::move(index).value() : nullptr;
  }

  RetrievalRequest Request(const uint8_t* packed) const {
    RetrievalRequest request;
    request.packed_query = packed;
    request.mask_size = cache_->options().mask_size;
    return request;
  }

  TempDir dir_;
  std::string library_;
  PrecomputeOptions options_;
  std::unique_ptr<CacheReader> cache_;
};

TEST_F(MaskIndexTest, EveryBackendFindsEachGalleryMaskFirstLikeTheExactSearch) {
  for (const DescriptorKind kind : {DescriptorKind::kDistance, DescriptorKind::kArea}) {
    for (const std::string backend :
         {"auto", "flann-linear", "flann-kdtree", "faiss-hnsw", "faiss-flat"}) {
      MaskIndexOptions options;
      options.descriptor.kind = kind;
      options.descriptor.pca_dims = kind == DescriptorKind::kArea ? 0 : 32;
      options.search.backend = backend;
      options.shortlist = 16;
      std::unique_ptr<MaskIndex> index = BuildIndex(options);
      ASSERT_NE(index, nullptr);
      const std::string path = DefaultIndexPath(cache_path());
      ASSERT_TRUE(index->Save(path).ok());
      auto loaded = MaskIndex::LoadForCache(path, *cache_, options);
      ASSERT_TRUE(loaded.ok()) << loaded.status();
      EXPECT_EQ((*loaded)->gallery().size(), cache_->model_count() * 45);
      for (int64_t model = 0; model < cache_->model_count(); ++model) {
        for (const int view : {0, 13, 44}) {
          RetrievalRequest request = Request(*cache_->Mask(model, view));
          request.top_k = 3;
          auto indexed = (*loaded)->Retrieve(request);
          auto exact = RetrieveExact(index->gallery(), request, options.matching, 2);
          ASSERT_TRUE(indexed.ok() && exact.ok());
          // Boxes seen from straight above look alike, so several models may
          // score 1: the index must agree with the exact search, ties included.
          EXPECT_EQ(indexed->hits[0].score, exact->hits[0].score) << backend;
          EXPECT_EQ(indexed->per_model[0].model_id, exact->per_model[0].model_id) << backend;
          EXPECT_NEAR(indexed->hits[0].score, 1.0f, 1e-5);
        }
      }
    }
  }
}

TEST_F(MaskIndexTest, CategoriesFilterAndUnknownOnesListTheKnown) {
  std::unique_ptr<MaskIndex> index = BuildIndex(MaskIndexOptions());
  ASSERT_NE(index, nullptr);
  RetrievalRequest request = Request(*cache_->Mask(0, 0));
  request.category = "table";
  auto tables = index->Retrieve(request);
  ASSERT_TRUE(tables.ok());
  for (const auto& hit : tables->hits) EXPECT_EQ(hit.category, "table");
  request.category = "bed";
  auto unknown = index->Retrieve(request);
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(std::string(unknown.status().message()).find("chair, table"), std::string::npos);
}

TEST_F(MaskIndexTest, AnIndexOfAnotherCacheIsRefused) {
  const std::string path = DefaultIndexPath(cache_path());
  ASSERT_TRUE(BuildIndex(MaskIndexOptions())->Save(path).ok());
  // The library changes and the cache is rebuilt: the index no longer fits.
  testing::WriteObj(testing::MakeBox({0.2f, 1.0f, 0.2f}), library_ + "/table/box0.obj");
  cache_.reset();
  ASSERT_TRUE(Precompute({library_}, cache_path(), options_).ok());
  auto cache = CacheReader::Open(cache_path());
  ASSERT_TRUE(cache.ok());
  auto stale = MaskIndex::LoadForCache(path, **cache, MaskIndexOptions());
  ASSERT_FALSE(stale.ok());
  EXPECT_EQ(stale.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(std::string(stale.status().message()).find("built from another cache"),
            std::string::npos)
      << stale.status();
}

TEST_F(MaskIndexTest, DamagedIndexFilesAreRefused) {
  const std::string path = dir_ / "x.index";
  ASSERT_TRUE(BuildIndex(MaskIndexOptions())->Save(path).ok());
  const std::string good = *ReadFile(path);
  for (const size_t offset :
       {size_t{3}, size_t{20}, size_t{60}, size_t{100}, good.size() / 2, good.size() - 1}) {
    std::string bad = good;
    bad[offset] = static_cast<char>(bad[offset] ^ 0x40);
    testing::WriteFile(path, bad);
    EXPECT_FALSE(MaskIndex::Load(path, MaskIndexOptions()).ok()) << offset;
  }
  testing::WriteFile(path, good.substr(0, good.size() - 4));
  EXPECT_FALSE(MaskIndex::Load(path, MaskIndexOptions()).ok());
  testing::WriteFile(path, "not an index at all, but long enough to hold a header...........");
  EXPECT_FALSE(MaskIndex::Load(path, MaskIndexOptions()).ok());
}

// An exemplar gallery: the cache's masks written as images with a pix3d.json
// that names their models and poses, as a dataset's training masks would be.
TEST_F(MaskIndexTest, ExemplarMasksOfAnAnnotationFormAGallery) {
  const std::string root = dir_ / "dataset";
  ::mkdir(root.c_str(), 0755);
  ::mkdir((root + "/mask").c_str(), 0755);
  const GridSpec& grid = cache_->options().grid;
  std::string json = "[";
  int written = 0;
  for (int64_t model = 0; model < cache_->model_count(); ++model) {
    for (const int azimuth_bin : {0, 3, 6}) {
      const int view = grid.ViewIndex(azimuth_bin, 1);
      const std::string mask = "mask/" + std::to_string(written) + ".png";
      // A bigger, off-centre copy: normalization must undo that.
      cv::Mat1b image(200, 300, uint8_t{0});
      cv::Mat1b big;
      cv::resize(UnpackMask(*cache_->Mask(model, view), 64), big, cv::Size(128, 128), 0, 0,
                 cv::INTER_NEAREST);
      big.copyTo(image(cv::Rect(150, 40, 128, 128)));
      std::string mask_path = root;
      mask_path.append("/").append(mask);
      ASSERT_TRUE(cv::imwrite(mask_path, image));
      // The camera on the azimuth bin's centre, elevation 30°: x_cam = R·x + t.
      const CameraFrame camera = CameraFrame::Spec(grid.AzimuthCenter(azimuth_bin), 30, 3, 0);
      Eigen::Matrix3d rotation;
      rotation.row(0) = camera.right;
      rotation.row(1) = -camera.up;
      rotation.row(2) = camera.forward;
      const Eigen::Vector3d translation = -rotation * camera.position;
      char record[1024];
      std::snprintf(record, sizeof(record),
                    R"(%s{"img": "img/%d.png", "mask": "%s", "model": "%s", "category": "%s",)"
                    R"( "rot_mat": [[%.17g,%.17g,%.17g],[%.17g,%.17g,%.17g],[%.17g,%.17g,%.17g]],)"
                    R"( "trans_mat": [%.17g,%.17g,%.17g]})",
                    written > 0 ? "," : "", written, mask.c_str(), cache_->model(model).id.c_str(),
                    cache_->model(model).category.c_str(), rotation(0, 0), rotation(0, 1),
                    rotation(0, 2), rotation(1, 0), rotation(1, 1), rotation(1, 2), rotation(2, 0),
                    rotation(2, 1), rotation(2, 2), translation[0], translation[1], translation[2]);
      json += record;
      ++written;
    }
  }
  testing::WriteFile(root + "/pix3d.json", json + "]");
  auto gallery =
      GalleryFromAnnotations(root + "/pix3d.json", root, grid, QueryMaskOptions(), 64, 2);
  ASSERT_TRUE(gallery.ok()) << gallery.status();
  ASSERT_EQ(gallery->size(), written);
  EXPECT_EQ(gallery->models.size(), static_cast<size_t>(cache_->model_count()));
  for (int64_t entry = 0; entry < gallery->size(); ++entry) {
    EXPECT_EQ(gallery->entries[static_cast<size_t>(entry)].elevation_bin, 1);
  }
  auto index = MaskIndex::Create(*gallery, MaskIndexOptions(), 2);
  ASSERT_TRUE(index.ok()) << index.status();
  ASSERT_TRUE((*index)->Save(dir_ / "exemplars.index").ok());
  auto loaded = MaskIndex::Load(dir_ / "exemplars.index", MaskIndexOptions());
  ASSERT_TRUE(loaded.ok()) << loaded.status();
  EXPECT_EQ((*loaded)->gallery().source, gallery->source);
  const int64_t chair = *cache_->Find("chair/chair.obj");
  RetrievalRequest request = Request(*cache_->Mask(chair, grid.ViewIndex(3, 1)));
  auto result = (*loaded)->Retrieve(request);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->hits[0].model_id, "chair/chair.obj");
  EXPECT_EQ(result->hits[0].azimuth_bin, 3);
  EXPECT_GT(result->hits[0].score, 0.95f);

  // A missing mask is an error naming it.
  ASSERT_EQ(::unlink((root + "/mask/2.png").c_str()), 0);
  auto broken = GalleryFromAnnotations(root + "/pix3d.json", root, grid, QueryMaskOptions(), 64, 2);
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(std::string(broken.status().message()).find("mask/2.png"), std::string::npos)
      << broken.status();
}

}  // namespace
}  // namespace dmask
