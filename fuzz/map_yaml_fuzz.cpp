// map_server YAML files, with a small valid image beside them.
#include "fcmi/io/map_io.hpp"
#include "fuzz_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const auto image = fcmi::fuzz::WriteScratch("map.pgm", "P5\n2 2\n255\n\x00\xff\x80\xcd");
  (void)image;
  const auto path =
      fcmi::fuzz::WriteScratch("map.yaml", {reinterpret_cast<const char*>(data), size});
  try {
    (void)fcmi::io::LoadMapYaml(path);
  } catch (const fcmi::io::MapError&) {
  }
  return 0;
}
