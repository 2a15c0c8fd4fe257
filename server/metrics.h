#pragma once

// Request metrics of the server in the Prometheus text format: calls and
// errors by method and status code, latency histograms by method, and
// cache lookups that found their model or not,
// served on an HTTP port of their own (GET /metrics). Thread safe.

#include <array>
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "absl/status/statusor.h"

namespace dmask {

class Metrics {
 public:
  // Upper bounds of the latency buckets, seconds.
  static constexpr std::array<double, 12> kBuckets = {0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005,
                                                      0.01,   0.025,   0.05,   0.1,   0.5,    2.5};

  void Record(const std::string& method, int code, double seconds);
  // A model looked up in the served cache (GetModel, GetDMasks): found or not.
  void CountCacheLookup(bool hit);
  std::string Render() const;

 private:
  struct Histogram {
    std::array<int64_t, kBuckets.size()> buckets{};
    int64_t count = 0;
    double sum = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::pair<std::string, int>, int64_t> calls_;  // (method, code) → calls
  std::map<std::string, Histogram> latency_;
  std::atomic<int64_t> cache_hits_{0};
  std::atomic<int64_t> cache_misses_{0};
};

// A minimal HTTP/1.0 server answering GET /metrics from `metrics`, on its
// own thread; stops on destruction.
class MetricsHttpServer {
 public:
  // `address`: host:port (port 0 picks one). `metrics` must outlive it.
  static absl::StatusOr<std::unique_ptr<MetricsHttpServer>> Start(const std::string& address,
                                                                  const Metrics* metrics);
  ~MetricsHttpServer();
  int port() const { return port_; }

 private:
  MetricsHttpServer() = default;
  void Serve();

  const Metrics* metrics_ = nullptr;
  int socket_ = -1;
  int port_ = 0;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
};

}  // namespace dmask
