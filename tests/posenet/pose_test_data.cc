#include "tests/posenet/pose_test_data.h"

#include <opencv2/imgcodecs.hpp>
#include <random>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "cache/cache.h"
#include "midlevel/feature_file.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask::testing {

nlohmann::json PoseRecord(const std::string& image, const std::string& mask,
                          const std::string& model, const std::string& category, double azimuth,
                          double elevation) {
  const Extrinsics extrinsics = ExtrinsicsFromCamera(CameraFrame::Spec(azimuth, elevation, 3.0));
  nlohmann::json rotation = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) {
    rotation.push_back(
        {extrinsics.rotation(r, 0), extrinsics.rotation(r, 1), extrinsics.rotation(r, 2)});
  }
  return {{"img", image},
          {"mask", mask},
          {"model", model},
          {"category", category},
          {"rot_mat", rotation},
          {"trans_mat",
           {extrinsics.translation.x(), extrinsics.translation.y(), extrinsics.translation.z()}}};
}

absl::Status CopyFeaturesAsMirrored(const std::string& from, const std::string& to) {
  DMASK_ASSIGN_OR_RETURN(const FeatureFile plain, FeatureFile::Open(from));
  FeatureFileHeader header = plain.header();
  header.mirrored = true;
  FeatureFileWriter writer;
  DMASK_RETURN_IF_ERROR(writer.Open(to, header));
  std::vector<float> record(header.record_floats());
  for (size_t i = 0; i < plain.size(); ++i) {
    DMASK_RETURN_IF_ERROR(plain.Read(i, record.data()));
    DMASK_RETURN_IF_ERROR(writer.Append(record.data()));
  }
  return writer.Commit();
}

int BarWidth(int azimuth_bin) { return 10 + 6 * azimuth_bin; }

cv::Mat1b CenteredBar(int side, int height, int width) {
  cv::Mat1b image(side, side, uint8_t{0});
  image(cv::Rect((side - width) / 2, (side - height) / 2, width, height)).setTo(255);
  return image;
}

absl::Status WriteBarsCache(const std::string& path, const std::string& mesh_path) {
  DMaskOptions options;
  options.mask_size = kBarsMaskSize;
  std::vector<uint8_t> grid(options.grid_bytes());
  for (int a = 0; a < options.grid.azimuth_bins; ++a) {
    for (int e = 0; e < options.grid.elevation_bins; ++e) {
      PackMask(CenteredBar(kBarsMaskSize, kBarsMaskSize, BarWidth(a)),
               grid.data() + options.grid.ViewIndex(a, e) * options.mask_bytes());
    }
  }
  CacheWriter writer(options);
  CachedModel model;
  model.id = kBarsModel;
  model.category = "chair";
  model.name = "bars";
  if (!mesh_path.empty()) {
    DMASK_ASSIGN_OR_RETURN(const auto library, Library::Open(mesh_path, LibraryOptions()));
    DMASK_ASSIGN_OR_RETURN(model.source_hash, library->SourceHash(library->models()[0]));
    model.source_path = mesh_path;
  }
  DMASK_RETURN_IF_ERROR(writer.Add(model, grid));
  return writer.Write(path).status();
}

absl::StatusOr<std::vector<BarsSample>> WriteBarsDataset(const std::string& root, int count,
                                                         unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_int_distribution<int> azimuth_bin(0, 8), elevation_bin(0, 3);
  std::uniform_real_distribution<double> jitter(-1, 1);
  for (const char* folder : {"/img/chair", "/mask/chair", "/model/chair/a"}) {
    DMASK_RETURN_IF_ERROR(MakeDirectories(root + folder));
  }
  DMASK_RETURN_IF_ERROR(
      WriteFileAtomically(root + "/" + kBarsModel, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"));
  nlohmann::json records = nlohmann::json::array();
  std::vector<BarsSample> samples;
  for (int i = 0; i < count; ++i) {
    const int a = azimuth_bin(random), e = elevation_bin(random);
    const std::string image = absl::StrCat("img/chair/", i, ".png");
    const std::string mask = absl::StrCat("mask/chair/", i, ".png");
    nlohmann::json record =
        PoseRecord(image, mask, kBarsModel, "chair", a * 40.0 + 10 * jitter(random),
                   10 + 20 * e + 5 * jitter(random));
    const int x0 = (96 - BarWidth(a)) / 2;
    record["bbox"] = {x0, 16, x0 + BarWidth(a), 80};
    records.push_back(record);
    if (!cv::imwrite(absl::StrCat(root, "/", mask), CenteredBar(96, 64, BarWidth(a))) ||
        !cv::imwrite(absl::StrCat(root, "/", image), cv::Mat3b(96, 96, cv::Vec3b(90, 90, 90)))) {
      return absl::InternalError(absl::StrCat("cannot write ", root, "/", image));
    }
    samples.push_back({image, a, e});
  }
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(root + "/pix3d.json", records.dump()));
  return samples;
}

}  // namespace dmask::testing
