// gRPC load generator: closed loop, N concurrent callers (each issues its
// next call when the last one returns), bounded by a call count and a
// duration, against a dmask server on loopback. Reports throughput, latency
// percentiles, errors, and the server's CPU time and RSS (from /proc/PID).
// With --cache, also the same Retrieve work in process (decode, normalize,
// index) on every core, just before and after each Retrieve run, which the
// server's Retrieve throughput is compared with.
//
//   dmask_grpc_load_bench --server ADDR [--server-pid PID] --rpc get-dmasks|retrieve
//       [--callers 1,8,64] [--calls N] [--seconds S] [--bins K] [--cache C] [--json-out F]

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "bench/bench_util.h"
#include "cache/cache.h"
#include "dmask/v1/dmask.grpc.pb.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "util/parallel.h"

namespace dmask {
namespace {

using Clock = std::chrono::steady_clock;

struct ProcessStats {
  double cpu_seconds = 0;
  double rss_mib = 0;
};

ProcessStats ReadProcess(int pid) {
  ProcessStats stats;
  if (pid <= 0) return stats;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  std::getline(stat, line);
  // Fields after the command name (which is in parentheses and may hold spaces).
  const size_t close = line.rfind(')');
  if (close != std::string::npos) {
    std::istringstream fields(line.substr(close + 2));
    std::string field;
    double utime = 0, stime = 0;
    for (int i = 3; fields >> field; ++i) {
      if (i == 14) utime = std::stod(field);
      if (i == 15) {
        stime = std::stod(field);
        break;
      }
    }
    stats.cpu_seconds = (utime + stime) / static_cast<double>(sysconf(_SC_CLK_TCK));
  }
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) stats.rss_mib = std::stod(line.substr(6)) / 1024.0;
  }
  return stats;
}

// One closed-loop run: `callers` calls in flight until `calls` are done or
// `seconds` have passed.
template <typename Request, typename Reply, typename Issue>
nlohmann::json RunLoad(const Request& request, int callers, int64_t calls, double seconds,
                       int server_pid, const Issue& issue) {
  std::mutex mutex;
  std::condition_variable done;
  std::vector<double> latencies;
  latencies.reserve(static_cast<size_t>(std::min<int64_t>(calls, 10'000'000)));
  int64_t started = 0, finished = 0, errors = 0;
  int in_flight = 0;
  std::string first_error;
  const ProcessStats before = ReadProcess(server_pid);
  const Clock::time_point start = Clock::now();
  const Clock::time_point end =
      start + std::chrono::microseconds(static_cast<int64_t>(seconds * 1e6));
  struct Call {
    grpc::ClientContext context;
    Reply reply;
    Clock::time_point start;
  };
  std::function<void()> launch = [&]() {
    // Called with `mutex` held.
    ++started;
    ++in_flight;
    auto* call = new Call();
    call->start = Clock::now();
    call->context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    issue(&call->context, &request, &call->reply, [&, call](const grpc::Status& status) {
      const double ms =
          std::chrono::duration<double, std::milli>(Clock::now() - call->start).count();
      delete call;
      std::lock_guard<std::mutex> lock(mutex);
      --in_flight;
      ++finished;
      latencies.push_back(ms);
      if (!status.ok()) {
        ++errors;
        if (first_error.empty()) first_error = status.error_message();
      }
      if (started < calls && Clock::now() < end) {
        launch();
      } else if (in_flight == 0) {
        done.notify_all();
      }
    });
  };
  {
    std::unique_lock<std::mutex> lock(mutex);
    for (int c = 0; c < callers && started < calls; ++c) launch();
    done.wait(lock, [&] { return in_flight == 0; });
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  const ProcessStats after = ReadProcess(server_pid);
  return {{"callers", callers},
          {"calls", finished},
          {"errors", errors},
          {"first_error", first_error},
          {"seconds", elapsed},
          {"calls_per_second", static_cast<double>(finished) / elapsed},
          {"p50_ms", Percentile(latencies, 0.5)},
          {"p99_ms", Percentile(latencies, 0.99)},
          {"p999_ms", Percentile(latencies, 0.999)},
          {"server_cpu_seconds", after.cpu_seconds - before.cpu_seconds},
          {"server_rss_mib_before", before.rss_mib},
          {"server_rss_mib_after", after.rss_mib}};
}

int Run(int argc, char** argv) {
  const Args args = ParseArgsOrExit(
      argc, argv,
      {"server", "server-pid", "rpc", "callers", "calls", "seconds", "bins", "cache", "json-out"},
      {});
  const std::string server = args.Get("server", "127.0.0.1:50051");
  const std::string rpc = args.Get("rpc", "get-dmasks"), cache_path = args.Get("cache");
  const std::string json_out = args.Get("json-out");
  std::vector<int> callers_list;
  for (const absl::string_view part : absl::StrSplit(args.Get("callers", "1,8,64"), ',')) {
    int callers = 0;
    if (!absl::SimpleAtoi(part, &callers) || callers < 1) {
      std::cerr << "--callers: expected positive integers, got '" << part << "'\n";
      return 2;
    }
    callers_list.push_back(callers);
  }
  const int64_t calls = OrExit(args.GetInt("calls", 100000, 1, 2000000000));
  const double seconds = OrExit(args.GetDouble("seconds", 20, 0.001, 86400));
  const int server_pid = OrExit(args.GetInt("server-pid", 0, 0, 1 << 30));
  const int bins = OrExit(args.GetInt("bins", 3, 1, 45));
  if (rpc != "get-dmasks" && rpc != "retrieve") {
    std::cerr << "--rpc must be get-dmasks or retrieve\n";
    return 2;
  }
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);  // as the server does
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(64 << 20);
  auto channel = grpc::CreateCustomChannel(server, grpc::InsecureChannelCredentials(), arguments);
  auto stub = v1::DMaskService::NewStub(channel);
  // A real model and, for Retrieve, one of its D-masks as the query PNG.
  v1::ListModelsRequest list;
  list.set_page_size(1);
  list.set_category("chair");
  v1::ListModelsResponse models;
  {
    grpc::ClientContext context;
    const grpc::Status status = stub->ListModels(&context, list, &models);
    if (!status.ok() || models.models_size() == 0) {
      std::cerr << "cannot list models at " << server << ": " << status.error_message() << "\n";
      return 1;
    }
  }
  v1::GetDMasksRequest dmasks;
  dmasks.set_model_id(models.models(0).id());
  for (int b = 0; b < bins; ++b) {
    v1::Bin* bin = dmasks.add_bins();
    bin->set_azimuth(b % 9);
    bin->set_elevation(1);
  }
  v1::RetrieveRequest retrieve;
  {
    v1::GetDMasksRequest one = dmasks;
    one.clear_bins();
    v1::Bin* bin = one.add_bins();
    bin->set_azimuth(3);
    bin->set_elevation(1);
    one.set_encoding(v1::PNG);
    v1::GetDMasksResponse reply;
    grpc::ClientContext context;
    if (!stub->GetDMasks(&context, one, &reply).ok()) return 1;
    retrieve.mutable_mask()->set_png(reply.masks(0).data());
    retrieve.set_category("chair");
  }
  // With --cache: the same Retrieve work in process (decode, normalize, index)
  // on every core, measured just before and just after each gRPC run, since
  // this machine's speed drifts.
  std::unique_ptr<CacheReader> cache;
  std::unique_ptr<MaskIndex> index;
  if (rpc == "retrieve" && !cache_path.empty()) {
    auto opened = CacheReader::Open(cache_path);
    if (!opened.ok()) {
      std::cerr << opened.status() << "\n";
      return 1;
    }
    cache = std::move(opened).value();
    auto loaded = MaskIndex::LoadForCache(DefaultIndexPath(cache_path), *cache, MaskIndexOptions());
    if (!loaded.ok()) {
      std::cerr << loaded.status() << "\n";
      return 1;
    }
    index = std::move(loaded).value();
  }
  auto in_process = [&]() {
    QueryMaskOptions query_options;
    query_options.mask_size = cache->options().mask_size;
    const int threads = HardwareThreads();
    const int64_t per_thread = 1500;
    const Clock::time_point start = Clock::now();
    ParallelFor(threads, threads, [&](int64_t, int) {
      for (int64_t i = 0; i < per_thread; ++i) {
        auto query = DecodeAndNormalizeMask(retrieve.mask().png(), "query", query_options);
        RetrievalRequest request;
        request.packed_query = query->data();
        request.mask_size = query_options.mask_size;
        request.category = "chair";
        (void)index->Retrieve(request);
      }
    });
    return static_cast<double>(per_thread * threads) /
           std::chrono::duration<double>(Clock::now() - start).count();
  };
  nlohmann::json report = {{"rpc", rpc}, {"server", server}, {"runs", nlohmann::json::array()}};
  std::printf(
      "| rpc | callers | calls | errors | calls/s | p50 ms | p99 ms | p99.9 ms | server CPU s "
      "| server RSS MiB before → after |\n|---|---|---|---|---|---|---|---|---|---|\n");
  for (const int callers : callers_list) {
    nlohmann::json run;
    if (rpc == "get-dmasks") {
      run = RunLoad<v1::GetDMasksRequest, v1::GetDMasksResponse>(
          dmasks, callers, calls, seconds, server_pid,
          [&](grpc::ClientContext* context, const v1::GetDMasksRequest* request,
              v1::GetDMasksResponse* reply, std::function<void(grpc::Status)> callback) {
            stub->async()->GetDMasks(context, request, reply, std::move(callback));
          });
    } else {
      const double before = index ? in_process() : 0;
      run = RunLoad<v1::RetrieveRequest, v1::RetrieveResponse>(
          retrieve, callers, calls, seconds, server_pid,
          [&](grpc::ClientContext* context, const v1::RetrieveRequest* request,
              v1::RetrieveResponse* reply, std::function<void(grpc::Status)> callback) {
            stub->async()->Retrieve(context, request, reply, std::move(callback));
          });
      if (index) {
        const double around = (before + in_process()) / 2;
        run["in_process_calls_per_second"] = around;
        run["fraction_of_in_process"] = run["calls_per_second"].get<double>() / around;
      }
    }
    report["runs"].push_back(run);
    std::printf("| %s | %d | %lld | %lld | %.0f | %.3f | %.3f | %.3f | %.1f | %.0f → %.0f |\n",
                rpc.c_str(), callers, static_cast<long long>(run["calls"].get<int64_t>()),
                static_cast<long long>(run["errors"].get<int64_t>()),
                run["calls_per_second"].get<double>(), run["p50_ms"].get<double>(),
                run["p99_ms"].get<double>(), run["p999_ms"].get<double>(),
                run["server_cpu_seconds"].get<double>(), run["server_rss_mib_before"].get<double>(),
                run["server_rss_mib_after"].get<double>());
    if (run.contains("fraction_of_in_process")) {
      std::printf("|  | in process, just before and after: %.0f/s; gRPC = %.0f %% of it |\n",
                  run["in_process_calls_per_second"].get<double>(),
                  100 * run["fraction_of_in_process"].get<double>());
    }
    std::fflush(stdout);
  }
  if (!json_out.empty()) std::ofstream(json_out) << report.dump(2) << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::RunReportingExceptions(argc, argv, dmask::Run); }
