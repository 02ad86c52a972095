#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "fcmi/ray_layout.hpp"

namespace fcmi {
namespace {

struct Case {
  int width;
  int height;
  int rays_per_cell;
};

// Every cell is sampled exactly once per phase at every angle, and the pieces of each column
// add up to the ray's length across it.
void CheckLayoutOf(const AngleLayout& layout, const Case& c, double theta, SampleRule rule) {
  ASSERT_EQ(static_cast<int>(layout.phases.size()), c.rays_per_cell);
  const double along = layout.x_major ? std::cos(theta) : std::sin(theta);
  const double chord = 1.0 / std::abs(along);
  for (const PhaseLayout& phase : layout.phases) {
    std::vector<int> samples(static_cast<std::size_t>(c.width) * c.height, 0);
    ASSERT_EQ(static_cast<int>(phase.steps.size()), layout.major_size);
    for (const LayoutStep& step : phase.steps) {
      double total = 0.0;
      bool sample_row_crossed = false;
      for (int p = 0; p < step.piece_count; ++p) {
        total += step.pieces[p].width;
        sample_row_crossed |= step.pieces[p].row == step.sample_row;
        EXPECT_GE(step.pieces[p].row, step.min_row);
        EXPECT_LE(step.pieces[p].row, step.max_row);
      }
      EXPECT_NEAR(total, chord, 1e-5) << "theta " << theta;
      EXPECT_TRUE(sample_row_crossed);
      EXPECT_LT(step.sample_after, step.piece_count);
      // The sample lies on the sampled cell's part of the ray: at the end of the piece before
      // it or inside the piece after it.
      const bool after_in_cell = step.pieces[step.sample_after].row == step.sample_row;
      const bool next_in_cell = step.sample_after + 1 < step.piece_count &&
                                step.pieces[step.sample_after + 1].row == step.sample_row;
      EXPECT_TRUE(after_in_cell || next_in_cell);
      EXPECT_LE(step.max_row - step.min_row, 1);
      // The half piece, from the sampled cell's centre line to a column edge: every step has
      // one with centre-line samples, of the same width for every ray and phase, which the
      // phases share.
      if (rule == SampleRule::kCentreLine) {
        ASSERT_GE(step.half_piece, 0) << "theta " << theta;
        const LayoutPiece& half = step.pieces[step.half_piece];
        EXPECT_EQ(half.row, step.sample_row);
        EXPECT_NEAR(half.width, 0.5 * chord, 1e-6 * chord) << "theta " << theta;
        const LayoutStep& lead = layout.phases[0].steps[&step - phase.steps.data()];
        EXPECT_EQ(half.width, lead.pieces[lead.half_piece].width) << "theta " << theta;
        EXPECT_TRUE(step.half_piece == 0 || step.half_piece == step.piece_count - 1);
      } else {
        EXPECT_EQ(step.half_piece, -1);
      }
      for (int k = phase.ray_begin; k < phase.ray_end; ++k) {
        const int minor = k + step.sample_row;
        if (minor < 0 || minor >= layout.minor_size) continue;
        const int x = layout.x_major ? step.major : minor;
        const int y = layout.x_major ? minor : step.major;
        ++samples[static_cast<std::size_t>(y) * c.width + x];
      }
    }
    for (std::size_t i = 0; i < samples.size(); ++i) {
      ASSERT_EQ(samples[i], 1) << "cell " << i << " theta " << theta;
    }
  }
}

void CheckLayout(const Case& c, double theta, SampleRule rule) {
  CheckLayoutOf(BuildAngleLayout(c.width, c.height, theta, c.rays_per_cell, rule), c, theta, rule);
}

TEST(RayLayout, EveryCellSampledExactlyOncePerPhase) {
  const Case cases[] = {{1, 1, 1}, {7, 3, 2}, {3, 11, 2}, {40, 25, 1}, {33, 47, 3}, {64, 64, 4}};
  for (const Case& c : cases) {
    for (int j = 0; j < 64; ++j) {
      const double theta = 2.0 * std::numbers::pi * j / 64;
      CheckLayout(c, theta, SampleRule::kCentreLine);
      CheckLayout(c, theta, SampleRule::kNearestToCentre);
      // The second half of the beams mirrors the first.
      CheckLayoutOf(BuildBeamLayout(c.width, c.height, j, 64, c.rays_per_cell), c, theta,
                    SampleRule::kCentreLine);
    }
    CheckLayout(c, 0.3217, SampleRule::kCentreLine);
  }
}

TEST(RayLayout, CentreLineSamplesSplitUnbrokenColumnsInHalves) {
  const AngleLayout layout = BuildAngleLayout(50, 50, 0.1, 2);
  int halves = 0;
  for (const LayoutStep& step : layout.phases[0].steps) {
    if (step.piece_count == 2 && step.pieces[0].row == step.pieces[1].row) {
      EXPECT_TRUE(step.repeats_first);
      EXPECT_FLOAT_EQ(step.pieces[0].width, step.pieces[1].width);
      ++halves;
    }
  }
  EXPECT_GT(halves, 30);  // slope 0.1: most columns have no side crossing
}

TEST(RayLayout, WalkStartsAtTheFarEnd) {
  // A beam pointing along +x sees the cells at larger x, so the walk starts at the last column.
  EXPECT_EQ(BuildAngleLayout(10, 5, 0.0, 1).phases[0].steps.front().major, 9);
  EXPECT_EQ(BuildAngleLayout(10, 5, std::numbers::pi, 1).phases[0].steps.front().major, 0);
  const AngleLayout up = BuildAngleLayout(10, 5, std::numbers::pi / 2, 1);
  EXPECT_FALSE(up.x_major);
  EXPECT_EQ(up.phases[0].steps.front().major, 4);
}

TEST(RayLayout, RejectsBadArguments) {
  EXPECT_THROW((void)BuildAngleLayout(0, 5, 0.0, 1), std::invalid_argument);
  EXPECT_THROW((void)BuildAngleLayout(5, 5, 0.0, 0), std::invalid_argument);
  EXPECT_THROW((void)BuildAngleLayout(5, 5, 0.0, 9), std::invalid_argument);
}

// Clamping the slope of a forced wrong axis would build rays at 45 degrees instead.
TEST(RayLayout, RefusesAForcedAxisThatIsNotTheMajorOne) {
  const double pi = std::numbers::pi;
  for (const double theta : {pi / 2, -pi / 2, pi / 3, 0.6 * pi}) {
    EXPECT_THROW((void)BuildAngleLayout(8, 6, theta, 2, SampleRule::kCentreLine, true),
                 std::invalid_argument)
        << theta;
  }
  for (const double theta : {0.0, pi, pi / 6, 1.2 * pi}) {
    EXPECT_THROW((void)BuildAngleLayout(8, 6, theta, 2, SampleRule::kCentreLine, false),
                 std::invalid_argument)
        << theta;
  }
  // Either axis at 45 degrees.
  for (const double theta : {pi / 4, 3 * pi / 4, 5 * pi / 4, 7 * pi / 4}) {
    for (const bool x_major : {true, false}) {
      EXPECT_NO_THROW((void)BuildAngleLayout(8, 6, theta, 2, SampleRule::kCentreLine, x_major))
          << theta << " " << x_major;
    }
  }
}

TEST(RayLayout, AcceptsTheAxisOfEveryBeam) {
  for (const int beams : {7, 8, 200, 360}) {
    for (int j = 0; j < beams; ++j) {
      const double theta = 2.0 * std::numbers::pi / beams * j;
      EXPECT_NO_THROW(
          (void)BuildAngleLayout(9, 5, theta, 2, SampleRule::kCentreLine, BeamIsXMajor(j, beams)))
          << j << " of " << beams;
    }
  }
}

// The second half of the beams is the first half mirrored: it must be what building the
// opposite angle directly gives, up to the rounding of the widths. (On the diagonals a
// centre-line sample can fall on a row boundary, where either row is right and the rounding
// of the slope decides; those angles are left to the test above.)
void ExpectSameStep(const LayoutStep& mirrored, const LayoutStep& direct) {
  EXPECT_EQ(mirrored.major, direct.major);
  EXPECT_EQ(mirrored.sample_row, direct.sample_row);
  EXPECT_EQ(mirrored.min_row, direct.min_row);
  EXPECT_EQ(mirrored.max_row, direct.max_row);
  ASSERT_EQ(mirrored.piece_count, direct.piece_count);
  EXPECT_EQ(mirrored.sample_after, direct.sample_after);
  EXPECT_EQ(mirrored.repeats_first, direct.repeats_first);
  EXPECT_EQ(mirrored.half_piece, direct.half_piece);
  EXPECT_NEAR(mirrored.sample_weight, direct.sample_weight, 1e-6);
  for (int p = 0; p < direct.piece_count; ++p) {
    EXPECT_EQ(mirrored.pieces[p].row, direct.pieces[p].row) << "piece " << p;
    EXPECT_NEAR(mirrored.pieces[p].width, direct.pieces[p].width, 1e-5) << "piece " << p;
  }
}

TEST(RayLayout, MirroredBeamsMatchTheirDirectLayouts) {
  for (const Case c : {Case{9, 5, 2}, Case{31, 47, 2}, Case{20, 20, 3}, Case{64, 17, 1}}) {
    for (const int beams : {8, 200, 360}) {
      for (int j = beams / 2; j < beams; ++j) {
        const double theta = 2.0 * std::numbers::pi / beams * j;
        if (std::abs(std::abs(std::tan(theta)) - 1.0) < 1e-9) continue;
        const AngleLayout mirrored = BuildBeamLayout(c.width, c.height, j, beams, c.rays_per_cell);
        const AngleLayout direct =
            BuildAngleLayout(c.width, c.height, theta, c.rays_per_cell, SampleRule::kCentreLine,
                             BeamIsXMajor(j, beams));
        EXPECT_EQ(mirrored.theta, theta);
        ASSERT_EQ(mirrored.x_major, direct.x_major);
        ASSERT_EQ(mirrored.phases.size(), direct.phases.size());
        for (std::size_t p = 0; p < direct.phases.size(); ++p) {
          const PhaseLayout& a = mirrored.phases[p];
          const PhaseLayout& b = direct.phases[p];
          EXPECT_EQ(a.ray_begin, b.ray_begin);
          EXPECT_EQ(a.ray_end, b.ray_end);
          ASSERT_EQ(a.steps.size(), b.steps.size());
          for (std::size_t s = 0; s < b.steps.size(); ++s) {
            SCOPED_TRACE(::testing::Message()
                         << c.width << " x " << c.height << ", beam " << j << " of " << beams
                         << ", phase " << p << ", step " << s);
            ExpectSameStep(a.steps[s], b.steps[s]);
          }
        }
        // Given the opposite layout, the mirror is the same.
        const AngleLayout lead =
            BuildBeamLayout(c.width, c.height, j - beams / 2, beams, c.rays_per_cell);
        const AngleLayout from_lead = BuildBeamLayout(c.width, c.height, j, beams, c.rays_per_cell,
                                                      SampleRule::kCentreLine, &lead);
        EXPECT_EQ(from_lead.phases[0].steps.front().pieces[0].width,
                  mirrored.phases[0].steps.front().pieces[0].width);
      }
    }
  }
}

TEST(RayLayout, OddBeamCountsAndOtherRulesAreBuiltDirectly) {
  const int beams = 7;
  for (int j = 0; j < beams; ++j) {
    const double theta = 2.0 * std::numbers::pi / beams * j;
    const AngleLayout layout = BuildBeamLayout(12, 9, j, beams, 2);
    const AngleLayout direct =
        BuildAngleLayout(12, 9, theta, 2, SampleRule::kCentreLine, BeamIsXMajor(j, beams));
    ASSERT_EQ(layout.phases[1].steps.size(), direct.phases[1].steps.size());
    for (std::size_t s = 0; s < direct.phases[1].steps.size(); ++s) {
      EXPECT_EQ(layout.phases[1].steps[s].pieces[0].width,
                direct.phases[1].steps[s].pieces[0].width);
    }
  }
  const AngleLayout nearest = BuildBeamLayout(12, 9, 5, 8, 2, SampleRule::kNearestToCentre);
  const AngleLayout direct = BuildAngleLayout(12, 9, 2.0 * std::numbers::pi / 8 * 5, 2,
                                              SampleRule::kNearestToCentre, BeamIsXMajor(5, 8));
  for (std::size_t s = 0; s < direct.phases[0].steps.size(); ++s) {
    EXPECT_EQ(nearest.phases[0].steps[s].sample_after, direct.phases[0].steps[s].sample_after);
    EXPECT_EQ(nearest.phases[0].steps[s].pieces[0].width,
              direct.phases[0].steps[s].pieces[0].width);
  }
}

}  // namespace
}  // namespace fcmi
