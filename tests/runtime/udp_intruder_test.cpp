// The I/O box's session cannot be taken over (issue 11, defect 1): a second sender on the machine, from another
// port, that speaks the protocol correctly; replays of a client's own frames; with a key, forged and untagged frames.
// The box (SimServer, the reference for a real box) and the clients run in lock step on this thread over real
// sockets on 127.0.0.1: a datagram sent before the box's receive is in its queue when the receive runs, and the
// box's answer (an ack, a measurement) is in the sender's queue when the box's call returns, so that every check
// below is of a count or a value, never of a time.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "runtime/runtime_test_support.hpp"
#include "softankle/runtime/protocol.hpp"
#include "softankle/runtime/sim_server.hpp"
#include "softankle/runtime/udp_backend.hpp"
#include "support/alloc_counter.hpp"

namespace softankle::runtime {
namespace {

constexpr double kPeriod = 0.01;  // 10 ms: the client's receive timeout (5 ms) is ample on a loaded machine
constexpr std::uint32_t kHold = 10;

void set_period(model::RobotParams* r, double period) {
  r->integrator.control_period_s = period;
  r->integrator.substeps = std::max(2, static_cast<int>(std::ceil(period / 0.5e-3 - 1e-9)));
}

sim::RunSetup setup_slow() {
  sim::RunSetup s = testing::make_setup(5);
  set_period(&s.truth, kPeriod);
  set_period(&s.nominal, kPeriod);
  return s;
}

UdpBackendOptions client_options(std::uint16_t port) {
  UdpBackendOptions o;
  o.endpoint.port = port;
  o.period_s = kPeriod;
  o.receive_timeout_s = 0.5 * kPeriod;
  o.connect_timeout_s = 5.0;
  o.hello_interval_s = 1.0;
  return o;
}

ValveCommand volts(double a, double b, double c) { return ValveCommand{Vec3(a, b, c), false}; }

/// A UDP socket on 127.0.0.1 (its own port), for an intruder or a client made by hand.
struct Peer {
  Peer() {
    fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
  }
  ~Peer() { ::close(fd); }
  Peer(const Peer&) = delete;
  Peer& operator=(const Peer&) = delete;
  void send(const std::vector<std::uint8_t>& b, std::uint16_t to_port) const {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(to_port);
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ::sendto(fd, b.data(), b.size(), 0, reinterpret_cast<const sockaddr*>(&a), sizeof a);
  }
  /// Every datagram already waiting (no wait), decoded; those that do not decode are counted in *bad.
  std::vector<Frame> take(int* bad = nullptr) const {
    std::vector<Frame> out;
    std::array<std::uint8_t, 512> buf{};
    for (;;) {
      const ssize_t r = ::recv(fd, buf.data(), buf.size(), MSG_DONTWAIT);
      if (r < 0) break;
      Frame f;
      if (decode_frame(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(r)), &f) ==
          FrameStatus::kOk) {
        out.push_back(f);
      } else if (bad != nullptr) {
        ++*bad;
      }
    }
    return out;
  }
  int fd = -1;
  std::uint16_t port = 0;
};

std::vector<std::uint8_t> encoded(const Frame& f) {
  std::vector<std::uint8_t> b(kMaxFrameSize);
  std::size_t n = 0;
  EXPECT_EQ(encode_frame(f, b, &n), FrameStatus::kOk);
  b.resize(n);
  return b;
}

std::vector<std::uint8_t> encoded(const Frame& f, const LinkKey* key) {
  std::vector<std::uint8_t> b(kMaxFrameSize);
  std::size_t n = 0;
  EXPECT_EQ(encode_frame(f, b, &n, key), FrameStatus::kOk);
  b.resize(n);
  return b;
}

Frame hello_frame(std::uint64_t seq, std::uint64_t nonce = 0) {
  Frame h;
  h.type = FrameType::kHello;
  h.sequence = seq;
  h.timestamp_ns = protocol_clock_ns();
  h.hello.period_ns = static_cast<std::uint32_t>(std::llround(kPeriod * 1e9));
  h.hello.nonce = nonce;
  return h;
}

Frame command_frame(std::uint64_t seq, const Vec3& v, std::uint64_t session = 1) {
  Frame c;
  c.type = FrameType::kCommand;
  c.sequence = seq;
  c.session = session;
  c.timestamp_ns = protocol_clock_ns();
  c.command.voltage_v = v;
  c.command.vent = false;
  return c;
}

std::size_t count_type(const std::vector<Frame>& frames, FrameType t) {
  std::size_t n = 0;
  for (const Frame& f : frames) n += f.type == t ? 1 : 0;
  return n;
}

/// The box, and the legitimate client (the udp backend) in session with it.
struct Session {
  explicit Session(const SimServerOptions& so, std::shared_ptr<const LinkKey> client_key = nullptr) {
    server = std::make_unique<SimServer>(setup_slow(), so);
    std::string err;
    EXPECT_TRUE(server->open(&err)) << err;
    UdpBackendOptions o = client_options(server->port());
    o.key = std::move(client_key);
    client = std::make_unique<UdpBackend>(o);
  }
  bool start() {
    std::thread t([this] { server->wait_for_client(10.0); });
    const bool ok = client->configure();
    t.join();
    if (!ok) {
      ADD_FAILURE() << client->error();
      return false;
    }
    server->tick();
    if (!client->activate()) {
      ADD_FAILURE() << client->error();
      return false;
    }
    return true;
  }
  /// The client reads and writes; `between` runs (the intruder sends); the box takes what came, then ticks.
  template <typename F>
  bool cycle(const ValveCommand& cmd, F&& between) {
    Measurements m;
    const bool fresh = client->read(&m);
    client->write(cmd);
    between();
    server->receive_for(0.5 * kPeriod);
    server->tick();
    return fresh;
  }
  bool cycle(const ValveCommand& cmd) {
    return cycle(cmd, [] {});
  }
  std::unique_ptr<SimServer> server;
  std::unique_ptr<UdpBackend> client;
};

/// The session ends the tick the box vents (the shortest timeout allowed), so that the tests stay short.
SimServerOptions box_options() {
  SimServerOptions so;
  so.hold_ticks = kHold;
  so.session_timeout_ticks = kHold;
  return so;
}

// ---- a live session refuses every other sender ------------------------------------------------------------------

TEST(UdpIntruder, ALiveSessionRefusesAnotherSendersHelloAndCommands) {
  Session S(box_options());
  ASSERT_TRUE(S.start());
  const ValveCommand mine = volts(1.2, 1.3, 1.4);
  for (int k = 0; k < 10; ++k) S.cycle(mine);

  Peer intruder;
  intruder.send(encoded(hello_frame(1)), S.server->port());
  S.server->receive_for(0.5 * kPeriod);
  EXPECT_EQ(count_type(intruder.take(), FrameType::kAck), 0u) << "the box must not answer another sender's hello";
  EXPECT_EQ(S.server->stats().hello_refused, 1u);

  // Thirty periods of the intruder's 5-V command on valve 1, one before each of the client's, with sequence numbers
  // far ahead of the client's and the session's own id (as if the intruder had read it off the wire).
  const std::uint64_t id = S.client->session_id();
  ASSERT_NE(id, 0u);
  ASSERT_EQ(id, S.server->session_id());
  int stale_reads = 0;
  std::size_t to_intruder = 0;
  for (int k = 0; k < 30; ++k) {
    const bool fresh = S.cycle(mine, [&] {
      intruder.send(encoded(command_frame(1000 + static_cast<std::uint64_t>(k), Vec3(5.0, 0.0, 0.0), id)),
                    S.server->port());
      if (k % 10 == 0) intruder.send(encoded(hello_frame(2 + static_cast<std::uint64_t>(k))), S.server->port());
    });
    stale_reads += fresh ? 0 : 1;
    EXPECT_EQ(S.server->robot().last_written().voltage_v, mine.voltage_v) << "period " << k;
    EXPECT_FALSE(S.server->robot().last_written().vent) << "period " << k;
    to_intruder += intruder.take().size();
  }
  EXPECT_EQ(stale_reads, 0) << "the client's session kept streaming";
  EXPECT_EQ(to_intruder, 0u) << "nothing of the session went to the intruder";
  EXPECT_LT(S.server->robot().plant().state().x.pressure_pa[0], 5.0e5) << "muscle 1 was never driven to 5 V";
  // ... and the box says so in its counters.
  const SimServerStats st = S.server->stats();
  EXPECT_EQ(st.foreign_rejected, 30u) << "every one of the intruder's commands";
  EXPECT_EQ(st.hello_refused, 4u) << "every one of its hellos";
  EXPECT_EQ(st.rejected, 34u);
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(st.hellos, 1u);
  EXPECT_EQ(st.commands, S.client->link().commands_sent) << "every command of the client was taken";
  EXPECT_EQ(st.session_timeouts, 0u);
  EXPECT_TRUE(S.server->session_live());
  EXPECT_EQ(S.server->session_id(), id) << "the session is the client's still";
}

TEST(UdpIntruder, ALiveSessionRefusesAUdpBackendThatConnectsToo) {
  // The intruder as the program it would most likely be: a second `softankle run` against the same box.
  Session S(box_options());
  ASSERT_TRUE(S.start());
  for (int k = 0; k < 5; ++k) S.cycle(volts(1.0, 1.0, 1.0));
  UdpBackendOptions o = client_options(S.server->port());
  o.connect_timeout_s = 0.3;
  o.hello_interval_s = 0.05;
  UdpBackend second(o);
  std::atomic<bool> done{false};
  std::thread pump([&] {
    while (!done.load()) S.server->receive_for(0.005);
  });
  const bool configured = second.configure();
  done.store(true);
  pump.join();
  EXPECT_FALSE(configured) << "the box answered a second client while its session was live";
  EXPECT_NE(std::string(second.error()).find("no answer"), std::string::npos) << second.error();
  EXPECT_GE(S.server->stats().hello_refused, 1u);
  EXPECT_EQ(S.server->stats().sessions, 1u);
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(S.cycle(volts(1.0, 1.0, 1.0))) << "the first client's session goes on";
}

// ---- after the client goes silent: only a timed-out, vented session may be taken ---------------------------------

TEST(UdpIntruder, ANewSenderIsAcceptedOnlyAfterTheSessionTimedOutAndVented) {
  Session S(box_options());
  ASSERT_TRUE(S.start());
  for (int k = 0; k < 10; ++k) S.cycle(volts(2.0, 2.0, 2.0));

  // The client goes silent. Each period the next one says hello before the box ticks.
  Peer next;
  std::uint64_t hello_seq = 0;
  int refused_while_held = 0;
  for (std::uint32_t k = 1; k <= kHold; ++k) {
    next.send(encoded(hello_frame(++hello_seq)), S.server->port());
    S.server->receive_for(0.5 * kPeriod);
    S.server->tick();
    refused_while_held += count_type(next.take(), FrameType::kAck) == 0 ? 1 : 0;
    EXPECT_FALSE(S.server->robot().last_written().vent) << "tick " << k << ": the box holds the last command";
  }
  EXPECT_EQ(refused_while_held, static_cast<int>(kHold)) << "no hello answered while the session is live";

  EXPECT_EQ(S.server->stats().hello_refused, kHold);
  EXPECT_TRUE(S.server->session_live());

  S.server->tick();  // hold_ticks + 1 without a command: the box vents, the session is over
  EXPECT_TRUE(S.server->robot().last_written().vent);
  EXPECT_EQ(count_type(next.take(), FrameType::kAck), 0u);
  EXPECT_FALSE(S.server->session_live());
  EXPECT_EQ(S.server->stats().session_timeouts, 1u);

  // The silent client's next command (a newer sequence number, the same address) does not bring the session back.
  Measurements m;
  S.client->read(&m);
  S.client->write(volts(3.0, 3.0, 3.0));
  S.server->receive_for(0.5 * kPeriod);
  S.server->tick();
  EXPECT_TRUE(S.server->robot().last_written().vent) << "a timed-out session is not resumed by its client's command";
  EXPECT_EQ(S.server->stats().expired_rejected, 1u);
  EXPECT_FALSE(S.client->read(&m)) << "the box's samples of the ended session are not fresh";
  EXPECT_GE(S.client->link().session_ended, 1u);

  // Now a hello from the other sender opens a new session.
  const std::uint64_t old_id = S.server->session_id();
  next.take();
  next.send(encoded(hello_frame(++hello_seq, 77)), S.server->port());
  S.server->receive_for(0.5 * kPeriod);
  const std::vector<Frame> answer = next.take();
  ASSERT_EQ(count_type(answer, FrameType::kAck), 1u) << "the vented box takes a new session";
  const Frame& ack = answer.back();
  EXPECT_EQ(ack.ack.nonce, 77u);
  EXPECT_NE(ack.session, old_id) << "a new session has a new id";
  EXPECT_EQ(S.server->stats().sessions, 2u);

  // Its commands drive the valves; the old client's do not.
  next.send(encoded(command_frame(1, Vec3(1.7, 1.7, 1.7), ack.session)), S.server->port());
  S.client->write(volts(3.0, 3.0, 3.0));
  S.server->receive_for(0.5 * kPeriod);
  S.server->tick();
  EXPECT_EQ(S.server->robot().last_written().voltage_v, Vec3::Constant(1.7));
  EXPECT_EQ(S.server->stats().foreign_rejected, 1u) << "the old client's command, of another session";
  EXPECT_EQ(count_type(next.take(), FrameType::kMeasurement), 1u) << "the new client gets the samples";
}

TEST(UdpIntruder, AVentedSessionIsStillTheClientsUntilItTimesOut) {
  // The default: the box vents after hold_ticks, the session lasts until session_timeout_ticks.
  SimServerOptions so;
  so.hold_ticks = kHold;
  so.session_timeout_ticks = 3 * kHold;
  Session S(so);
  ASSERT_TRUE(S.start());
  for (int k = 0; k < 5; ++k) S.cycle(volts(2.0, 2.0, 2.0));
  Peer next;
  const auto silent_ticks = [&](std::uint32_t n) {
    int answered = 0;
    for (std::uint32_t k = 0; k < n; ++k) {
      next.send(encoded(hello_frame(1)), S.server->port());
      S.server->receive_for(0.5 * kPeriod);
      S.server->tick();
      answered += count_type(next.take(), FrameType::kAck) > 0 ? 1 : 0;
    }
    return answered;
  };
  EXPECT_EQ(silent_ticks(2 * kHold), 0);
  EXPECT_TRUE(S.server->robot().last_written().vent) << "vented after the hold";
  EXPECT_TRUE(S.server->session_live());
  S.cycle(volts(1.5, 1.5, 1.5));  // the client comes back within the session timeout: its command is taken
  EXPECT_EQ(S.server->robot().last_written().voltage_v, Vec3::Constant(1.5));
  EXPECT_FALSE(S.server->robot().last_written().vent);
  EXPECT_EQ(silent_ticks(3 * kHold), 0) << "no other sender while the session is live, vented or not";
  EXPECT_EQ(S.server->stats().hello_refused, 5 * kHold);
  S.server->tick();  // 3 * kHold + 1 ticks without a command: the session ends
  EXPECT_FALSE(S.server->session_live());
  EXPECT_EQ(silent_ticks(1), 1) << "now the other sender gets the box";
}

// ---- replays: the session id and the sequence numbers ----------------------------------------------------------

/// A client made by hand (so that it can send again the very bytes it sent before), with or without a key.
struct HandClient {
  HandClient(SimServer& s, const LinkKey* k) : server(s), key(k) {}
  /// hello with `nonce`; the session id from the ack (0 if none came).
  std::uint64_t hello(std::uint64_t nonce) {
    sent_hello = encoded(hello_frame(++hello_seq, nonce), key);
    peer.send(sent_hello, server.port());
    server.receive_for(0.5 * kPeriod);
    session = 0;
    for (const Frame& f : take()) {
      if (f.type == FrameType::kAck && f.ack.nonce == nonce) session = f.session;
    }
    return session;
  }
  std::vector<std::uint8_t> command(std::uint64_t seq, double v) const {
    return encoded(command_frame(seq, Vec3::Constant(v), session), key);
  }
  void send(const std::vector<std::uint8_t>& bytes) {
    peer.send(bytes, server.port());
    server.receive_for(0.5 * kPeriod);
  }
  std::vector<Frame> take() {
    std::vector<Frame> out;
    std::array<std::uint8_t, 512> buf{};
    for (;;) {
      const ssize_t r = ::recv(peer.fd, buf.data(), buf.size(), MSG_DONTWAIT);
      if (r < 0) break;
      Frame f;
      if (decode_frame(std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(r)), &f, key) ==
          FrameStatus::kOk) {
        out.push_back(f);
      }
    }
    return out;
  }
  SimServer& server;
  const LinkKey* key;
  Peer peer;
  std::uint64_t hello_seq = 0;
  std::uint64_t session = 0;
  std::vector<std::uint8_t> sent_hello;
};

LinkKey test_key(std::uint8_t seed) {
  std::array<std::uint8_t, LinkKey::kKeySize> k{};
  for (std::size_t i = 0; i < k.size(); ++i) k[i] = static_cast<std::uint8_t>(seed + 7 * i);
  return LinkKey(k);
}

void replays_are_refused(const std::shared_ptr<const LinkKey>& key) {
  SimServerOptions so = box_options();
  so.key = key;
  SimServer server(setup_slow(), so);
  std::string err;
  ASSERT_TRUE(server.open(&err)) << err;
  HandClient c(server, key.get());
  const std::uint64_t first = c.hello(11);
  ASSERT_NE(first, 0u);
  server.tick();
  std::vector<std::vector<std::uint8_t>> recorded;
  for (std::uint64_t k = 1; k <= 6; ++k) recorded.push_back(c.command(k, 1.0 + 0.1 * static_cast<double>(k)));
  for (std::size_t k = 0; k < 5; ++k) {  // 1..5 sent; 6 is held back, as an attacker on the path might
    c.send(recorded[k]);
    server.tick();
  }
  EXPECT_EQ(server.robot().last_written().voltage_v, Vec3::Constant(1.5));
  // The same bytes again (command 3), the client's very hello again: nothing changes.
  c.send(recorded[2]);
  server.tick();
  EXPECT_EQ(server.robot().last_written().voltage_v, Vec3::Constant(1.5)) << "a replayed command is stale";
  EXPECT_EQ(server.stats().stale_commands, 1u);
  c.peer.send(c.sent_hello, server.port());
  server.receive_for(0.5 * kPeriod);
  EXPECT_EQ(server.stats().sessions, 1u) << "the client's own hello again re-acks, it does not restart the session";
  EXPECT_EQ(server.session_id(), first);

  // The session times out; the command held back (newer than any applied) does not bring it back.
  for (std::uint32_t k = 0; k <= kHold; ++k) server.tick();
  ASSERT_FALSE(server.session_live());
  ASSERT_TRUE(server.robot().last_written().vent);
  c.send(recorded[5]);
  server.tick();
  EXPECT_TRUE(server.robot().last_written().vent) << "a timed-out session is not resumed by a withheld command";
  EXPECT_EQ(server.stats().expired_rejected, 1u);

  // A new session from the same address: the old session's frames are another session's.
  const std::uint64_t second = c.hello(12);
  ASSERT_NE(second, 0u);
  EXPECT_NE(second, first);
  for (const auto& bytes : recorded) c.send(bytes);
  server.tick();
  EXPECT_TRUE(server.robot().last_written().vent) << "the old session's commands do not drive the new one";
  EXPECT_EQ(server.stats().foreign_rejected, recorded.size());
  EXPECT_EQ(server.stats().commands, 5u);
  c.send(c.command(1, 2.0));
  server.tick();
  EXPECT_EQ(server.robot().last_written().voltage_v, Vec3::Constant(2.0)) << "the new session's own command does";
}

TEST(UdpReplay, WithoutAKeyTheSessionIdAndSequenceRefuseReplays) { replays_are_refused(nullptr); }

TEST(UdpReplay, WithAKeyTheSessionIdAndSequenceRefuseReplays) {
  replays_are_refused(std::make_shared<const LinkKey>(test_key(3)));
}

// ---- with a key: only frames tagged with it ---------------------------------------------------------------------

TEST(UdpKeyed, TheBoxRefusesAndCountsForgedAndUntaggedFrames) {
  const auto key = std::make_shared<const LinkKey>(test_key(3));
  const LinkKey wrong = test_key(4);
  SimServerOptions so = box_options();
  so.key = key;
  Session S(so, key);
  ASSERT_TRUE(S.start());
  const ValveCommand mine = volts(1.1, 1.2, 1.3);
  for (int k = 0; k < 5; ++k) EXPECT_TRUE(S.cycle(mine)) << "a keyed client and box talk";
  const std::uint64_t id = S.client->session_id();

  Peer other;
  other.send(encoded(hello_frame(1, 5), nullptr), S.server->port());  // no tag
  other.send(encoded(hello_frame(2, 5), &wrong), S.server->port());   // another key
  S.server->receive_for(0.5 * kPeriod);
  EXPECT_EQ(other.take().size(), 0u) << "not answered";
  // Commands of the session from the other sender: untagged, another key's, and the right key's bytes changed.
  std::vector<std::uint8_t> forged = encoded(command_frame(500, Vec3(5.0, 0.0, 0.0), id), key.get());
  forged[32] ^= 0x40;  // the first voltage's low byte
  const std::uint32_t crc = crc32(std::span<const std::uint8_t>(forged.data(), forged.size() - 4));
  for (int i = 0; i < 4; ++i) forged[forged.size() - 4 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(crc >> (8 * i));
  for (int k = 0; k < 10; ++k) {
    S.cycle(mine, [&] {
      other.send(encoded(command_frame(600 + static_cast<std::uint64_t>(k), Vec3(5.0, 0.0, 0.0), id), nullptr),
                 S.server->port());
      other.send(encoded(command_frame(700 + static_cast<std::uint64_t>(k), Vec3(5.0, 0.0, 0.0), id), &wrong),
                 S.server->port());
      other.send(forged, S.server->port());
    });
    EXPECT_EQ(S.server->robot().last_written().voltage_v, mine.voltage_v) << k;
  }
  const SimServerStats st = S.server->stats();
  EXPECT_EQ(st.rejected_by_status[static_cast<std::size_t>(FrameStatus::kNoMac)], 11u);
  EXPECT_EQ(st.rejected_by_status[static_cast<std::size_t>(FrameStatus::kBadMac)], 21u);
  EXPECT_EQ(st.rejected, 32u);
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(S.client->link().rejected, 0u);
}

TEST(UdpKeyed, MismatchedKeysDoNotConnectAndTheBoxSaysWhy) {
  struct Case {
    std::shared_ptr<const LinkKey> box, client;
    FrameStatus box_sees;
  };
  const auto k3 = std::make_shared<const LinkKey>(test_key(3));
  const auto k4 = std::make_shared<const LinkKey>(test_key(4));
  for (const Case& c : {Case{k3, nullptr, FrameStatus::kNoMac}, Case{nullptr, k3, FrameStatus::kUnexpectedMac},
                        Case{k3, k4, FrameStatus::kBadMac}}) {
    SCOPED_TRACE(to_string(c.box_sees));
    SimServerOptions so = box_options();
    so.key = c.box;
    SimServer server(setup_slow(), so);
    std::string err;
    ASSERT_TRUE(server.open(&err)) << err;
    UdpBackendOptions o = client_options(server.port());
    o.key = c.client;
    o.connect_timeout_s = 0.25;
    o.hello_interval_s = 0.05;
    UdpBackend client(o);
    std::atomic<bool> done{false};
    std::thread pump([&] {
      while (!done.load()) server.receive_for(0.005);
    });
    const bool configured = client.configure();
    done.store(true);
    pump.join();
    EXPECT_FALSE(configured);
    EXPECT_NE(std::string(client.error()).find("key"), std::string::npos) << client.error();
    EXPECT_GE(server.stats().rejected_by_status[static_cast<std::size_t>(c.box_sees)], 1u);
    EXPECT_FALSE(server.has_client());
  }
}

TEST(UdpKeyed, AKeyedSessionIsAllocationFreeAndStreams) {
  const auto key = std::make_shared<const LinkKey>(test_key(9));
  SimServerOptions so = box_options();
  so.key = key;
  Session S(so, key);
  ASSERT_TRUE(S.start());
  for (int k = 0; k < 10; ++k) S.cycle(volts(1, 1, 1));
  int fresh = 0;
  {
    test::AllocationScope scope;
    for (int k = 0; k < 50; ++k) fresh += S.cycle(volts(1.1, 1.2, 1.3)) ? 1 : 0;
    EXPECT_EQ(scope.count(), 0u);
  }
  EXPECT_EQ(fresh, 50);
  EXPECT_EQ(S.server->stats().commands, S.client->link().commands_sent);
  EXPECT_EQ(S.server->stats().rejected + S.client->link().rejected, 0u);
}

// ---- the command lines ------------------------------------------------------------------------------------------

const char* const kKeyHex = "4f2a9c1d7e6b5a4039281706f5e4d3c2b1a09f8e7d6c5b4a3928170615243342";

/// A key file with kKeyHex in a fresh directory (removed at the end).
struct KeyFile {
  KeyFile() {
    dir = std::filesystem::temp_directory_path() / ("softankle_cli_key_" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    path = (dir / "box.key").string();
    std::ofstream(path) << kKeyHex << "\n";
    ::chmod(path.c_str(), 0600);
  }
  ~KeyFile() { std::filesystem::remove_all(dir); }
  LinkKey key() const { return load_link_key(path); }
  std::filesystem::path dir;
  std::string path;
};

TEST(ServeSimCommand, AKeyedBoxServesItsClientAndCountsAnIntrudersHello) {
  const std::string cli = SOFTANKLE_CLI;
  if (cli.empty()) GTEST_SKIP() << "the command line is not built";
  const KeyFile kf;
  const std::string cmd = cli + " serve-sim --port 0 --duration-s 1.5 --json --no-rt --key " + kf.path;
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char line[8192];
  ASSERT_NE(std::fgets(line, sizeof line, p), nullptr);
  const std::string first = line;
  EXPECT_NE(first.find("authenticated"), std::string::npos) << first;
  const auto at = first.find("udp://127.0.0.1:");
  ASSERT_NE(at, std::string::npos) << first;
  const auto port = static_cast<std::uint16_t>(std::atoi(first.c_str() + at + 16));
  ASSERT_GT(port, 0) << first;

  const auto key = std::make_shared<const LinkKey>(kf.key());
  UdpBackendOptions o;
  o.endpoint.port = port;
  o.period_s = 1e-3;
  o.key = key;
  UdpBackend hw(o);
  ASSERT_TRUE(hw.configure()) << hw.error();
  ASSERT_TRUE(hw.activate()) << hw.error();
  Peer intruder;
  intruder.send(encoded(hello_frame(1, 99), key.get()), port);  // a valid, keyed hello from another port
  Measurements m;
  int fresh = 0;
  for (int k = 0; k < 1000 && fresh < 100; ++k) {
    fresh += hw.read(&m) ? 1 : 0;
    hw.write(volts(1.2, 1.2, 1.2));
  }
  hw.shutdown();
  std::string rest;
  while (std::fgets(line, sizeof line, p) != nullptr) rest = line;
  const int status = ::pclose(p);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  const nlohmann::json j = nlohmann::json::parse(rest);
  EXPECT_TRUE(j["authenticated"].get<bool>());
  EXPECT_EQ(j["sessions"].get<int>(), 1) << j.dump();
  EXPECT_EQ(j["hello_refused"].get<int>(), 1) << j.dump();
  EXPECT_GT(j["commands"].get<int>(), 50);
  EXPECT_EQ(intruder.take().size(), 0u) << "nothing went to the intruder";
  EXPECT_GT(fresh, 0);
  EXPECT_EQ(hw.link().rejected, 0u);
}

TEST(ServeSimCommand, KeyFileErrorsExitWithTwoAndNameTheFile) {
  const std::string cli = SOFTANKLE_CLI;
  if (cli.empty()) GTEST_SKIP() << "the command line is not built";
  const KeyFile kf;
  const std::string open = (kf.dir / "open.key").string();
  std::ofstream(open) << kKeyHex << "\n";
  ::chmod(open.c_str(), 0644);
  const std::string missing = (kf.dir / "missing.key").string();
  const std::string scenario = std::string(SOFTANKLE_SOURCE_DIR) + "/scenarios/step.yaml";
  const std::string out = (kf.dir / "out.txt").string();
  struct Case {
    std::string args, says;
  };
  for (const Case& c : {Case{" serve-sim --port 0 --no-rt --key " + missing, missing},
                        Case{" serve-sim --port 0 --no-rt --key " + open, "chmod 600"},
                        Case{" serve-sim --port 0 --no-rt --key " + kf.dir.string(), "directory"},
                        Case{" run " + scenario + " --controller pid --no-rt --backend udp://127.0.0.1:9 --key " + open, "chmod 600"},
                        Case{" run " + scenario + " --controller pid --no-rt --backend udp://127.0.0.1:9?key=" + missing, missing},
                        Case{" run " + scenario + " --no-rt --backend sim --key " + kf.path, "udp backend"}}) {
    const int status = std::system((cli + c.args + " >" + out + " 2>&1").c_str());
    std::ifstream f(out);
    const std::string text((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << c.args << ": " << text;
    EXPECT_NE(text.find(c.says), std::string::npos) << c.args << ": " << text;
  }
}

}  // namespace
}  // namespace softankle::runtime
