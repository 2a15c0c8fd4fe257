#include "dataset/pix3d.h"

#include <map>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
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
    sample.truncated = Flag(record, "truncated");
    sample.occluded = Flag(record, "occluded");
    sample.slightly_occluded = Flag(record, "slightly_occluded");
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
  std::map<std::string, std::string> categories, images;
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
    images[key(image["id"])] = image["file_name"].get<std::string>();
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
    sample.image = image->second;
    sample.category = category->second;
    DMASK_ASSIGN_OR_RETURN(sample.mask, RequiredString(record, "segmentation", where));
    DMASK_ASSIGN_OR_RETURN(sample.model, RequiredString(record, "model", where));
    DMASK_RETURN_IF_ERROR(ReadPose(record, where, &sample));
    samples.push_back(std::move(sample));
  }
  return samples;
}

}  // namespace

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

}  // namespace dmask
