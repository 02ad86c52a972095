#pragma once

// Memory of the running process, for the benchmark and the memory test: both measure the
// peak a computation adds, so they read the same fields the same way.

#include <cstddef>
#include <fstream>
#include <string>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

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

// The resident memory that what runs after its construction adds at its peak. Memory freed
// earlier is given back to the system first: glibc keeps freed heap memory resident, and the
// computation would reuse it unseen.
class PeakMemoryProbe {
 public:
  PeakMemoryProbe() {
#if defined(__GLIBC__)
    malloc_trim(0);
#endif
    ResetPeakMemory();
    before_ = StatusBytes("VmRSS:");
  }
  // False where /proc/self/status is missing.
  [[nodiscard]] bool Available() const { return before_ != 0; }
  [[nodiscard]] std::size_t AddedBytes() const { return StatusBytes("VmHWM:") - before_; }

 private:
  std::size_t before_ = 0;
};

}  // namespace fcmi::support
