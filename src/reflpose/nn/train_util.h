// Internal helpers of the nn training loops: seeded mixing and a SIGINT/SIGTERM stop flag
// (a long training run stops at the next step boundary and writes its checkpoint).
#pragma once

#include <atomic>
#include <csignal>
#include <cstdint>

namespace reflpose::train_util {

// SplitMix64 of (a, b): the per-step / per-sample seed of every random choice.
inline uint64_t Mix(uint64_t a, uint64_t b) {
  uint64_t z = a * 0x9E3779B97F4A7C15ull + b + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

inline std::atomic<bool>& StopFlag() {
  static std::atomic<bool> flag{false};
  return flag;
}

// Installs the stop handler for its lifetime (restores the previous handlers after).
class StopOnSignal {
 public:
  StopOnSignal() {
    StopFlag() = false;
    old_int_ = std::signal(SIGINT, OnSignal);
    old_term_ = std::signal(SIGTERM, OnSignal);
  }
  ~StopOnSignal() {
    std::signal(SIGINT, old_int_);
    std::signal(SIGTERM, old_term_);
  }
  bool stopped() const { return StopFlag(); }

 private:
  static void OnSignal(int) { StopFlag() = true; }
  void (*old_int_)(int) = nullptr;
  void (*old_term_)(int) = nullptr;
};

}  // namespace reflpose::train_util
