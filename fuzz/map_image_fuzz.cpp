// map_server images (PGM, PNG 8/16-bit, alpha) in every mode.
#include "fcmi/io/map_io.hpp"
#include "fuzz_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  // The first byte picks the mode and negation; the rest is the image.
  const auto path = fcmi::fuzz::WriteScratch((data[0] & 4) != 0 ? "in.png" : "in.pgm",
                                             {reinterpret_cast<const char*>(data + 1), size - 1});
  fcmi::io::MapYaml meta;
  meta.image = path;
  meta.resolution = 0.05;
  meta.mode = static_cast<fcmi::io::MapMode>(data[0] % 3);
  meta.negate = (data[0] & 8) != 0;
  try {
    (void)fcmi::io::LoadMapImage(meta);
  } catch (const fcmi::io::MapError&) {
  }
  return 0;
}
