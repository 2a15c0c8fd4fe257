// A feature file of a synthetic dataset's own proxy-task targets in place of
// an encoder's features: each target cropped as the encoders' input is
// (midlevel/proxy_tasks.h, at --size), then pooled by area to the feature
// grid (16 × 16). Stage 1 trained on it (`dmask train --stage 1 --features F
// --channels C`) says how much pose perfect proxy maps would carry: the
// ceiling of what better encoders of those tasks can give (issue 21).
//
//   dmask_oracle_features --dataset DIR [--annotations FILE] --task T [--task T ...]
//                         --out FILE [--size 64]
// Prints JSON: images, channels, seconds.

#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "bench/bench_util.h"
#include "dataset/pix3d.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/feature_file.h"
#include "midlevel/options.h"
#include "midlevel/proxy_tasks.h"

namespace dmask {
namespace {

void ExitUnlessOk(const absl::Status& status) {
  if (status.ok()) return;
  std::fprintf(stderr, "%s\n", std::string(status.message()).c_str());
  std::exit(1);
}

int Run(int argc, char** argv) {
  const Args args =
      ParseArgsOrExit(argc, argv, {"dataset", "annotations", "task", "out", "size"}, {});
  const auto start = Clock::now();
  const std::vector<std::string> tasks = args.GetAll("task");
  if (tasks.empty() || !args.Has("out")) {
    std::fprintf(stderr, "%s: --task and --out are required\n", argv[0]);
    return 2;
  }
  ObjectCropOptions crop;
  crop.size = OrExit(args.GetInt("size", OwnEncoderConfig().input_size, kFeatureSide,
                                 OwnEncoderConfig::kMaxInputSize));
  const Pix3dDataset dataset =
      OrExit(OpenPix3dDataset(args.Get("dataset"), args.Get("annotations", "")));
  FeatureFileHeader header;
  for (const std::string& task : tasks) {
    header.channels += OrExit(ProxyTaskChannels(task));
    header.tasks.push_back(task);
    header.encoders.push_back({{"task", task}, {"path", "targets"}, {"hash", ""}});
  }
  header.side = kFeatureSide;
  header.margin = crop.margin;
  header.source = absl::StrCat(args.Get("dataset"), " (targets of ",
                               args.Get("annotations", "pix3d.json"), ")");
  for (const Pix3dSample& sample : dataset.samples) header.images.push_back(sample.image);
  FeatureFileWriter writer;
  ExitUnlessOk(writer.Open(args.Get("out"), header));
  std::vector<float> record(header.record_floats());
  for (const Pix3dSample& sample : dataset.samples) {
    size_t offset = 0;
    for (const std::string& task : tasks) {
      const cv::Mat target = OrExit(CropProxyTarget(dataset, sample, task, crop));
      cv::Mat pooled;
      cv::resize(target, pooled, cv::Size(kFeatureSide, kFeatureSide), 0, 0, cv::INTER_AREA);
      std::vector<cv::Mat> planes;
      cv::split(pooled, planes);
      for (const cv::Mat& plane : planes) {  // channel-major, as the encoders' features
        for (int y = 0; y < kFeatureSide; ++y) {
          for (int x = 0; x < kFeatureSide; ++x) record[offset++] = plane.at<float>(y, x);
        }
      }
    }
    ExitUnlessOk(writer.Append(record.data()));
  }
  ExitUnlessOk(writer.Commit());
  std::cout << nlohmann::json{{"images", dataset.samples.size()},
                              {"channels", header.channels},
                              {"seconds", Seconds(start)}}
            << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::RunReportingExceptions(argc, argv, dmask::Run); }
