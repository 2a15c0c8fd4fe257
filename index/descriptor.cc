#include "index/descriptor.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace dmask {

absl::StatusOr<DescriptorKind> ParseDescriptorKind(const std::string& name) {
  if (name == "area") return DescriptorKind::kArea;
  if (name == "distance") return DescriptorKind::kDistance;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown descriptor '", name, "' (known: area, distance)"));
}

std::string DescriptorKindName(DescriptorKind kind) {
  return kind == DescriptorKind::kArea ? "area" : "distance";
}

absl::Status DescriptorOptions::Check() const {
  if (side < 2 || side > 64) {
    return absl::InvalidArgumentError(absl::StrCat("descriptor side must be in 2..64, got ", side));
  }
  if (pca_dims < 0 || pca_dims > raw_dims()) {
    return absl::InvalidArgumentError(
        absl::StrCat("descriptor PCA dimensions must be in 0..", raw_dims(), ", got ", pca_dims));
  }
  return absl::OkStatus();
}

void RawDescriptor(const uint64_t* rows, int match_size, const DescriptorOptions& options,
                   float* out) {
  cv::Mat1b mask(match_size, match_size);
  for (int y = 0; y < match_size; ++y) {
    for (int x = 0; x < match_size; ++x) mask(y, x) = ((rows[y] >> x) & 1) ? 255 : 0;
  }
  cv::Mat1f values;
  if (options.kind == DescriptorKind::kArea) {
    mask.convertTo(values, CV_32F, 1.0 / 255);
  } else {
    // Distances to the nearest pixel of the other side; a pixel outside the
    // image counts as background, so pad by one.
    cv::Mat1b padded;
    cv::copyMakeBorder(mask, padded, 1, 1, 1, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
    cv::Mat1f inside, outside;
    cv::distanceTransform(padded, inside, cv::DIST_L2, cv::DIST_MASK_3);
    cv::distanceTransform(255 - padded, outside, cv::DIST_L2, cv::DIST_MASK_3);
    const float clip = static_cast<float>(match_size) / 8.0f;
    values = cv::Mat1f(match_size, match_size);
    for (int y = 0; y < match_size; ++y) {
      for (int x = 0; x < match_size; ++x) {
        const float signed_distance = inside(y + 1, x + 1) - outside(y + 1, x + 1);
        values(y, x) = std::clamp(signed_distance, -clip, clip) / clip;
      }
    }
  }
  cv::Mat1f cells;
  cv::resize(values, cells, cv::Size(options.side, options.side), 0, 0, cv::INTER_AREA);
  std::copy(cells.begin(), cells.end(), out);
}

Projection Projection::Fit(const float* data, int64_t count, int input_dims, int output_dims,
                           int64_t max_samples) {
  const int64_t samples = std::min(count, std::max<int64_t>(1, max_samples));
  Eigen::MatrixXd sample(samples, input_dims);
  for (int64_t i = 0; i < samples; ++i) {
    const int64_t row = samples > 1 ? i * (count - 1) / (samples - 1) : 0;
    for (int d = 0; d < input_dims; ++d) sample(i, d) = data[row * input_dims + d];
  }
  const Eigen::RowVectorXd mean = sample.colwise().mean();
  sample.rowwise() -= mean;
  const Eigen::MatrixXd covariance =
      sample.transpose() * sample / static_cast<double>(std::max<int64_t>(1, samples - 1));
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver(covariance);
  Projection projection;
  projection.input_dims = input_dims;
  projection.output_dims = output_dims;
  projection.mean.assign(mean.data(), mean.data() + input_dims);
  projection.basis.resize(static_cast<size_t>(output_dims) * static_cast<size_t>(input_dims));
  // Eigenvalues come in increasing order: the last columns are the largest.
  for (int k = 0; k < output_dims; ++k) {
    const Eigen::VectorXd axis = solver.eigenvectors().col(input_dims - 1 - k);
    // The sign of an eigenvector is arbitrary; fix it for reproducible files.
    Eigen::Index largest = 0;
    axis.cwiseAbs().maxCoeff(&largest);
    const double sign = axis[largest] < 0 ? -1.0 : 1.0;
    for (int d = 0; d < input_dims; ++d) {
      projection.basis[static_cast<size_t>(k) * input_dims + d] =
          static_cast<float>(sign * axis[d]);
    }
  }
  return projection;
}

void Projection::Apply(const float* in, float* out) const {
  for (int k = 0; k < output_dims; ++k) {
    const float* axis = &basis[static_cast<size_t>(k) * static_cast<size_t>(input_dims)];
    float sum = 0;
    for (int d = 0; d < input_dims; ++d) sum += axis[d] * (in[d] - mean[d]);
    out[k] = sum;
  }
}

}  // namespace dmask
