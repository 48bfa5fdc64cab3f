#pragma once
// The simulated robot served over UDP as an I/O box would be (`softankle serve-sim`, docs/protocol.md): so that the
// runtime is tested across a real socket, with injectable loss, delay and reordering. It is the reference for a real
// box: what it does with sessions and senders is what docs/protocol.md requires of one.
//
// The box listens on 127.0.0.1:PORT. Sessions (docs/protocol.md, "Sessions"):
//   - A hello, when no session is live, opens one: the box binds it to the sender's address and port and to the
//     hello's nonce, draws a new random session id, and answers with an ack carrying both. Every later frame of the
//     session carries the id.
//   - While a session is live, every datagram from another sender, or with another session id, is refused and
//     counted (hello_refused, foreign_rejected); the client's own hello again (same address, port and nonce: its ack
//     was lost) is answered again with the same session; its hello with another nonce is refused too.
//   - Without a new command the box holds the last one for hold_ticks ticks, then vents (the session goes on: the
//     client's next command is taken). A session ends (times out) on the tick that finds no new command for more
//     than session_timeout_ticks ticks (>= hold_ticks: the box has vented by then), counted from the last command or
//     the hello. From then on the box takes no command of that session (expired_rejected), however new its sequence
//     number: a timed-out session is never resumed. The measurements go on to its client, flagged vented and
//     session-ended. Only then may a hello, from any sender, open a new session.
//   - With a key (SimServerOptions::key) every frame in and out is tagged with HMAC-SHA256; frames whose tag is
//     wrong or missing are refused and counted by status (rejected_by_status: bad-mac, no-mac).
// From the first hello on, every tick of its clock (the control period, on CLOCK_MONOTONIC with absolute
// deadlines), the box:
//   1. takes every datagram waiting: as above; the newest command of the session is kept, older ones are counted
//      stale and dropped;
//   2. applies the newest command if one came this tick; otherwise holds the last one for up to hold_ticks ticks,
//      then vents (and it vents before the first command); ends the session after session_timeout_ticks;
//   3. advances the plant one control period with it (the first tick only samples the robot as it stands) — the
//      simulated robot is the in-process one (SimBackend, simulated clock): same plant, same scenario events;
//   4. sends the measurement frame, through the impairment: dropped with probability `loss`, sent `delay_ticks`
//      ticks later, or held back by one tick so that it goes after the next frame (probability `reorder`), seeded.
// A tick that comes late (the server's thread was not scheduled in time) advances the plant by every period that
// passed (at most 50) and sends one frame: the robot moves on with the wall clock, as a real one would.
//
// tick() is noexcept and allocates nothing (the frames wait in a ring allocated once); tests drive it directly, in
// lock step with a client, over the real socket.
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "softankle/core/random.hpp"
#include "softankle/runtime/link_key.hpp"
#include "softankle/runtime/protocol.hpp"
#include "softankle/runtime/sim_backend.hpp"
#include "softankle/sim/scenario.hpp"

namespace softankle::runtime {

/// What the box does to the frames it sends (measurements; acks are never impaired).
struct LinkImpairment {
  double loss_probability = 0.0;     ///< each frame dropped with this probability, 0..1 [-]
  int delay_ticks = 0;               ///< every frame sent this many ticks after it was sampled, 0..1000 [ticks]
  double reorder_probability = 0.0;  ///< a frame held back one tick, sent after the next one, 0..1 [-]
  std::uint64_t seed = 1;            ///< of the loss and reorder draws
};
/// Throws std::invalid_argument when a value is out of its range (NaN included).
void validate(const LinkImpairment& impairment);

struct SimServerOptions {
  std::uint16_t port = 0;           ///< 0: any free port (port() tells which)
  LinkImpairment impairment;
  std::uint32_t hold_ticks = 20;    ///< ticks the last command is held without a new one, then the box vents
  /// Ticks without a new command after which the session ends (the box vented at hold_ticks already); at least
  /// hold_ticks. 1000 (1 s at 1 kHz) covers the client's set-up between its hello and its loop's first command.
  std::uint32_t session_timeout_ticks = 1000;
  double duration_s = std::numeric_limits<double>::infinity();  ///< serve() ends this long after the first hello
  int max_catch_up_ticks = 50;      ///< most periods one late tick advances the plant [-]
  std::shared_ptr<const LinkKey> key;  ///< tag and check every frame with it (none: frames carry a zero tag)
};

/// Counters of the box (any thread may read them while it serves).
struct SimServerStats {
  std::uint64_t ticks = 0;            ///< ticks done (frames sampled)
  std::uint64_t plant_periods = 0;      ///< control periods simulated
  std::uint64_t late_ticks = 0;       ///< ticks that advanced the plant more than one period
  std::uint64_t max_tick_late_ns = 0; ///< serve(): the latest wake-up of a tick after its deadline [ns]
  std::uint64_t frames_sent = 0;      ///< measurement frames sent
  std::uint64_t dropped = 0;          ///< frames dropped by the impairment
  std::uint64_t delayed = 0;          ///< frames sent after their own tick (delay or reordering)
  std::uint64_t reordered = 0;        ///< frames sent after a newer frame
  std::uint64_t send_failures = 0;
  std::uint64_t hellos = 0;           ///< hellos answered (those that opened a session, and a client's repeats)
  std::uint64_t sessions = 0;         ///< sessions opened
  std::uint64_t session_timeouts = 0; ///< sessions that ended for want of commands (session_timeout_ticks)
  std::uint64_t commands = 0;         ///< valid commands of the session received
  std::uint64_t stale_commands = 0;   ///< commands not newer than the one applied (late, reordered, repeated)
  std::uint64_t rejected = 0;         ///< every datagram refused: the four kinds below and an unexpected type
  std::array<std::uint64_t, kFrameStatusCount> rejected_by_status{};  ///< refused by decode_frame(), by status
  std::uint64_t hello_refused = 0;    ///< hellos refused: another session was live (or not from loopback)
  std::uint64_t foreign_rejected = 0; ///< commands from another sender or of another session than the live one
  std::uint64_t expired_rejected = 0; ///< commands of a session that had timed out
  std::uint64_t discarded = 0;        ///< frames of an ended session still queued when a new session opened
  std::uint64_t holding_ticks = 0;    ///< ticks that held an earlier command
  std::uint64_t vented_ticks = 0;     ///< ticks that vented (no command yet, none for hold_ticks, or a vent command)
  std::uint64_t last_command_seq = 0; ///< sequence number of the command applied last
  std::uint64_t queued = 0;           ///< frames made but not yet sent (delayed or held for reordering) when read
};

class SimServer {
 public:
  /// The robot of `setup` (the scenario's true robot, subject, seed, pose and events). Throws std::invalid_argument
  /// for options out of range.
  SimServer(const sim::RunSetup& setup, const SimServerOptions& options);
  ~SimServer();
  SimServer(const SimServer&) = delete;
  SimServer& operator=(const SimServer&) = delete;

  /// Binds 127.0.0.1:port. False with *error set when the port cannot be had.
  bool open(std::string* error);
  /// The bound port (after open()).
  std::uint16_t port() const noexcept { return port_; }
  /// "udp://127.0.0.1:PORT".
  std::string address() const;
  /// Control period of the robot [s].
  double period_s() const noexcept { return period_s_; }

  /// Handles datagrams (hellos acked, commands kept) until a client has said hello, or `timeout_s` passed, or
  /// request_stop(). True when there is a client.
  bool wait_for_client(double timeout_s);
  // The three below: on the ticking thread, or while nothing ticks.
  /// A session was opened (it may have ended since).
  bool has_client() const noexcept { return session_ != SessionState::kNone; }
  /// A session is open and has not timed out.
  bool session_live() const noexcept { return session_ == SessionState::kLive; }
  /// The present (or last) session's id; 0 before the first.
  std::uint64_t session_id() const noexcept { return session_id_; }
  /// Waits up to `timeout_s` for a datagram, then handles every one waiting as tick() would (hellos acked, the
  /// newest command kept for the next tick). True when one came.
  bool receive_for(double timeout_s) noexcept;

  /// One tick: datagrams in, command chosen, `plant_periods` (>= 1) periods simulated (none on the first tick),
  /// one measurement out through the impairment, due frames sent. Real-time safe.
  void tick(int plant_periods = 1) noexcept;

  /// Real time: waits for the first hello, then ticks at every deadline of the period until request_stop() or the
  /// duration (counted from the first hello; also the longest wait for it). Returns false if no client came.
  bool serve();
  /// From any thread or a signal handler.
  void request_stop() noexcept { stop_.store(true, std::memory_order_relaxed); }

  SimServerStats stats() const noexcept;
  /// Changes the impairment between ticks (on the ticking thread); frames already waiting keep their schedule.
  void set_impairment(const LinkImpairment& impairment);
  /// The simulated robot (truth for tests; read it only while nothing ticks).
  const SimBackend& robot() const noexcept { return *robot_; }

 private:
  struct Pending {
    std::uint64_t due_tick = 0;
    std::uint64_t sequence = 0;
    bool held = false;                // reordered: goes after the other frames due in the same tick
    std::size_t size = 0;
    std::array<std::uint8_t, kMaxFrameSize> bytes{};
  };
  struct Counters {
    std::atomic<std::uint64_t> ticks{0}, plant_periods{0}, late_ticks{0}, max_tick_late_ns{0}, frames_sent{0}, dropped{0}, delayed{0},
        reordered{0}, send_failures{0}, hellos{0}, sessions{0}, session_timeouts{0}, commands{0}, stale_commands{0},
        rejected{0}, hello_refused{0}, foreign_rejected{0}, expired_rejected{0}, discarded{0}, holding_ticks{0},
        vented_ticks{0}, last_command_seq{0}, queued{0};
    std::array<std::atomic<std::uint64_t>, kFrameStatusCount> by_status{};
  };
  enum class SessionState : std::uint8_t { kNone, kLive, kEnded };

  void receive() noexcept;
  void handle(const std::uint8_t* data, std::size_t size, std::size_t real_size, const void* from,
              unsigned from_len) noexcept;
  void send_ack(std::uint64_t hello_sequence) noexcept;
  void open_session(const void* from, unsigned from_len, std::uint64_t nonce) noexcept;
  void send_due() noexcept;
  bool send_bytes(const std::uint8_t* data, std::size_t size) noexcept;
  static void bump(std::atomic<std::uint64_t>& c, std::uint64_t n = 1) noexcept {
    c.store(c.load(std::memory_order_relaxed) + n, std::memory_order_relaxed);
  }

  SimServerOptions options_;
  SimulatedClock plant_clock_;  // the plant's time: one period per box tick (the box's wall clock decides ticks)
  std::unique_ptr<SimBackend> robot_;
  double period_s_ = 1e-3;
  int fd_ = -1;
  std::uint16_t port_ = 0;
  std::atomic<bool> stop_{false};

  // session
  SessionState session_ = SessionState::kNone;
  std::uint64_t session_id_ = 0;       // random, never 0, new for every session
  std::uint64_t client_nonce_ = 0;     // of the hello that opened it
  std::array<std::uint8_t, 16> client_addr_{};   // sockaddr_in of the client
  unsigned client_len_ = 0;
  bool first_tick_ = true;
  std::uint64_t tick_ = 0;             // ticks done
  std::uint64_t next_seq_ = 1;         // of the next measurement frame
  std::uint64_t applied_seq_ = 0;      // newest command of the session (applied or to apply)
  ValveCommand newest_cmd_;
  bool new_command_ = false;           // a newer command came since the last tick
  bool have_command_ = false;          // a command came in this session
  std::uint64_t ticks_without_ = 0;    // ticks since the last new command (or the hello)

  const LinkKey* key_ = nullptr;       // options_.key's

  // impairment
  LinkImpairment impairment_;
  Rng rng_;
  std::vector<Pending> queue_;         // FIFO, capacity fixed at construction / set_impairment
  std::size_t queued_ = 0;
  bool holding_frame_ = false;         // a reordered frame waits

  Counters counters_;
};

}  // namespace softankle::runtime
