// The frame protocol (src/runtime/protocol.cpp, docs/protocol.md): the CRC against its check value and a bitwise
// reference, the byte layout, round trips of every type, every malformed case with its status, the tag (HMAC-SHA256
// against a value computed by another implementation, forged, missing and unexpected tags), a fuzz loop of random
// and mutated datagrams that never accepts a frame whose CRC is wrong, no allocation, and the sequence accounting.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "softankle/core/random.hpp"
#include "softankle/runtime/protocol.hpp"
#include "support/alloc_counter.hpp"

namespace softankle::runtime {
namespace {

using Bytes = std::vector<std::uint8_t>;

// Bit-at-a-time CRC-32 (reflected 0xEDB88320), written independently of the table-driven one.
std::uint32_t crc32_bitwise(const std::uint8_t* p, std::size_t n) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) {
    c ^= p[i];
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xEDB88320u & (0u - (c & 1u)));
  }
  return c ^ 0xFFFFFFFFu;
}

std::uint32_t le32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | static_cast<std::uint32_t>(p[1]) << 8 |
         static_cast<std::uint32_t>(p[2]) << 16 | static_cast<std::uint32_t>(p[3]) << 24;
}

/// True when the last four bytes are the CRC-32 of the others.
bool crc_is_right(const Bytes& b) {
  return b.size() >= 4 && crc32_bitwise(b.data(), b.size() - 4) == le32(b.data() + b.size() - 4);
}

/// Rewrites the CRC after a deliberate change (to reach the checks behind the CRC).
void fix_crc(Bytes* b) {
  const std::uint32_t c = crc32_bitwise(b->data(), b->size() - 4);
  for (int i = 0; i < 4; ++i) (*b)[b->size() - 4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(c >> (8 * i));
}

void put_f64(Bytes* b, std::size_t at, double v) {
  std::uint64_t u = 0;
  std::memcpy(&u, &v, 8);
  for (int i = 0; i < 8; ++i) (*b)[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(u >> (8 * i));
}

Frame sample_measurement(std::uint64_t seq = 42) {
  Frame f;
  f.type = FrameType::kMeasurement;
  f.sequence = seq;
  f.timestamp_ns = 123456789012345ull;
  Measurements& m = f.measurement.sample;
  m.t_s = 12.345;
  m.angles_rad = Vec2(0.1234, -0.0567);
  m.actuator_m = Vec3(0.0123, -0.0045, 0.0067);
  m.pressure_pa = Vec3(2.1e5, 1.9e5, 2.05e5);
  m.force_n = Vec3(1.5, -2.5, 30.25);
  m.torque_nm = Vec3(-0.125, 0.5, 0.0625);
  m.supply_pa = 6.0e5;
  f.session = 0x5E55'10Dull;
  f.measurement.command_echo = 41;
  f.measurement.box_flags = kBoxHolding;
  return f;
}

Frame sample_command(std::uint64_t seq = 7) {
  Frame f;
  f.type = FrameType::kCommand;
  f.sequence = seq;
  f.timestamp_ns = 99;
  f.session = 0x5E55'10Dull;
  f.command.voltage_v = Vec3(1.5, 2.25, -0.0);
  f.command.vent = false;
  return f;
}

Frame sample_hello() {
  Frame f;
  f.type = FrameType::kHello;
  f.sequence = 1;
  f.timestamp_ns = 5;
  f.hello.period_ns = 1'000'000;
  f.hello.nonce = 0xA1B2C3D4E5F60718ull;
  return f;
}

Frame sample_ack() {
  Frame f;
  f.type = FrameType::kAck;
  f.sequence = 3;
  f.timestamp_ns = 6;
  f.ack.period_ns = 1'000'000;
  f.ack.hold_ticks = 20;
  f.ack.next_sequence = 1001;
  f.ack.nonce = 0xA1B2C3D4E5F60718ull;
  f.session = 0x5E55'10Dull;
  return f;
}

/// The key 00 01 02 ... 1F.
LinkKey counting_key(std::uint8_t offset = 0) {
  std::array<std::uint8_t, LinkKey::kKeySize> k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(i + offset);
  return LinkKey(k);
}

Bytes encode(const Frame& f, const LinkKey* key = nullptr) {
  Bytes b(kMaxFrameSize + 16);
  std::size_t n = 0;
  EXPECT_EQ(encode_frame(f, b, &n, key), FrameStatus::kOk);
  b.resize(n);
  return b;
}

FrameStatus decode(const Bytes& b, Frame* out = nullptr, const LinkKey* key = nullptr) {
  Frame tmp;
  return decode_frame(b, out != nullptr ? out : &tmp, key);
}

TEST(ProtocolCrc, CheckValueAndBitwiseReference) {
  const std::string check = "123456789";
  const auto* p = reinterpret_cast<const std::uint8_t*>(check.data());
  EXPECT_EQ(crc32(std::span<const std::uint8_t>(p, check.size())), 0xCBF43926u);
  EXPECT_EQ(crc32(std::span<const std::uint8_t>()), 0u);
  Rng rng(3);
  for (int k = 0; k < 200; ++k) {
    Bytes b(static_cast<std::size_t>(rng.next_u64() % 300));
    for (auto& x : b) x = static_cast<std::uint8_t>(rng.next_u64());
    EXPECT_EQ(crc32(b), crc32_bitwise(b.data(), b.size()));
    // Continuing a CRC over two pieces gives the CRC of the whole.
    const std::size_t cut = b.size() / 3;
    const std::uint32_t first = crc32(std::span<const std::uint8_t>(b.data(), cut));
    EXPECT_EQ(crc32(std::span<const std::uint8_t>(b.data() + cut, b.size() - cut), first), crc32(b));
  }
}

TEST(ProtocolLayout, SizesAndTheBytesOfACommandFrame) {
  EXPECT_EQ(kProtocolVersion, 2u);
  EXPECT_EQ(frame_size(FrameType::kHello), 84u);
  EXPECT_EQ(frame_size(FrameType::kAck), 92u);
  EXPECT_EQ(frame_size(FrameType::kCommand), 100u);
  EXPECT_EQ(frame_size(FrameType::kMeasurement), 212u);
  EXPECT_EQ(kMaxFrameSize, 212u);
  EXPECT_EQ(frame_size(static_cast<FrameType>(0)), 0u);

  Frame f = sample_command(0x0102030405060708ull);
  f.timestamp_ns = 0x1112131415161718ull;
  f.session = 0x2122232425262728ull;
  f.command.vent = true;
  const Bytes b = encode(f);
  ASSERT_EQ(b.size(), 100u);
  const Bytes head{'S',  'A',  'N',  'K',  2,    3,    32,   0,    8,    7,    6,    5,    4,    3,    2,    1,
                   0x18, 0x17, 0x16, 0x15, 0x14, 0x13, 0x12, 0x11, 0x28, 0x27, 0x26, 0x25, 0x24, 0x23, 0x22, 0x21};
  EXPECT_EQ(Bytes(b.begin(), b.begin() + 32), head);
  // 1.5 = 0x3FF8000000000000, little-endian; 2.25 = 0x4002000000000000; -0.0 keeps its sign bit.
  EXPECT_EQ(Bytes(b.begin() + 32, b.begin() + 40), (Bytes{0, 0, 0, 0, 0, 0, 0xF8, 0x3F}));
  EXPECT_EQ(Bytes(b.begin() + 40, b.begin() + 48), (Bytes{0, 0, 0, 0, 0, 0, 0x02, 0x40}));
  EXPECT_EQ(Bytes(b.begin() + 48, b.begin() + 56), (Bytes{0, 0, 0, 0, 0, 0, 0, 0x80}));
  EXPECT_EQ(b[56], 1u) << "vent flag";
  for (std::size_t i = 57; i < 64; ++i) EXPECT_EQ(b[i], 0u) << "reserved byte " << i;
  for (std::size_t i = 64; i < 96; ++i) EXPECT_EQ(b[i], 0u) << "no key: a zero tag, byte " << i;
  EXPECT_EQ(le32(b.data() + 96), crc32_bitwise(b.data(), 96));

  // hello: period, reserved, nonce; ack: period, hold, next sequence, nonce
  const Bytes h = encode(sample_hello());
  ASSERT_EQ(h.size(), 84u);
  EXPECT_EQ(Bytes(h.begin() + 24, h.begin() + 32), Bytes(8, 0)) << "a hello has no session";
  EXPECT_EQ(Bytes(h.begin() + 40, h.begin() + 48), (Bytes{0x18, 0x07, 0xF6, 0xE5, 0xD4, 0xC3, 0xB2, 0xA1}));
  const Bytes a = encode(sample_ack());
  ASSERT_EQ(a.size(), 92u);
  EXPECT_EQ(Bytes(a.begin() + 48, a.begin() + 56), (Bytes{0x18, 0x07, 0xF6, 0xE5, 0xD4, 0xC3, 0xB2, 0xA1}));
}

TEST(ProtocolTag, IsTheHmacSha256OfHeaderAndPayload) {
  // Against Python's hmac module (an implementation independent of libsodium):
  //   hmac.new(bytes(range(32)), bytes(range(200)), hashlib.sha256).hexdigest()
  const LinkKey key = counting_key();
  Bytes msg(200);
  for (std::size_t i = 0; i < msg.size(); ++i) msg[i] = static_cast<std::uint8_t>(i);
  LinkKey::Tag t{};
  key.tag(msg, &t);
  const Bytes expected{0xc4, 0xd7, 0x83, 0x16, 0xaa, 0x3d, 0xe9, 0xce, 0x6b, 0xd0, 0xb2, 0xe6, 0x1c, 0x4f, 0x4d, 0xd6,
                       0xbd, 0xf0, 0xec, 0x95, 0xaa, 0xb8, 0x4a, 0xb8, 0x7f, 0xc2, 0xa1, 0x19, 0x03, 0x99, 0x1a, 0xd3};
  EXPECT_EQ(Bytes(t.begin(), t.end()), expected);
  key.tag(msg, &t);
  EXPECT_EQ(Bytes(t.begin(), t.end()), expected) << "the keyed state is not consumed by a tag";
  EXPECT_TRUE(key.verify(msg, std::span<const std::uint8_t, 32>(expected.data(), 32)));
  Bytes other = expected;
  other[31] ^= 1;
  EXPECT_FALSE(key.verify(msg, std::span<const std::uint8_t, 32>(other.data(), 32)));

  // In a frame: the tag is the HMAC of bytes 0 .. 32+N-1, the CRC covers the tag.
  for (const Frame& f : {sample_hello(), sample_ack(), sample_command(), sample_measurement()}) {
    const Bytes b = encode(f, &key);
    const std::size_t n = payload_size(f.type);
    key.tag(std::span<const std::uint8_t>(b.data(), 32 + n), &t);
    EXPECT_EQ(Bytes(b.begin() + static_cast<long>(32 + n), b.begin() + static_cast<long>(64 + n)),
              Bytes(t.begin(), t.end()))
        << to_string(f.type);
    EXPECT_EQ(le32(b.data() + 64 + n), crc32_bitwise(b.data(), 64 + n));
    Frame out;
    EXPECT_EQ(decode(b, &out, &key), FrameStatus::kOk) << to_string(f.type);
    EXPECT_EQ(encode(out, &key), b) << "decode then encode gives the same bytes";
  }
}

TEST(ProtocolTag, ForgedMissingAndUnexpectedTagsAreRefused) {
  const LinkKey key = counting_key();
  const LinkKey other = counting_key(1);
  for (const Frame& f : {sample_hello(), sample_ack(), sample_command(), sample_measurement()}) {
    SCOPED_TRACE(to_string(f.type));
    const Bytes signed_frame = encode(f, &key);
    const Bytes plain = encode(f);
    EXPECT_EQ(decode(plain, nullptr, &key), FrameStatus::kNoMac) << "a keyed receiver refuses an untagged frame";
    EXPECT_EQ(decode(signed_frame), FrameStatus::kUnexpectedMac) << "a keyless receiver refuses a tagged frame";
    EXPECT_EQ(decode(signed_frame, nullptr, &other), FrameStatus::kBadMac) << "another key";
    // Any bit of the header or payload changed (the CRC made right again, as a forger would): bad-mac, before any
    // field check.
    const std::size_t covered = 32 + payload_size(f.type);
    for (std::size_t i = 8; i < covered; ++i) {
      Bytes b = signed_frame;
      b[i] ^= static_cast<std::uint8_t>(1u << (i % 8));
      fix_crc(&b);
      ASSERT_EQ(decode(b, nullptr, &key), FrameStatus::kBadMac) << "byte " << i;
    }
    // Any bit of the tag changed.
    for (std::size_t i = covered; i < covered + 32; ++i) {
      Bytes b = signed_frame;
      b[i] ^= 0x80;
      fix_crc(&b);
      ASSERT_EQ(decode(b, nullptr, &key), FrameStatus::kBadMac) << "tag byte " << i;
    }
  }
  Frame out = sample_ack();
  Bytes forged = encode(sample_command(), &key);
  forged[40] ^= 1;
  fix_crc(&forged);
  ASSERT_EQ(decode(forged, &out, &key), FrameStatus::kBadMac);
  EXPECT_EQ(out.type, FrameType::kAck) << "nothing of a refused frame is used";
}

TEST(ProtocolRoundTrip, EveryTypeComesBackFieldForField) {
  Frame out;
  {
    const Frame f = sample_measurement();
    const Bytes b = encode(f);
    ASSERT_EQ(decode(b, &out), FrameStatus::kOk);
    EXPECT_EQ(out.type, FrameType::kMeasurement);
    EXPECT_EQ(out.sequence, f.sequence);
    EXPECT_EQ(out.timestamp_ns, f.timestamp_ns);
    const Measurements& a = out.measurement.sample;
    const Measurements& e = f.measurement.sample;
    EXPECT_EQ(a.t_s, e.t_s);
    EXPECT_EQ(a.sequence, f.sequence) << "the sample's counter is the frame's sequence number";
    EXPECT_EQ(a.angles_rad, e.angles_rad);
    EXPECT_EQ(a.actuator_m, e.actuator_m);
    EXPECT_EQ(a.pressure_pa, e.pressure_pa);
    EXPECT_EQ(a.force_n, e.force_n);
    EXPECT_EQ(a.torque_nm, e.torque_nm);
    EXPECT_EQ(a.supply_pa, e.supply_pa);
    EXPECT_EQ(out.measurement.command_echo, 41u);
    EXPECT_EQ(out.measurement.box_flags, kBoxHolding);
    EXPECT_EQ(encode(out), b) << "decode then encode gives the same bytes";
  }
  {
    Frame f = sample_command();
    f.command.vent = true;
    ASSERT_EQ(decode(encode(f), &out), FrameStatus::kOk);
    EXPECT_EQ(out.type, FrameType::kCommand);
    EXPECT_EQ(out.command.voltage_v, f.command.voltage_v);
    EXPECT_TRUE(std::signbit(out.command.voltage_v[2])) << "bit-exact doubles";
    EXPECT_TRUE(out.command.vent);
  }
  {
    ASSERT_EQ(decode(encode(sample_hello()), &out), FrameStatus::kOk);
    EXPECT_EQ(out.type, FrameType::kHello);
    EXPECT_EQ(out.hello.period_ns, 1'000'000u);
  }
  {
    ASSERT_EQ(decode(encode(sample_ack()), &out), FrameStatus::kOk);
    EXPECT_EQ(out.type, FrameType::kAck);
    EXPECT_EQ(out.sequence, 3u);
    EXPECT_EQ(out.ack.period_ns, 1'000'000u);
    EXPECT_EQ(out.ack.hold_ticks, 20u);
    EXPECT_EQ(out.ack.next_sequence, 1001u);
  }
}

TEST(ProtocolRoundTrip, NonFiniteSensorChannelsPassThrough) {
  // The box reports what it reads; a NaN goniometer is the supervisor's to catch, not the link's to hide.
  Frame f = sample_measurement();
  f.measurement.sample.angles_rad[1] = std::numeric_limits<double>::quiet_NaN();
  f.measurement.sample.pressure_pa[0] = std::numeric_limits<double>::infinity();
  Frame out;
  ASSERT_EQ(decode(encode(f), &out), FrameStatus::kOk);
  EXPECT_TRUE(std::isnan(out.measurement.sample.angles_rad[1]));
  EXPECT_TRUE(std::isinf(out.measurement.sample.pressure_pa[0]));
}

TEST(ProtocolDecode, EveryMalformedCaseHasItsStatus) {
  for (const Frame& f : {sample_hello(), sample_ack(), sample_command(), sample_measurement()}) {
    const Bytes good = encode(f);
    SCOPED_TRACE(to_string(f.type));
    ASSERT_EQ(decode(good), FrameStatus::kOk);
    // short: every truncation
    for (std::size_t n = 0; n < good.size(); ++n) {
      EXPECT_EQ(decode(Bytes(good.begin(), good.begin() + static_cast<long>(n))), FrameStatus::kTooShort) << n;
    }
    // long: one byte or a whole frame too many
    Bytes longer = good;
    longer.push_back(0);
    EXPECT_EQ(decode(longer), FrameStatus::kTooLong);
    longer.insert(longer.end(), good.begin(), good.end());
    EXPECT_EQ(decode(longer), FrameStatus::kTooLong);
    // magic, version, type, length
    for (std::size_t i = 0; i < 4; ++i) {
      Bytes b = good;
      b[i] ^= 0x20;
      EXPECT_EQ(decode(b), FrameStatus::kBadMagic) << i;
    }
    for (const int v : {0, 1, 3, 255}) {  // 1: the version before the session id and the tag
      Bytes b = good;
      b[4] = static_cast<std::uint8_t>(v);
      EXPECT_EQ(decode(b), FrameStatus::kBadVersion) << v;
    }
    for (const int t : {0, 5, 128, 255}) {
      Bytes b = good;
      b[5] = static_cast<std::uint8_t>(t);
      EXPECT_EQ(decode(b), FrameStatus::kBadType) << t;
    }
    for (const std::size_t len : {0u, 1u, 143u, 145u, 0xFFFFu}) {
      if (len == payload_size(f.type)) continue;
      Bytes b = good;
      b[6] = static_cast<std::uint8_t>(len & 0xFFu);
      b[7] = static_cast<std::uint8_t>(len >> 8);
      EXPECT_EQ(decode(b), FrameStatus::kBadLength) << len;
    }
    // CRC: any single bit flipped anywhere behind the type checks, the CRC itself included
    for (std::size_t i = 8; i < good.size(); ++i) {
      for (int bit = 0; bit < 8; ++bit) {
        Bytes b = good;
        b[i] ^= static_cast<std::uint8_t>(1u << bit);
        ASSERT_EQ(decode(b), FrameStatus::kBadCrc) << "byte " << i << " bit " << bit;
      }
    }
    // sequence 0 is never sent
    Bytes b = good;
    std::fill(b.begin() + 8, b.begin() + 16, 0);
    fix_crc(&b);
    EXPECT_EQ(decode(b), FrameStatus::kBadField);
    // a hello has no session id, every other frame has one
    Bytes s = good;
    if (f.type == FrameType::kHello) {
      s[24] = 1;
    } else {
      std::fill(s.begin() + 24, s.begin() + 32, 0);
    }
    fix_crc(&s);
    EXPECT_EQ(decode(s), FrameStatus::kBadField) << "session";
  }
}

TEST(ProtocolDecode, PayloadChecksBehindTheCrc) {
  const auto patched = [](const Frame& f, std::size_t at, std::uint8_t value) {
    Bytes b = encode(f);
    b[at] = value;
    fix_crc(&b);
    return b;
  };
  // command: a non-finite voltage, an unknown flag bit, a reserved byte
  for (const double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                           -std::numeric_limits<double>::infinity()}) {
    for (std::size_t i = 0; i < 3; ++i) {
      Bytes b = encode(sample_command());
      put_f64(&b, 32 + 8 * i, bad);
      fix_crc(&b);
      EXPECT_EQ(decode(b), FrameStatus::kNonFinite) << "muscle " << i;
    }
  }
  EXPECT_EQ(decode(patched(sample_command(), 56, 2)), FrameStatus::kBadField);
  for (std::size_t i = 57; i < 64; ++i) EXPECT_EQ(decode(patched(sample_command(), i, 1)), FrameStatus::kBadField);
  // measurement: the sample time must be finite; flags outside the mask and the reserved word are refused
  {
    Bytes b = encode(sample_measurement());
    put_f64(&b, 32, std::numeric_limits<double>::quiet_NaN());
    fix_crc(&b);
    EXPECT_EQ(decode(b), FrameStatus::kNonFinite);
  }
  EXPECT_EQ(decode(patched(sample_measurement(), 32 + 136, 8)), FrameStatus::kBadField);
  EXPECT_EQ(decode(patched(sample_measurement(), 32 + 139, 0x80)), FrameStatus::kBadField);
  EXPECT_EQ(decode(patched(sample_measurement(), 32 + 140, 1)), FrameStatus::kBadField);
  {
    Frame e = sample_measurement();
    e.measurement.box_flags = kBoxVented | kBoxSessionEnded;
    Frame out;
    ASSERT_EQ(decode(encode(e), &out), FrameStatus::kOk) << "bit 2: the session ended";
    EXPECT_EQ(out.measurement.box_flags, kBoxVented | kBoxSessionEnded);
  }
  // hello: reserved word; ack: period 0, next sequence 0
  EXPECT_EQ(decode(patched(sample_hello(), 32 + 4, 1)), FrameStatus::kBadField);
  {
    Frame a = sample_ack();
    a.ack.period_ns = 0x100;
    EXPECT_EQ(decode(patched(a, 32 + 1, 0)), FrameStatus::kBadField) << "period 0";
    Frame z = sample_ack();
    z.ack.next_sequence = 0x100;
    EXPECT_EQ(decode(patched(z, 32 + 9, 0)), FrameStatus::kBadField) << "next sequence 0";
  }
}

TEST(ProtocolDecode, AFailedDecodeLeavesTheOutputAlone) {
  Frame out = sample_ack();
  Bytes b = encode(sample_measurement());
  b[30] ^= 1;
  ASSERT_EQ(decode(b, &out), FrameStatus::kBadCrc);
  EXPECT_EQ(out.type, FrameType::kAck);
  EXPECT_EQ(out.ack.next_sequence, 1001u);
  Bytes c = encode(sample_command());
  put_f64(&c, 32, std::numeric_limits<double>::quiet_NaN());
  fix_crc(&c);
  ASSERT_EQ(decode(c, &out), FrameStatus::kNonFinite);
  EXPECT_EQ(out.type, FrameType::kAck);
}

TEST(ProtocolEncode, RefusesWhatMayNotBeSent) {
  std::array<std::uint8_t, kMaxFrameSize> buf{};
  std::size_t n = 99;
  for (std::size_t cap = 0; cap < 100; ++cap) {
    n = 99;
    EXPECT_EQ(encode_frame(sample_command(), std::span<std::uint8_t>(buf.data(), cap), &n),
              FrameStatus::kBufferTooSmall);
    EXPECT_EQ(n, 0u);
  }
  EXPECT_EQ(encode_frame(sample_command(), std::span<std::uint8_t>(buf.data(), 100), &n), FrameStatus::kOk);
  EXPECT_EQ(n, 100u);
  Frame no_session = sample_command();
  no_session.session = 0;
  EXPECT_EQ(encode_frame(no_session, buf, &n), FrameStatus::kBadField);
  Frame hello_session = sample_hello();
  hello_session.session = 3;
  EXPECT_EQ(encode_frame(hello_session, buf, &n), FrameStatus::kBadField);
  Frame nan = sample_command();
  nan.command.voltage_v[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(encode_frame(nan, buf, &n), FrameStatus::kNonFinite);
  EXPECT_EQ(n, 0u);
  Frame zero = sample_measurement();
  zero.sequence = 0;
  EXPECT_EQ(encode_frame(zero, buf, &n), FrameStatus::kBadField);
  Frame t = sample_measurement();
  t.measurement.sample.t_s = std::numeric_limits<double>::infinity();
  EXPECT_EQ(encode_frame(t, buf, &n), FrameStatus::kNonFinite);
  Frame flags = sample_measurement();
  flags.measurement.box_flags = 1u << 7;
  EXPECT_EQ(encode_frame(flags, buf, &n), FrameStatus::kBadField);
  Frame ack = sample_ack();
  ack.ack.period_ns = 0;
  EXPECT_EQ(encode_frame(ack, buf, &n), FrameStatus::kBadField);
  Frame type = sample_command();
  type.type = static_cast<FrameType>(9);
  EXPECT_EQ(encode_frame(type, buf, &n), FrameStatus::kBadType);
}

TEST(ProtocolFuzz, RandomAndMutatedDatagramsNeverPassWithAWrongCrc) {
  // 200 000 datagrams: random bytes (some behind a valid header start, to reach the deeper checks) and valid frames
  // with bytes changed, inserted, removed, or cut. Each lives in a buffer of exactly its size (the sanitizer build
  // catches any read past it). A frame that decodes must carry the right CRC; a changed frame must never decode.
  Rng rng(20240611);
  const std::array<Bytes, 4> valid{encode(sample_hello()), encode(sample_ack()), encode(sample_command()),
                                   encode(sample_measurement())};
  std::array<std::uint64_t, kFrameStatusCount> seen{};
  std::uint64_t accepted = 0, accepted_changed = 0, wrong_crc_accepted = 0;
  for (int it = 0; it < 200'000; ++it) {
    Bytes b;
    bool changed = true;
    const std::uint64_t kind = rng.next_u64() % 8;
    if (kind < 2) {
      b.resize(static_cast<std::size_t>(rng.next_u64() % 300));
      for (auto& x : b) x = static_cast<std::uint8_t>(rng.next_u64());
      if (kind == 1 && b.size() >= 8) {  // a plausible header start
        std::memcpy(b.data(), kFrameMagic.data(), 4);
        b[4] = kProtocolVersion;
        b[5] = static_cast<std::uint8_t>(1 + rng.next_u64() % 4);
        const auto len = static_cast<std::uint16_t>(payload_size(static_cast<FrameType>(b[5])));
        b[6] = static_cast<std::uint8_t>(len);
        b[7] = static_cast<std::uint8_t>(len >> 8);
        if (rng.uniform() < 0.5) b.resize(frame_size(static_cast<FrameType>(b[5])));
      }
    } else {
      b = valid[rng.next_u64() % 4];
      const std::uint64_t how = rng.next_u64() % 4;
      if (how == 0) {  // 1..8 bytes changed (XOR with a non-zero value: really changed)
        const int n = 1 + static_cast<int>(rng.next_u64() % 8);
        for (int k = 0; k < n; ++k) {
          b[rng.next_u64() % b.size()] ^= static_cast<std::uint8_t>(1 + rng.next_u64() % 255);
        }
        changed = b != valid[0] && b != valid[1] && b != valid[2] && b != valid[3];
      } else if (how == 1) {  // cut
        b.resize(static_cast<std::size_t>(rng.next_u64() % b.size()));
      } else if (how == 2) {  // bytes inserted
        const std::size_t at = rng.next_u64() % (b.size() + 1);
        const std::size_t n = 1 + rng.next_u64() % 16;
        for (std::size_t k = 0; k < n; ++k) b.insert(b.begin() + static_cast<long>(at), static_cast<std::uint8_t>(rng.next_u64()));
      } else {  // a byte removed
        b.erase(b.begin() + static_cast<long>(rng.next_u64() % b.size()));
      }
    }
    Bytes exact(b);  // exactly sized heap buffer
    Frame out;
    const FrameStatus st = decode_frame(exact, &out);
    ++seen[static_cast<std::size_t>(st)];
    if (st == FrameStatus::kOk) {
      ++accepted;
      if (!crc_is_right(exact)) ++wrong_crc_accepted;
      if (kind >= 2 && changed) ++accepted_changed;
    }
  }
  EXPECT_EQ(wrong_crc_accepted, 0u);
  EXPECT_EQ(accepted_changed, 0u);
  // The fuzz reached every check of the header and the CRC (a loop that only hit the first check proves little).
  for (const FrameStatus s : {FrameStatus::kTooShort, FrameStatus::kTooLong, FrameStatus::kBadMagic,
                              FrameStatus::kBadVersion, FrameStatus::kBadType, FrameStatus::kBadLength,
                              FrameStatus::kBadCrc}) {
    EXPECT_GT(seen[static_cast<std::size_t>(s)], 100u) << to_string(s);
  }
  EXPECT_EQ(seen[static_cast<std::size_t>(FrameStatus::kBufferTooSmall)], 0u) << "an encoder status";
  (void)accepted;
}

TEST(ProtocolCodec, EncodeAndDecodeAllocateNothing) {
  std::array<std::uint8_t, kMaxFrameSize> buf{};
  std::size_t n = 0;
  Frame out;
  const Frame frames[] = {sample_hello(), sample_ack(), sample_command(), sample_measurement()};
  const LinkKey key = counting_key();
  test::AllocationScope scope;
  int ok = 0;
  for (int k = 0; k < 100; ++k) {
    for (const Frame& f : frames) {
      encode_frame(f, buf, &n);
      ok += decode_frame(std::span<const std::uint8_t>(buf.data(), n), &out) == FrameStatus::kOk ? 1 : 0;
      decode_frame(std::span<const std::uint8_t>(buf.data(), n - 1), &out);
      encode_frame(f, buf, &n, &key);
      ok += decode_frame(std::span<const std::uint8_t>(buf.data(), n), &out, &key) == FrameStatus::kOk ? 1 : 0;
    }
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_EQ(ok, 800);
}

TEST(ProtocolNames, EveryStatusAndTypeHasItsOwnName) {
  std::set<std::string> names;
  for (int i = 0; i < kFrameStatusCount; ++i) names.insert(to_string(static_cast<FrameStatus>(i)));
  EXPECT_EQ(names.size(), static_cast<std::size_t>(kFrameStatusCount));
  EXPECT_EQ(names.count("unknown"), 0u);
  EXPECT_STREQ(to_string(FrameStatus::kBadCrc), "bad-crc");
  EXPECT_STREQ(to_string(FrameType::kMeasurement), "measurement");
  EXPECT_STREQ(to_string(static_cast<FrameType>(0)), "unknown");
}

// ---- sequence accounting ----------------------------------------------------------------------------------------

TEST(SequenceTracker, InOrderGapsReorderingDuplicatesAndTheWindow) {
  using A = SequenceTracker::Arrival;
  SequenceTracker t;
  t.reset(10);  // the stream continues at 11
  EXPECT_EQ(t.accept(10), A::kTooOld) << "from before the session";
  EXPECT_EQ(t.accept(11), A::kNewest);
  EXPECT_EQ(t.accept(12), A::kNewest);
  EXPECT_EQ(t.lost(), 0u);
  EXPECT_EQ(t.accept(15), A::kNewest);  // 13, 14 missing
  EXPECT_EQ(t.lost(), 2u);
  EXPECT_EQ(t.accept(13), A::kReordered);  // fills a gap: no longer lost
  EXPECT_EQ(t.lost(), 1u);
  EXPECT_EQ(t.reordered(), 1u);
  EXPECT_EQ(t.accept(13), A::kDuplicate);
  EXPECT_EQ(t.accept(15), A::kDuplicate);
  EXPECT_EQ(t.duplicates(), 2u);
  EXPECT_EQ(t.lost(), 1u);
  EXPECT_EQ(t.newest(), 15u);
  EXPECT_EQ(t.received(), 4u);
  // a jump beyond the window: everything in between lost, and too old to fill afterwards
  EXPECT_EQ(t.accept(15 + 100), A::kNewest);
  EXPECT_EQ(t.lost(), 1u + 99u);
  EXPECT_EQ(t.accept(14), A::kTooOld);
  EXPECT_EQ(t.accept(115 - 64), A::kTooOld);
  EXPECT_EQ(t.accept(115 - 63), A::kReordered);
  EXPECT_EQ(t.lost(), 99u);
  EXPECT_EQ(t.too_old(), 3u);
}

TEST(SequenceTracker, CountsMatchARandomStreamExactly) {
  // A stream with drops and adjacent swaps (as the server's impairment makes them): lost = dropped, reordered =
  // swaps that put an older frame behind a newer one.
  Rng rng(5);
  SequenceTracker t;
  t.reset(0);
  std::uint64_t dropped = 0, swaps = 0;
  std::vector<std::uint64_t> arrivals;
  for (std::uint64_t s = 1; s <= 5000; ++s) {
    if (rng.uniform() < 0.1) {
      ++dropped;
      continue;
    }
    arrivals.push_back(s);
  }
  for (std::size_t i = 0; i + 1 < arrivals.size(); ++i) {
    if (rng.uniform() < 0.05) {
      std::swap(arrivals[i], arrivals[i + 1]);
      ++swaps;
      ++i;
    }
  }
  std::uint64_t newest = 0;
  for (const std::uint64_t s : arrivals) {
    t.accept(s);
    newest = std::max(newest, s);
  }
  EXPECT_EQ(t.newest(), newest);
  EXPECT_EQ(t.lost(), dropped - (5000 - newest)) << "drops after the newest arrival cannot be seen";
  EXPECT_EQ(t.reordered(), swaps);
  EXPECT_EQ(t.duplicates(), 0u);
  EXPECT_EQ(t.received(), arrivals.size());
}

}  // namespace
}  // namespace softankle::runtime
