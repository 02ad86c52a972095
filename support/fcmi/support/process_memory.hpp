#pragma once

// Memory of the running process, for the benchmark and the memory test: both measure the
// peak a computation adds, so they read the same fields the same way.

#include <cstddef>
#include <fstream>
#include <string>

namespace fcmi::support {

// A size field of /proc/self/status ("VmRSS:", "VmHWM:") in bytes, or 0 where there is none.
inline std::size_t StatusBytes(const std::string& field) {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    std::size_t kib = 0;
    if (key == field && status >> kib) return kib * 1024;
  }
  return 0;
}

// Resets the peak (VmHWM) to the current resident size.
inline void ResetPeakMemory() { std::ofstream("/proc/self/clear_refs") << "5"; }

}  // namespace fcmi::support
