#pragma once

// Files and directories for the server tests.

#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>

namespace fcmi::server::testing {

// A fresh directory under the system temp directory, removed with everything in it.
struct TempDir {
  std::filesystem::path path = std::filesystem::temp_directory_path() /
                               ("fcmi-test-" + std::to_string(std::random_device{}()));
  TempDir() { std::filesystem::create_directories(path); }
  ~TempDir() { std::filesystem::remove_all(path); }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

inline std::string ReadBytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline void WriteBytes(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

}  // namespace fcmi::server::testing
