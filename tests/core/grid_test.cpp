#include "fcmi/grid.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "fcmi/cell_rates.hpp"
#include "fcmi/params.hpp"

namespace fcmi {
namespace {

const GridGeometry kThreeByTwo{3, 2, 0.5, {1.0, -2.0, 0.0}};

TEST(Grid, RejectsBadGeometryAndValues) {
  EXPECT_THROW(OccupancyGrid({0, 2, 1.0, {}}, {}), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid({2, 2, -1.0, {}}, std::vector<float>(4, 0.5F)), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid({2, 2, 1.0, {}}, std::vector<float>(3, 0.5F)), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid({1, 1, 1.0, {}}, {std::numeric_limits<float>::quiet_NaN()}),
               std::invalid_argument);
  EXPECT_THROW(OccupancyGrid({1, 1, 1.0, {}}, {1.5F}), std::invalid_argument);
  EXPECT_THROW(OccupancyGrid({1, 1, 1.0, {std::nan(""), 0, 0}}, {0.5F}), std::invalid_argument);
  // Finite in every part, but the far corner is not.
  EXPECT_THROW(OccupancyGrid({30, 20, 1e308, {}}, std::vector<float>(600, 0.5F)),
               std::invalid_argument);
  EXPECT_THROW(OccupancyGrid({2, 2, 1e307, {1.7e308, 0, 0}}, std::vector<float>(4, 0.5F)),
               std::invalid_argument);
  EXPECT_NO_THROW(
      OccupancyGrid({30, 20, 1e300, {1e300, -1e300, 0}}, std::vector<float>(600, 0.5F)));
}

TEST(Grid, RosInt8Conversion) {
  const std::vector<std::int8_t> ros{-1, 0, 100, 50, 25, 75};
  const OccupancyGrid grid = OccupancyGrid::FromRosInt8(kThreeByTwo, ros);
  EXPECT_TRUE(OccupancyGrid::IsUnknown(grid.at(0, 0)));
  EXPECT_FLOAT_EQ(grid.at(1, 0), 0.0F);
  EXPECT_FLOAT_EQ(grid.at(2, 0), 1.0F);
  EXPECT_FLOAT_EQ(grid.at(0, 1), 0.5F);
  EXPECT_FLOAT_EQ(grid.at(2, 1), 0.75F);
  const std::vector<std::int8_t> bad{0, 0, 0, 0, 0, 101};
  EXPECT_THROW(OccupancyGrid::FromRosInt8(kThreeByTwo, bad), std::invalid_argument);
}

TEST(Grid, LogOddsConversion) {
  const float inf = std::numeric_limits<float>::infinity();
  const std::vector<float> l{0.0F, std::log(3.0F), -std::log(3.0F), inf, -inf, 80.0F};
  const OccupancyGrid grid = OccupancyGrid::FromLogOdds(kThreeByTwo, l);
  EXPECT_FLOAT_EQ(grid.at(0, 0), 0.5F);
  EXPECT_FLOAT_EQ(grid.at(1, 0), 0.75F);
  EXPECT_FLOAT_EQ(grid.at(2, 0), 0.25F);
  EXPECT_FLOAT_EQ(grid.at(0, 1), 1.0F);
  EXPECT_FLOAT_EQ(grid.at(1, 1), 0.0F);
  EXPECT_FLOAT_EQ(grid.at(2, 1), 1.0F);
  const std::vector<float> with_nan{0, 0, 0, 0, 0, std::nanf("")};
  EXPECT_THROW(OccupancyGrid::FromLogOdds(kThreeByTwo, with_nan), std::invalid_argument);
}

TEST(Grid, WorldAndGridCoordinatesInvert) {
  GridGeometry g{10, 10, 0.25, {2.0, 3.0, 0.7}};
  const OccupancyGrid grid = OccupancyGrid::Unknown(g);
  const WorldPoint w = grid.GridToWorld({4.0, 0.0});
  // Four cells along the rotated x axis.
  EXPECT_NEAR(w.x, 2.0 + std::cos(0.7), 1e-12);
  EXPECT_NEAR(w.y, 3.0 + std::sin(0.7), 1e-12);
  const GridPoint back = grid.WorldToGrid(w);
  EXPECT_NEAR(back.x, 4.0, 1e-12);
  EXPECT_NEAR(back.y, 0.0, 1e-12);
}

TEST(Grid, LambdaSemantics) {
  MiParams params;
  params.p_unknown = 0.3;
  EXPECT_NEAR(CellLambda(0.5F, params, 0.05), std::log(2.0), 1e-7);
  EXPECT_NEAR(CellLambda(OccupancyGrid::kUnknown, params, 1.0), -std::log(0.7), 1e-7);
  EXPECT_DOUBLE_EQ(CellLambda(1.0F, params, 1.0), std::exp(params.ln_lambda));
  EXPECT_DOUBLE_EQ(CellLambda(0.0F, params, 1.0), kMinRate);
  params.semantics = Semantics::kPerMetre;
  // (1 - p) per metre, so a 5 cm cell is 20 times more transparent.
  EXPECT_NEAR(CellLambda(0.5F, params, 0.05), 0.05 * std::log(2.0), 1e-8);
}

TEST(Params, ValidationNamesTheField) {
  MiParams p;
  p.beams = 0;
  try {
    Validate(p);
    FAIL() << "expected an error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("beams"), std::string::npos);
  }
  p = {};
  p.ln_lambda = std::nan("");
  EXPECT_THROW(Validate(p), std::invalid_argument);
  p = {};
  p.p_unknown = 1.5;
  EXPECT_THROW(Validate(p), std::invalid_argument);
}

}  // namespace
}  // namespace fcmi
