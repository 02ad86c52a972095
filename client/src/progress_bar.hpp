#pragma once

#include <cstdio>

namespace fcmi::cli {

// A one-line progress bar on stderr, drawn only when stderr is a terminal so that logs and
// pipes stay clean. Erases itself when finished.
class ProgressBar {
 public:
  ProgressBar();
  ~ProgressBar();
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  [[nodiscard]] bool enabled() const { return enabled_; }
  // fraction in [0, 1]; redraws only when the shown percentage changes.
  void Update(double fraction);
  void Finish();

 private:
  bool enabled_;
  int shown_percent_ = -1;
};

}  // namespace fcmi::cli
