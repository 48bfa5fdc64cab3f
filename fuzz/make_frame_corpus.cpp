// Writes the frame decoder's seed corpus: one valid frame of each type, encoded by the public encode_frame() (so
// the corpus follows the frame layout). Run again after a change of layout:
//   build/fuzz/fuzz/make_frame_corpus fuzz/corpus/frame_decoder
#include <array>
#include <cstdint>
#include <cstdio>
#include <string>

#include "softankle/runtime/protocol.hpp"

int main(int argc, char** argv) {
  using namespace softankle::runtime;
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_frame_corpus DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  for (FrameType type : {FrameType::kHello, FrameType::kAck, FrameType::kCommand, FrameType::kMeasurement}) {
    Frame f;
    f.type = type;
    f.sequence = 7;
    f.timestamp_ns = 123456789;
    f.hello.period_ns = 1000000;
    f.ack.period_ns = 1000000;
    f.ack.hold_ticks = 50;
    f.ack.next_sequence = 1;
    f.measurement.sample.t_s = 1.5;
    std::array<std::uint8_t, kMaxFrameSize> buf{};
    std::size_t n = 0;
    if (encode_frame(f, buf, &n) != FrameStatus::kOk) {
      std::fprintf(stderr, "cannot encode a %s frame\n", to_string(type));
      return 1;
    }
    const std::string path = dir + "/" + to_string(type) + ".bin";
    std::FILE* out = std::fopen(path.c_str(), "wb");
    if (out == nullptr || std::fwrite(buf.data(), 1, n, out) != n || std::fclose(out) != 0) {
      std::fprintf(stderr, "cannot write %s\n", path.c_str());
      return 1;
    }
  }
  return 0;
}
