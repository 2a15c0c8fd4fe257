#include "server/metrics.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace dmask {
namespace {

// gRPC status code names, as Prometheus labels.
const char* CodeName(int code) {
  static const char* const kNames[] = {"OK",
                                       "CANCELLED",
                                       "UNKNOWN",
                                       "INVALID_ARGUMENT",
                                       "DEADLINE_EXCEEDED",
                                       "NOT_FOUND",
                                       "ALREADY_EXISTS",
                                       "PERMISSION_DENIED",
                                       "RESOURCE_EXHAUSTED",
                                       "FAILED_PRECONDITION",
                                       "ABORTED",
                                       "OUT_OF_RANGE",
                                       "UNIMPLEMENTED",
                                       "INTERNAL",
                                       "UNAVAILABLE",
                                       "DATA_LOSS",
                                       "UNAUTHENTICATED"};
  return code >= 0 && code <= 16 ? kNames[code] : "UNKNOWN";
}

}  // namespace

void Metrics::Record(const std::string& method, int code, double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++calls_[{method, code}];
  Histogram& histogram = latency_[method];
  for (size_t i = 0; i < kBuckets.size(); ++i) {
    if (seconds <= kBuckets[i]) ++histogram.buckets[i];
  }
  ++histogram.count;
  histogram.sum += seconds;
}

void Metrics::CountCacheLookup(bool hit) { ++(hit ? cache_hits_ : cache_misses_); }

std::string Metrics::Render() const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::string text =
      "# HELP dmask_requests_total Calls by method and status code.\n"
      "# TYPE dmask_requests_total counter\n";
  for (const auto& [key, count] : calls_) {
    absl::StrAppend(&text, "dmask_requests_total{method=\"", key.first, "\",code=\"",
                    CodeName(key.second), "\"} ", count, "\n");
  }
  absl::StrAppend(&text,
                  "# HELP dmask_request_errors_total Calls that did not return OK, by method.\n"
                  "# TYPE dmask_request_errors_total counter\n");
  std::map<std::string, int64_t> errors;
  for (const auto& [key, count] : calls_) {
    errors[key.first] += key.second != 0 ? count : 0;
  }
  for (const auto& [method, count] : errors) {
    absl::StrAppend(&text, "dmask_request_errors_total{method=\"", method, "\"} ", count, "\n");
  }
  absl::StrAppend(&text,
                  "# HELP dmask_request_seconds Time to answer a call, by method.\n"
                  "# TYPE dmask_request_seconds histogram\n");
  for (const auto& [method, histogram] : latency_) {
    for (size_t i = 0; i < kBuckets.size(); ++i) {
      absl::StrAppend(&text, "dmask_request_seconds_bucket{method=\"", method, "\",le=\"",
                      absl::StrFormat("%g", kBuckets[i]), "\"} ", histogram.buckets[i], "\n");
    }
    absl::StrAppend(&text, "dmask_request_seconds_bucket{method=\"", method, "\",le=\"+Inf\"} ",
                    histogram.count, "\n", "dmask_request_seconds_sum{method=\"", method, "\"} ",
                    absl::StrFormat("%.9g", histogram.sum), "\n",
                    "dmask_request_seconds_count{method=\"", method, "\"} ", histogram.count, "\n");
  }
  absl::StrAppend(&text,
                  "# HELP dmask_cache_lookups_total Models looked up in the served cache.\n"
                  "# TYPE dmask_cache_lookups_total counter\n",
                  "dmask_cache_lookups_total{result=\"hit\"} ", cache_hits_.load(), "\n",
                  "dmask_cache_lookups_total{result=\"miss\"} ", cache_misses_.load(), "\n");
  return text;
}

absl::StatusOr<std::unique_ptr<MetricsHttpServer>> MetricsHttpServer::Start(
    const std::string& address, const Metrics* metrics) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat("metrics address '", address, "' has no port"));
  }
  std::string host = address.substr(0, colon);
  const std::string port = address.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[') host = host.substr(1, host.size() - 2);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.empty() ? nullptr : host.c_str(), port.c_str(), &hints, &found) != 0 ||
      found == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot resolve metrics address '", address, "'"));
  }
  auto server = std::unique_ptr<MetricsHttpServer>(new MetricsHttpServer());
  server->metrics_ = metrics;
  server->socket_ = socket(found->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
  const int yes = 1;
  setsockopt(server->socket_, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof(yes));
  const bool bound = server->socket_ >= 0 &&
                     bind(server->socket_, found->ai_addr, found->ai_addrlen) == 0 &&
                     listen(server->socket_, 16) == 0;
  freeaddrinfo(found);
  if (!bound) {
    return absl::UnavailableError(
        absl::StrCat("cannot listen for metrics on '", address, "': ", std::strerror(errno)));
  }
  sockaddr_storage local{};
  socklen_t length = sizeof(local);
  getsockname(server->socket_, reinterpret_cast<sockaddr*>(&local), &length);
  server->port_ =
      ntohs(local.ss_family == AF_INET6 ? reinterpret_cast<sockaddr_in6*>(&local)->sin6_port
                                        : reinterpret_cast<sockaddr_in*>(&local)->sin_port);
  server->thread_ = std::thread([raw = server.get()] { raw->Serve(); });
  return server;
}

MetricsHttpServer::~MetricsHttpServer() {
  stopping_ = true;
  if (thread_.joinable()) thread_.join();
  if (socket_ >= 0) close(socket_);
}

void MetricsHttpServer::Serve() {
  while (!stopping_) {
    pollfd waiting{socket_, POLLIN, 0};
    if (poll(&waiting, 1, 100) <= 0) continue;  // wake up to notice stopping_
    const int client = accept4(socket_, nullptr, nullptr, SOCK_CLOEXEC);
    if (client < 0) continue;
    timeval timeout{1, 0};
    setsockopt(client, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
    char request[1024];
    const ssize_t got = recv(client, request, sizeof(request) - 1, 0);
    const std::string line(request, got > 0 ? static_cast<size_t>(got) : 0);
    std::string reply;
    if (line.rfind("GET /metrics", 0) == 0) {
      const std::string body = metrics_->Render();
      reply = absl::StrCat("HTTP/1.0 200 OK\r\nContent-Type: text/plain; version=0.0.4\r\n",
                           "Content-Length: ", body.size(), "\r\n\r\n", body);
    } else {
      reply = "HTTP/1.0 404 Not Found\r\nContent-Length: 0\r\n\r\n";
    }
    size_t sent = 0;
    while (sent < reply.size()) {
      const ssize_t wrote = send(client, reply.data() + sent, reply.size() - sent, MSG_NOSIGNAL);
      if (wrote <= 0) break;
      sent += static_cast<size_t>(wrote);
    }
    close(client);
  }
}

}  // namespace dmask
