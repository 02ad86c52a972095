// .npy reading and writing, and occupancy grids from .npy files. Test files are assembled
// byte by byte, as NumPy lays them out.

#include "fcmi/io/npy.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "fcmi/io/map_io.hpp"
#include "test_util.hpp"

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;
using testing::DoubleBytes;
using testing::FloatBytes;
using testing::NpyBytes;
using testing::TempDir;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string Dict(const std::string& descr, const std::string& shape, bool fortran = false) {
  return "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
         ", 'shape': " + shape + ", }\n";
}

template <typename F>
std::string ErrorOf(F action) {
  try {
    static_cast<void>(action());
  } catch (const IoError& e) {
    std::string message = e.what();
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    return message;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected an IoError, got: " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected an IoError, nothing was thrown";
  return "";
}

class NpyTest : public ::testing::Test {
 protected:
  fs::path Write(const std::string& name, const std::string& bytes) {
    fs::path path = dir_ / name;
    testing::WriteFile(path, bytes);
    return path;
  }

  // The MapError message of LoadNpyGrid on a file with these bytes; checks the file is named.
  std::string GridError(const std::string& bytes) {
    const fs::path path = Write("bad.npy", bytes);
    std::string message;
    try {
      static_cast<void>(LoadNpyGrid(path));
      ADD_FAILURE() << "expected a MapError";
    } catch (const MapError& e) {
      message = e.what();
    }
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    return message;
  }

  TempDir dir_;
};

TEST_F(NpyTest, WritesTheNumpyLayout) {
  const fs::path path = dir_ / "a.npy";
  const std::vector<float> data = {1.0F, 0.0F, -2.0F, 0.5F, 3.0F, 4.0F};
  WriteNpy(path, data, 2, 3);
  const std::string bytes = testing::ReadFile(path);
  ASSERT_GE(bytes.size(), 10U);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const std::size_t header_length =
      static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  EXPECT_EQ((10 + header_length) % 64, 0U);
  const std::string header = bytes.substr(10, header_length);
  EXPECT_NE(header.find("'descr': '<f4'"), std::string::npos) << header;
  EXPECT_NE(header.find("'fortran_order': False"), std::string::npos) << header;
  EXPECT_NE(header.find("'shape': (2, 3)"), std::string::npos) << header;
  EXPECT_EQ(header.back(), '\n');
  // 1.0f is 0x3F800000, stored little-endian.
  EXPECT_EQ(bytes.substr(10 + header_length, 4), std::string("\x00\x00\x80\x3F", 4));
  EXPECT_EQ(bytes.size(), 10 + header_length + 4 * data.size());
  EXPECT_FALSE(fs::exists(dir_ / "a.npy.tmp"));
}

TEST_F(NpyTest, RoundTripFloat32) {
  const std::vector<float> data = {0.0F, 0.25F, 1.0F, -7.5F, 1e-30F, 3.4e38F};
  WriteNpy(dir_ / "f4.npy", data, 3, 2);
  const NpyArray array = ReadNpy(dir_ / "f4.npy");
  EXPECT_EQ(array.dtype, "<f4");
  EXPECT_EQ(array.height, 3);
  EXPECT_EQ(array.width, 2);
  ASSERT_EQ(array.values.size(), data.size());
  for (std::size_t i = 0; i < data.size(); ++i) {
    EXPECT_EQ(array.values[i], static_cast<double>(data[i])) << i;
  }
  EXPECT_EQ(array.at(1, 1), -7.5);
}

TEST_F(NpyTest, RoundTripFloat64) {
  const std::vector<double> data = {0.1, 1.0 / 3.0, -1e300, 5.0};
  WriteNpy(dir_ / "f8.npy", data, 1, 4);
  const NpyArray array = ReadNpy(dir_ / "f8.npy");
  EXPECT_EQ(array.dtype, "<f8");
  EXPECT_EQ(array.height, 1);
  EXPECT_EQ(array.width, 4);
  EXPECT_EQ(array.values, data);
}

TEST_F(NpyTest, ReadsVersionsTwoAndThree) {
  for (const int version : {1, 2, 3}) {
    SCOPED_TRACE(version);
    const fs::path path =
        Write("v.npy", NpyBytes(version, Dict("<f8", "(1, 2)"), DoubleBytes({0.5, 2.0})));
    const NpyArray array = ReadNpy(path);
    EXPECT_EQ(array.values, (std::vector<double>{0.5, 2.0}));
  }
}

TEST_F(NpyTest, ReadsIntegerDtypes) {
  const fs::path u1 =
      Write("u1.npy", NpyBytes(1, Dict("|u1", "(2, 2)"), std::string("\x00\x01\x7F\xFF", 4)));
  EXPECT_EQ(ReadNpy(u1).values, (std::vector<double>{0, 1, 127, 255}));
  const fs::path i4 = Write("i4.npy", NpyBytes(1, Dict("<i4", "(1, 2)"),
                                               std::string("\xFF\xFF\xFF\xFF\x02\x01\x00\x00", 8)));
  EXPECT_EQ(ReadNpy(i4).values, (std::vector<double>{-1, 258}));
}

TEST_F(NpyTest, AcceptsHeaderVariations) {
  // Double quotes, keys in another order, no trailing comma, no padding newline.
  const std::string dict = "{\"shape\": (2,1), \"fortran_order\": False, \"descr\": \"<f4\"}";
  const NpyArray array = ReadNpy(Write("h.npy", NpyBytes(1, dict, FloatBytes({1.0F, 2.0F}))));
  EXPECT_EQ(array.height, 2);
  EXPECT_EQ(array.width, 1);
}

TEST_F(NpyTest, GridElementYXIsCellXY) {
  // Element [y][x] = (10 y + x) / 100, NaN at [1][2].
  std::vector<double> values;
  for (int y = 0; y < 2; ++y) {
    for (int x = 0; x < 3; ++x) {
      values.push_back((y == 1 && x == 2) ? kNaN : (10.0 * y + x) / 100.0);
    }
  }
  const fs::path path = Write("g.npy", NpyBytes(1, Dict("<f8", "(2, 3)"), DoubleBytes(values)));
  const OccupancyGrid grid = LoadNpyGrid(path, 0.25, Origin{1.0, 2.0, 0.0});
  ASSERT_EQ(grid.width(), 3);
  ASSERT_EQ(grid.height(), 2);
  EXPECT_FLOAT_EQ(grid.at(0, 0), 0.0F);
  EXPECT_FLOAT_EQ(grid.at(2, 0), 0.02F);
  EXPECT_FLOAT_EQ(grid.at(0, 1), 0.10F);
  EXPECT_FLOAT_EQ(grid.at(1, 1), 0.11F);
  EXPECT_TRUE(OccupancyGrid::IsUnknown(grid.at(2, 1)));
  EXPECT_DOUBLE_EQ(grid.geometry().resolution, 0.25);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.x, 1.0);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.y, 2.0);
}

TEST_F(NpyTest, LoadMapDispatchesNpyWithResolution) {
  const fs::path path =
      Write("m.NPY", NpyBytes(1, Dict("<f4", "(1, 2)"), FloatBytes({0.0F, 1.0F})));
  MapLoadOptions options;
  options.resolution_override = 0.5;
  const OccupancyGrid grid = LoadMap(path, options);
  EXPECT_DOUBLE_EQ(grid.geometry().resolution, 0.5);
  EXPECT_EQ(grid.at(1, 0), 1.0F);
  EXPECT_DOUBLE_EQ(LoadMap(path).geometry().resolution, 1.0);
}

TEST_F(NpyTest, MissingFile) {
  EXPECT_NE(ErrorOf([&] { return ReadNpy(dir_ / "none.npy"); }).find("file not found"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { return LoadNpyGrid(dir_ / "none.npy"); }).find("file not found"),
            std::string::npos);
}

TEST_F(NpyTest, NotNpy) {
  EXPECT_NE(GridError("").find("truncated"), std::string::npos);
  EXPECT_NE(GridError("hello world, this is text").find("bad magic"), std::string::npos);
  EXPECT_NE(GridError(NpyBytes(4, Dict("<f4", "(1, 1)"), FloatBytes({0.0F})))
                .find("unsupported .npy format version 4"),
            std::string::npos);
}

// A grid of the wrong dtype or size is refused from its header, before any data is read: the
// files below hold a header only, so a loader that read first would call them truncated.
TEST_F(NpyTest, WrongDtypeOrSizeIsRefusedBeforeTheData) {
  EXPECT_NE(GridError(NpyBytes(1, Dict("|u1", "(40000, 40000)"), ""))
                .find("dtype '|u1' is not supported"),
            std::string::npos);
  EXPECT_NE(GridError(NpyBytes(1, Dict("<f4", "(3, 2000000)"), "")).find("grid side exceeds"),
            std::string::npos);
}

TEST_F(NpyTest, TruncatedHeader) {
  const std::string full = NpyBytes(1, Dict("<f4", "(1, 1)"), FloatBytes({0.0F}));
  EXPECT_NE(GridError(full.substr(0, 9)).find("truncated"), std::string::npos);
  EXPECT_NE(GridError(full.substr(0, 20)).find("truncated"), std::string::npos);
  // A whole header, but longer than any numpy writes.
  std::string dict = Dict("<f4", "(1, 1)");
  dict.insert(dict.size() - 1, std::string(std::size_t{2} << 20, ' '));
  EXPECT_NE(GridError(NpyBytes(2, dict, FloatBytes({0.0F}))).find("more than the 1048576"),
            std::string::npos);
  // A v2 length field claiming 4 GiB.
  EXPECT_NE(GridError(std::string("\x93NUMPY\x02\x00\xFF\xFF\xFF\xFF{", 13)).find("truncated"),
            std::string::npos);
}

TEST_F(NpyTest, TruncatedAndOverlongData) {
  const std::string header_only = NpyBytes(1, Dict("<f4", "(2, 3)"), "");
  EXPECT_NE(GridError(header_only + FloatBytes({0, 0, 0, 0, 0})).find("expected 24 data bytes"),
            std::string::npos);
  EXPECT_NE(GridError(header_only).find("truncated"), std::string::npos);
  EXPECT_NE(GridError(header_only + FloatBytes({0, 0, 0, 0, 0, 0, 0})).find("unexpected bytes"),
            std::string::npos);
}

TEST_F(NpyTest, CorruptHeaderText) {
  for (const std::string& dict :
       {std::string("not a dict"), std::string("{'descr': '<f4', 'shape': (1, 1)}"),
        std::string("{'descr': '<f4', 'fortran_order': Maybe, 'shape': (1, 1)}"),
        std::string("{'descr': '<f4', 'fortran_order': False, 'shape': (1, -1)}"),
        std::string("{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1), 'x': 1}"),
        std::string("{'descr': '<f4, 'fortran_order': False, 'shape': (1, 1)}"),
        std::string("{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1"),
        std::string("{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999999, 1)}")}) {
    SCOPED_TRACE(dict);
    EXPECT_NE(GridError(NpyBytes(1, dict, FloatBytes({0.0F}))).find("header"), std::string::npos);
  }
}

// np.save of a transposed array writes it column-major: element [y][x] comes x * height + y
// into the data.
TEST_F(NpyTest, FortranOrderIsReadAsTheArrayItIs) {
  const fs::path path = Write(
      "fortran.npy",
      NpyBytes(1, Dict("<f4", "(2, 3)", true), FloatBytes({0.0F, 0.1F, 0.2F, 0.3F, 0.4F, 0.5F})));
  const NpyArray array = ReadNpy(path);
  ASSERT_EQ(array.height, 2);
  ASSERT_EQ(array.width, 3);
  EXPECT_EQ(array.at(0, 0), 0.0F);
  EXPECT_EQ(array.at(1, 0), 0.1F);
  EXPECT_EQ(array.at(0, 1), 0.2F);
  EXPECT_EQ(array.at(1, 2), 0.5F);
}

TEST_F(NpyTest, UnsupportedDtypes) {
  for (const char* descr : {">f4", "<c8", "<f2", "<U3", "O"}) {
    SCOPED_TRACE(descr);
    EXPECT_NE(GridError(NpyBytes(1, Dict(descr, "(1, 1)"), FloatBytes({0.0F}))).find(descr),
              std::string::npos);
  }
  // Integers are valid .npy data but not occupancy probabilities.
  const std::string message =
      GridError(NpyBytes(1, Dict("<i4", "(1, 1)"), std::string("\x00\x00\x00\x00", 4)));
  EXPECT_NE(message.find("'<i4' is not supported for an occupancy grid"), std::string::npos)
      << message;
}

TEST_F(NpyTest, WrongDimensionCount) {
  EXPECT_NE(GridError(NpyBytes(1, Dict("<f4", "(2,)"), FloatBytes({0, 0}))).find("shape (2,)"),
            std::string::npos);
  EXPECT_NE(
      GridError(NpyBytes(1, Dict("<f4", "(1, 1, 2)"), FloatBytes({0, 0}))).find("shape (1, 1, 2)"),
      std::string::npos);
  EXPECT_NE(GridError(NpyBytes(1, Dict("<f4", "()"), FloatBytes({0}))).find("2-D"),
            std::string::npos);
}

TEST_F(NpyTest, EmptyArrayIsNotAGrid) {
  EXPECT_NE(GridError(NpyBytes(1, Dict("<f4", "(0, 3)"), "")).find("positive"), std::string::npos);
}

TEST_F(NpyTest, OutOfRangeValues) {
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {1.5, -0.1, inf, -inf, 1.0000001, -1.0}) {
    SCOPED_TRACE(bad);
    const std::string message =
        GridError(NpyBytes(1, Dict("<f8", "(2, 2)"), DoubleBytes({0.0, 0.5, 1.0, bad})));
    EXPECT_NE(message.find("element [1][1]"), std::string::npos) << message;
    EXPECT_NE(message.find("[0, 1]"), std::string::npos) << message;
  }
  // The value as it reads back, not rounded onto the range's end.
  const std::string message =
      GridError(NpyBytes(1, Dict("<f8", "(1, 2)"), DoubleBytes({0.5, 1.0000001})));
  EXPECT_NE(message.find("= 1.0000001 is not"), std::string::npos) << message;
}

TEST_F(NpyTest, WriteErrors) {
  const std::vector<float> data = {1.0F, 2.0F};
  EXPECT_NE(ErrorOf([&] {
              WriteNpy(dir_ / "no" / "such" / "dir.npy", data, 1, 2);
              return 0;
            }).find("No such file or directory"),
            std::string::npos);
  EXPECT_THROW(WriteNpy(dir_ / "x.npy", data, 2, 2), std::invalid_argument);
}

// A header alone must not make the loader allocate a grid past the cap images have: (65536,
// 65536) of f4 is 16 GiB of cells, refused before any data is read.
TEST_F(NpyTest, AGridPastTheCellCapIsRefusedFromItsHeader) {
  for (const char* shape : {"(65536, 65536)", "(8193, 8192)"}) {
    SCOPED_TRACE(shape);
    const std::string message = GridError(NpyBytes(1, Dict("<f4", shape), FloatBytes({0.0F})));
    EXPECT_NE(message.find("the most this loader takes is 67108864"), std::string::npos) << message;
  }
  // The cap itself still loads (the data is checked, and here missing, only after the header).
  EXPECT_NE(
      GridError(NpyBytes(1, Dict("<f4", "(8192, 8192)"), FloatBytes({0.0F}))).find("truncated"),
      std::string::npos);
}

// The grid loader decodes to float directly: float64 probabilities land as the nearest floats,
// in C and Fortran order, and an out-of-range one is named as the float it became.
TEST_F(NpyTest, Float64GridsAreDecodedStraightToFloat) {
  const std::vector<double> values = {0.1, 0.2, 0.3, 0.4, 0.7, kNaN};
  for (const bool fortran : {false, true}) {
    SCOPED_TRACE(fortran);
    const fs::path path =
        Write("f8.npy", NpyBytes(1, Dict("<f8", "(2, 3)", fortran), DoubleBytes(values)));
    const OccupancyGrid grid = LoadNpyGrid(path);
    const NpyFloatArray array = ReadNpyFloat(path);
    ASSERT_EQ(array.values.size(), 6U);
    for (int y = 0; y < 2; ++y) {
      for (int x = 0; x < 3; ++x) {
        const double expected = fortran ? values[x * 2 + y] : values[y * 3 + x];
        if (std::isnan(expected)) {
          EXPECT_TRUE(OccupancyGrid::IsUnknown(grid.at(x, y)));
          EXPECT_TRUE(std::isnan(array.at(y, x)));
        } else {
          EXPECT_EQ(grid.at(x, y), static_cast<float>(expected));
          EXPECT_EQ(array.at(y, x), static_cast<float>(expected));
        }
      }
    }
  }
  EXPECT_NE(GridError(NpyBytes(1, Dict("<f8", "(1, 2)"), DoubleBytes({0.5, 2.3}))).find("= 2.3 "),
            std::string::npos);
}

}  // namespace
}  // namespace fcmi::io
