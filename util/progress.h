#pragma once

// A one-line progress bar on stderr. It draws only when stderr is a terminal,
// so pipes and logs stay clean. Thread safe.

#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>

namespace dmask {

class ProgressBar {
 public:
  ProgressBar(std::string label, int64_t total);
  ~ProgressBar();  // Finishes the line if anything was drawn.

  void Advance(int64_t steps = 1);
  // A short note shown after the bar (the model being worked on, say).
  void SetNote(const std::string& note);

 private:
  void Draw(bool force);

  const std::string label_;
  const int64_t total_;
  const bool enabled_;
  const std::chrono::steady_clock::time_point start_;
  std::atomic<int64_t> done_{0};
  std::mutex mutex_;
  std::string note_;
  std::chrono::steady_clock::time_point last_draw_;
  bool drawn_ = false;
};

}  // namespace dmask
