// SQLite write-ahead logs: any bytes are read without failing, and damage found is consistent.
#include "fuzz_file.hpp"
#include "write_ahead_log.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = fcmi::fuzz::WriteScratch("log", {reinterpret_cast<const char*>(data), size});
  const auto damage = fcmi::server::FindLogDamage(path.string());
  if (damage && (damage->frame < 1 || damage->frame > damage->frames || damage->later_commits < 2 ||
                 damage->later_commits >= damage->frames)) {
    __builtin_trap();
  }
  return 0;
}
