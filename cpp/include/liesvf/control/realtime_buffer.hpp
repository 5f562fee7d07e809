#pragma once
// A lock-free hand-over of a value from non-real-time writers to ONE real-time reader: a triple buffer.
//
// The writer fills the back slot, then atomically swaps it with the middle slot (flagging it new); the reader, if
// the middle slot is new, swaps it with its front slot. Each slot is owned by exactly one side at any time, so the
// reader never sees a half-written value (no torn pose) and never waits: read() is wait-free and allocation-free
// (T's copy must not allocate). Writers are serialised among themselves by a mutex, which the reader never
// touches. The acquire/release pairs on the index are all the synchronisation (ThreadSanitizer-clean).
#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>

namespace liesvf {

template <class T>
class RealtimeBuffer {
 public:
  explicit RealtimeBuffer(const T& initial = T{}) { reset(initial); }
  RealtimeBuffer(const RealtimeBuffer&) = delete;
  RealtimeBuffer& operator=(const RealtimeBuffer&) = delete;

  /// Not concurrent with anything: sets all slots (e.g. while configuring).
  void reset(const T& value) {
    std::lock_guard<std::mutex> lock(write_mutex_);
    for (auto& s : slots_) s = value;
    back_ = 0;
    middle_.store(1, std::memory_order_release);
    front_ = 2;
  }

  /// Any non-real-time thread. Publishes a copy of value; the reader sees it at its next read().
  void write(const T& value) {
    std::lock_guard<std::mutex> lock(write_mutex_);
    slots_[back_] = value;
    const std::uint8_t previous = middle_.exchange(static_cast<std::uint8_t>(back_ | kNew), std::memory_order_acq_rel);
    back_ = previous & kIndex;
  }

  /// The single real-time reader: the newest published value. The reference stays valid until the next read().
  const T& read() noexcept {
    if (middle_.load(std::memory_order_relaxed) & kNew) {
      const std::uint8_t previous = middle_.exchange(front_, std::memory_order_acq_rel);
      front_ = previous & kIndex;
    }
    return slots_[front_];
  }

 private:
  static constexpr std::uint8_t kIndex = 0x3, kNew = 0x4;
  std::array<T, 3> slots_{};
  std::atomic<std::uint8_t> middle_{1};
  std::uint8_t back_ = 0;   // writer-owned (under write_mutex_)
  std::uint8_t front_ = 2;  // reader-owned
  std::mutex write_mutex_;
};

}  // namespace liesvf
