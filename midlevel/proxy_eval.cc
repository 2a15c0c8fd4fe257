#include "midlevel/proxy_eval.h"

#include <algorithm>
#include <cmath>
#include <mutex>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "dataset/pix3d.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/object_crop.h"
#include "midlevel/own_encoder.h"
#include "midlevel/proxy_tasks.h"
#include "plot/line_plot.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr double kHistogramStepDeg = 0.01;

// One crop in [−1, 1] (1 or 3 channels, RGB) as an 8-bit BGR tile.
cv::Mat3b Tile(const cv::Mat& planes, int side) {
  cv::Mat scaled;
  planes.convertTo(scaled, CV_8U, 127.5, 127.5);
  cv::Mat3b bgr;
  if (scaled.channels() == 1) {
    cv::cvtColor(scaled, bgr, cv::COLOR_GRAY2BGR);
  } else {
    cv::cvtColor(scaled, bgr, cv::COLOR_RGB2BGR);
  }
  cv::Mat3b tile;
  cv::resize(bgr, tile, {side, side}, 0, 0, cv::INTER_NEAREST);
  return tile;
}

// A C×H×W float tensor as a CV_32FC(C) image.
cv::Mat ToImage(const torch::Tensor& chw) {
  const torch::Tensor hwc = chw.permute({1, 2, 0}).contiguous();
  const int channels = static_cast<int>(chw.size(0));
  cv::Mat image(static_cast<int>(chw.size(1)), static_cast<int>(chw.size(2)), CV_32FC(channels),
                hwc.data_ptr<float>());
  return image.clone();
}

struct EvalItem {
  cv::Mat3f input;  // S×S
  cv::Mat target;   // E×E
  cv::Mat1f mask;   // E×E
};

}  // namespace

AngularErrorAccumulator::AngularErrorAccumulator()
    : histogram_(static_cast<size_t>(180.0 / kHistogramStepDeg) + 1, 0) {}

void AngularErrorAccumulator::Add(const cv::Mat& predicted, const cv::Mat& truth,
                                  const cv::Mat1f& weight) {
  const cv::Mat3f p = predicted, t = truth;
  for (int r = 0; r < p.rows; ++r) {
    for (int c = 0; c < p.cols; ++c) {
      if (weight(r, c) < 0.5f) continue;
      const cv::Vec3f& a = p(r, c);
      const cv::Vec3f& b = t(r, c);
      const double la = cv::norm(a), lb = cv::norm(b);
      // Targets that are no unit normal (nothing hit) are not scored.
      if (!(lb > 0.75 && lb < 1.25)) continue;
      const double cosine = la > 1e-9 ? std::clamp(a.dot(b) / (la * lb), -1.0, 1.0) : -1.0;
      const double degrees = std::acos(cosine) * 180.0 / M_PI;
      sum_ += degrees;
      ++count_;
      ++histogram_[static_cast<size_t>(std::lround(degrees / kHistogramStepDeg))];
    }
  }
}

AngularErrorStats AngularErrorAccumulator::Stats() const {
  AngularErrorStats stats;
  stats.pixels = count_;
  if (count_ == 0) return stats;
  stats.mean = sum_ / static_cast<double>(count_);
  int64_t seen = 0;
  bool median_found = false;
  for (size_t i = 0; i < histogram_.size(); ++i) {
    seen += histogram_[i];
    const double degrees = static_cast<double>(i) * kHistogramStepDeg;
    if (!median_found && 2 * seen >= count_) {
      stats.median = degrees;
      median_found = true;
    }
    const double share = static_cast<double>(seen) / static_cast<double>(count_);
    if (degrees < 11.25) stats.under_11_25 = share;
    if (degrees < 22.5) stats.under_22_5 = share;
    if (degrees < 30) stats.under_30 = share;
  }
  return stats;
}

absl::StatusOr<ProxyEvalReport> EvaluateProxyTask(const ProxyEvalOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const int threads = options.threads > 0 ? options.threads : HardwareThreads();
  torch::set_num_threads(threads);
  OwnEncoderConfig config;
  DMASK_ASSIGN_OR_RETURN(OwnEncoder encoder, LoadOwnEncoder(options.encoder, &config));
  DMASK_ASSIGN_OR_RETURN(ProxyDecoder decoder, LoadProxyDecoder(options.encoder, config));
  DMASK_ASSIGN_OR_RETURN(const Pix3dDataset dataset,
                         OpenPix3dDataset(options.dataset, options.annotations));
  const int64_t count =
      options.limit > 0
          ? std::min<int64_t>(options.limit, static_cast<int64_t>(dataset.samples.size()))
          : static_cast<int64_t>(dataset.samples.size());
  if (count == 0) return absl::InvalidArgumentError(absl::StrCat(options.dataset, ": no images"));

  ProxyEvalReport report;
  report.task = config.task;
  report.input_size = config.input_size;
  report.eval_size = options.eval_size;
  std::vector<int64_t> picture_at;
  for (int k = 0; k < std::min<int64_t>(options.pictures, count); ++k) {
    picture_at.push_back(k * count / std::min<int64_t>(options.pictures, count));
  }
  ObjectCropOptions input_crop, eval_crop;
  input_crop.size = config.input_size;
  eval_crop.size = options.eval_size;
  const bool normals = config.task == "normal";
  AngularErrorAccumulator angular_all, angular_object;
  double l1_all = 0, l1_object = 0, object_weight = 0;
  int64_t all_values = 0;
  std::vector<cv::Mat3b> rows;
  std::unique_ptr<ProgressBar> progress;
  if (options.progress) progress = std::make_unique<ProgressBar>("evaluate", count);
  for (int64_t first = 0; first < count; first += options.batch) {
    const int64_t n = std::min<int64_t>(options.batch, count - first);
    std::vector<EvalItem> items(static_cast<size_t>(n));
    std::mutex mutex;
    absl::Status failure;
    ParallelFor(n, threads, [&](int64_t k, int) {
      const Pix3dSample& sample = dataset.samples[static_cast<size_t>(first + k)];
      EvalItem& item = items[static_cast<size_t>(k)];
      absl::StatusOr<cv::Mat3f> input = CropSampleImage(dataset, sample, sample.image, input_crop);
      absl::StatusOr<cv::Mat> target = CropProxyTarget(dataset, sample, config.task, eval_crop);
      absl::StatusOr<cv::Mat1f> mask = CropSampleMask(dataset, sample, eval_crop);
      absl::Status status = !input.ok()    ? input.status()
                            : !target.ok() ? target.status()
                                           : mask.status();
      if (status.ok()) {
        item = {*input, *target, *mask};
      } else {
        std::lock_guard<std::mutex> lock(mutex);
        if (failure.ok()) failure = status;
      }
    });
    DMASK_RETURN_IF_ERROR(failure);
    torch::Tensor batch = torch::empty({n, 3, config.input_size, config.input_size});
    for (int64_t k = 0; k < n; ++k) CropToChannels(items[static_cast<size_t>(k)].input, batch[k]);
    torch::Tensor predictions;
    try {
      torch::NoGradGuard no_grad;
      predictions = decoder->forward(encoder->forward(batch));
      if (config.input_size != options.eval_size) {
        predictions = torch::upsample_bilinear2d(
            predictions, std::vector<int64_t>{options.eval_size, options.eval_size},
            /*align_corners=*/false);
      }
      predictions = predictions.contiguous();
    } catch (const c10::Error& error) {
      return absl::InternalError(
          absl::StrCat(options.encoder, ": ", error.what_without_backtrace()));
    }
    for (int64_t k = 0; k < n; ++k) {
      const EvalItem& item = items[static_cast<size_t>(k)];
      const cv::Mat predicted = ToImage(predictions[k]);
      cv::Mat difference;
      cv::absdiff(predicted, item.target, difference);
      const cv::Scalar sums = cv::sum(difference);
      std::vector<cv::Mat1f> channels;
      cv::split(difference, channels);
      for (const cv::Mat1f& channel : channels) l1_object += channel.dot(item.mask);
      for (int c = 0; c < difference.channels(); ++c) l1_all += sums[c];
      all_values += static_cast<int64_t>(difference.total()) * difference.channels();
      object_weight += cv::sum(item.mask)[0] * difference.channels();
      if (normals) {
        angular_all.Add(predicted, item.target, cv::Mat1f(item.mask.size(), 1.0f));
        angular_object.Add(predicted, item.target, item.mask);
      }
      if (std::find(picture_at.begin(), picture_at.end(), first + k) != picture_at.end()) {
        cv::Mat3b row;
        cv::hconcat(std::vector<cv::Mat3b>{Tile(item.input, options.eval_size),
                                           Tile(predicted, options.eval_size),
                                           Tile(item.target, options.eval_size)},
                    row);
        rows.push_back(row);
      }
    }
    if (progress) progress->Advance(n);
  }
  report.images = count;
  report.l1_all = l1_all / static_cast<double>(all_values);
  report.l1_object = object_weight > 0 ? l1_object / object_weight : 0;
  if (normals) {
    report.angular_all = angular_all.Stats();
    report.angular_object = angular_object.Stats();
  }
  if (!rows.empty()) {
    cv::Mat3b header(22, 3 * options.eval_size, cv::Vec3b(255, 255, 255));
    const char* labels[] = {"input", "prediction", "target"};
    for (int i = 0; i < 3; ++i) {
      cv::putText(header, labels[i], {i * options.eval_size + 4, 16}, cv::FONT_HERSHEY_SIMPLEX,
                  0.45, {40, 40, 40}, 1, cv::LINE_AA);
    }
    rows.insert(rows.begin(), header);
    cv::vconcat(rows, report.sheet);
  }
  return report;
}

nlohmann::json ProxyEvalToJson(const ProxyEvalReport& report) {
  nlohmann::json json = {{"task", report.task},           {"input_size", report.input_size},
                         {"eval_size", report.eval_size}, {"images", report.images},
                         {"l1_all", report.l1_all},       {"l1_object", report.l1_object}};
  const auto angular = [](const AngularErrorStats& stats) {
    return nlohmann::json{{"pixels", stats.pixels},         {"mean_deg", stats.mean},
                          {"median_deg", stats.median},     {"under_11_25", stats.under_11_25},
                          {"under_22_5", stats.under_22_5}, {"under_30", stats.under_30}};
  };
  if (report.angular_all) json["angular_all"] = angular(*report.angular_all);
  if (report.angular_object) json["angular_object"] = angular(*report.angular_object);
  return json;
}

std::string ProxyEvalToText(const ProxyEvalReport& report) {
  std::string text = absl::StrFormat(
      "%s encoder (input %d), %d images, compared at %d x %d\n"
      "  L1 (in [-1, 1] units): %.4f over the crop, %.4f over the object\n",
      report.task, report.input_size, report.images, report.eval_size, report.eval_size,
      report.l1_all, report.l1_object);
  const auto angular = [&](const char* where, const AngularErrorStats& stats) {
    absl::StrAppendFormat(&text,
                          "  angular error over the %s: mean %.2f deg, median %.2f deg, "
                          "%.1f %% < 11.25, %.1f %% < 22.5, %.1f %% < 30 (%d pixels)\n",
                          where, stats.mean, stats.median, 100 * stats.under_11_25,
                          100 * stats.under_22_5, 100 * stats.under_30, stats.pixels);
  };
  if (report.angular_all) angular("crop", *report.angular_all);
  if (report.angular_object) angular("object", *report.angular_object);
  return text;
}

absl::StatusOr<cv::Mat3b> PlotTrainingCurves(const std::string& encoder) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(encoder + ".json", 1 << 22));
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (!json.is_object() || !json.contains("train_loss") || !json.contains("validation_loss") ||
      !json["train_loss"].is_array() || !json["validation_loss"].is_array()) {
    return absl::InvalidArgumentError(
        absl::StrCat(encoder, ".json has no train_loss / validation_loss curves"));
  }
  LineSeries train{"train", {}, {}}, validation{"validation", {}, {}};
  for (const auto& [series, field] :
       {std::pair{&train, "train_loss"}, std::pair{&validation, "validation_loss"}}) {
    for (size_t i = 0; i < json[field].size(); ++i) {
      if (!json[field][i].is_number()) {
        return absl::InvalidArgumentError(
            absl::StrCat(encoder, ".json: ", field, "[", i, "] is not a number"));
      }
      series->x.push_back(static_cast<double>(i + 1));
      series->y.push_back(json[field][i].get<double>());
    }
  }
  LinePlotOptions plot;
  plot.title =
      absl::StrCat(json.value("task", "?"), " encoder (input ", json.value("input_size", 0),
                   ", width ", json.value("width", 0), "): L1 loss per epoch");
  plot.x_label = "epoch";
  plot.y_label = "L1";
  return LinePlot({train, validation}, plot);
}

}  // namespace dmask
