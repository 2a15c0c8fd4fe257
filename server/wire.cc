#include "server/wire.h"

#include <vector>

#include "absl/strings/str_cat.h"
#include "codec/image_io.h"  // EncodeImageBytes, and the cv::IMREAD_* flags
#include "renderer/mask.h"
#include "util/object_mask.h"
#include "util/status.h"

namespace dmask {

grpc::Status ToGrpc(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

grpc::Status Invalid(const std::string& message) {
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, message);
}

void FillMask(const uint8_t* packed, int mask_size, int azimuth, int elevation,
              v1::MaskEncoding encoding, v1::DMask* mask) {
  mask->mutable_bin()->set_azimuth(azimuth);
  mask->mutable_bin()->set_elevation(elevation);
  if (encoding == v1::PACKED) {
    mask->set_data(packed, PackedMaskBytes(mask_size));
  } else {
    // A grey 8-bit image always encodes; an empty reply would say it did not.
    const absl::StatusOr<std::vector<uint8_t>> png =
        EncodeImageBytes(".png", UnpackMask(packed, mask_size));
    if (png.ok()) mask->set_data(png->data(), png->size());
  }
}

absl::StatusOr<v1::MaskEncoding> EncodingOf(v1::MaskEncoding encoding) {
  if (encoding == v1::MASK_ENCODING_UNSPECIFIED) return v1::PACKED;
  if (encoding != v1::PACKED && encoding != v1::PNG) {
    return absl::InvalidArgumentError(absl::StrCat("encoding: unknown value ", encoding));
  }
  return encoding;
}

absl::StatusOr<cv::Mat1b> DecodeObjectMask(const v1::ObjectMask& mask,
                                           const QueryMaskOptions& limits,
                                           const std::string& field) {
  switch (mask.mask_case()) {
    case v1::ObjectMask::kPng: {
      DMASK_ASSIGN_OR_RETURN(const cv::Mat image,
                             DecodeImage(mask.png(), field + ".png", limits, cv::IMREAD_GRAYSCALE));
      return cv::Mat1b(image >= kObjectGreyLevel);
    }
    case v1::ObjectMask::kPacked: {
      const v1::PackedMask& packed = mask.packed();
      const int64_t pixels = static_cast<int64_t>(packed.width()) * packed.height();
      if (packed.width() < 1 || packed.height() < 1) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".packed: width and height must be positive, got ", packed.width(),
                         "x", packed.height()));
      }
      if (pixels > limits.max_pixels) {
        return absl::ResourceExhaustedError(absl::StrCat(field, ".packed: ", packed.width(), "x",
                                                         packed.height(), " is over the limit of ",
                                                         limits.max_pixels, " pixels"));
      }
      if (static_cast<int64_t>(packed.bits().size()) != (pixels + 7) / 8) {
        return absl::InvalidArgumentError(absl::StrCat(
            field, ".packed.bits: ", packed.bits().size(), " bytes for ", packed.width(), "x",
            packed.height(), " pixels, expected ", (pixels + 7) / 8));
      }
      cv::Mat1b image(packed.height(), packed.width());
      const auto* bits = reinterpret_cast<const uint8_t*>(packed.bits().data());
      for (int64_t i = 0; i < pixels; ++i) {
        image(static_cast<int>(i / packed.width()), static_cast<int>(i % packed.width())) =
            ((bits[i >> 3] >> (7 - (i & 7))) & 1) ? 255 : 0;
      }
      return image;
    }
    default:
      return absl::InvalidArgumentError(absl::StrCat(field, ": give png or packed"));
  }
}

void FillHit(const RetrievalHit& hit, v1::RetrievalHit* out) {
  out->set_model_id(hit.model_id);
  out->set_instance(hit.instance);
  out->set_category(hit.category);
  out->set_azimuth_bin(hit.azimuth_bin);
  out->set_elevation_bin(hit.elevation_bin);
  out->set_score(hit.score);
}

grpc::Status NoModel(const std::string& id, const std::string& field) {
  return grpc::Status(grpc::StatusCode::NOT_FOUND,
                      absl::StrCat(field, ": the cache has no model '", id, "'"));
}

void FillModel(const CachedModel& model, v1::Model* out) {
  out->set_id(model.id);
  out->set_category(model.category);
  out->set_name(model.name);
  out->set_triangles(model.stats.triangles);
}

}  // namespace dmask
