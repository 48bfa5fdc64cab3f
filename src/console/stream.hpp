#pragma once
// The console's live stream (docs/console.md): out of the loop through the runtime's lock-free ring, into a bounded
// broadcast buffer that every browser reads at its own pace.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

#include "softankle/runtime/log_ring.hpp"
#include "softankle/runtime/record.hpp"

namespace softankle::console::detail {

/// On the loop's thread: every `decimation`-th record into a LogRing (lossy: a full ring drops the sample and counts
/// it, the loop never waits), and the OR of every cycle's clip flags for the status. noexcept, allocation-free.
class StreamTap final : public runtime::RecordSink {
 public:
  StreamTap(runtime::LogRing& ring, std::uint64_t decimation) noexcept : ring_(ring), decimation_(decimation) {}
  void record(const runtime::LogRecord& r) noexcept override {
    clips_.fetch_or(r.clip_flags, std::memory_order_relaxed);
    if (r.cycle % decimation_ == 0) ring_.push(r);
  }
  /// A full ring is the web side's loss, never the robot's: the tap stays healthy.
  bool healthy() const noexcept override { return true; }
  /// The clip flags of every cycle since the last call.
  std::uint32_t take_clips() noexcept { return clips_.exchange(0, std::memory_order_relaxed); }

 private:
  runtime::LogRing& ring_;
  std::uint64_t decimation_;
  std::atomic<std::uint32_t> clips_{0};
};

/// Server-Sent Events for every browser: the newest `capacity` events, numbered. A reader that fell behind by more
/// than that skips ahead (its browser loses samples; nobody waits for it).
class Broadcast {
 public:
  explicit Broadcast(std::size_t capacity) : capacity_(capacity) {}
  void publish(std::string event);
  /// Waits up to `timeout_ms` for events after *cursor, appends them to out, moves the cursor; returns how many events
  /// the reader skipped because it fell behind. Returns at once when closed.
  std::uint64_t read(std::uint64_t* cursor, std::string* out, int timeout_ms);
  /// The sequence number the next event gets (a new reader starts there).
  std::uint64_t next() const;
  void close();
  bool closed() const;

 private:
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<std::string> events_;
  std::uint64_t first_ = 0;  // sequence number of events_.front()
  std::size_t capacity_;
  bool closed_ = false;
};

}  // namespace softankle::console::detail
