#pragma once
// The robot behind an I/O box that speaks the frame protocol (protocol.hpp, docs/protocol.md) over UDP: the hardware
// interface's backend for `--backend udp://127.0.0.1:PORT`. `softankle serve-sim` (sim_server.hpp) is such a box,
// with the simulated robot inside.
//
//   configure(): opens a UDP socket connected to the box, sends hello (with a new random nonce) and waits for the
//                ack that echoes it (retrying), takes the session id the box gave, checks that the box runs at the
//                loop's control period.
//   activate():  waits until the box streams measurements (the valves only go live on a box that is talking).
//   read():      takes the newest measurement frame that has arrived; when none is waiting, waits for one for at
//                most the receive timeout (below the control period), then reports no fresh sample (the base class
//                counts lost_cycles, the supervisor's watchdog trips on them).
//                The sample's time is put on the loop's clock (docs/runtime.md): the first sample read after
//                configure() is time 0, later ones keep the box's time differences, so that the supervisor's
//                sample-age check (loop time - Measurements::t_s) sees a delay on the link (to within a period).
//   write():     sends one command frame (the vent is a flag of the frame); never blocks.
//   acknowledge(): refused while the last read got no fresh frame.
//
// Every frame sent carries the session id; a measurement of another session is refused (foreign_session), one the
// box flags session-ended is not used (session_ended: the box timed the session out and vented; only a new
// configure() opens another). With a key (UdpBackendOptions::key, or "?key=FILE" in the address) every frame in and
// out is tagged with HMAC-SHA256 (link_key.hpp); frames whose tag is wrong or missing are refused by status.
//
// Sequence numbers tell apart what arrived newest, what came after a newer frame (reordered, not used), twice
// (duplicate) or not at all (lost). The box echoes in each measurement the sequence number of the command it
// applied; the sample's age in control periods is the number of commands sent since then. A frame older than
// late_age_cycles is counted late; one older than stale_age_cycles is not used at all (as if lost).
//
// Only loopback addresses are accepted (127.0.0.0/8, or "localhost"): the link to a real box is to be a dedicated
// one, specified with the box (docs/protocol.md says what the protocol protects against, and what it does not).
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "softankle/runtime/hardware_interface.hpp"
#include "softankle/runtime/link_key.hpp"
#include "softankle/runtime/loop.hpp"
#include "softankle/runtime/protocol.hpp"

namespace softankle::runtime {

/// A parsed udp://HOST:PORT.
struct UdpEndpoint {
  std::string host = "127.0.0.1";  ///< dotted IPv4 in 127.0.0.0/8 ("localhost" is turned into 127.0.0.1)
  std::uint16_t port = 0;          ///< 1..65535
};
/// Parses "udp://HOST:PORT"; throws std::invalid_argument naming what is wrong (not udp://, no port, port out of
/// 1..65535, a host that is not a loopback IPv4 address).
UdpEndpoint parse_udp_endpoint(const std::string& spec);

/// A parsed --backend value "udp://HOST:PORT[?key=FILE]".
struct UdpBackendSpec {
  UdpEndpoint endpoint;
  std::string key_file;  ///< "" = no key
};
/// Parses "udp://HOST:PORT" with an optional "?key=FILE"; throws std::invalid_argument naming what is wrong.
UdpBackendSpec parse_udp_backend_spec(const std::string& spec);

struct UdpBackendOptions {
  UdpEndpoint endpoint;
  double period_s = 1e-3;             ///< the loop's control period; the box's (from its ack) must agree to 1 % [s]
  double receive_timeout_s = 0.0;     ///< longest wait in read(); 0: 0.6 of the period [s]
  double connect_timeout_s = 2.0;     ///< configure() / activate() give up after this [s]
  double hello_interval_s = 0.1;      ///< hello repeated this often until the ack [s]
  std::uint32_t late_age_cycles = 2;  ///< a sample older than this many periods is counted late [-]
  std::uint32_t stale_age_cycles = 20;  ///< a sample older than this is not used (0: any age is used) [-]
  std::shared_ptr<const LinkKey> key;   ///< tag and check every frame with it (none: zero tags)
};

/// What the link saw (the loop's thread; read between cycles or after the run).
struct UdpLinkStats {
  std::uint64_t datagrams = 0;         ///< datagrams received
  std::uint64_t measurements = 0;      ///< valid measurement frames of this session (received, incl. reordered)
  std::uint64_t delivered = 0;         ///< samples handed to the loop (fresh reads)
  std::uint64_t lost = 0;              ///< measurement sequence numbers never received (up to the newest)
  std::uint64_t reordered = 0;         ///< frames that came after a newer one (not used)
  std::uint64_t duplicates = 0;        ///< frames received twice (not used)
  std::uint64_t too_old = 0;           ///< frames too old to place (before the session, or beyond the window)
  std::uint64_t superseded = 0;        ///< frames replaced by a newer one before a read took them
  std::uint64_t late = 0;              ///< delivered samples older than late_age_cycles
  std::uint64_t aged_out = 0;          ///< samples older than stale_age_cycles (not used)
  std::uint64_t rejected = 0;          ///< datagrams that failed decoding (by status below)
  std::array<std::uint64_t, kFrameStatusCount> rejected_by_status{};
  std::uint64_t unexpected = 0;        ///< valid frames of a type the client does not expect (hello, command)
  std::uint64_t foreign_session = 0;   ///< valid frames with another session id than the ack gave (not used)
  std::uint64_t session_ended = 0;     ///< reads whose newest sample the box flagged session-ended (not used)
  std::uint64_t timeouts = 0;          ///< reads that waited the whole receive timeout for nothing
  std::uint64_t receive_errors = 0;    ///< recv() errors (e.g. nobody listening on the port)
  std::uint64_t commands_sent = 0;
  std::uint64_t send_failures = 0;
  std::uint64_t box_holding = 0;       ///< delivered samples for which the box held an old command
  std::uint64_t box_vented = 0;        ///< delivered samples for which the box vented
  std::uint64_t newest_sequence = 0;   ///< newest measurement sequence number received
  std::uint32_t last_age_cycles = 0;   ///< age of the last delivered sample [periods]
  std::uint32_t max_age_cycles = 0;    ///< largest age of a delivered sample [periods]
};

class UdpBackend final : public HardwareInterface {
 public:
  explicit UdpBackend(const UdpBackendOptions& options);
  ~UdpBackend() override;

  const char* name() const noexcept override { return "udp"; }
  /// "udp://HOST:PORT".
  const std::string& address() const noexcept { return address_; }
  const UdpBackendOptions& options() const noexcept { return options_; }
  const UdpLinkStats& link() const noexcept { return link_; }
  /// What the box said in its ack (valid after configure()).
  const AckPayload& box() const noexcept { return box_; }
  /// The session id the box gave in its ack (valid after configure()).
  std::uint64_t session_id() const noexcept { return session_id_; }
  /// The box's time of the first sample read since configure(), subtracted from every sample's time [s].
  double box_time_offset_s() const noexcept { return t0_s_; }
  /// For the supervisor's watchdog: the last read got a fresh frame / consecutive reads without one.
  bool comm_ok() const noexcept { return health().lost_cycles == 0 && health().reads > 0; }
  std::uint32_t lost_cycles() const noexcept { return health().lost_cycles; }
  /// Age in time of each newest measurement frame when a read took it from the socket: from the box making it to
  /// the client's drain, i.e. the transit plus the wait in the socket for the read (the phase between the box's
  /// clock and the loop's). Meaningful only when the box runs on the same machine (both timestamps are
  /// CLOCK_MONOTONIC), as serve-sim does.
  const DurationHistogram& sample_age_histogram() const noexcept { return sample_age_; }

 protected:
  bool on_configure(std::string* error) override;
  bool on_activate(std::string* error) override;
  bool on_acknowledge(std::string* error) override;
  void on_shutdown() override;
  bool on_read(Measurements* out) noexcept override;
  bool on_write(const ValveCommand& cmd) noexcept override;

 private:
  void close_socket() noexcept;
  /// Takes every datagram waiting; true when a new newest measurement is pending.
  void drain() noexcept;
  /// Waits up to `timeout_ns` for a new measurement; true when one is pending.
  bool wait_for_measurement(std::int64_t timeout_ns) noexcept;
  void handle(const std::uint8_t* data, std::size_t size, std::size_t real_size) noexcept;

  UdpBackendOptions options_;
  std::string address_;
  int fd_ = -1;
  AckPayload box_;
  SequenceTracker tracker_;
  UdpLinkStats link_;
  DurationHistogram sample_age_;
  MeasurementPayload pending_;
  bool pending_fresh_ = false;
  bool first_sample_ = true;
  double t0_s_ = 0.0;
  std::uint64_t command_seq_ = 0;
  std::uint64_t hello_seq_ = 0;
  std::uint64_t nonce_ = 0;       // of this configure()'s hellos
  std::uint64_t session_id_ = 0;  // from the ack
  bool session_ended_ = false;    // the box said so
  const LinkKey* key_ = nullptr;  // options_.key's
  std::int64_t timeout_ns_ = 0;
};

/// The backend for a --backend value "udp://HOST:PORT[?key=FILE]" driving a loop of period `period_s`; throws
/// std::invalid_argument for a malformed or non-loopback address, KeyFileError for a key file that cannot be used.
std::unique_ptr<UdpBackend> make_udp_backend(const std::string& spec, double period_s);

}  // namespace softankle::runtime
