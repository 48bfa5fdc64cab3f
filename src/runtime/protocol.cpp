#include "softankle/runtime/protocol.hpp"

#include <bit>
#include <cmath>
#include <cstring>

#include "clock.hpp"

namespace softankle::runtime {

namespace {

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) != 0 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

// Little-endian writers / readers, independent of the host's byte order.
void put_u16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void put_u32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put_u64(std::uint8_t* p, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put_f64(std::uint8_t* p, double v) noexcept { put_u64(p, std::bit_cast<std::uint64_t>(v)); }

std::uint16_t get_u16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t get_u32(const std::uint8_t* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t get_u64(const std::uint8_t* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}
double get_f64(const std::uint8_t* p) noexcept { return std::bit_cast<double>(get_u64(p)); }

bool known_type(std::uint8_t t) noexcept {
  return t >= static_cast<std::uint8_t>(FrameType::kHello) && t <= static_cast<std::uint8_t>(FrameType::kMeasurement);
}

// Measurement payload offsets [bytes from the payload start].
constexpr std::size_t kMeasT = 0, kMeasAngles = 8, kMeasActuator = 24, kMeasPressure = 48, kMeasForce = 72,
                      kMeasTorque = 96, kMeasSupply = 120, kMeasEcho = 128, kMeasFlags = 136, kMeasReserved = 140;
// Command payload offsets.
constexpr std::size_t kCmdVoltage = 0, kCmdFlags = 24, kCmdReserved = 25;
constexpr std::uint8_t kCmdVent = 1u;

template <int N, typename V>
void put_vec(std::uint8_t* p, const V& v) noexcept {
  for (int i = 0; i < N; ++i) put_f64(p + 8 * i, v[i]);
}
template <int N, typename V>
void get_vec(const std::uint8_t* p, V* v) noexcept {
  for (int i = 0; i < N; ++i) (*v)[i] = get_f64(p + 8 * i);
}

// Header and payload checks shared by the encoder (what may be sent) and the decoder (what may be accepted).
FrameStatus check_payload(const Frame& f) noexcept {
  if (f.sequence == 0) return FrameStatus::kBadField;
  // A hello opens a session, so it has no id yet; every other frame belongs to one.
  if ((f.type == FrameType::kHello) != (f.session == 0)) return FrameStatus::kBadField;
  switch (f.type) {
    case FrameType::kHello: return FrameStatus::kOk;
    case FrameType::kAck:
      return f.ack.period_ns > 0 && f.ack.next_sequence > 0 ? FrameStatus::kOk : FrameStatus::kBadField;
    case FrameType::kCommand:
      return f.command.voltage_v.allFinite() ? FrameStatus::kOk : FrameStatus::kNonFinite;
    case FrameType::kMeasurement:
      if ((f.measurement.box_flags & ~kMeasurementFlagsMask) != 0) return FrameStatus::kBadField;
      return std::isfinite(f.measurement.sample.t_s) ? FrameStatus::kOk : FrameStatus::kNonFinite;
  }
  return FrameStatus::kBadType;
}

}  // namespace

const char* to_string(FrameType t) noexcept {
  switch (t) {
    case FrameType::kHello: return "hello";
    case FrameType::kAck: return "ack";
    case FrameType::kCommand: return "command";
    case FrameType::kMeasurement: return "measurement";
  }
  return "unknown";
}

const char* to_string(FrameStatus s) noexcept {
  switch (s) {
    case FrameStatus::kOk: return "ok";
    case FrameStatus::kTooShort: return "too-short";
    case FrameStatus::kTooLong: return "too-long";
    case FrameStatus::kBadMagic: return "bad-magic";
    case FrameStatus::kBadVersion: return "bad-version";
    case FrameStatus::kBadType: return "bad-type";
    case FrameStatus::kBadLength: return "bad-length";
    case FrameStatus::kBadCrc: return "bad-crc";
    case FrameStatus::kNonFinite: return "non-finite";
    case FrameStatus::kBadField: return "bad-field";
    case FrameStatus::kBufferTooSmall: return "buffer-too-small";
    case FrameStatus::kBadMac: return "bad-mac";
    case FrameStatus::kNoMac: return "no-mac";
    case FrameStatus::kUnexpectedMac: return "unexpected-mac";
    case FrameStatus::kCount: break;
  }
  return "unknown";
}

std::size_t payload_size(FrameType t) noexcept {
  switch (t) {
    case FrameType::kHello: return kHelloPayloadSize;
    case FrameType::kAck: return kAckPayloadSize;
    case FrameType::kCommand: return kCommandPayloadSize;
    case FrameType::kMeasurement: return kMeasurementPayloadSize;
  }
  return 0;
}

std::size_t frame_size(FrameType t) noexcept {
  const std::size_t n = payload_size(t);
  return n == 0 ? 0 : kFrameOverhead + n;
}

std::uint32_t crc32(std::span<const std::uint8_t> data, std::uint32_t crc) noexcept {
  std::uint32_t c = ~crc;
  for (const std::uint8_t b : data) c = kCrcTable[(c ^ b) & 0xFFu] ^ (c >> 8);
  return ~c;
}

FrameStatus encode_frame(const Frame& f, std::span<std::uint8_t> out, std::size_t* size, const LinkKey* key) noexcept {
  *size = 0;
  const std::size_t n = payload_size(f.type);
  if (n == 0) return FrameStatus::kBadType;
  const FrameStatus check = check_payload(f);
  if (check != FrameStatus::kOk) return check;
  const std::size_t total = kFrameOverhead + n;
  if (out.size() < total) return FrameStatus::kBufferTooSmall;

  std::uint8_t* p = out.data();
  std::memcpy(p, kFrameMagic.data(), kFrameMagic.size());
  p[4] = kProtocolVersion;
  p[5] = static_cast<std::uint8_t>(f.type);
  put_u16(p + 6, static_cast<std::uint16_t>(n));
  put_u64(p + 8, f.sequence);
  put_u64(p + 16, f.timestamp_ns);
  put_u64(p + 24, f.session);
  std::uint8_t* q = p + kFrameHeaderSize;
  std::memset(q, 0, n);
  switch (f.type) {
    case FrameType::kHello:
      put_u32(q, f.hello.period_ns);
      put_u64(q + 8, f.hello.nonce);
      break;
    case FrameType::kAck:
      put_u32(q, f.ack.period_ns);
      put_u32(q + 4, f.ack.hold_ticks);
      put_u64(q + 8, f.ack.next_sequence);
      put_u64(q + 16, f.ack.nonce);
      break;
    case FrameType::kCommand:
      put_vec<3>(q + kCmdVoltage, f.command.voltage_v);
      q[kCmdFlags] = f.command.vent ? kCmdVent : 0;
      break;
    case FrameType::kMeasurement: {
      const Measurements& m = f.measurement.sample;
      put_f64(q + kMeasT, m.t_s);
      put_vec<2>(q + kMeasAngles, m.angles_rad);
      put_vec<3>(q + kMeasActuator, m.actuator_m);
      put_vec<3>(q + kMeasPressure, m.pressure_pa);
      put_vec<3>(q + kMeasForce, m.force_n);
      put_vec<3>(q + kMeasTorque, m.torque_nm);
      put_f64(q + kMeasSupply, m.supply_pa);
      put_u64(q + kMeasEcho, f.measurement.command_echo);
      put_u32(q + kMeasFlags, f.measurement.box_flags);
      break;
    }
  }
  std::uint8_t* tag = p + kFrameHeaderSize + n;
  if (key != nullptr) {
    LinkKey::Tag t;
    key->tag(std::span<const std::uint8_t>(p, kFrameHeaderSize + n), &t);
    std::memcpy(tag, t.data(), t.size());
  } else {
    std::memset(tag, 0, kFrameTagSize);
  }
  put_u32(tag + kFrameTagSize, crc32(std::span<const std::uint8_t>(p, kFrameHeaderSize + n + kFrameTagSize)));
  *size = total;
  return FrameStatus::kOk;
}

FrameStatus decode_frame(std::span<const std::uint8_t> data, Frame* out, const LinkKey* key) noexcept {
  const std::uint8_t* p = data.data();
  const std::size_t size = data.size();
  if (size < kFrameOverhead) return FrameStatus::kTooShort;
  if (std::memcmp(p, kFrameMagic.data(), kFrameMagic.size()) != 0) return FrameStatus::kBadMagic;
  if (p[4] != kProtocolVersion) return FrameStatus::kBadVersion;
  if (!known_type(p[5])) return FrameStatus::kBadType;
  const auto type = static_cast<FrameType>(p[5]);
  const std::size_t n = payload_size(type);
  if (get_u16(p + 6) != n) return FrameStatus::kBadLength;
  const std::size_t total = kFrameOverhead + n;
  if (size < total) return FrameStatus::kTooShort;
  if (size > total) return FrameStatus::kTooLong;
  const std::uint8_t* tag = p + kFrameHeaderSize + n;
  if (crc32(std::span<const std::uint8_t>(p, kFrameHeaderSize + n + kFrameTagSize)) !=
      get_u32(tag + kFrameTagSize)) {
    return FrameStatus::kBadCrc;
  }
  // The tag before any field is read: nothing of a frame that is not authentic is looked at.
  std::uint8_t any = 0;
  for (std::size_t i = 0; i < kFrameTagSize; ++i) any |= tag[i];
  if (key != nullptr) {
    if (any == 0) return FrameStatus::kNoMac;
    if (!key->verify(std::span<const std::uint8_t>(p, kFrameHeaderSize + n),
                     std::span<const std::uint8_t, kFrameTagSize>(tag, kFrameTagSize))) {
      return FrameStatus::kBadMac;
    }
  } else if (any != 0) {
    return FrameStatus::kUnexpectedMac;
  }

  Frame f;
  f.type = type;
  f.sequence = get_u64(p + 8);
  f.timestamp_ns = get_u64(p + 16);
  f.session = get_u64(p + 24);
  const std::uint8_t* q = p + kFrameHeaderSize;
  switch (type) {
    case FrameType::kHello:
      f.hello.period_ns = get_u32(q);
      if (get_u32(q + 4) != 0) return FrameStatus::kBadField;
      f.hello.nonce = get_u64(q + 8);
      break;
    case FrameType::kAck:
      f.ack.period_ns = get_u32(q);
      f.ack.hold_ticks = get_u32(q + 4);
      f.ack.next_sequence = get_u64(q + 8);
      f.ack.nonce = get_u64(q + 16);
      break;
    case FrameType::kCommand:
      get_vec<3>(q + kCmdVoltage, &f.command.voltage_v);
      if ((q[kCmdFlags] & ~kCmdVent) != 0) return FrameStatus::kBadField;
      for (std::size_t i = kCmdReserved; i < kCommandPayloadSize; ++i) {
        if (q[i] != 0) return FrameStatus::kBadField;
      }
      f.command.vent = (q[kCmdFlags] & kCmdVent) != 0;
      break;
    case FrameType::kMeasurement: {
      Measurements& m = f.measurement.sample;
      m.t_s = get_f64(q + kMeasT);
      m.sequence = f.sequence;
      get_vec<2>(q + kMeasAngles, &m.angles_rad);
      get_vec<3>(q + kMeasActuator, &m.actuator_m);
      get_vec<3>(q + kMeasPressure, &m.pressure_pa);
      get_vec<3>(q + kMeasForce, &m.force_n);
      get_vec<3>(q + kMeasTorque, &m.torque_nm);
      m.supply_pa = get_f64(q + kMeasSupply);
      f.measurement.command_echo = get_u64(q + kMeasEcho);
      f.measurement.box_flags = get_u32(q + kMeasFlags);
      if (get_u32(q + kMeasReserved) != 0) return FrameStatus::kBadField;
      break;
    }
  }
  const FrameStatus check = check_payload(f);
  if (check != FrameStatus::kOk) return check;
  *out = f;
  return FrameStatus::kOk;
}

std::uint64_t protocol_clock_ns() noexcept { return static_cast<std::uint64_t>(detail::monotonic_ns()); }

// ---- sequence accounting ----------------------------------------------------------------------------------------

void SequenceTracker::reset(std::uint64_t last_seen) noexcept {
  start_ = last_seen;
  newest_ = last_seen;
  seen_ = ~0ull;
  received_ = lost_ = reordered_ = duplicates_ = too_old_ = 0;
}

SequenceTracker::Arrival SequenceTracker::accept(std::uint64_t seq) noexcept {
  if (seq <= start_) {
    ++too_old_;
    return Arrival::kTooOld;
  }
  if (seq > newest_) {
    const std::uint64_t d = seq - newest_;
    lost_ += d - 1;
    seen_ = d >= kWindow ? 0 : seen_ << d;
    seen_ |= 1u;
    newest_ = seq;
    ++received_;
    return Arrival::kNewest;
  }
  const std::uint64_t back = newest_ - seq;
  if (back >= kWindow) {
    ++too_old_;
    return Arrival::kTooOld;
  }
  const std::uint64_t bit = 1ull << back;
  if ((seen_ & bit) != 0) {
    ++duplicates_;
    return Arrival::kDuplicate;
  }
  seen_ |= bit;
  ++reordered_;
  ++received_;
  if (lost_ > 0) --lost_;
  return Arrival::kReordered;
}

}  // namespace softankle::runtime
