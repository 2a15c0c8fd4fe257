// EstimatePose latency and EstimatePoses throughput against a running
// server (dmask serve --model DIR), with the queries of a dataset: each
// sample's image, its predicted mask (else its mask) and its box.
//
//   dmask_pose_latency_bench --server ADDR --dataset DIR [--annotations FILE]
//                            [--queries N] [--batch B] [--refine]
// Prints JSON: single-call p50 / p90 / mean in ms (sequential calls, one in
// flight) and the batch form's queries per second.

#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/bench_util.h"
#include "client/dmask_client.h"
#include "dataset/pix3d.h"
#include "util/file.h"

namespace dmask {
namespace {

using Clock = std::chrono::steady_clock;

int Run(int argc, char** argv) {
  const Args args = ParseArgsOrExit(
      argc, argv, {"server", "dataset", "annotations", "queries", "batch"}, {"refine"});
  const int count = OrExit(args.GetInt("queries", 200, 1, 100000));
  const int batch = OrExit(args.GetInt("batch", 16, 1, 4096));
  const Pix3dDataset dataset =
      OrExit(OpenPix3dDataset(args.Get("dataset"), args.Get("annotations", "")));
  std::vector<v1::EstimatePoseRequest> queries;
  for (const Pix3dSample& sample : dataset.samples) {
    if (static_cast<int>(queries.size()) == count) break;
    v1::EstimatePoseRequest request;
    request.set_image(OrExit(ReadFile(dataset.PathOf(sample.image))));
    const auto predicted = sample.extra.find("predicted_mask");
    request.mutable_mask()->set_png(OrExit(ReadFile(
        dataset.PathOf(predicted != sample.extra.end() ? predicted->second : sample.mask))));
    if (sample.bbox[2] > sample.bbox[0]) {
      request.mutable_box()->set_x(sample.bbox[0]);
      request.mutable_box()->set_y(sample.bbox[1]);
      request.mutable_box()->set_width(sample.bbox[2] - sample.bbox[0]);
      request.mutable_box()->set_height(sample.bbox[3] - sample.bbox[1]);
    }
    request.set_refine(args.Has("refine"));
    queries.push_back(std::move(request));
  }
  ClientOptions options;
  options.server = args.Get("server", options.server);
  options.deadline_seconds = 60;
  auto client = OrExit(DMaskClient::Connect(options));
  OrExit(client->EstimatePose(queries.front()));  // warm-up
  std::vector<double> milliseconds;
  for (const v1::EstimatePoseRequest& query : queries) {
    const auto start = Clock::now();
    OrExit(client->EstimatePose(query));
    milliseconds.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  double total = 0;
  for (const double ms : milliseconds) total += ms;
  const auto start = Clock::now();
  for (size_t first = 0; first < queries.size(); first += static_cast<size_t>(batch)) {
    v1::EstimatePosesRequest request;
    for (size_t i = first; i < std::min(queries.size(), first + static_cast<size_t>(batch)); ++i) {
      *request.add_queries() = queries[i];
    }
    OrExit(client->EstimatePoses(request));
  }
  const double batch_seconds = std::chrono::duration<double>(Clock::now() - start).count();
  std::cout << nlohmann::json({{"queries", queries.size()},
                               {"single_p50_ms", Percentile(milliseconds, 0.5)},
                               {"single_p90_ms", Percentile(milliseconds, 0.9)},
                               {"single_mean_ms", total / static_cast<double>(milliseconds.size())},
                               {"single_queries_per_second",
                                1000.0 * static_cast<double>(milliseconds.size()) / total},
                               {"batch", batch},
                               {"refine", args.Has("refine")},
                               {"batch_queries_per_second",
                                static_cast<double>(queries.size()) / batch_seconds}})
                   .dump(2)
            << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::Run(argc, argv); }
