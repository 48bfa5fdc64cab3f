#include "softankle/runtime/udp_backend.hpp"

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

sockaddr_in loopback_address(const std::string& host, std::uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) != 1) throw std::invalid_argument("bad address " + host);
  return a;
}

}  // namespace

UdpEndpoint parse_udp_endpoint(const std::string& spec) {
  const std::string prefix = "udp://";
  const std::string form = "expected udp://127.0.0.1:PORT";
  if (spec.rfind(prefix, 0) != 0) throw std::invalid_argument("backend '" + spec + "': " + form);
  const std::string rest = spec.substr(prefix.size());
  const auto colon = rest.rfind(':');
  if (colon == std::string::npos || colon + 1 >= rest.size()) {
    throw std::invalid_argument("backend '" + spec + "': no port (" + form + ")");
  }
  const std::string host = rest.substr(0, colon);
  const std::string port_text = rest.substr(colon + 1);
  if (port_text.size() > 5 || !std::all_of(port_text.begin(), port_text.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    throw std::invalid_argument("backend '" + spec + "': port '" + port_text + "' is not a number in 1..65535");
  }
  const long port = std::stol(port_text);
  if (!(1 <= port && port <= 65535)) {
    throw std::invalid_argument("backend '" + spec + "': port " + port_text + " outside 1..65535");
  }
  UdpEndpoint e;
  e.port = static_cast<std::uint16_t>(port);
  if (host == "localhost") {
    e.host = "127.0.0.1";
  } else {
    in_addr a{};
    if (host.empty() || inet_pton(AF_INET, host.c_str(), &a) != 1) {
      throw std::invalid_argument("backend '" + spec + "': host '" + host + "' is not a dotted IPv4 address (" +
                                  form + ")");
    }
    if ((ntohl(a.s_addr) >> 24) != 127u) {
      throw std::invalid_argument("backend '" + spec + "': host " + host +
                                  " is not a loopback address; only 127.0.0.0/8 is accepted (docs/protocol.md)");
    }
    e.host = host;
  }
  return e;
}

UdpBackendSpec parse_udp_backend_spec(const std::string& spec) {
  UdpBackendSpec s;
  const auto q = spec.find('?');
  s.endpoint = parse_udp_endpoint(spec.substr(0, q));
  if (q == std::string::npos) return s;
  const std::string option = spec.substr(q + 1);
  const std::string key = "key=";
  if (option.rfind(key, 0) != 0 || option.size() == key.size()) {
    throw std::invalid_argument("backend '" + spec + "': '" + option +
                                "' is not an option of the udp backend (accepted: ?key=FILE)");
  }
  s.key_file = option.substr(key.size());
  return s;
}

std::unique_ptr<UdpBackend> make_udp_backend(const std::string& spec, double period_s) {
  const UdpBackendSpec s = parse_udp_backend_spec(spec);
  UdpBackendOptions o;
  o.endpoint = s.endpoint;
  o.period_s = period_s;
  if (!s.key_file.empty()) o.key = std::make_shared<const LinkKey>(load_link_key(s.key_file));
  return std::make_unique<UdpBackend>(o);
}

UdpBackend::UdpBackend(const UdpBackendOptions& options)
    : options_(options), sample_age_(1e-6, 0.02), key_(options.key.get()) {
  init_link_crypto();
  if (!(options_.period_s > 0.0 && options_.period_s <= 1.0)) {
    throw std::invalid_argument("udp backend: control period " + std::to_string(options_.period_s) +
                                " s outside (0, 1] s");
  }
  const double timeout = options_.receive_timeout_s > 0.0 ? options_.receive_timeout_s : 0.6 * options_.period_s;
  if (!(timeout < options_.period_s)) {
    throw std::invalid_argument("udp backend: receive timeout " + std::to_string(timeout) +
                                " s must be below the control period " + std::to_string(options_.period_s) + " s");
  }
  if (!(options_.connect_timeout_s > 0.0 && options_.hello_interval_s > 0.0)) {
    throw std::invalid_argument("udp backend: connect timeout and hello interval must be positive");
  }
  timeout_ns_ = static_cast<std::int64_t>(std::llround(timeout * 1e9));
  address_ = "udp://" + options_.endpoint.host + ":" + std::to_string(options_.endpoint.port);
  tracker_.reset();
}

UdpBackend::~UdpBackend() {
  shutdown();  // vents the box's valves (a last command frame), then closes the socket
  close_socket();
}

void UdpBackend::close_socket() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool UdpBackend::on_configure(std::string* error) {
  close_socket();
  link_ = UdpLinkStats{};
  sample_age_.clear();
  pending_fresh_ = false;
  first_sample_ = true;
  t0_s_ = 0.0;
  command_seq_ = 0;
  session_id_ = 0;
  session_ended_ = false;
  nonce_ = random_nonzero_u64();
  tracker_.reset();

  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd_ < 0) {
    *error = std::string("udp backend: cannot open a socket: ") + std::strerror(errno);
    return false;
  }
  const sockaddr_in local = loopback_address("127.0.0.1", 0);
  const sockaddr_in box = loopback_address(options_.endpoint.host, options_.endpoint.port);
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0 ||
      ::connect(fd_, reinterpret_cast<const sockaddr*>(&box), sizeof box) != 0) {
    *error = "udp backend: cannot connect a socket to " + address_ + ": " + std::strerror(errno);
    close_socket();
    return false;
  }

  const auto period_ns = static_cast<std::uint32_t>(std::llround(options_.period_s * 1e9));
  const std::int64_t deadline = now_ns() + static_cast<std::int64_t>(options_.connect_timeout_s * 1e9);
  const auto interval = static_cast<std::int64_t>(options_.hello_interval_s * 1e9);
  std::int64_t next_hello = now_ns();
  bool refused = false;
  bool acked = false;
  std::array<std::uint8_t, kRxBuffer> buf{};
  while (!acked && now_ns() < deadline) {
    if (now_ns() >= next_hello) {
      Frame h;
      h.type = FrameType::kHello;
      h.sequence = ++hello_seq_;
      h.timestamp_ns = protocol_clock_ns();
      h.hello.period_ns = period_ns;
      h.hello.nonce = nonce_;
      std::size_t n = 0;
      encode_frame(h, buf, &n, key_);
      if (::send(fd_, buf.data(), n, MSG_NOSIGNAL) < 0 && errno == ECONNREFUSED) refused = true;
      next_hello += interval;
    }
    pollfd p{fd_, POLLIN, 0};
    const timespec ts = to_timespec(std::max<std::int64_t>(0, std::min(next_hello, deadline) - now_ns()));
    if (::ppoll(&p, 1, &ts, nullptr) <= 0) continue;
    for (int k = 0; k < kMaxDrain && !acked; ++k) {
      const ssize_t r = ::recv(fd_, buf.data(), buf.size(), MSG_DONTWAIT | MSG_TRUNC);
      if (r < 0) {
        if (errno == ECONNREFUSED) refused = true;
        if (errno == EINTR) continue;
        break;
      }
      Frame f;
      const auto size = static_cast<std::size_t>(r);
      if (size > buf.size() ||
          decode_frame(std::span<const std::uint8_t>(buf.data(), size), &f, key_) != FrameStatus::kOk) {
        continue;
      }
      // Only the answer to this configure()'s hellos: an ack of an earlier one (replayed, or late) is not.
      if (f.type == FrameType::kAck && f.sequence <= hello_seq_ && f.ack.nonce == nonce_) {
        box_ = f.ack;
        session_id_ = f.session;
        acked = true;
      }
    }
  }
  if (!acked) {
    // A box answers nothing it refuses (a hello without the right MAC, of another version, or while another
    // client's session is live): all this end can say is what may be wrong.
    const std::string why =
        refused ? " (nothing listens on that port; is `softankle serve-sim` running?)"
                : std::string(" (is it serving another client? it answers none until that session has timed out; "
                              "does it require a key (") +
                      (key_ != nullptr ? "this end has one: the same file?" : "this end has none: --key FILE") +
                      ")? does it speak protocol version " + std::to_string(kProtocolVersion) + "?)";
    *error = "udp backend: no answer from the I/O box at " + address_ + " within " +
             std::to_string(options_.connect_timeout_s) + " s" + why;
    close_socket();
    return false;
  }
  const double box_period_s = box_.period_ns * 1e-9;
  if (std::fabs(box_period_s - options_.period_s) > 0.01 * options_.period_s) {
    *error = "udp backend: the I/O box at " + address_ + " runs at " + std::to_string(1.0 / box_period_s) +
             " Hz, the loop at " + std::to_string(1.0 / options_.period_s) + " Hz (give both the same rate)";
    close_socket();
    return false;
  }
  tracker_.reset(box_.next_sequence - 1);
  return true;
}

bool UdpBackend::on_activate(std::string* error) {
  if (!pending_fresh_ &&
      !wait_for_measurement(static_cast<std::int64_t>(options_.connect_timeout_s * 1e9))) {
    *error = "udp backend: the I/O box at " + address_ + " sends no measurements";
    return false;
  }
  return true;
}

bool UdpBackend::on_acknowledge(std::string* error) {
  if (session_ended_) {
    *error = "udp backend: the I/O box at " + address_ + " ended the session (no command reached it within its "
             "session timeout) and vented; it takes no more commands in it (configure again for a new session)";
    return false;
  }
  if (health().lost_cycles > 0) {
    *error = "udp backend: no fresh measurement from the I/O box at " + address_ + " in the last period";
    return false;
  }
  return true;
}

void UdpBackend::on_shutdown() { close_socket(); }

void UdpBackend::handle(const std::uint8_t* data, std::size_t size, std::size_t real_size) noexcept {
  ++link_.datagrams;
  Frame f;
  const FrameStatus st = real_size > size ? FrameStatus::kTooLong
                                          : decode_frame(std::span<const std::uint8_t>(data, size), &f, key_);
  if (st != FrameStatus::kOk) {
    ++link_.rejected;
    ++link_.rejected_by_status[static_cast<std::size_t>(st)];
    return;
  }
  if (f.session != session_id_) {  // an earlier session's, or not from the box
    ++link_.foreign_session;
    return;
  }
  switch (f.type) {
    case FrameType::kMeasurement: {
      const SequenceTracker::Arrival a = tracker_.accept(f.sequence);
      link_.measurements = tracker_.received();
      link_.lost = tracker_.lost();
      link_.reordered = tracker_.reordered();
      link_.duplicates = tracker_.duplicates();
      link_.too_old = tracker_.too_old();
      link_.newest_sequence = tracker_.newest();
      if (a == SequenceTracker::Arrival::kNewest) {
        if (pending_fresh_) ++link_.superseded;
        pending_ = f.measurement;
        pending_fresh_ = true;
        const std::uint64_t now = protocol_clock_ns();
        if (now >= f.timestamp_ns) sample_age_.add(static_cast<double>(now - f.timestamp_ns) * 1e-9);
      }
      break;
    }
    case FrameType::kAck: break;  // a late answer to a repeated hello
    case FrameType::kHello:
    case FrameType::kCommand: ++link_.unexpected; break;
  }
}

void UdpBackend::drain() noexcept {
  if (fd_ < 0) return;
  std::array<std::uint8_t, kRxBuffer> buf;
  for (int k = 0; k < kMaxDrain; ++k) {
    const ssize_t r = ::recv(fd_, buf.data(), buf.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (r < 0) {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) ++link_.receive_errors;
      return;
    }
    const auto real = static_cast<std::size_t>(r);
    handle(buf.data(), std::min(real, buf.size()), real);
  }
}

bool UdpBackend::wait_for_measurement(std::int64_t timeout_ns) noexcept {
  if (fd_ < 0) return false;
  const std::int64_t deadline = now_ns() + timeout_ns;
  while (!pending_fresh_) {
    const std::int64_t left = deadline - now_ns();
    if (left <= 0) return false;
    pollfd p{fd_, POLLIN, 0};
    const timespec ts = to_timespec(left);
    const int r = ::ppoll(&p, 1, &ts, nullptr);
    if (r < 0 && errno != EINTR) return false;
    if (r > 0) drain();
  }
  return true;
}

bool UdpBackend::on_read(Measurements* out) noexcept {
  drain();
  if (!pending_fresh_ && !wait_for_measurement(timeout_ns_)) {
    ++link_.timeouts;
    return false;
  }
  pending_fresh_ = false;
  if ((pending_.box_flags & kBoxSessionEnded) != 0) {  // the box vented and takes no more commands of this session
    session_ended_ = true;
    ++link_.session_ended;
    return false;
  }
  const std::uint64_t echo = pending_.command_echo;
  const std::uint64_t age = echo > 0 && echo <= command_seq_ ? command_seq_ - echo : 0;
  link_.last_age_cycles = static_cast<std::uint32_t>(std::min<std::uint64_t>(age, UINT32_MAX));
  link_.max_age_cycles = std::max(link_.max_age_cycles, link_.last_age_cycles);
  if (options_.stale_age_cycles > 0 && age > options_.stale_age_cycles) {
    ++link_.aged_out;
    return false;
  }
  if (age > options_.late_age_cycles) ++link_.late;
  if ((pending_.box_flags & kBoxHolding) != 0) ++link_.box_holding;
  if ((pending_.box_flags & kBoxVented) != 0) ++link_.box_vented;
  ++link_.delivered;
  if (first_sample_) {  // the loop's time 0
    first_sample_ = false;
    t0_s_ = pending_.sample.t_s;
  }
  *out = pending_.sample;
  out->t_s -= t0_s_;
  return true;
}

bool UdpBackend::on_write(const ValveCommand& cmd) noexcept {
  if (fd_ < 0) return false;
  Frame f;
  f.type = FrameType::kCommand;
  f.sequence = command_seq_ + 1;
  f.timestamp_ns = protocol_clock_ns();
  f.session = session_id_;
  f.command.vent = cmd.vent || !cmd.voltage_v.allFinite();
  f.command.voltage_v = f.command.vent ? Vec3::Zero() : cmd.voltage_v;
  std::array<std::uint8_t, kMaxFrameSize> buf;
  std::size_t n = 0;
  if (encode_frame(f, buf, &n, key_) != FrameStatus::kOk ||
      ::send(fd_, buf.data(), n, MSG_DONTWAIT | MSG_NOSIGNAL) != static_cast<ssize_t>(n)) {
    ++link_.send_failures;
    return false;
  }
  command_seq_ = f.sequence;
  ++link_.commands_sent;
  return true;
}

}  // namespace softankle::runtime
