#include "util/progress.h"

#include <unistd.h>

#include <cstdio>

namespace dmask {

ProgressBar::ProgressBar(std::string label, int64_t total)
    : label_(std::move(label)),
      total_(total),
      enabled_(::isatty(STDERR_FILENO) == 1),
      start_(std::chrono::steady_clock::now()) {}

ProgressBar::~ProgressBar() {
  if (!enabled_) return;
  Draw(/*force=*/true);
  if (drawn_) std::fputc('\n', stderr);
}

void ProgressBar::Advance(int64_t steps) {
  done_.fetch_add(steps, std::memory_order_relaxed);
  if (enabled_) Draw(/*force=*/false);
}

void ProgressBar::SetNote(const std::string& note) {
  if (!enabled_) return;
  std::lock_guard<std::mutex> lock(mutex_);
  note_ = note;
}

void ProgressBar::Draw(bool force) {
  std::lock_guard<std::mutex> lock(mutex_);
  const auto now = std::chrono::steady_clock::now();
  if (!force && drawn_ && now - last_draw_ < std::chrono::milliseconds(100)) {
    return;
  }
  last_draw_ = now;
  drawn_ = true;
  const int64_t done = done_.load(std::memory_order_relaxed);
  const double fraction =
      total_ > 0 ? static_cast<double>(done) / static_cast<double>(total_) : 1.0;
  constexpr int kWidth = 30;
  const int filled = static_cast<int>(fraction * kWidth);
  std::string bar(static_cast<size_t>(filled), '#');
  bar.resize(kWidth, '.');
  const double seconds = std::chrono::duration<double>(now - start_).count();
  std::fprintf(stderr, "\r\033[K%s [%s] %lld/%lld %.1fs %.40s", label_.c_str(), bar.c_str(),
               static_cast<long long>(done), static_cast<long long>(total_), seconds,
               note_.c_str());
  std::fflush(stderr);
}

}  // namespace dmask
