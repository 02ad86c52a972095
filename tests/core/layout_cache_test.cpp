#include "layout_cache.hpp"

#include <gtest/gtest.h>

#include <vector>

#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"

namespace fcmi::detail {
namespace {

void ExpectSameSteps(const AngleLayout& a, const AngleLayout& b) {
  ASSERT_EQ(a.phases.size(), b.phases.size());
  for (std::size_t p = 0; p < a.phases.size(); ++p) {
    const std::vector<LayoutStep>& x = a.phases[p].steps;
    const std::vector<LayoutStep>& y = b.phases[p].steps;
    ASSERT_EQ(x.size(), y.size());
    for (std::size_t s = 0; s < x.size(); ++s) {
      EXPECT_EQ(x[s].major, y[s].major);
      EXPECT_EQ(x[s].sample_row, y[s].sample_row);
      EXPECT_EQ(x[s].piece_count, y[s].piece_count);
      for (int k = 0; k < x[s].piece_count; ++k) {
        EXPECT_EQ(x[s].pieces[k].row, y[s].pieces[k].row);
        EXPECT_EQ(x[s].pieces[k].width, y[s].pieces[k].width);
      }
    }
  }
}

TEST(LayoutCache, KeepsOneCopyPerGeometryAndBuildsWhatADirectCallBuilds) {
  ReleaseCachedLayouts();
  const std::vector<int> group = {3, 103};
  const LayoutOptions options;
  const auto first = GroupLayouts(group, 200, 90, 70, options, true);
  const auto again = GroupLayouts(group, 200, 90, 70, options, true);
  EXPECT_EQ(first.get(), again.get());
  ASSERT_EQ(first->size(), 2U);
  for (std::size_t i = 0; i < group.size(); ++i) {
    ExpectSameSteps((*first)[i],
                    BuildAngleLayout(90, 70, kFullCircle * group[i] / 200, options.rays_per_cell,
                                     options.sample_rule, true));
  }
  // Any part of the key makes another entry.
  EXPECT_NE(GroupLayouts(group, 200, 91, 70, options, true).get(), first.get());
  EXPECT_NE(GroupLayouts(group, 200, 90, 70, {.rays_per_cell = 3}, true).get(), first.get());
  EXPECT_NE(GroupLayouts(group, 202, 90, 70, options, true).get(), first.get());
  EXPECT_NE(GroupLayouts(std::vector<int>{3}, 200, 90, 70, options, true).get(), first.get());
  EXPECT_GT(CachedLayoutBytes(), 0U);
  ReleaseCachedLayouts();
  EXPECT_EQ(CachedLayoutBytes(), 0U);
  // Still alive for its holder, and rebuilt for the next caller.
  EXPECT_EQ(first->size(), 2U);
  EXPECT_NE(GroupLayouts(group, 200, 90, 70, options, true).get(), first.get());
}

TEST(LayoutCache, StaysWithinItsBound) {
  ReleaseCachedLayouts();
  // A 3000 x 3000 beam pair with 8 rays per cell: 8 phases of 3000 steps each, twice, 2.3 MB;
  // 60 of them are twice the bound.
  for (int j = 0; j < 60; ++j) {
    (void)GroupLayouts(std::vector<int>{j, j + 100}, 200, 3000, 3000, {.rays_per_cell = 8}, true);
    EXPECT_LE(CachedLayoutBytes(), kMaxCachedLayoutBytes);
  }
  EXPECT_GT(CachedLayoutBytes(), kMaxCachedLayoutBytes / 2);
  ReleaseCachedLayouts();
}

}  // namespace
}  // namespace fcmi::detail
