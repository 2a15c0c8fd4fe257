#include "dataset/pix3d.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "renderer/category_map.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

using Json = nlohmann::json;

// Reads the fields both formats share; `where` names the record in errors.
absl::Status ReadPose(const Json& record, const std::string& where, Pix3dSample* sample) {
  const Json* rotation = record.contains("rot_mat") ? &record["rot_mat"] : nullptr;
  const Json* translation = record.contains("trans_mat") ? &record["trans_mat"] : nullptr;
  if (rotation == nullptr || !rotation->is_array() || rotation->size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": rot_mat must be a 3×3 array"));
  }
  if (translation == nullptr || !translation->is_array() || translation->size() != 3) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": trans_mat must be 3 numbers"));
  }
  for (int r = 0; r < 3; ++r) {
    const Json& row = (*rotation)[r];
    if (!row.is_array() || row.size() != 3) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": rot_mat must be a 3×3 array"));
    }
    for (int c = 0; c < 3; ++c) {
      if (!row[c].is_number()) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": rot_mat holds a non-number"));
      }
      sample->rotation(r, c) = row[c].get<double>();
    }
    if (!(*translation)[r].is_number()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": trans_mat holds a non-number"));
    }
    sample->translation[r] = (*translation)[r].get<double>();
  }
  if (!sample->rotation.allFinite() || !sample->translation.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": the pose is not finite"));
  }
  sample->angles = AnglesFromExtrinsics(sample->rotation, sample->translation);
  return absl::OkStatus();
}

absl::StatusOr<std::string> RequiredString(const Json& record, const char* field,
                                           const std::string& where) {
  if (!record.contains(field) || !record[field].is_string()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": '", field, "' must be a string"));
  }
  return record[field].get<std::string>();
}

// An optional number; absent is `fallback`, present but not a finite number
// is an error.
absl::StatusOr<double> OptionalNumber(const Json& record, const char* field, double fallback,
                                      const std::string& where) {
  if (!record.contains(field) || record[field].is_null()) return fallback;
  if (!record[field].is_number() || !std::isfinite(record[field].get<double>())) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": '", field, "' must be a number"));
  }
  return record[field].get<double>();
}

// `count` finite numbers in a list, or nothing when the field is absent.
absl::StatusOr<std::vector<double>> OptionalNumbers(const Json& record, const char* field,
                                                    size_t count, const std::string& where) {
  if (!record.contains(field) || record[field].is_null()) return std::vector<double>{};
  const Json& value = record[field];
  const absl::Status bad = absl::InvalidArgumentError(
      absl::StrCat(where, ": '", field, "' must be ", count, " numbers"));
  if (!value.is_array() || value.size() != count) return bad;
  std::vector<double> numbers;
  for (const Json& item : value) {
    if (!item.is_number() || !std::isfinite(item.get<double>())) return bad;
    numbers.push_back(item.get<double>());
  }
  return numbers;
}

absl::Status CheckCamera(const Pix3dSample& sample, const std::string& where) {
  if (sample.width < 0 || sample.height < 0 || sample.width > 100000 || sample.height > 100000 ||
      sample.focal_px < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": the image size or focal length is out of range"));
  }
  return absl::OkStatus();
}

// String and number fields a reader does not consume, kept (numbers as their
// JSON text) for whoever knows them.
void KeepExtras(const Json& record, Pix3dSample* sample) {
  static const std::set<std::string>* const kConsumed =
      new std::set<std::string>{"img", "mask", "model", "category", "segmentation", "file_name"};
  for (const auto& [key, value] : record.items()) {
    if (kConsumed->count(key) > 0) continue;
    if (value.is_string()) {
      sample->extra[key] = value.get<std::string>();
    } else if (value.is_number()) {
      sample->extra[key] = value.dump();
    }
  }
}

bool Flag(const Json& record, const char* field) {
  if (!record.contains(field)) return false;
  const Json& value = record[field];
  return value.is_boolean() ? value.get<bool>() : value.is_number() && value.get<double>() != 0;
}

absl::StatusOr<std::vector<Pix3dSample>> ReadPix3dList(const Json& records,
                                                       const std::string& path) {
  std::vector<Pix3dSample> samples;
  for (size_t i = 0; i < records.size(); ++i) {
    const std::string where = absl::StrCat(path, ": record ", i);
    const Json& record = records[i];
    if (!record.is_object()) return absl::InvalidArgumentError(where + " is not an object");
    Pix3dSample sample;
    DMASK_ASSIGN_OR_RETURN(sample.image, RequiredString(record, "img", where));
    DMASK_ASSIGN_OR_RETURN(sample.mask, RequiredString(record, "mask", where));
    DMASK_ASSIGN_OR_RETURN(sample.model, RequiredString(record, "model", where));
    DMASK_ASSIGN_OR_RETURN(sample.category, RequiredString(record, "category", where));
    DMASK_RETURN_IF_ERROR(ReadPose(record, where, &sample));
    DMASK_ASSIGN_OR_RETURN(const std::vector<double> size,
                           OptionalNumbers(record, "img_size", 2, where));
    if (!size.empty()) {
      sample.width = static_cast<int>(size[0]);
      sample.height = static_cast<int>(size[1]);
    }
    DMASK_ASSIGN_OR_RETURN(const double focal_mm, OptionalNumber(record, "focal_length", 0, where));
    if (focal_mm > 0 && sample.width > 0 && sample.height > 0) {
      sample.focal_px = FocalMmToPixels(focal_mm, sample.width, sample.height);
      sample.cx = 0.5 * sample.width;
      sample.cy = 0.5 * sample.height;
    }
    DMASK_ASSIGN_OR_RETURN(const std::vector<double> bbox,
                           OptionalNumbers(record, "bbox", 4, where));
    std::copy(bbox.begin(), bbox.end(), sample.bbox);
    DMASK_RETURN_IF_ERROR(CheckCamera(sample, where));
    sample.truncated = Flag(record, "truncated");
    sample.occluded = Flag(record, "occluded");
    sample.slightly_occluded = Flag(record, "slightly_occluded");
    KeepExtras(record, &sample);
    samples.push_back(std::move(sample));
  }
  return samples;
}

absl::StatusOr<std::vector<Pix3dSample>> ReadMeshRcnnSplit(const Json& split,
                                                           const std::string& path) {
  for (const char* section : {"images", "annotations", "categories"}) {
    if (!split.contains(section) || !split[section].is_array()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": a Mesh R-CNN split needs a '", section, "' list"));
    }
  }
  // Ids are numbers in some files and strings in others.
  auto key = [](const Json& id) { return id.is_string() ? id.get<std::string>() : id.dump(); };
  struct Image {
    std::string file_name;
    int width = 0, height = 0;
  };
  std::map<std::string, std::string> categories;
  std::map<std::string, Image> images;
  for (const Json& category : split["categories"]) {
    if (!category.is_object() || !category.contains("id") || !category.contains("name") ||
        !category["name"].is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": a category lacks id or name"));
    }
    categories[key(category["id"])] = category["name"].get<std::string>();
  }
  for (const Json& image : split["images"]) {
    if (!image.is_object() || !image.contains("id") || !image.contains("file_name") ||
        !image["file_name"].is_string()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": an image lacks id or file_name"));
    }
    const std::string where = absl::StrCat(path, ": image ", image["id"].dump());
    DMASK_ASSIGN_OR_RETURN(const double width, OptionalNumber(image, "width", 0, where));
    DMASK_ASSIGN_OR_RETURN(const double height, OptionalNumber(image, "height", 0, where));
    images[key(image["id"])] = {image["file_name"].get<std::string>(), static_cast<int>(width),
                                static_cast<int>(height)};
  }
  std::vector<Pix3dSample> samples;
  const Json& annotations = split["annotations"];
  for (size_t i = 0; i < annotations.size(); ++i) {
    const std::string where = absl::StrCat(path, ": annotation ", i);
    const Json& record = annotations[i];
    if (!record.is_object() || !record.contains("image_id") || !record.contains("category_id")) {
      return absl::InvalidArgumentError(where + " lacks image_id or category_id");
    }
    Pix3dSample sample;
    const auto image = images.find(key(record["image_id"]));
    if (image == images.end()) return absl::InvalidArgumentError(where + ": unknown image_id");
    const auto category = categories.find(key(record["category_id"]));
    if (category == categories.end()) {
      return absl::InvalidArgumentError(where + ": unknown category_id");
    }
    sample.image = image->second.file_name;
    sample.width = image->second.width;
    sample.height = image->second.height;
    sample.category = category->second;
    DMASK_ASSIGN_OR_RETURN(sample.mask, RequiredString(record, "segmentation", where));
    DMASK_ASSIGN_OR_RETURN(sample.model, RequiredString(record, "model", where));
    DMASK_RETURN_IF_ERROR(ReadPose(record, where, &sample));
    DMASK_ASSIGN_OR_RETURN(const std::vector<double> k, OptionalNumbers(record, "K", 3, where));
    if (!k.empty()) {
      sample.focal_px = k[0];
      sample.cx = k[1];
      sample.cy = k[2];
    }
    DMASK_ASSIGN_OR_RETURN(const std::vector<double> box,
                           OptionalNumbers(record, "bbox", 4, where));
    if (!box.empty()) {  // COCO: x, y, width, height
      sample.bbox[0] = box[0];
      sample.bbox[1] = box[1];
      sample.bbox[2] = box[0] + box[2];
      sample.bbox[3] = box[1] + box[3];
    }
    DMASK_RETURN_IF_ERROR(CheckCamera(sample, where));
    KeepExtras(record, &sample);
    samples.push_back(std::move(sample));
  }
  return samples;
}

}  // namespace

double FocalMmToPixels(double focal_mm, int width, int height) {
  return focal_mm / 32.0 * std::max(width, height);
}

double FocalPixelsToMm(double focal_px, int width, int height) {
  return focal_px * 32.0 / std::max(width, height);
}

PoseLabels LabelsFor(const ViewAngles& angles, const GridSpec& grid) {
  PoseLabels labels;
  labels.azimuth_bin = grid.AzimuthBin(angles.azimuth_deg);
  labels.elevation_bin = grid.ElevationBin(angles.elevation_deg);
  labels.accepted_azimuth_bins.push_back(labels.azimuth_bin);
  for (const int step : {-1, 1}) {
    const int neighbour = (labels.azimuth_bin + step + grid.azimuth_bins) % grid.azimuth_bins;
    if (neighbour != labels.azimuth_bin && grid.AzimuthCorrect(angles.azimuth_deg, neighbour)) {
      labels.accepted_azimuth_bins.push_back(neighbour);
    }
  }
  return labels;
}

absl::StatusOr<Pix3dSplit> ParsePix3dSplit(const std::string& name) {
  if (name == "all") return Pix3dSplit::kAll;
  if (name == "even") return Pix3dSplit::kEven;
  if (name == "odd") return Pix3dSplit::kOdd;
  return absl::InvalidArgumentError(
      absl::StrCat("split '", name, "': all, even (choosing settings) or odd (reporting)"));
}

bool InSplit(const Pix3dSample& sample, Pix3dSplit split) {
  if (split == Pix3dSplit::kAll) return true;
  const std::string& path = sample.image.empty() ? sample.mask : sample.image;
  const size_t slash = path.rfind('/');
  const char* name = path.c_str() + (slash == std::string::npos ? 0 : slash + 1);
  const bool even = std::atoi(name) % 2 == 0;
  return even == (split == Pix3dSplit::kEven);
}

bool Pix3dFilter::Keeps(const Pix3dSample& sample) const {
  if (!InSplit(sample, split)) return false;
  if (!categories.empty() &&
      std::find(categories.begin(), categories.end(), sample.category) == categories.end()) {
    return false;
  }
  if (drop_truncated && sample.truncated) return false;
  if (drop_occluded && (sample.occluded || sample.slightly_occluded)) return false;
  return true;
}

std::vector<Pix3dSample> FilterSamples(std::vector<Pix3dSample> samples,
                                       const Pix3dFilter& filter) {
  samples.erase(std::remove_if(samples.begin(), samples.end(),
                               [&](const Pix3dSample& sample) { return !filter.Keeps(sample); }),
                samples.end());
  return samples;
}

absl::StatusOr<Pix3dDataset> OpenPix3dDataset(const std::string& root,
                                              const std::string& annotations,
                                              const Pix3dFilter& filter) {
  const std::string annotation_path = annotations.empty() ? root + "/pix3d.json" : annotations;
  DMASK_ASSIGN_OR_RETURN(std::vector<Pix3dSample> samples, ReadPix3dAnnotations(annotation_path));
  Pix3dDataset dataset;
  dataset.root = root;
  dataset.samples = FilterSamples(std::move(samples), filter);
  std::vector<std::string> missing;
  size_t missing_count = 0;
  std::map<std::string, bool> readable;  // by file
  std::vector<Pix3dSample> complete;
  for (Pix3dSample& sample : dataset.samples) {
    bool whole = true;
    for (const std::string* file : {&sample.image, &sample.mask, &sample.model}) {
      auto [found, added] = readable.emplace(*file, false);
      if (added) {
        found->second = ::access(dataset.PathOf(*file).c_str(), R_OK) == 0;
        if (!found->second && ++missing_count <= 5) missing.push_back(*file);
      }
      whole = whole && found->second;
    }
    if (whole) {
      complete.push_back(std::move(sample));
    } else {
      ++dataset.dropped_missing;
    }
  }
  if (missing_count > 0 && !filter.drop_missing_files) {
    return absl::NotFoundError(absl::StrCat(
        root, ": ", missing_count, " file(s) named by ", annotation_path,
        " are missing or unreadable, first: ", absl::StrJoin(missing, ", "),
        " (with --skip-missing, the samples that name them are left out and counted)"));
  }
  dataset.samples = std::move(complete);
  dataset.first_missing = std::move(missing);
  return dataset;
}

absl::StatusOr<std::vector<Pix3dSample>> ReadPix3dAnnotations(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path));
  return ParsePix3dAnnotations(text, path);
}

absl::StatusOr<std::vector<Pix3dSample>> ParsePix3dAnnotations(const std::string& text,
                                                               const std::string& path) {
  const Json json = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return absl::InvalidArgumentError(path + " is not valid JSON");
  if (json.is_array()) return ReadPix3dList(json, path);
  if (json.is_object()) return ReadMeshRcnnSplit(json, path);
  return absl::InvalidArgumentError(path +
                                    ": neither a pix3d.json list nor a Mesh R-CNN split object");
}

nlohmann::json MeshRcnnSplitJson(const std::vector<const nlohmann::json*>& records) {
  using Json = nlohmann::json;
  Json images = Json::array(), annotations = Json::array(), categories = Json::array();
  const std::vector<std::string>& names = Pix3dCategories();
  std::map<std::string, int> category_ids;
  for (size_t i = 0; i < names.size(); ++i) {
    category_ids[names[i]] = static_cast<int>(i) + 1;
    categories.push_back({{"id", i + 1}, {"name", names[i]}});
  }
  int id = 0;
  for (const Json* record : records) {
    ++id;
    const Json& size = (*record)["img_size"];
    images.push_back(
        {{"id", id}, {"file_name", (*record)["img"]}, {"width", size[0]}, {"height", size[1]}});
    const Json& box = (*record)["bbox"];
    const double width = box[2].get<double>() - box[0].get<double>();
    const double height = box[3].get<double>() - box[1].get<double>();
    annotations.push_back({{"id", id},
                           {"image_id", id},
                           {"category_id", category_ids.at((*record)["category"])},
                           {"bbox", {box[0], box[1], width, height}},
                           {"area", width * height},
                           {"iscrowd", 0},
                           {"segmentation", (*record)["mask"]},
                           {"model", (*record)["model"]},
                           {"K", (*record)["K"]},
                           {"rot_mat", (*record)["rot_mat"]},
                           {"trans_mat", (*record)["trans_mat"]}});
    for (const char* field :
         {"amodal_mask", "predicted_mask", "normal", "reshading", "depth", "depth_scale"}) {
      if (record->contains(field)) annotations.back()[field] = (*record)[field];
    }
  }
  return {{"info", {{"description", "dmask synth split"}}},
          {"licenses", Json::array()},
          {"images", images},
          {"annotations", annotations},
          {"categories", categories}};
}

absl::Status WritePix3dAnnotations(const std::string& root,
                                   const std::vector<const nlohmann::json*>& records,
                                   const std::function<bool(const nlohmann::json&)>& s1_test,
                                   const std::function<bool(const nlohmann::json&)>& s2_test) {
  nlohmann::json list = nlohmann::json::array();
  std::vector<const nlohmann::json*> s1_train, s1_test_records, s2_train, s2_test_records;
  for (const nlohmann::json* record : records) {
    list.push_back(*record);
    (s1_test(*record) ? s1_test_records : s1_train).push_back(record);
    (s2_test(*record) ? s2_test_records : s2_train).push_back(record);
  }
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(root + "/pix3d.json", list.dump() + "\n"));
  DMASK_RETURN_IF_ERROR(MakeDirectories(root + "/splits"));
  const std::pair<const char*, const std::vector<const nlohmann::json*>*> splits[] = {
      {"pix3d_s1_train.json", &s1_train},
      {"pix3d_s1_test.json", &s1_test_records},
      {"pix3d_s2_train.json", &s2_train},
      {"pix3d_s2_test.json", &s2_test_records}};
  for (const auto& [name, members] : splits) {
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(absl::StrCat(root, "/splits/", name),
                                              MeshRcnnSplitJson(*members).dump() + "\n"));
  }
  return absl::OkStatus();
}

}  // namespace dmask
