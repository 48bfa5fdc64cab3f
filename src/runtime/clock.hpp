#pragma once
// The runtime's monotonic clock in nanoseconds, and the timespec of a time or a span, shared by the loop, the UDP
// backend and the simulated I/O box (internal to the library).
#include <time.h>

#include <cstddef>
#include <cstdint>

namespace softankle::runtime::detail {

inline constexpr std::int64_t kNsPerS = 1'000'000'000;

/// CLOCK_MONOTONIC in nanoseconds (the protocol's timestamps are this clock).
inline std::int64_t monotonic_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerS + ts.tv_nsec;
}

/// A non-negative time or span in nanoseconds as a timespec.
inline timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / kNsPerS);
  ts.tv_nsec = static_cast<long>(ns % kNsPerS);
  return ts;
}

// The UDP ends' reads: at most this many datagrams per drain, so that a read stays bounded in time when the other
// end floods the socket; a receive buffer larger than any frame, so that a longer datagram is seen as too long
// (MSG_TRUNC gives its size).
inline constexpr int kUdpMaxDrain = 256;
inline constexpr std::size_t kUdpRxBuffer = 512;

}  // namespace softankle::runtime::detail
