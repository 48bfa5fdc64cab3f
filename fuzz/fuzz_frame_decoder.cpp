// libFuzzer harness: one datagram into the public frame decoder, as it came and again with its last four bytes set
// to the CRC-32 of the rest (little-endian, where the frame carries it), so that the checks past the CRC are
// reached too. A frame the decoder accepts must encode again to the same size.
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <span>
#include <vector>

#include "softankle/runtime/protocol.hpp"

namespace {
void check(std::span<const std::uint8_t> data) {
  using namespace softankle::runtime;
  Frame frame{};
  if (decode_frame(data, &frame) != FrameStatus::kOk) return;
  std::array<std::uint8_t, kMaxFrameSize> out{};
  std::size_t n = 0;
  if (encode_frame(frame, out, &n) != FrameStatus::kOk || n != data.size()) std::abort();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  check(std::span<const std::uint8_t>(data, size));
  if (size >= 4) {
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::uint32_t crc = softankle::runtime::crc32(std::span<const std::uint8_t>(fixed.data(), size - 4));
    for (int i = 0; i < 4; ++i) fixed[size - 4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(crc >> (8 * i));
    check(fixed);
  }
  return 0;
}
