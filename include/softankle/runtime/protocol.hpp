#pragma once
// The binary protocol between the runtime and an I/O box over UDP (docs/protocol.md gives the layout byte by byte).
//
//   offset  size  field
//        0     4  magic "SANK" (0x53 0x41 0x4E 0x4B)
//        4     1  version (kProtocolVersion, 2)
//        5     1  type: 1 hello, 2 ack, 3 command, 4 measurement
//        6     2  payload length [bytes], little-endian; fixed per type
//        8     8  sequence number, little-endian; per sender and type, from 1 (0 is never sent)
//       16     8  timestamp: the sender's CLOCK_MONOTONIC when it made the frame [ns], little-endian
//       24     8  session: the id the box gave the session in its ack (a hello: 0), little-endian
//       32     N  payload (little-endian IEEE-754 doubles and unsigned integers, see below)
//     32+N    32  tag: HMAC-SHA256 of bytes 0 .. 32+N-1 with the link's key (link_key.hpp); 32 zero bytes on a
//                 link without a key
//     64+N     4  CRC-32 (IEEE 802.3 / zlib) of bytes 0 .. 64+N-1, little-endian
//
// Every frame has one fixed size per type; a datagram is exactly one frame. encode_frame() and decode_frame() are
// noexcept and allocate nothing; decode_frame() checks everything (size, magic, version, type, length, CRC, the tag,
// then the payload's reserved bits and finite values) and says what was wrong. Nothing in a frame that failed a
// check is to be used. The session id and the sequence numbers are the receiver's to check (sim_server.hpp,
// udp_backend.hpp).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "softankle/core/measurements.hpp"
#include "softankle/runtime/link_key.hpp"

namespace softankle::runtime {

inline constexpr std::array<std::uint8_t, 4> kFrameMagic{0x53, 0x41, 0x4E, 0x4B};  ///< "SANK"
/// 2: the session id in the header, the hello's nonce (echoed by the ack), the tag; 1 had none of them.
inline constexpr std::uint8_t kProtocolVersion = 2;
inline constexpr std::size_t kFrameHeaderSize = 32;
inline constexpr std::size_t kFrameTagSize = LinkKey::kTagSize;
inline constexpr std::size_t kFrameCrcSize = 4;
/// Header, tag and CRC: what every frame has besides its payload [bytes].
inline constexpr std::size_t kFrameOverhead = kFrameHeaderSize + kFrameTagSize + kFrameCrcSize;
inline constexpr std::size_t kHelloPayloadSize = 16;
inline constexpr std::size_t kAckPayloadSize = 24;
inline constexpr std::size_t kCommandPayloadSize = 32;
inline constexpr std::size_t kMeasurementPayloadSize = 144;
/// The largest frame (a measurement) [bytes].
inline constexpr std::size_t kMaxFrameSize = kFrameOverhead + kMeasurementPayloadSize;

enum class FrameType : std::uint8_t {
  kHello = 1,        ///< client -> box: open a session
  kAck = 2,          ///< box -> client: the session is open (answers a hello)
  kCommand = 3,      ///< client -> box: valve command, every control period
  kMeasurement = 4,  ///< box -> client: sensor sample, every control period
};
/// "hello", "ack", "command", "measurement"; "unknown" otherwise.
const char* to_string(FrameType t) noexcept;
/// Payload size of a type; 0 for a value that is not a type.
std::size_t payload_size(FrameType t) noexcept;
/// Whole frame size of a type (header + payload + tag + CRC); 0 for a value that is not a type.
std::size_t frame_size(FrameType t) noexcept;

/// What encode_frame() / decode_frame() found. The numbering is stable (it is counted and logged).
enum class FrameStatus : std::uint8_t {
  kOk = 0,
  kTooShort,        ///< fewer bytes than the header + tag + CRC, or than the type's frame size
  kTooLong,         ///< more bytes than the type's frame size
  kBadMagic,        ///< not "SANK"
  kBadVersion,      ///< a version other than kProtocolVersion
  kBadType,         ///< a type byte that is not one of FrameType
  kBadLength,       ///< the length field is not the type's payload size
  kBadCrc,          ///< the CRC-32 does not match
  kNonFinite,       ///< a NaN/Inf where none is allowed (a command's voltages, a sample's time)
  kBadField,        ///< sequence 0, a session id where none may be (hello) or none where one must be, reserved
                    ///< bits set, or a value out of its range (e.g. an ack's period 0)
  kBufferTooSmall,  ///< encode: the output buffer cannot hold the frame
  kBadMac,          ///< the receiver has a key and the tag is not the frame's HMAC with it (forged, or another key)
  kNoMac,           ///< the receiver has a key and the tag is all zero: the sender has none
  kUnexpectedMac,   ///< the receiver has no key and the tag is not all zero: the sender has one
  kCount
};
inline constexpr int kFrameStatusCount = static_cast<int>(FrameStatus::kCount);
/// "ok", "too-short", "too-long", "bad-magic", "bad-version", "bad-type", "bad-length", "bad-crc", "non-finite",
/// "bad-field", "buffer-too-small", "bad-mac", "no-mac", "unexpected-mac"; "unknown" otherwise.
const char* to_string(FrameStatus s) noexcept;

/// hello: the client's control period, for the box to check against its own (0: any), and the client's nonce.
struct HelloPayload {
  std::uint32_t period_ns = 0;  ///< [ns]
  std::uint64_t nonce = 0;      ///< random, new for every configure(); the ack echoes it (the box does not check it)
};

/// ack: the box's rate and what it does without commands, and where its measurement stream stands.
struct AckPayload {
  std::uint32_t period_ns = 0;      ///< the box's control period, > 0 [ns]
  std::uint32_t hold_ticks = 0;     ///< periods the box holds the last command without a new one, then vents
  std::uint64_t next_sequence = 1;  ///< sequence number of the next measurement frame the box will send
  std::uint64_t nonce = 0;          ///< the nonce of the hello this ack answers
};

/// Bits of MeasurementPayload::box_flags (the others are reserved, 0).
enum MeasurementFlags : std::uint32_t {
  kBoxHolding = 1u << 0,  ///< no new command came this period: the box held the last one
  kBoxVented = 1u << 1,   ///< the valves vent: no command yet, none for hold_ticks, or the command said so
  kBoxSessionEnded = 1u << 2,  ///< the session timed out (no command for hold_ticks): the box vents and takes no
                               ///< more commands in it; only a new hello opens a session
};
inline constexpr std::uint32_t kMeasurementFlagsMask = kBoxHolding | kBoxVented | kBoxSessionEnded;

/// measurement: one sample of every sensor plus what the box did with the commands.
struct MeasurementPayload {
  /// The sample (SI units); `sample.sequence` is set to the frame's sequence number by decode_frame(). Only t_s must
  /// be finite: a sensor channel may carry a NaN/Inf as the box read it (the supervisor's to catch).
  Measurements sample;
  std::uint64_t command_echo = 0;  ///< sequence number of the command applied for this sample (0: none yet)
  std::uint32_t box_flags = 0;     ///< MeasurementFlags
};

/// One frame, decoded or to encode: the header fields and the payload of `type` (the other payloads are unused).
struct Frame {
  FrameType type = FrameType::kMeasurement;
  std::uint64_t sequence = 1;      ///< >= 1
  std::uint64_t timestamp_ns = 0;  ///< the sender's CLOCK_MONOTONIC when it made the frame [ns]
  std::uint64_t session = 0;       ///< the box's id of the session; 0 in a hello and only there
  HelloPayload hello;
  AckPayload ack;
  ValveCommand command;            ///< voltages must be finite; vent is one flag bit
  MeasurementPayload measurement;
};

/// CRC-32 as zlib's crc32() (reflected polynomial 0xEDB88320, initial and final XOR 0xFFFFFFFF); `crc` continues a
/// previous result. crc32("123456789") = 0xCBF43926.
std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc = 0) noexcept;

/// Writes `frame` into `out`, tagged with `key` (none: a zero tag); *size = bytes written (0 on failure).
/// kBufferTooSmall, kBadType, kBadField (sequence 0, a session where none may be or none where one must be,
/// reserved bits, ack period 0) and kNonFinite (a command voltage, a sample time) refuse to encode.
FrameStatus encode_frame(const Frame& frame, std::span<std::uint8_t> out, std::size_t* size,
                         const LinkKey* key = nullptr) noexcept;
/// Checks and decodes one datagram; with `key`, its tag must be the frame's HMAC (kBadMac, kNoMac), without, it must
/// be zero (kUnexpectedMac). On kOk *out holds the frame; on anything else *out is left as it was.
FrameStatus decode_frame(std::span<const std::uint8_t> data, Frame* out, const LinkKey* key = nullptr) noexcept;

/// The sender's clock for Frame::timestamp_ns: CLOCK_MONOTONIC [ns].
std::uint64_t protocol_clock_ns() noexcept;

/// Receive-side accounting of one stream of sequence numbers: what arrived newest, late out of order, twice, or
/// too late to tell, and what is missing. A 64-frame window behind the newest remembers what arrived, so that a
/// frame that comes after a newer one fills its gap (reordered, not lost). Allocation-free.
class SequenceTracker {
 public:
  enum class Arrival : std::uint8_t {
    kNewest,     ///< newer than anything so far: the one to use
    kReordered,  ///< older than the newest, not seen before, within the window (fills a gap)
    kDuplicate,  ///< seen before
    kTooOld,     ///< older than the window, or from before reset(): ignored, counts unchanged otherwise
  };
  static constexpr std::uint64_t kWindow = 64;

  /// Starts a stream whose next frame is `last_seen + 1` (frames <= last_seen are too old).
  void reset(std::uint64_t last_seen = 0) noexcept;
  Arrival accept(std::uint64_t sequence) noexcept;

  std::uint64_t newest() const noexcept { return newest_; }
  std::uint64_t received() const noexcept { return received_; }      ///< kNewest + kReordered
  std::uint64_t lost() const noexcept { return lost_; }              ///< numbers <= newest never received
  std::uint64_t reordered() const noexcept { return reordered_; }
  std::uint64_t duplicates() const noexcept { return duplicates_; }
  std::uint64_t too_old() const noexcept { return too_old_; }

 private:
  std::uint64_t start_ = 0;
  std::uint64_t newest_ = 0;
  std::uint64_t seen_ = ~0ull;  // bit i: newest_ - i arrived (or is before the start)
  std::uint64_t received_ = 0, lost_ = 0, reordered_ = 0, duplicates_ = 0, too_old_ = 0;
};

}  // namespace softankle::runtime
