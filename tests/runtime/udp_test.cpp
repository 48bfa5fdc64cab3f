// The udp backend and the simulated I/O box (src/runtime/udp_backend.cpp, src/runtime/sim_server.cpp) over real
// sockets on 127.0.0.1. Most tests run the box and the client in lock step on one thread (read, write, tick), so
// that every count is exact: the measurements are bit-identical to the in-process simulated robot's, and loss,
// reordering and delay are counted as the box made them. Then a real-time closed loop in two threads, `softankle
// run --backend udp://...` through run(), and the serve-sim command line. Frames are counted, never timed.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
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
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/protocol.hpp"
#include "softankle/config/loader.hpp"
#include "softankle/core/error.hpp"
#include "softankle/experiment/run.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "softankle/runtime/sim_server.hpp"
#include "softankle/runtime/udp_backend.hpp"
#include "support/alloc_counter.hpp"

namespace softankle::runtime {
namespace {

// Lock-step tests run the robot at 10 ms: the receive timeout (half of it) leaves the kernel ample time to deliver a
// datagram on a loaded machine, so that a frame the box sent is never mistaken for a lost one.
constexpr double kSlowPeriod = 0.01;

void set_period(model::RobotParams* r, double period) {
  r->integrator.control_period_s = period;
  r->integrator.substeps = std::max(2, static_cast<int>(std::ceil(period / 0.5e-3 - 1e-9)));
}

sim::RunSetup setup_at(double period, std::uint64_t seed = 1) {
  sim::RunSetup s = testing::make_setup(seed);
  set_period(&s.truth, period);
  set_period(&s.nominal, period);
  return s;
}

UdpBackendOptions client_options(std::uint16_t port, double period) {
  UdpBackendOptions o;
  o.endpoint.port = port;
  o.period_s = period;
  o.receive_timeout_s = 0.5 * period;
  o.connect_timeout_s = 5.0;
  o.hello_interval_s = 1.0;  // one hello is enough on loopback; a repeated one would restart the box's session
  return o;
}

ValveCommand volts(double a, double b, double c) { return ValveCommand{Vec3(a, b, c), false}; }

/// The box and a client on one thread: cycle() = client read, client write, box tick. Each side waits (up to half
/// a period) for the other's datagram, so that the counts do not depend on how fast the kernel delivers.
struct Lockstep {
  explicit Lockstep(const sim::RunSetup& setup, const SimServerOptions& so = {}, double period = kSlowPeriod) {
    server = std::make_unique<SimServer>(setup, so);
    std::string err;
    EXPECT_TRUE(server->open(&err)) << err;
    client = std::make_unique<UdpBackend>(client_options(server->port(), period));
  }
  /// configure (the box answers the hello on a helper thread), `ticks` box ticks, activate.
  bool start(int ticks = 1) {
    std::thread t([this] { server->wait_for_client(10.0); });
    const bool ok = client->configure();
    t.join();
    if (!ok) {
      ADD_FAILURE() << client->error();
      return false;
    }
    for (int k = 0; k < ticks; ++k) server->tick();
    if (!client->activate()) {
      ADD_FAILURE() << client->error();
      return false;
    }
    return true;
  }
  bool cycle(const ValveCommand& cmd, Measurements* m) {
    const bool fresh = client->read(m);
    client->write(cmd);
    server->receive_for(0.5 * kSlowPeriod);  // the command is there before the tick, however loaded the machine
    server->tick();
    return fresh;
  }
  std::unique_ptr<SimServer> server;
  std::unique_ptr<UdpBackend> client;
};

TEST(UdpEndpoint, ParsesLoopbackAddressesOnly) {
  const UdpEndpoint e = parse_udp_endpoint("udp://127.0.0.1:5005");
  EXPECT_EQ(e.host, "127.0.0.1");
  EXPECT_EQ(e.port, 5005);
  EXPECT_EQ(parse_udp_endpoint("udp://localhost:65535").host, "127.0.0.1");
  for (const char* bad : {"udp://127.0.0.1", "udp://127.0.0.1:", "udp://127.0.0.1:0", "udp://127.0.0.1:65536",
                          "udp://127.0.0.1:12ab", "udp://:5005", "udp://io-box:5005", "udp://127.0.0.256:5005",
                          "tcp://127.0.0.1:5005", "sim", "udp://127.0.0.1:123456"}) {
    EXPECT_THROW(parse_udp_endpoint(bad), std::invalid_argument) << bad;
  }
  try {
    parse_udp_endpoint("udp://io-box:5005");
  } catch (const std::invalid_argument& ex) {
    EXPECT_NE(std::string(ex.what()).find("io-box"), std::string::npos) << ex.what();
  }
  EXPECT_EQ(experiment::backend_scheme("udp://127.0.0.1:5005"), "udp");
  EXPECT_EQ(experiment::default_backends().count("udp"), 1u) << "run() knows the udp backend";
}

TEST(UdpBackendOptionsCheck, TheReceiveTimeoutMustBeBelowThePeriod) {
  UdpBackendOptions o = client_options(5005, 1e-3);
  o.receive_timeout_s = 1e-3;
  EXPECT_THROW(UdpBackend b(o), std::invalid_argument);
  o.receive_timeout_s = 0.0;  // the default: 0.6 of the period
  EXPECT_NO_THROW(UdpBackend b(o));
  o.period_s = std::nan("");
  EXPECT_THROW(UdpBackend b(o), std::invalid_argument);
}

TEST(UdpLockstep, MeasurementsAreBitIdenticalToTheInProcessRobot) {
  const sim::RunSetup setup = setup_at(kSlowPeriod, 11);
  Lockstep L(setup);
  ASSERT_TRUE(L.start());
  SimulatedClock ref_clock;
  SimBackend ref(setup, ref_clock);
  ASSERT_TRUE(ref.configure());
  ASSERT_TRUE(ref.activate());
  bool first = true;  // the first read samples the robot as it stands; each next one is a period later
  auto ref_read = [&](Measurements* m) {
    if (!first) ref_clock.sleep_until_ns(ref_clock.now_ns() + period_ns(ref.period_s()));
    first = false;
    return ref.read(m);
  };
  const int n = 150;
  for (int k = 0; k < n; ++k) {
    const double s = std::sin(0.05 * k);
    const ValveCommand cmd = volts(1.5 + 0.8 * s, 1.4 - 0.5 * s, 1.6 + 0.3 * s);
    Measurements a, b;
    ASSERT_TRUE(L.cycle(cmd, &a)) << "cycle " << k;
    ASSERT_TRUE(ref_read(&b));
    ref.write(cmd);
    ASSERT_EQ(a.t_s, b.t_s) << k;
    ASSERT_EQ(a.angles_rad, b.angles_rad) << k;
    ASSERT_EQ(a.actuator_m, b.actuator_m) << k;
    ASSERT_EQ(a.pressure_pa, b.pressure_pa) << k;
    ASSERT_EQ(a.force_n, b.force_n) << k;
    ASSERT_EQ(a.torque_nm, b.torque_nm) << k;
    ASSERT_EQ(a.supply_pa, b.supply_pa) << k;
  }
  Measurements last;
  ref_read(&last);  // the box's last tick stepped its plant with the last command: the reference does it too
  EXPECT_EQ(L.server->robot().plant().state().x.q, ref.plant().state().x.q);
  EXPECT_GT(L.server->robot().plant().state().x.pressure_pa.minCoeff(), 0.5e5) << "the commands moved the robot";
  const UdpLinkStats& l = L.client->link();
  const SimServerStats s = L.server->stats();
  EXPECT_EQ(l.delivered, static_cast<std::uint64_t>(n));
  EXPECT_EQ(l.lost + l.reordered + l.duplicates + l.rejected + l.late, 0u);
  EXPECT_EQ(l.max_age_cycles, 0u) << "in lock step the box applies each command before the next sample";
  EXPECT_EQ(s.commands, l.commands_sent) << "every command (the configure vent included) reached the box";
  EXPECT_EQ(s.stale_commands + s.rejected + s.dropped, 0u);
  EXPECT_EQ(s.frames_sent, s.ticks);
}

TEST(UdpLockstep, LossAndReorderingAreCountedAsTheBoxMadeThem) {
  SimServerOptions so;
  so.impairment.loss_probability = 0.15;
  so.impairment.reorder_probability = 0.1;
  so.impairment.seed = 9;
  Lockstep L(setup_at(kSlowPeriod), so);
  ASSERT_TRUE(L.start(5));  // a few ticks: the first frames may be dropped or held
  Measurements m;
  for (int k = 0; k < 300; ++k) L.cycle(volts(1.2, 1.2, 1.2), &m);
  // Flush: without impairment the frame held back goes out, and a last loss is seen once a newer frame comes.
  L.server->set_impairment(LinkImpairment{});
  for (int k = 0; k < 3; ++k) L.cycle(volts(1.2, 1.2, 1.2), &m);
  L.client->read(&m);  // the frame of the last tick

  const SimServerStats s = L.server->stats();
  const UdpLinkStats& l = L.client->link();
  EXPECT_GT(s.dropped, 20u);
  EXPECT_GT(s.reordered, 5u);
  EXPECT_EQ(l.lost, s.dropped);
  EXPECT_EQ(l.reordered, s.reordered);
  EXPECT_EQ(l.duplicates, 0u);
  EXPECT_EQ(l.rejected, 0u);
  EXPECT_EQ(l.measurements, s.frames_sent);
  EXPECT_EQ(l.measurements + l.lost, l.newest_sequence - (L.client->box().next_sequence - 1))
      << "every sequence number is accounted for";
  EXPECT_EQ(s.frames_sent + s.dropped, s.ticks);
  EXPECT_EQ(s.queued, 0u) << "the flush sent the frame held back";
  // A read that found nothing is a stale read: the base class counted it for the watchdog.
  EXPECT_GT(L.client->health().stale_reads, 0u);
  EXPECT_LE(L.client->health().stale_reads, s.dropped + s.reordered + s.delayed);
}

TEST(UdpLockstep, DelayShowsAsTheAgeOfTheSamples) {
  SimServerOptions so;
  so.impairment.delay_ticks = 4;
  Lockstep L(setup_at(kSlowPeriod), so);
  ASSERT_TRUE(L.start(so.impairment.delay_ticks + 1));
  Measurements m;
  int fresh = 0;
  for (int k = 0; k < 100; ++k) fresh += L.cycle(volts(1.3, 1.3, 1.3), &m) ? 1 : 0;
  const UdpLinkStats& l = L.client->link();
  const SimServerStats s = L.server->stats();
  EXPECT_GE(fresh, 95) << "delayed, the frames still come one per period";
  EXPECT_EQ(l.last_age_cycles, 4u);
  EXPECT_EQ(l.max_age_cycles, 4u);
  EXPECT_EQ(l.late, l.delivered - 3) << "ages 0, 1, 2 while the delay fills, then every sample is 4 periods old";
  EXPECT_EQ(l.lost, 0u);
  EXPECT_EQ(s.delayed, s.ticks);
  EXPECT_TRUE(L.client->comm_ok());
}

TEST(UdpLockstep, SamplesOlderThanTheStaleAgeCountAsLostCycles) {
  SimServerOptions so;
  so.impairment.delay_ticks = 25;  // beyond stale_age_cycles = 20
  Lockstep L(setup_at(kSlowPeriod), so);
  ASSERT_TRUE(L.start(so.impairment.delay_ticks + 1));
  Measurements m;
  bool last_fresh = true;
  for (int k = 0; k < 60; ++k) last_fresh = L.cycle(volts(1.3, 1.3, 1.3), &m);
  const UdpLinkStats& l = L.client->link();
  EXPECT_FALSE(last_fresh);
  EXPECT_GT(l.aged_out, 30u);
  EXPECT_FALSE(L.client->comm_ok());
  EXPECT_GT(L.client->lost_cycles(), 30u) << "the supervisor's comm watchdog sees a link that delivers too late";
}

TEST(UdpLockstep, TheBoxHoldsTheLastCommandThenVents) {
  SimServerOptions so;
  so.hold_ticks = 10;
  Lockstep L(setup_at(kSlowPeriod), so);
  ASSERT_TRUE(L.start());
  Measurements m;
  for (int k = 0; k < 40; ++k) L.cycle(volts(2.5, 2.5, 2.5), &m);
  const SimServerStats before = L.server->stats();
  const Vec3 p_driven = L.server->robot().plant().state().x.pressure_pa;
  // The client goes silent: reads, no commands.
  for (int k = 0; k < 40; ++k) {
    L.client->read(&m);
    L.server->tick();
  }
  const SimServerStats after = L.server->stats();
  EXPECT_EQ(before.holding_ticks, 0u);
  EXPECT_EQ(after.holding_ticks, 10u);
  EXPECT_EQ(after.vented_ticks - before.vented_ticks, 30u);
  EXPECT_TRUE(L.server->robot().last_written().vent);
  const Vec3 p_vented = L.server->robot().plant().state().x.pressure_pa;
  EXPECT_LT(p_vented.maxCoeff(), 0.5 * p_driven.minCoeff()) << "the muscles exhaust";
  EXPECT_GE(L.client->link().box_holding, 9u) << "the client sees the box's flags";
  EXPECT_GE(L.client->link().box_vented, 25u);
  EXPECT_EQ(after.session_timeouts, 0u) << "vented, the session lives on until its timeout (1000 ticks)";
  EXPECT_TRUE(L.server->session_live());
}

TEST(UdpLockstep, AfterTheSessionTimeoutTheClientSeesTheSessionEnded) {
  SimServerOptions so;
  so.hold_ticks = 10;
  so.session_timeout_ticks = 15;
  Lockstep L(setup_at(kSlowPeriod), so);
  ASSERT_TRUE(L.start());
  Measurements m;
  for (int k = 0; k < 10; ++k) L.cycle(volts(2.5, 2.5, 2.5), &m);
  for (int k = 0; k < 40; ++k) {  // the client reads, sends nothing
    L.client->read(&m);
    L.server->tick();
  }
  EXPECT_EQ(L.server->stats().session_timeouts, 1u);
  EXPECT_FALSE(L.server->session_live());
  EXPECT_GE(L.client->link().session_ended, 20u) << "the box's samples of the ended session are not fresh";
  EXPECT_FALSE(L.client->comm_ok());
  L.client->fault("comm-watchdog");
  EXPECT_FALSE(L.client->acknowledge());
  EXPECT_NE(std::string(L.client->error()).find("ended the session"), std::string::npos) << L.client->error();
  L.client->write(volts(2.5, 2.5, 2.5));
  L.server->receive_for(0.5 * kSlowPeriod);
  L.server->tick();
  EXPECT_TRUE(L.server->robot().last_written().vent) << "the ended session's commands are not taken";
  EXPECT_EQ(L.server->stats().expired_rejected, 2u) << "the fault's vent and the write after it";
}

TEST(UdpLockstep, AcknowledgeIsRefusedWhileTheBoxIsSilent) {
  Lockstep L(setup_at(kSlowPeriod));
  ASSERT_TRUE(L.start());
  Measurements m;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(L.cycle(volts(1, 1, 1), &m));
  EXPECT_TRUE(L.client->read(&m)) << "the frame of the last tick";
  EXPECT_FALSE(L.client->read(&m)) << "no tick, no frame";
  EXPECT_EQ(L.client->link().timeouts, 1u);
  L.client->fault("comm-watchdog");
  ASSERT_EQ(L.client->state(), HardwareState::kFaulted);
  EXPECT_FALSE(L.client->acknowledge());
  EXPECT_NE(std::string(L.client->error()).find("no fresh measurement"), std::string::npos) << L.client->error();
  L.server->tick();
  EXPECT_TRUE(L.client->read(&m));
  EXPECT_TRUE(L.client->acknowledge()) << L.client->error();
  EXPECT_EQ(L.client->state(), HardwareState::kConfigured);
}

TEST(UdpLockstep, ReadWriteAndTickAllocateNothing) {
  SimServerOptions so;
  so.impairment = LinkImpairment{0.1, 2, 0.1, 3};
  Lockstep L(setup_at(kSlowPeriod), so);
  ASSERT_TRUE(L.start(3));
  Measurements m;
  for (int k = 0; k < 10; ++k) L.cycle(volts(1, 1, 1), &m);
  test::AllocationScope scope;
  for (int k = 0; k < 100; ++k) L.cycle(volts(1.1, 1.2, 1.3), &m);
  EXPECT_EQ(scope.count(), 0u);
}

// ---- a box made by hand: what the client does with duplicates and malformed datagrams --------------------------

struct RawSocket {
  RawSocket() {
    fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
    port = ntohs(a.sin_port);
  }
  ~RawSocket() { ::close(fd); }
  /// Waits up to 5 s for a datagram; its size (0 if none), the sender in *from.
  std::size_t receive(std::uint8_t* buf, std::size_t cap, sockaddr_in* from) const {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 5000) <= 0) return 0;
    socklen_t len = sizeof *from;
    const ssize_t r = ::recvfrom(fd, buf, cap, 0, reinterpret_cast<sockaddr*>(from), &len);
    return r > 0 ? static_cast<std::size_t>(r) : 0;
  }
  void send(const std::vector<std::uint8_t>& b, const sockaddr_in& to) const {
    ::sendto(fd, b.data(), b.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  }
  sockaddr_in address() const {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(port);
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    return a;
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

constexpr std::uint64_t kHandSession = 0x0123456789ABCDEFull;  // the hand-made box's session id

Frame measurement(std::uint64_t seq, double t, std::uint64_t session = kHandSession) {
  Frame f;
  f.type = FrameType::kMeasurement;
  f.sequence = seq;
  f.session = session;
  f.timestamp_ns = protocol_clock_ns();
  f.measurement.sample.t_s = t;
  f.measurement.sample.angles_rad = Vec2(0.01 * static_cast<double>(seq), 0.0);
  return f;
}

TEST(UdpBackendClient, SortsWhatAHandMadeBoxSends) {
  RawSocket box;
  UdpBackend client(client_options(box.port, kSlowPeriod));
  sockaddr_in peer{};
  std::thread handshake([&] {
    std::array<std::uint8_t, 256> buf{};
    const std::size_t n = box.receive(buf.data(), buf.size(), &peer);
    Frame hello;
    ASSERT_EQ(decode_frame(std::span<const std::uint8_t>(buf.data(), n), &hello), FrameStatus::kOk);
    ASSERT_EQ(hello.type, FrameType::kHello);
    EXPECT_EQ(hello.hello.period_ns, 10'000'000u);
    EXPECT_NE(hello.hello.nonce, 0u);
    EXPECT_EQ(hello.session, 0u);
    Frame ack;
    ack.type = FrameType::kAck;
    ack.sequence = hello.sequence;
    ack.session = kHandSession + 1;
    ack.ack.period_ns = 10'000'000;
    ack.ack.hold_ticks = 5;
    ack.ack.next_sequence = 50;
    ack.ack.nonce = hello.hello.nonce + 1;  // an ack of another hello (an old one replayed): not taken
    box.send(encoded(ack), peer);
    ack.session = kHandSession;
    ack.ack.next_sequence = 100;
    ack.ack.nonce = hello.hello.nonce;
    box.send(encoded(ack), peer);
  });
  const bool configured = client.configure();
  handshake.join();
  ASSERT_TRUE(configured) << client.error();
  EXPECT_EQ(client.box().next_sequence, 100u);
  EXPECT_EQ(client.session_id(), kHandSession) << "the ack that echoes this hello's nonce";
  // The configure vent reached the box as a command frame.
  {
    std::array<std::uint8_t, 256> buf{};
    sockaddr_in from{};
    const std::size_t n = box.receive(buf.data(), buf.size(), &from);
    Frame c;
    ASSERT_EQ(decode_frame(std::span<const std::uint8_t>(buf.data(), n), &c), FrameStatus::kOk);
    EXPECT_EQ(c.type, FrameType::kCommand);
    EXPECT_TRUE(c.command.vent);
    EXPECT_EQ(c.sequence, 1u);
    EXPECT_EQ(c.session, kHandSession);
  }
  box.send(encoded(measurement(100, 0.0)), peer);
  ASSERT_TRUE(client.activate()) << client.error();

  std::vector<std::uint8_t> bad_crc = encoded(measurement(104, 0.04));
  bad_crc[40] ^= 0x01;
  std::vector<std::uint8_t> cut = encoded(measurement(105, 0.05));
  cut.resize(cut.size() - 1);
  std::vector<std::uint8_t> huge(600, 0x53);
  std::vector<std::uint8_t> garbage(100, 0xA5);
  Frame cmd;
  cmd.type = FrameType::kCommand;
  cmd.sequence = 1;
  cmd.session = kHandSession;
  box.send(encoded(measurement(99, 0.0)), peer);    // before the session
  box.send(encoded(measurement(100, 0.0)), peer);   // duplicate
  box.send(encoded(measurement(102, 0.02)), peer);  // 101 missing for now
  box.send(encoded(measurement(101, 0.01)), peer);  // ... here it is: reordered
  box.send(bad_crc, peer);
  box.send(cut, peer);
  box.send(huge, peer);
  box.send(garbage, peer);
  box.send(encoded(cmd), peer);                     // a type the client does not expect
  box.send(encoded(measurement(110, 0.1, kHandSession + 1)), peer);  // another session's
  box.send(encoded(measurement(103, 0.03)), peer);

  Measurements m;
  ASSERT_TRUE(client.read(&m));
  EXPECT_EQ(m.sequence, 103u) << "the newest valid frame";
  EXPECT_EQ(m.t_s, 0.0) << "the first sample read is the loop's time 0";
  EXPECT_DOUBLE_EQ(client.box_time_offset_s(), 0.03);
  EXPECT_DOUBLE_EQ(m.angles_rad[0], 1.03);
  const UdpLinkStats& l = client.link();
  EXPECT_EQ(l.too_old, 1u);
  EXPECT_EQ(l.duplicates, 1u);
  EXPECT_EQ(l.reordered, 1u);
  EXPECT_EQ(l.lost, 0u);
  EXPECT_EQ(l.measurements, 4u);  // 100, 102, 101, 103
  EXPECT_EQ(l.superseded, 2u);    // 100 (from activate) and 102 replaced before the read
  EXPECT_EQ(l.rejected, 4u);
  EXPECT_EQ(l.rejected_by_status[static_cast<std::size_t>(FrameStatus::kBadCrc)], 1u);
  EXPECT_EQ(l.rejected_by_status[static_cast<std::size_t>(FrameStatus::kTooShort)], 1u);
  EXPECT_EQ(l.rejected_by_status[static_cast<std::size_t>(FrameStatus::kTooLong)], 1u);
  EXPECT_EQ(l.rejected_by_status[static_cast<std::size_t>(FrameStatus::kBadMagic)], 1u);
  EXPECT_EQ(l.unexpected, 1u);
  EXPECT_EQ(l.foreign_session, 1u);
  EXPECT_FALSE(client.read(&m)) << "nothing new: a stale read after the timeout";
  EXPECT_EQ(m.sequence, 103u) << "the last sample is held";
  box.send(encoded(measurement(106, 0.06)), peer);
  ASSERT_TRUE(client.read(&m));
  EXPECT_NEAR(m.t_s, 0.03, 1e-15) << "later samples keep the box's time differences";
  EXPECT_EQ(client.link().lost, 2u) << "104 (bad CRC) and 105 (cut) never arrived whole";
}

TEST(UdpBackendClient, ConfigureSaysWhyItFails) {
  std::uint16_t free_port = 0;
  { free_port = RawSocket().port; }  // bound and released: nobody listens there now
  UdpBackendOptions o = client_options(free_port, 1e-3);
  o.connect_timeout_s = 0.3;
  o.hello_interval_s = 0.05;
  UdpBackend nobody(o);
  EXPECT_FALSE(nobody.configure());
  EXPECT_EQ(nobody.state(), HardwareState::kUnconfigured);
  EXPECT_NE(std::string(nobody.error()).find("no answer"), std::string::npos) << nobody.error();

  // A box at 100 Hz, a loop at 1 kHz.
  SimServer server(setup_at(kSlowPeriod), {});
  std::string err;
  ASSERT_TRUE(server.open(&err)) << err;
  std::thread t([&] { server.wait_for_client(5.0); });
  UdpBackend fast(client_options(server.port(), 1e-3));
  EXPECT_FALSE(fast.configure());
  t.join();
  EXPECT_NE(std::string(fast.error()).find("100"), std::string::npos) << fast.error();
  EXPECT_NE(std::string(fast.error()).find("Hz"), std::string::npos) << fast.error();
}

sockaddr_in box_address(const SimServer& server) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(server.port());
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  return a;
}

Frame receive_frame(const RawSocket& s) {
  std::array<std::uint8_t, 256> buf{};
  sockaddr_in from{};
  const std::size_t n = s.receive(buf.data(), buf.size(), &from);
  Frame f;
  f.sequence = 0;
  EXPECT_EQ(decode_frame(std::span<const std::uint8_t>(buf.data(), n), &f), FrameStatus::kOk);
  return f;
}

TEST(SimServerBox, TakesOnlyTheNewestCommandOfItsClient) {
  SimServer server(setup_at(kSlowPeriod), {});
  std::string err;
  ASSERT_TRUE(server.open(&err)) << err;
  const sockaddr_in box = box_address(server);
  RawSocket client, stranger;
  Frame hello;
  hello.type = FrameType::kHello;
  hello.sequence = 7;
  hello.hello.period_ns = 10'000'000;
  hello.hello.nonce = 0xC0FFEE;
  client.send(encoded(hello), box);
  ASSERT_TRUE(server.wait_for_client(5.0));
  const Frame ack = receive_frame(client);
  EXPECT_EQ(ack.type, FrameType::kAck);
  EXPECT_EQ(ack.sequence, 7u) << "the ack answers its hello";
  EXPECT_EQ(ack.ack.nonce, 0xC0FFEEu) << "and echoes its nonce";
  EXPECT_NE(ack.session, 0u);
  EXPECT_EQ(ack.session, server.session_id());
  EXPECT_EQ(ack.ack.period_ns, 10'000'000u);
  EXPECT_EQ(ack.ack.hold_ticks, 20u);
  EXPECT_EQ(ack.ack.next_sequence, 1u);

  server.tick();
  const Frame first = receive_frame(client);
  EXPECT_EQ(first.type, FrameType::kMeasurement);
  EXPECT_EQ(first.sequence, 1u);
  EXPECT_EQ(first.measurement.command_echo, 0u);
  EXPECT_EQ(first.measurement.box_flags, static_cast<std::uint32_t>(kBoxVented)) << "vented before any command";
  EXPECT_EQ(first.session, ack.session);

  const auto command = [&](std::uint64_t seq, double v) {
    Frame c;
    c.type = FrameType::kCommand;
    c.sequence = seq;
    c.session = ack.session;
    c.command = volts(v, v, v);
    return encoded(c);
  };
  client.send(command(5, 2.0), box);
  client.send(command(3, 2.5), box);    // older than 5: stale
  client.send(command(5, 2.5), box);    // repeated: stale
  stranger.send(command(9, 3.0), box);  // not the client's (though it has the session id)
  client.send(std::vector<std::uint8_t>(60, 0), box);
  server.tick();
  const Frame second = receive_frame(client);
  EXPECT_EQ(second.sequence, 2u);
  EXPECT_EQ(second.measurement.command_echo, 5u);
  EXPECT_EQ(second.measurement.box_flags, 0u);
  EXPECT_EQ(server.robot().last_written().voltage_v, Vec3::Constant(2.0));
  EXPECT_FALSE(server.robot().last_written().vent);
  server.tick();
  EXPECT_EQ(receive_frame(client).measurement.box_flags, static_cast<std::uint32_t>(kBoxHolding));
  const SimServerStats st = server.stats();
  EXPECT_EQ(st.commands, 1u);
  EXPECT_EQ(st.stale_commands, 2u);
  EXPECT_EQ(st.rejected, 2u);
  EXPECT_EQ(st.foreign_rejected, 1u) << "the stranger's command";
  EXPECT_EQ(st.rejected_by_status[static_cast<std::size_t>(FrameStatus::kTooShort)], 1u) << "the 60 zero bytes";
  EXPECT_EQ(st.hellos, 1u);
  EXPECT_EQ(st.sessions, 1u);
  EXPECT_EQ(st.frames_sent, 3u);
  EXPECT_EQ(st.plant_periods, 2u) << "the first tick samples the robot as it stands";
}

TEST(SimServerBox, RefusesImpairmentsOutOfRange) {
  const sim::RunSetup setup = setup_at(kSlowPeriod);
  {
    SimServerOptions o;
    o.hold_ticks = 20;
    o.session_timeout_ticks = 19;  // the session would end before the box vents
    EXPECT_THROW(SimServer s(setup, o), std::invalid_argument);
    o.session_timeout_ticks = 20;
    EXPECT_NO_THROW(SimServer s(setup, o));
  }
  for (const LinkImpairment& bad : {LinkImpairment{-0.1, 0, 0.0, 1}, LinkImpairment{1.5, 0, 0.0, 1},
                                    LinkImpairment{std::nan(""), 0, 0.0, 1}, LinkImpairment{0.0, -1, 0.0, 1},
                                    LinkImpairment{0.0, 1001, 0.0, 1}, LinkImpairment{0.0, 0, 2.0, 1}}) {
    SimServerOptions o;
    o.impairment = bad;
    EXPECT_THROW(SimServer s(setup, o), std::invalid_argument);
  }
  SimServerOptions o;
  o.duration_s = 0.0;
  EXPECT_THROW(SimServer s(setup, o), std::invalid_argument);
}

// ---- real time, two threads -------------------------------------------------------------------------------------

TEST(UdpRealTime, ClosedLoopOverTheSocketWithLossAndReordering) {
  // The box serves in real time at 1 kHz on its thread; the loop drives it with a PD on the actuator positions,
  // holding the first pose, in real time on this one. Counts only: how many cycles ran on this machine varies.
  const sim::RunSetup setup = testing::make_setup(3);
  SimServerOptions so;
  so.impairment = LinkImpairment{0.05, 0, 0.03, 7};
  so.hold_ticks = 500;   // a loaded machine may starve the loop's thread for tens of ms: hold, do not vent
  so.duration_s = 30.0;  // a bound should the test fail half way
  SimServer server(setup, so);
  std::string err;
  ASSERT_TRUE(server.open(&err)) << err;
  std::thread box([&] { server.serve(); });

  UdpBackendOptions o = client_options(server.port(), setup.truth.integrator.control_period_s);
  o.receive_timeout_s = 0.0;  // the default, 0.6 of the period
  UdpBackend hw(o);
  testing::ActuatorPd pd(setup.nominal.geometry);
  // The supervisor of this test watches the platform, not the link: 5 % of the frames are dropped and 3 % reordered
  // on purpose, and a loaded test machine stalls the box's thread and this one (the link's own watchdog and its
  // counters are what is tested here).
  SupervisorConfig safety(setup.nominal, model::RangeOfMotion{});
  safety.stall_s = 1.0;
  safety.overrun_factor = 100.0;
  safety.comm_max_lost_cycles = 200;
  safety.max_sample_age_s = 0.0;
  LoopConfig cfg;
  cfg.duration_s = 0.8;
  cfg.geometry = setup.nominal.geometry;
  MonotonicClock wall;
  Loop loop(cfg, wall, hw, pd, safety);
  const bool prepared = loop.prepare(&err);
  StopReason reason = StopReason::kNotReady;
  if (prepared) reason = loop.run();
  hw.shutdown();  // a last vent to the box
  const UdpLinkStats link = hw.link();
  for (int k = 0; k < 200 && server.stats().last_command_seq < link.commands_sent; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));  // until the box has taken the vent
  }
  server.request_stop();
  box.join();
  ASSERT_TRUE(prepared) << err;

  const LoopStats& ls = loop.stats();
  const SimServerStats s = server.stats();
  EXPECT_EQ(reason, StopReason::kDuration) << ls.first_fault.text.data();
  EXPECT_GT(ls.cycles, 100u);
  EXPECT_GT(link.delivered, 0u);
  EXPECT_LE(link.delivered, s.frames_sent);
  // A frame delayed or held for reordering when the box stopped was neither sent nor dropped.
  EXPECT_EQ(s.frames_sent + s.dropped + s.send_failures + s.queued, s.ticks)
      << "every tick's frame went out, was dropped, failed or is still queued";
  EXPECT_LE(s.queued, 1u) << "no delay: at most the one frame held for reordering";
  EXPECT_EQ(s.commands, link.commands_sent) << "every command reached the box, the last vent included";
  EXPECT_LE(link.lost, s.dropped) << "the client cannot see more losses than the box made";
  EXPECT_LE(link.reordered, s.reordered);
  EXPECT_EQ(link.duplicates + link.rejected, 0u);
  EXPECT_TRUE(server.robot().last_written().vent) << "the run ended with the box's valves vented";
  EXPECT_GT(hw.sample_age_histogram().count(), 0u);

  // When the box kept up with its clock (a sanitizer build on a loaded machine may not: it then ticks late and
  // catches the plant up, and the loop gets few samples), the loop tracked as well as the same loop in process.
  if (s.late_ticks * 10 < s.ticks) {
    EXPECT_GT(link.delivered, ls.cycles / 2);
    EXPECT_GT(link.lost, 0u) << "5 % of the frames were dropped";
    SimulatedClock sim_clock;
    SimBackend local(setup, sim_clock);
    testing::ActuatorPd pd_local(setup.nominal.geometry);
    Loop reference(cfg, sim_clock, local, pd_local, safety);
    ASSERT_TRUE(reference.prepare(&err)) << err;
    reference.run();
    EXPECT_LT(ls.max_abs_error_rad, reference.stats().max_abs_error_rad + deg2rad(0.5));
    EXPECT_LT(ls.max_abs_error_rad, deg2rad(5.0));
  } else {
    std::printf("the box fell behind its clock (%llu of %llu ticks late): tracking not compared\n",
                static_cast<unsigned long long>(s.late_ticks), static_cast<unsigned long long>(s.ticks));
  }
}

TEST(UdpRealTime, RunDrivesTheBoxThroughTheBackendMaker) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("softankle_udp_run_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string scenario = (dir / "hold.yaml").string();
  std::ofstream(scenario) << "name: udp-hold\nduration_s: 0.5\nseed: 3\ntrajectory:\n  kind: hold\n"
                             "  pose_deg: [0, 0]\ncontroller: test-pd\n";
  sim::RunSetup setup = config::prepare_run(config::load_scenario(scenario));
  SimServerOptions so;
  so.duration_s = 30.0;
  SimServer server(setup, so);
  std::string err;
  ASSERT_TRUE(server.open(&err)) << err;
  std::thread box([&] { server.serve(); });

  experiment::RunRequest req;
  req.scenario_path = scenario;
  req.backend = server.address();
  req.out_dir = (dir / "out").string();
  req.realtime_setup = false;
  const ControllerMaker maker = [](const std::string&, const std::string&, const sim::RunSetup& s) {
    return std::unique_ptr<control::Controller>(std::make_unique<testing::ActuatorPd>(s.nominal.geometry));
  };
  experiment::RunOutcome out;
  std::string what;
  try {
    out = experiment::run(req, maker, experiment::default_backends());
  } catch (const std::exception& e) {
    what = e.what();
  }
  server.request_stop();
  box.join();
  ASSERT_TRUE(what.empty()) << what;
  EXPECT_EQ(out.backend, server.address());
  EXPECT_GT(out.stats.cycles, 100u);
  EXPECT_TRUE(out.reason == StopReason::kDuration || out.reason == StopReason::kFault) << to_string(out.reason);
  EXPECT_GT(server.stats().commands, out.stats.cycles / 2) << "the loop's commands went to the box";
  EXPECT_TRUE(fs::exists(out.log_path));
  // The link's counters are in the outcome and in summary.json, and agree with what the box did.
  ASSERT_TRUE(out.link.has_value());
  // The box was stopped right after the run: it may not have taken the last few datagrams.
  EXPECT_GE(out.link->commands_sent, server.stats().commands);
  EXPECT_LE(out.link->commands_sent, server.stats().commands + 5);
  EXPECT_LE(out.link->measurements, server.stats().frames_sent);
  EXPECT_GT(out.link->delivered, 0u);
  EXPECT_LE(out.link->delivered, out.link->measurements) << "only received frames are delivered";
  std::ifstream sf(out.summary_path);
  const nlohmann::json j = nlohmann::json::parse(sf);
  ASSERT_TRUE(j.contains("link")) << j.dump();
  EXPECT_EQ(j["link"]["commands_sent"].get<std::uint64_t>(), out.link->commands_sent);
  EXPECT_EQ(j["link"]["lost"].get<std::uint64_t>(), out.link->lost);
  EXPECT_EQ(j["link"]["measurements"].get<std::uint64_t>(), out.link->measurements);
  EXPECT_EQ(j["link"]["rejected"].get<std::uint64_t>(), 0u);
  EXPECT_EQ(j["link"]["foreign_session"].get<std::uint64_t>(), out.link->foreign_session);
  EXPECT_EQ(j["link"]["session_ended"].get<std::uint64_t>(), out.link->session_ended);
  EXPECT_EQ(j["hardware"]["reads"].get<std::uint64_t>(), out.health.reads);
  EXPECT_EQ(j["hardware"]["stale_reads"].get<std::uint64_t>(), out.health.stale_reads);

  // A bad address is refused before anything moves.
  req.backend = "udp://127.0.0.1:0";
  req.out_dir = (dir / "out2").string();
  EXPECT_THROW(experiment::run(req, maker, experiment::default_backends()), std::exception);
  fs::remove_all(dir);
}

// ---- the command line -------------------------------------------------------------------------------------------

TEST(ServeSimCommand, ServesAClientAndReportsItsCounters) {
  const std::string cli = SOFTANKLE_CLI;
  if (cli.empty()) GTEST_SKIP() << "the command line is not built";
  const std::string cmd = cli + " serve-sim --port 0 --duration-s 1.5 --loss 0.1 --seed 4 --json --no-rt";
  FILE* p = ::popen(cmd.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char line[4096];
  ASSERT_NE(std::fgets(line, sizeof line, p), nullptr);
  const std::string first = line;
  const auto at = first.find("udp://127.0.0.1:");
  ASSERT_NE(at, std::string::npos) << first;
  const int port = std::atoi(first.c_str() + at + 16);
  ASSERT_GT(port, 0) << first;

  UdpBackend hw(client_options(static_cast<std::uint16_t>(port), 1e-3));
  ASSERT_TRUE(hw.configure()) << hw.error();
  ASSERT_TRUE(hw.activate()) << hw.error();
  Measurements m;
  int fresh = 0;
  for (int k = 0; k < 1500 && fresh < 150; ++k) {  // at most 1500 reads of at most 0.6 ms: within the 1.5 s served
    fresh += hw.read(&m) ? 1 : 0;
    hw.write(volts(1.2, 1.2, 1.2));
  }
  hw.shutdown();
  std::string rest;
  while (std::fgets(line, sizeof line, p) != nullptr) rest = line;
  const int status = ::pclose(p);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  const nlohmann::json j = nlohmann::json::parse(rest);
  EXPECT_EQ(j["hellos"].get<int>(), 1);
  EXPECT_EQ(j["address"].get<std::string>(), "udp://127.0.0.1:" + std::to_string(port));
  EXPECT_GT(j["commands"].get<int>(), 50);
  // Frames, not rates: a slow build's box ticks late (and catches the plant up), but every tick's frame is either
  // sent or dropped, and the client never sees more than the box sent or dropped.
  EXPECT_EQ(j["frames_sent"].get<std::uint64_t>() + j["dropped"].get<std::uint64_t>(), j["ticks"].get<std::uint64_t>());
  EXPECT_GT(fresh, 0);
  EXPECT_LE(hw.link().measurements, j["frames_sent"].get<std::uint64_t>());
  EXPECT_LE(hw.link().lost, j["dropped"].get<std::uint64_t>()) << j.dump();
}

TEST(ServeSimCommand, BadArgumentsExitWithTwo) {
  const std::string cli = SOFTANKLE_CLI;
  if (cli.empty()) GTEST_SKIP() << "the command line is not built";
  for (const char* args : {" serve-sim", " serve-sim --port 0 --loss 2", " serve-sim --port 70000",
                           " serve-sim --port 0 --delay-ticks -1"}) {
    const int status = std::system((cli + args + " >/dev/null 2>&1").c_str());
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << args;
  }
}

// --cpu N pins the box's serving thread (with or without --no-rt); a CPU this process may not use is refused with
// exit 2 before anything is served.
TEST(ServeSimCommand, CpuPinsTheServingThreadAndRefusesACpuOutOfReach) {
  const std::string cli = SOFTANKLE_CLI;
  if (cli.empty()) GTEST_SKIP() << "the command line is not built";
  const std::vector<int> cpus = thread_cpus();
  if (cpus.size() < 2) GTEST_SKIP() << "one CPU: --cpu must leave another";
  const int cpu = cpus.back();
  const std::string base = cli + " serve-sim --no-rt --port 0 --duration-s 0.2 --json";
  FILE* p = ::popen((base + " --cpu " + std::to_string(cpu) + " 2>/dev/null").c_str(), "r");
  ASSERT_NE(p, nullptr);
  char line[8192];
  std::string last;
  while (std::fgets(line, sizeof line, p) != nullptr) last = line;
  const int status = ::pclose(p);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << "no client came: " << status;
  const nlohmann::json j = nlohmann::json::parse(last);
  EXPECT_EQ(j["cpu"].get<int>(), cpu) << last;
  EXPECT_FALSE(j["served"].get<bool>());

  FILE* q = ::popen((base + " 2>/dev/null").c_str(), "r");
  ASSERT_NE(q, nullptr);
  while (std::fgets(line, sizeof line, q) != nullptr) last = line;
  ::pclose(q);
  EXPECT_EQ(nlohmann::json::parse(last)["cpu"].get<int>(), -1) << "not pinned unless asked: " << last;

  FILE* r = ::popen((base + " --cpu 4095 2>&1").c_str(), "r");
  ASSERT_NE(r, nullptr);
  std::string out;
  while (std::fgets(line, sizeof line, r) != nullptr) out += line;
  const int refused = ::pclose(r);
  EXPECT_TRUE(WIFEXITED(refused) && WEXITSTATUS(refused) == 2) << out;
  EXPECT_NE(out.find("--cpu"), std::string::npos) << out;
  EXPECT_EQ(out.find("waiting for a client"), std::string::npos) << "nothing served: " << out;
}

}  // namespace
}  // namespace softankle::runtime
