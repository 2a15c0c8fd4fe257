#pragma once

// A picture of a retrieval: the query mask beside its hits (the gallery's
// masks), each labelled with model, bins and score.

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "index/exact_retrieval.h"
#include "index/gallery.h"

namespace dmask {

// `query`: packed query_size × query_size. One row, 128-pixel cells; hits of
// `right_model_id` (when given) are framed in green, others in red.
cv::Mat3b RetrievalSheet(const std::vector<uint8_t>& query, int query_size,
                         const RetrievalResult& result, const Gallery& gallery,
                         const std::string& right_model_id = "");

}  // namespace dmask
