// Cost of the pose networks on this CPU, per variant (paper, compact) and
// stage: weights, one training step on a batch of 20 (forward, backward,
// Adam), and inference per sample (batch 1 and batch 64), on random inputs
// of the real shapes.
//
//   dmask_pose_net_bench [--threads N] [--steps N]
// Prints JSON.

#include <torch/optim.h>

#include <chrono>
#include <iostream>
#include <nlohmann/json.hpp>

#include "bench/bench_util.h"
#include "posenet/pose_net.h"

namespace dmask {
namespace {

int64_t Weights(torch::nn::Module& module) {
  int64_t count = 0;
  for (const torch::Tensor& parameter : module.parameters()) count += parameter.numel();
  return count;
}

// The mean over `steps` calls after one warm-up call.
template <typename Step>
double MeanSeconds(int steps, Step step) {
  step();
  const auto start = Clock::now();
  for (int i = 0; i < steps; ++i) step();
  return Seconds(start) / steps;
}

nlohmann::json Measure(const std::string& variant, int steps) {
  PoseNetConfig config;
  config.variant = variant;
  const int side = Stage2Side(config);
  const auto features = [](int64_t n) { return torch::randn({n, 16, 16, 16}); };
  const auto pictures = [side](int64_t n) { return torch::rand({n, 1, side, side}); };
  Stage1Net stage1(config);
  Stage2Net stage2(config);
  torch::optim::Adam adam1(stage1->parameters()), adam2(stage2->parameters());
  const torch::Tensor batch = features(20), masks = pictures(20), dmasks = pictures(20);
  const torch::Tensor azimuth = torch::randint(0, 9, {20}, torch::kLong);
  const torch::Tensor elevation = torch::randint(0, 5, {20}, torch::kLong);
  const torch::Tensor labels = torch::randint(0, 2, {20}).to(torch::kFloat);
  stage1->train();
  stage2->train();
  const double train1 = MeanSeconds(steps, [&] {
    const Stage1Logits logits = stage1->forward(batch, {});
    const torch::Tensor loss = torch::cross_entropy_loss(logits.azimuth, azimuth) +
                               torch::cross_entropy_loss(logits.elevation, elevation);
    adam1.zero_grad();
    loss.backward();
    adam1.step();
  });
  const double train2 = MeanSeconds(steps, [&] {
    const torch::Tensor loss =
        torch::binary_cross_entropy_with_logits(stage2->forward(batch, masks, dmasks), labels);
    adam2.zero_grad();
    loss.backward();
    adam2.step();
  });
  stage1->eval();
  stage2->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor one = features(1), one_mask = pictures(1), three_masks = pictures(3);
  const torch::Tensor many = features(64), many_masks = pictures(64);
  const double infer1_single = MeanSeconds(steps, [&] { stage1->forward(one, {}); });
  // One query's stage 2: its three candidates in one batch.
  const double infer2_query = MeanSeconds(steps, [&] {
    stage2->forward(one.expand({3, 16, 16, 16}), one_mask.expand({3, 1, side, side}), three_masks);
  });
  const double infer1_batch = MeanSeconds(steps, [&] { stage1->forward(many, {}); }) / 64;
  const double infer2_batch =
      MeanSeconds(steps, [&] { stage2->forward(many, many_masks, many_masks); }) / 64;
  return {{"variant", variant},
          {"stage1_weights", Weights(*stage1)},
          {"stage2_weights", Weights(*stage2)},
          {"stage2_side", side},
          {"stage1_train_step_ms", 1e3 * train1},
          {"stage2_train_step_ms", 1e3 * train2},
          {"stage1_ms_per_query", 1e3 * infer1_single},
          {"stage2_ms_per_query_3_candidates", 1e3 * infer2_query},
          {"stage1_ms_per_sample_batch64", 1e3 * infer1_batch},
          {"stage2_ms_per_candidate_batch64", 1e3 * infer2_batch}};
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) try {
  const dmask::Args args = dmask::ParseArgsOrExit(argc, argv, {"threads", "steps"}, {});
  const int threads = dmask::OrExit(args.GetInt("threads", 2, 1, 256));
  const int steps = dmask::OrExit(args.GetInt("steps", 20, 1, 100000));
  torch::set_num_threads(threads);
  torch::manual_seed(1);
  nlohmann::json out = {
      {"threads", threads}, {"steps", steps}, {"variants", nlohmann::json::array()}};
  for (const char* variant : {"compact", "paper"}) {
    out["variants"].push_back(dmask::Measure(variant, steps));
  }
  std::cout << out.dump(2) << "\n";
  return 0;
} catch (const std::exception& error) {  // libtorch reports failures by exception
  std::cerr << "dmask_pose_net_bench: " << error.what() << "\n";
  return 2;
}
