// OutputSet::Stage when memory runs out at any allocation: nothing is left behind, neither an
// open descriptor nor a temporary file. A separate binary, as it replaces operator new.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include "fcmi/io/output_files.hpp"
#include "test_util.hpp"

namespace {

// Allocations still allowed before operator new throws; negative: no limit.
std::atomic<long> g_allocations_left{-1};

}  // namespace

void* operator new(std::size_t size) {
  if (g_allocations_left.load() == 0) throw std::bad_alloc();
  if (g_allocations_left.load() > 0) --g_allocations_left;
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
// GCC takes free() in a replacement operator delete for a mismatch with new; it is the pair.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t /*size*/) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;

std::size_t OpenDescriptors() {
  std::size_t count = 0;
  for ([[maybe_unused]] const fs::directory_entry& entry :
       fs::directory_iterator("/proc/self/fd")) {
    ++count;
  }
  return count;
}

TEST(OutputAllocTest, StageLeavesNothingWhenAnAllocationFails) {
  const testing::TempDir dir;
  const OutputTarget target = ResolveOutput(dir / "out.npy");
  const std::size_t descriptors = OpenDescriptors();
  bool staged = false;
  for (long allowed = 0; !staged && allowed < 1000; ++allowed) {
    SCOPED_TRACE("allocations allowed: " + std::to_string(allowed));
    {
      OutputSet outputs;
      std::string bytes(100, 'x');
      g_allocations_left = allowed;
      try {
        outputs.Stage(target, std::move(bytes));
        staged = true;
      } catch (const std::bad_alloc&) {
      }
      g_allocations_left = -1;
    }
    EXPECT_EQ(OpenDescriptors(), descriptors);
    EXPECT_EQ(testing::OutputTemporaries(dir.path()), std::vector<std::string>{});
  }
  EXPECT_TRUE(staged);
  EXPECT_FALSE(fs::exists(dir / "out.npy"));  // staged, never committed
}

}  // namespace
}  // namespace fcmi::io
