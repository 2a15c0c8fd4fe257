#pragma once

// Pix3D annotations: the dataset's own pix3d.json (a list of records with
// img, mask, model, category, rot_mat, trans_mat, ...) and the Mesh R-CNN
// split files (COCO-style images / annotations / categories, the mask path in
// `segmentation`), such as ../shared/pix3d/pix3d_s1_test.json. The format is
// recognised from the top-level JSON value. Paths stay as written, relative
// to the dataset root.

#include <Eigen/Core>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/camera.h"

namespace dmask {

struct Pix3dSample {
  std::string image;                                       // "img/chair/0001.png"
  std::string mask;                                        // "mask/chair/0001.png"
  std::string model;                                       // "model/chair/IKEA_X/model.obj"
  std::string category;                                    // "chair"
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // x_cam = R·x_obj + t
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  ViewAngles angles;  // by the spec's formulas from rotation and translation
  // The camera: pix3d.json gives img_size and focal_length in millimetres
  // (Blender's camera: a 32 mm sensor across the larger image side, principal
  // point at the centre); the splits give width, height and K = [f, cx, cy].
  // 0 when the file has none.
  int width = 0, height = 0;
  double focal_px = 0, cx = 0, cy = 0;
  // [x0, y0, x1, y1] of the object in pixels (the splits' COCO [x, y, w, h]
  // converted); all 0 when absent.
  double bbox[4] = {0, 0, 0, 0};
  bool truncated = false;
  bool occluded = false;
  bool slightly_occluded = false;
  // The record's other string and number fields, numbers as their JSON text
  // (a synthetic dataset's amodal_mask, predicted_mask, normal, reshading,
  // depth, depth_scale, ...).
  std::map<std::string, std::string> extra;

  bool has_camera() const { return width > 0 && height > 0 && focal_px > 0; }
  Intrinsics intrinsics() const { return IntrinsicsFromPix3d(focal_px, cx, cy, width, height); }
};

// Pix3D's focal length in millimetres ↔ pixels for a W×H image.
double FocalMmToPixels(double focal_mm, int width, int height);
double FocalPixelsToMm(double focal_px, int width, int height);

// The pose labels of the spec for one sample at a bin count.
struct PoseLabels {
  int azimuth_bin = 0;  // the plain bin: the training label
  int elevation_bin = 0;
  // Every azimuth bin that counts as correct at evaluation (the bin, plus its
  // neighbour when the azimuth lies within the overlap of their border).
  std::vector<int> accepted_azimuth_bins;
};
PoseLabels LabelsFor(const ViewAngles& angles, const GridSpec& grid);

// The real-data protocol's halves (../shared/pix3d/README.md): a sample's
// number is that of its image file (img/chair/0412.jpg: 412; its mask's when
// the record names no image). Settings are chosen on the even numbers and
// figures reported on the odd ones.
enum class Pix3dSplit { kAll, kEven, kOdd };
// "all", "even" or "odd".
absl::StatusOr<Pix3dSplit> ParsePix3dSplit(const std::string& name);
bool InSplit(const Pix3dSample& sample, Pix3dSplit split);

// Which samples a reader keeps. Defaults keep everything.
struct Pix3dFilter {
  std::vector<std::string> categories;  // empty: all
  Pix3dSplit split = Pix3dSplit::kAll;
  bool drop_truncated = false;
  bool drop_occluded = false;  // `occluded` and `slightly_occluded`
  // OpenPix3dDataset: drop (and count) the samples whose image, mask or model
  // file is missing, instead of failing. Keeps() does not look at files.
  bool drop_missing_files = false;

  bool Keeps(const Pix3dSample& sample) const;
};
std::vector<Pix3dSample> FilterSamples(std::vector<Pix3dSample> samples, const Pix3dFilter& filter);

// Reads either format; an error names the file and the record and field at
// fault.
absl::StatusOr<std::vector<Pix3dSample>> ReadPix3dAnnotations(const std::string& path);
// The same, from the file's text; `path` names it in errors.
absl::StatusOr<std::vector<Pix3dSample>> ParsePix3dAnnotations(const std::string& text,
                                                               const std::string& path);

// A Pix3D root on disk: annotations whose image, mask and model files all
// exist under `root` (img/, mask/, model/ as the annotations name them).
struct Pix3dDataset {
  std::string root;
  std::vector<Pix3dSample> samples;
  // With Pix3dFilter::drop_missing_files: how many samples were dropped, and
  // the first few missing files.
  int64_t dropped_missing = 0;
  std::vector<std::string> first_missing;

  std::string PathOf(const std::string& relative) const { return root + "/" + relative; }
};
// Reads `annotations` (default: ROOT/pix3d.json) and checks that every file a
// kept sample names is there; the error counts the missing files and lists
// the first ones (unless the filter drops those samples).
absl::StatusOr<Pix3dDataset> OpenPix3dDataset(const std::string& root,
                                              const std::string& annotations = "",
                                              const Pix3dFilter& filter = {});

// A Mesh R-CNN split file (COCO-style images / annotations / categories)
// of pix3d.json records as dmask's datasets write them: one image entry per
// record, the mask path in `segmentation`, K, rot_mat and trans_mat kept, and
// the synthetic fields (amodal_mask, predicted_mask, normal, reshading,
// depth, depth_scale) where a record has them.
nlohmann::json MeshRcnnSplitJson(const std::vector<const nlohmann::json*>& records);

// Writes a dataset's annotation files under `root`, each atomically:
// pix3d.json (every record, in order) and splits/pix3d_s{1,2}_{train,test}.json,
// a record in s1's test split when `s1_test(record)`, in s2's when `s2_test`.
absl::Status WritePix3dAnnotations(const std::string& root,
                                   const std::vector<const nlohmann::json*>& records,
                                   const std::function<bool(const nlohmann::json&)>& s1_test,
                                   const std::function<bool(const nlohmann::json&)>& s2_test);

}  // namespace dmask
