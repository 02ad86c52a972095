#pragma once

#include <stdexcept>

namespace fcmi::io {

// Any failure to read or write a file. The message is one line that names the file and the
// problem, ready to show to a user.
class IoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A map that cannot be loaded: missing or unreadable file, bad metadata or bad cell values.
class MapError : public IoError {
 public:
  using IoError::IoError;
};

}  // namespace fcmi::io
