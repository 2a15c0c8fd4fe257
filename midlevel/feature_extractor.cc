#include "midlevel/feature_extractor.h"

#include <torch/script.h>

#include <cstring>
#include <mutex>
#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "midlevel/own_encoder.h"
#include "util/check.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

std::string ShapeText(const torch::Tensor& tensor) {
  return absl::StrCat("[", absl::StrJoin(tensor.sizes(), ", "), "]");
}

// A TorchScript module. Its forward() may keep state, so calls are
// serialised; libtorch parallelises inside each call.
class TorchScriptExtractor : public FeatureExtractor {
 public:
  TorchScriptExtractor(EncoderSpec spec, const torch::jit::Module& module)
      : FeatureExtractor(std::move(spec)), module_(module) {}

 protected:
  absl::StatusOr<torch::Tensor> Forward(const torch::Tensor& crops) const override {
    std::lock_guard<std::mutex> lock(mutex_);
    const torch::IValue result = module_.forward({crops});
    if (!result.isTensor()) {
      return absl::InvalidArgumentError(
          absl::StrCat("forward() returned a ", result.tagKind(), ", not a tensor"));
    }
    return result.toTensor();
  }

 private:
  mutable torch::jit::Module module_;
  mutable std::mutex mutex_;
};

// One of dmask's own encoders (midlevel/own_encoder.h).
class OwnExtractor : public FeatureExtractor {
 public:
  OwnExtractor(EncoderSpec spec, OwnEncoder encoder)
      : FeatureExtractor(std::move(spec)), encoder_(std::move(encoder)) {}

 protected:
  absl::StatusOr<torch::Tensor> Forward(const torch::Tensor& crops) const override {
    return encoder_->forward(crops);
  }

 private:
  mutable OwnEncoder encoder_;
};

// Checks a module's output against the contract.
absl::Status CheckOutput(const torch::Tensor& output, int64_t batch) {
  if (output.scalar_type() != torch::kFloat) {
    return absl::InvalidArgumentError(absl::StrCat(
        "output dtype is ", c10::toString(output.scalar_type()), ", expected float32"));
  }
  if (output.dim() != 4 || output.size(0) != batch || output.size(1) != kFeatureChannels ||
      output.size(2) != kFeatureSide || output.size(3) != kFeatureSide) {
    return absl::InvalidArgumentError(absl::StrCat("output shape is ", ShapeText(output),
                                                   ", expected [", batch, ", ", kFeatureChannels,
                                                   ", ", kFeatureSide, ", ", kFeatureSide, "]"));
  }
  if (!torch::isfinite(output).all().item<bool>()) {
    return absl::InvalidArgumentError("output holds NaN or infinity");
  }
  return absl::OkStatus();
}

}  // namespace

void CropToChannels(const cv::Mat& crop, const torch::Tensor& out) {
  DMASK_CHECK(crop.depth() == CV_32F && out.dim() == 3 && out.size(0) == crop.channels() &&
              out.size(1) == crop.rows && out.size(2) == crop.cols && out.is_contiguous());
  std::vector<cv::Mat1f> planes;
  cv::split(crop, planes);
  const size_t bytes = sizeof(float) * crop.total();
  for (int c = 0; c < crop.channels(); ++c) {
    std::memcpy(out[c].data_ptr<float>(), planes[static_cast<size_t>(c)].ptr<float>(), bytes);
  }
}

absl::StatusOr<torch::Tensor> FeatureExtractor::Extract(const torch::Tensor& crops) const {
  const std::string what = absl::StrCat("encoder '", spec_.task, "' (", spec_.path, ")");
  const int64_t size = spec_.input_size;
  if (crops.dim() != 4 || crops.size(0) < 1 || crops.size(1) != 3 || crops.size(2) != size ||
      crops.size(3) != size || crops.scalar_type() != torch::kFloat) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": input must be float N×3×", size, "×",
                                                   size, ", got ", ShapeText(crops)));
  }
  try {
    torch::InferenceMode inference;
    absl::StatusOr<torch::Tensor> output = Forward(crops);
    absl::Status status = output.ok() ? CheckOutput(*output, crops.size(0)) : output.status();
    if (!status.ok()) return absl::InvalidArgumentError(absl::StrCat(what, ": ", status.message()));
    return output->contiguous();
  } catch (const c10::Error& error) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " failed: ", error.what_without_backtrace()));
  } catch (const std::exception& error) {
    return absl::InternalError(absl::StrCat(what, " failed: ", error.what()));
  }
}

absl::StatusOr<std::unique_ptr<FeatureExtractor>> FeatureExtractor::Create(
    const EncoderSpec& requested) {
  DMASK_RETURN_IF_ERROR(requested.Check());
  EncoderSpec spec = requested;
  const std::string what = absl::StrCat("encoder '", spec.task, "' (", spec.path, ")");
  if (!FileExists(spec.path)) {
    return absl::NotFoundError(absl::StrCat(what, ": the file does not exist"));
  }
  if (IsOwnEncoder(spec.path)) {
    OwnEncoderConfig config;
    DMASK_ASSIGN_OR_RETURN(OwnEncoder encoder, LoadOwnEncoder(spec.path, &config));
    if (spec.input_size == 0) spec.input_size = config.input_size;
    if (config.input_size != spec.input_size) {
      return absl::InvalidArgumentError(absl::StrCat(what, " takes ", config.input_size, "×",
                                                     config.input_size, " crops, not ",
                                                     spec.input_size, " (--input-size)"));
    }
    return std::unique_ptr<FeatureExtractor>(new OwnExtractor(spec, std::move(encoder)));
  }
  if (spec.input_size == 0) spec.input_size = kTaskonomyInputSize;
  torch::jit::Module module;
  try {
    module = torch::jit::load(spec.path, torch::kCPU);
    module.eval();
  } catch (const c10::Error& error) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " is not a TorchScript module: ", error.what_without_backtrace()));
  } catch (const std::exception& error) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " is not a TorchScript module: ", error.what()));
  }
  auto extractor = std::make_unique<TorchScriptExtractor>(spec, std::move(module));
  // The probe: the contract is checked once, at load.
  const torch::Tensor probe = torch::zeros({1, 3, spec.input_size, spec.input_size});
  DMASK_RETURN_IF_ERROR(extractor->Extract(probe).status());
  return extractor;
}

}  // namespace dmask
