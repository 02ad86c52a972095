// .npy grids: any bytes either load as a valid grid or fail with MapError.
#include "fcmi/io/map_io.hpp"
#include "fuzz_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = fcmi::fuzz::WriteScratch("in.npy", {reinterpret_cast<const char*>(data), size});
  try {
    const fcmi::OccupancyGrid grid = fcmi::io::LoadNpyGrid(path);
    if (grid.cells().size() != grid.geometry().CellCount()) __builtin_trap();
  } catch (const fcmi::io::MapError&) {
  }
  return 0;
}
