#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "fcmi/io/error.hpp"

namespace fcmi::io {

// Where an output goes, found and checked before anything is computed.
struct OutputTarget {
  enum class Kind {
    kFile,        // a regular file, created or replaced whole
    kDescriptor,  // a descriptor this process has open: "-", /dev/stdout, /dev/fd/N, ...
    kDevice,      // a device, FIFO or socket named by path, written in place
  };
  std::filesystem::path requested;  // as given, for messages
  std::filesystem::path path;       // links followed, a dangling link's target included
  Kind kind = Kind::kFile;
  int descriptor = -1;  // kDescriptor only
  // What the output writes: the existing file's (or descriptor's) inode, or for a file still
  // to be created its absolute path with the directories' links resolved.
  bool has_inode = false;
  std::uint64_t device_id = 0;
  std::uint64_t inode = 0;
  std::filesystem::path absolute;
};

// Resolves `requested` and checks that it can be written: "-", /dev/stdout, /dev/stderr, /dev/fd/N
// and /proc/self/fd/N name this process's open descriptors, standard input refused; a link is
// followed to its target, relative to the link's directory, also when the target does not exist
// yet, but not when it sits in a sticky, world-writable directory and belongs to neither the
// caller nor that directory's owner (the kernel's fs.protected_symlinks rule); a device, FIFO or
// socket must be writable; otherwise the target's directory must exist and be writable, and an
// existing file must not be a directory, and must be writable and not write-protected (no write
// permission bit at all, which even the superuser is not allowed to replace). Throws IoError.
[[nodiscard]] OutputTarget ResolveOutput(const std::filesystem::path& requested);

// Checks that files can be written in directory `requested` once it is made: it, or the nearest of
// its parents that exists, is a directory the caller may write in. Throws IoError.
void CheckOutputDirectory(const std::filesystem::path& requested);

// Whether the two outputs would write the same file (devices named by path never clash).
[[nodiscard]] bool SameFile(const OutputTarget& a, const OutputTarget& b);

// Whether writing `output` would overwrite the existing file `input`.
[[nodiscard]] bool WritesTo(const OutputTarget& output, const std::filesystem::path& input);

// Files written all or none: each file is written to a temporary created exclusively under a
// fresh short name (".fcmi-XXXXXX") in its target's directory and synced to disk, and Commit
// renames them into place once every one, and every descriptor and device, is written.
// Temporaries not committed are removed on destruction.
class OutputSet {
 public:
  OutputSet() = default;
  OutputSet(const OutputSet&) = delete;
  OutputSet& operator=(const OutputSet&) = delete;
  OutputSet(OutputSet&&) = delete;
  OutputSet& operator=(OutputSet&&) = delete;
  ~OutputSet();

  // A file's bytes go to its temporary now; a descriptor's or a device's wait for Commit.
  // Throws IoError.
  void Stage(const OutputTarget& target, std::string bytes);
  // Writes descriptors and devices (in place, at their current offset or append mode), then
  // renames the temporaries over their targets: a failing write replaces no file, though a
  // descriptor or device written before it stays written. Throws IoError.
  void Commit();

 private:
  struct Staged {
    OutputTarget target;
    std::filesystem::path temporary;  // kFile: empty once renamed into place
    // kFile: where the temporary is, synced after the rename. Kept, not derived there, as
    // nothing may allocate (and so throw) once a file is renamed.
    std::filesystem::path directory;
    std::string bytes;  // other kinds: written by Commit
  };
  std::vector<Staged> staged_;
};

}  // namespace fcmi::io
