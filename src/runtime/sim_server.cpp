#include "softankle/runtime/sim_server.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "clock.hpp"

namespace softankle::runtime {

namespace {

using detail::to_timespec;
std::int64_t now_ns() noexcept { return detail::monotonic_ns(); }

constexpr int kMaxDrain = detail::kUdpMaxDrain;
constexpr std::size_t kRxBuffer = detail::kUdpRxBuffer;
constexpr int kMaxDelayTicks = 1000;
constexpr std::uint32_t kMaxSessionTicks = 1'000'000;

bool is_loopback(const sockaddr_in& a) noexcept { return (ntohl(a.sin_addr.s_addr) >> 24) == 127u; }
static_assert(sizeof(sockaddr_in) <= 16, "the client's address is kept in 16 bytes");

}  // namespace

void validate(const LinkImpairment& im) {
  if (!(0.0 <= im.loss_probability && im.loss_probability <= 1.0)) {
    throw std::invalid_argument("loss probability " + std::to_string(im.loss_probability) + ": accepted 0 to 1");
  }
  if (!(0.0 <= im.reorder_probability && im.reorder_probability <= 1.0)) {
    throw std::invalid_argument("reorder probability " + std::to_string(im.reorder_probability) +
                                ": accepted 0 to 1");
  }
  if (!(0 <= im.delay_ticks && im.delay_ticks <= kMaxDelayTicks)) {
    throw std::invalid_argument("delay " + std::to_string(im.delay_ticks) + " ticks: accepted 0 to " +
                                std::to_string(kMaxDelayTicks));
  }
}

SimServer::SimServer(const sim::RunSetup& setup, const SimServerOptions& options)
    : options_(options), key_(options.key.get()), impairment_(options.impairment), rng_(options.impairment.seed) {
  validate(options_.impairment);
  init_link_crypto();  // session ids are drawn on the ticking thread
  if (!(options_.duration_s > 0.0)) {
    throw std::invalid_argument("serve duration " + std::to_string(options_.duration_s) + " s: must be positive");
  }
  if (options_.max_catch_up_ticks < 1) throw std::invalid_argument("max_catch_up_ticks must be at least 1");
  if (!(options_.hold_ticks <= options_.session_timeout_ticks && options_.session_timeout_ticks <= kMaxSessionTicks)) {
    throw std::invalid_argument("session timeout " + std::to_string(options_.session_timeout_ticks) +
                                " ticks: accepted " + std::to_string(options_.hold_ticks) + " (the hold) to " +
                                std::to_string(kMaxSessionTicks));
  }
  // The box's own clock decides when the plant advances: one period per tick, on a simulated clock of its own.
  robot_ = std::make_unique<SimBackend>(setup, plant_clock_);
  period_s_ = robot_->period_s();
  if (!robot_->configure() || !robot_->activate()) {
    throw std::invalid_argument(std::string("the simulated robot could not be brought up: ") + robot_->error());
  }
  queue_.resize(static_cast<std::size_t>(impairment_.delay_ticks) + 4);
}

SimServer::~SimServer() {
  if (fd_ >= 0) ::close(fd_);
}

bool SimServer::open(std::string* error) {
  if (fd_ >= 0) return true;
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd_ < 0) {
    *error = std::string("serve-sim: cannot open a socket: ") + std::strerror(errno);
    return false;
  }
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(options_.port);
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    *error = "serve-sim: cannot listen on 127.0.0.1:" + std::to_string(options_.port) + ": " + std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    return false;
  }
  socklen_t len = sizeof a;
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
  return true;
}

std::string SimServer::address() const { return "udp://127.0.0.1:" + std::to_string(port_); }

void SimServer::set_impairment(const LinkImpairment& im) {
  validate(im);
  const std::size_t need = static_cast<std::size_t>(im.delay_ticks) + 4;
  if (queue_.size() < need) queue_.resize(need);
  if (im.seed != impairment_.seed) rng_.reseed(im.seed);
  impairment_ = im;
}

SimServerStats SimServer::stats() const noexcept {
  const auto get = [](const std::atomic<std::uint64_t>& c) { return c.load(std::memory_order_relaxed); };
  SimServerStats s;
  s.ticks = get(counters_.ticks);
  s.plant_periods = get(counters_.plant_periods);
  s.late_ticks = get(counters_.late_ticks);
  s.max_tick_late_ns = get(counters_.max_tick_late_ns);
  s.frames_sent = get(counters_.frames_sent);
  s.dropped = get(counters_.dropped);
  s.delayed = get(counters_.delayed);
  s.reordered = get(counters_.reordered);
  s.send_failures = get(counters_.send_failures);
  s.hellos = get(counters_.hellos);
  s.sessions = get(counters_.sessions);
  s.session_timeouts = get(counters_.session_timeouts);
  s.commands = get(counters_.commands);
  s.stale_commands = get(counters_.stale_commands);
  s.rejected = get(counters_.rejected);
  for (std::size_t i = 0; i < s.rejected_by_status.size(); ++i) s.rejected_by_status[i] = get(counters_.by_status[i]);
  s.hello_refused = get(counters_.hello_refused);
  s.foreign_rejected = get(counters_.foreign_rejected);
  s.expired_rejected = get(counters_.expired_rejected);
  s.discarded = get(counters_.discarded);
  s.holding_ticks = get(counters_.holding_ticks);
  s.vented_ticks = get(counters_.vented_ticks);
  s.last_command_seq = get(counters_.last_command_seq);
  s.queued = get(counters_.queued);
  return s;
}

// ---- receiving --------------------------------------------------------------------------------------------------

void SimServer::receive() noexcept {
  if (fd_ < 0) return;
  std::array<std::uint8_t, kRxBuffer> buf;
  for (int k = 0; k < kMaxDrain; ++k) {
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t r = ::recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT | MSG_TRUNC,
                                 reinterpret_cast<sockaddr*>(&from), &len);
    if (r < 0) {
      if (errno == EINTR) continue;
      return;  // EAGAIN, or an error report of an earlier send (e.g. the client went away)
    }
    const auto real = static_cast<std::size_t>(r);
    handle(buf.data(), std::min(real, buf.size()), real, &from, static_cast<unsigned>(len));
  }
}

void SimServer::handle(const std::uint8_t* data, std::size_t size, std::size_t real_size, const void* from,
                       unsigned from_len) noexcept {
  Frame f;
  const FrameStatus st = real_size > size ? FrameStatus::kTooLong
                                          : decode_frame(std::span<const std::uint8_t>(data, size), &f, key_);
  if (st != FrameStatus::kOk) {
    bump(counters_.by_status[static_cast<std::size_t>(st)]);
    bump(counters_.rejected);
    return;
  }
  if (from_len != sizeof(sockaddr_in)) {
    bump(counters_.rejected);
    return;
  }
  sockaddr_in src{};
  std::memcpy(&src, from, sizeof src);
  const bool from_client = session_ != SessionState::kNone && client_len_ == from_len &&
                           std::memcmp(client_addr_.data(), &src, sizeof src) == 0;
  if (f.type == FrameType::kHello) {
    if (!is_loopback(src)) {
      bump(counters_.hello_refused);
      bump(counters_.rejected);
      return;
    }
    if (session_ == SessionState::kLive) {
      if (from_client && f.hello.nonce == client_nonce_) {  // the client again: its ack was lost
        bump(counters_.hellos);
        send_ack(f.sequence);
        return;
      }
      bump(counters_.hello_refused);  // another sender, or the client's socket with another nonce
      bump(counters_.rejected);
      return;
    }
    open_session(from, from_len, f.hello.nonce);  // none yet, or the last one timed out (and the box vented)
    send_ack(f.sequence);
    return;
  }
  if (f.type != FrameType::kCommand) {
    bump(counters_.rejected);
    return;
  }
  if (!from_client || f.session != session_id_) {
    bump(counters_.foreign_rejected);
    bump(counters_.rejected);
    return;
  }
  if (session_ == SessionState::kEnded) {  // never resumed, whatever the sequence number
    bump(counters_.expired_rejected);
    bump(counters_.rejected);
    return;
  }
  if (f.sequence <= applied_seq_) {
    bump(counters_.stale_commands);
    return;
  }
  bump(counters_.commands);
  applied_seq_ = f.sequence;
  newest_cmd_ = f.command;
  new_command_ = true;
  have_command_ = true;
}

void SimServer::open_session(const void* from, unsigned from_len, std::uint64_t nonce) noexcept {
  // Its commands count from 1; the plant goes on as it is (vented, if a session ended before).
  std::uint64_t id = random_nonzero_u64();
  while (id == session_id_) id = random_nonzero_u64();
  session_id_ = id;
  client_nonce_ = nonce;
  std::memcpy(client_addr_.data(), from, from_len);
  client_len_ = from_len;
  session_ = SessionState::kLive;
  applied_seq_ = 0;
  have_command_ = false;
  new_command_ = false;
  ticks_without_ = 0;
  // Frames made for an earlier session are not the new client's.
  std::uint64_t gone = 0;
  for (std::size_t i = 0; i < queued_; ++i) gone += queue_[i].size > 0 ? 1 : 0;
  queued_ = 0;
  holding_frame_ = false;
  if (gone > 0) bump(counters_.discarded, gone);
  counters_.queued.store(0, std::memory_order_relaxed);
  bump(counters_.sessions);
  bump(counters_.hellos);
}

void SimServer::send_ack(std::uint64_t hello_sequence) noexcept {
  Frame a;
  a.type = FrameType::kAck;
  a.sequence = hello_sequence;
  a.timestamp_ns = protocol_clock_ns();
  a.session = session_id_;
  a.ack.period_ns = static_cast<std::uint32_t>(std::llround(period_s_ * 1e9));
  a.ack.hold_ticks = options_.hold_ticks;
  a.ack.next_sequence = next_seq_;
  a.ack.nonce = client_nonce_;
  std::array<std::uint8_t, kMaxFrameSize> buf;
  std::size_t n = 0;
  if (encode_frame(a, buf, &n, key_) != FrameStatus::kOk || !send_bytes(buf.data(), n)) {
    bump(counters_.send_failures);
  }
}

bool SimServer::send_bytes(const std::uint8_t* data, std::size_t size) noexcept {
  const ssize_t r = ::sendto(fd_, data, size, MSG_DONTWAIT | MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(client_addr_.data()), client_len_);
  return r == static_cast<ssize_t>(size);
}

bool SimServer::receive_for(double timeout_s) noexcept {
  if (fd_ < 0) return false;
  pollfd p{fd_, POLLIN, 0};
  const timespec ts = to_timespec(static_cast<std::int64_t>(std::clamp(timeout_s, 0.0, 3600.0) * 1e9));
  if (::ppoll(&p, 1, &ts, nullptr) <= 0) return false;
  receive();
  return true;
}

bool SimServer::wait_for_client(double timeout_s) {
  if (fd_ < 0) return false;
  const double t_end = static_cast<double>(now_ns()) * 1e-9 + timeout_s;  // inf stays inf
  while (!has_client() && !stop_.load(std::memory_order_relaxed)) {
    const double left = t_end - static_cast<double>(now_ns()) * 1e-9;
    if (!(left > 0.0)) break;
    receive_for(std::min(left, 0.05));
  }
  return has_client();
}

// ---- one tick ---------------------------------------------------------------------------------------------------

void SimServer::tick(int plant_periods) noexcept {
  receive();
  // 1. the command of this tick
  if (new_command_) {
    ticks_without_ = 0;
    new_command_ = false;
  } else {
    ++ticks_without_;
  }
  std::uint32_t flags = 0;
  ValveCommand cmd = vent_command();
  if (session_ == SessionState::kLive && ticks_without_ > options_.session_timeout_ticks) {
    // The session times out: the box vents (it did since hold_ticks already), and takes no more of its commands.
    session_ = SessionState::kEnded;
    bump(counters_.session_timeouts);
  }
  if (session_ != SessionState::kLive) {
    flags |= kBoxVented | (session_ == SessionState::kEnded ? kBoxSessionEnded : 0u);
  } else if (!have_command_ || ticks_without_ > options_.hold_ticks) {
    flags |= kBoxVented;
  } else {
    cmd = newest_cmd_;
    if (ticks_without_ > 0) flags |= kBoxHolding;
    if (cmd.vent) flags |= kBoxVented;
  }
  if ((flags & kBoxHolding) != 0) bump(counters_.holding_ticks);
  if ((flags & kBoxVented) != 0) bump(counters_.vented_ticks);

  // 2. the plant (the first tick samples the robot as it stands)
  Frame f;
  f.type = FrameType::kMeasurement;
  Measurements& m = f.measurement.sample;
  if (first_tick_) {
    first_tick_ = false;
    robot_->read(&m);
  } else {
    const int n = std::clamp(plant_periods, 1, options_.max_catch_up_ticks);
    robot_->write(cmd);
    for (int k = 0; k < n; ++k) {
      plant_clock_.sleep_until_ns(plant_clock_.now_ns() + period_ns(period_s_));
      robot_->read(&m);
    }
    bump(counters_.plant_periods, static_cast<std::uint64_t>(n));
    if (n > 1) bump(counters_.late_ticks);
  }
  f.sequence = next_seq_++;
  f.timestamp_ns = protocol_clock_ns();
  f.session = session_id_;
  f.measurement.command_echo = applied_seq_;
  f.measurement.box_flags = flags;
  counters_.last_command_seq.store(applied_seq_, std::memory_order_relaxed);

  // 3. through the impairment into the queue (both draws every tick: the loss and reorder streams stay apart)
  const double u_loss = rng_.uniform();
  const double u_reorder = rng_.uniform();
  if (u_loss < impairment_.loss_probability) {
    bump(counters_.dropped);
  } else if (queued_ < queue_.size()) {
    Pending& p = queue_[queued_];
    p.sequence = f.sequence;
    p.due_tick = tick_ + static_cast<std::uint64_t>(impairment_.delay_ticks);
    p.held = false;
    if (!holding_frame_ && u_reorder < impairment_.reorder_probability) {
      p.held = true;
      ++p.due_tick;
      holding_frame_ = true;
    }
    if (encode_frame(f, p.bytes, &p.size, key_) == FrameStatus::kOk) {
      if (p.due_tick > tick_) bump(counters_.delayed);
      ++queued_;
    } else {
      bump(counters_.send_failures);  // a sample time that is not finite, or no session yet: nothing to send
      if (p.held) holding_frame_ = false;
    }
  } else {
    bump(counters_.send_failures);  // cannot happen: the queue holds delay + 4 frames
  }
  bump(counters_.ticks);
  send_due();
  counters_.queued.store(queued_, std::memory_order_relaxed);
  ++tick_;
}

void SimServer::send_due() noexcept {
  std::uint64_t max_sent = 0;
  // The frames due, in their order, the held one(s) after the others; then the queue is compacted.
  for (int pass = 0; pass < 2; ++pass) {
    for (std::size_t i = 0; i < queued_; ++i) {
      Pending& p = queue_[i];
      if (p.size == 0 || p.due_tick > tick_ || p.held != (pass == 1)) continue;
      if (session_ != SessionState::kNone && send_bytes(p.bytes.data(), p.size)) {
        bump(counters_.frames_sent);
        if (p.sequence < max_sent) bump(counters_.reordered);
        max_sent = std::max(max_sent, p.sequence);
      } else {
        bump(counters_.send_failures);
      }
      if (p.held) holding_frame_ = false;
      p.size = 0;  // sent (or failed): free
    }
  }
  std::size_t w = 0;
  for (std::size_t i = 0; i < queued_; ++i) {
    if (queue_[i].size == 0) continue;
    if (w != i) queue_[w] = queue_[i];
    ++w;
  }
  queued_ = w;
}

// ---- real time --------------------------------------------------------------------------------------------------

bool SimServer::serve() {
  if (fd_ < 0) return false;
  if (!wait_for_client(options_.duration_s)) return false;
  const auto period_ns = static_cast<std::int64_t>(std::llround(period_s_ * 1e9));
  const std::int64_t origin = now_ns();
  const double duration_ns = options_.duration_s * 1e9;
  std::uint64_t done = 0;  // periods accounted for since the origin
  tick(1);
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t next = origin + static_cast<std::int64_t>(done + 1) * period_ns;
    const timespec ts = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t now = now_ns();
    if (now > next) {
      const auto late = static_cast<std::uint64_t>(now - next);
      if (late > counters_.max_tick_late_ns.load(std::memory_order_relaxed)) {
        counters_.max_tick_late_ns.store(late, std::memory_order_relaxed);
      }
    }
    if (!(static_cast<double>(now - origin) < duration_ns)) break;
    const auto due = static_cast<std::uint64_t>((now - origin) / period_ns);
    const std::uint64_t n = std::min<std::uint64_t>(due > done ? due - done : 1,
                                                    static_cast<std::uint64_t>(options_.max_catch_up_ticks));
    done += n;
    tick(static_cast<int>(n));
  }
  return true;
}

}  // namespace softankle::runtime
