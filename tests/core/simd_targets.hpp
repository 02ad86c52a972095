#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "fcmi/surface.hpp"

namespace fcmi::testing {

// Runs `check` once on each instruction set this CPU has, the dispatch limited to it and the
// failures traced to it, then gives the dispatch back the widest one.
inline void ForEachSimdTarget(const std::function<void(const char* target)>& check) {
  const std::string widest = ActiveSimdTarget();
  for (const char* target : {"EMU128", "SCALAR", "SSSE3", "SSE4", "AVX2", "AVX3", "AVX3_DL"}) {
    if (!LimitSimdTarget(target)) continue;
    SCOPED_TRACE(target);
    check(target);
  }
  ASSERT_TRUE(LimitSimdTarget(widest));
}

}  // namespace fcmi::testing
