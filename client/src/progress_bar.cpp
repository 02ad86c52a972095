#include "progress_bar.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace fcmi::cli {

namespace {
constexpr int kBarWidth = 40;
}

ProgressBar::ProgressBar() : enabled_(isatty(STDERR_FILENO) == 1) {}

ProgressBar::~ProgressBar() { Finish(); }

void ProgressBar::Update(double fraction) {
  if (!enabled_ || !(fraction >= 0.0)) {
    return;
  }
  const int percent = static_cast<int>(std::lround(std::min(fraction, 1.0) * 100.0));
  if (percent == shown_percent_) {
    return;
  }
  shown_percent_ = percent;
  const int filled = percent * kBarWidth / 100;
  const std::string bar = std::string(filled, '#') + std::string(kBarWidth - filled, '.');
  std::fprintf(stderr, "\rcomputing [%s] %3d%%", bar.c_str(), percent);
  std::fflush(stderr);
}

void ProgressBar::Finish() {
  if (enabled_ && shown_percent_ >= 0) {
    std::fputs("\r\033[2K", stderr);  // erase the line
    std::fflush(stderr);
  }
  shown_percent_ = -1;
}

}  // namespace fcmi::cli
