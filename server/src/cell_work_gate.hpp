#pragma once

#include <chrono>
#include <functional>
#include <semaphore>
#include <utility>

namespace fcmi::server {

// Bounds the calls served on handler threads whose memory grows with the map (a plain
// viewpoint pick scans a mask and a list of candidates over the whole map): many such calls
// at once on a large map wait their turn instead of taking the server's memory between them.
class CellWorkGate {
 public:
  explicit CellWorkGate(int slots) : slots_(slots) {}
  CellWorkGate(const CellWorkGate&) = delete;
  CellWorkGate& operator=(const CellWorkGate&) = delete;

  // A slot, given back when destroyed.
  class Pass {
   public:
    explicit Pass(CellWorkGate& gate) : gate_(&gate) {}
    ~Pass() {
      if (gate_ != nullptr) gate_->slots_.release();
    }
    Pass(Pass&& other) noexcept : gate_(std::exchange(other.gate_, nullptr)) {}
    Pass(const Pass&) = delete;
    Pass& operator=(const Pass&) = delete;
    Pass& operator=(Pass&&) = delete;

   private:
    CellWorkGate* gate_;
  };

  // Waits for a slot, calling `check` every `poll` while it waits: what `check` throws (the
  // call cancelled, the server stopping) ends the wait.
  [[nodiscard]] Pass Enter(const std::function<void()>& check, std::chrono::milliseconds poll) {
    while (!slots_.try_acquire_for(poll)) check();
    return Pass(*this);
  }

 private:
  std::counting_semaphore<> slots_;
};

}  // namespace fcmi::server
