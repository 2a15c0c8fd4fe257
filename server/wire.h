#pragma once

// Internal to server/: between the wire's messages (proto/dmask/v1/dmask.proto)
// and dmask's types, for the handlers. Errors name the request's field.

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "dmask/v1/dmask.pb.h"
#include "index/exact_retrieval.h"
#include "index/query_mask.h"

namespace dmask {

// absl's codes are gRPC's, number for number.
grpc::Status ToGrpc(const absl::Status& status);

// INVALID_ARGUMENT with `message`.
grpc::Status Invalid(const std::string& message);

// One packed D-mask into a reply, in the requested encoding.
void FillMask(const uint8_t* packed, int mask_size, int azimuth, int elevation,
              v1::MaskEncoding encoding, v1::DMask* mask);

// PACKED when unspecified; an unknown value is an error.
absl::StatusOr<v1::MaskEncoding> EncodingOf(v1::MaskEncoding encoding);

// An object mask of a request at full resolution, 0 or 255; errors name `field`.
absl::StatusOr<cv::Mat1b> DecodeObjectMask(const v1::ObjectMask& mask,
                                           const QueryMaskOptions& limits,
                                           const std::string& field);

// A retrieval hit as the wire has it.
void FillHit(const RetrievalHit& hit, v1::RetrievalHit* out);

// NOT_FOUND: the cache has no model `id` (asked for by `field`).
grpc::Status NoModel(const std::string& id, const std::string& field);

// A cached model as the wire has it.
void FillModel(const CachedModel& model, v1::Model* out);

}  // namespace dmask
