#include "softankle/runtime/loop.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <thread>

#include "clock.hpp"
#include "softankle/core/error.hpp"
#include "softankle/model/kinematics.hpp"

namespace softankle::runtime {

void LiveText::store(const char* text) noexcept {
  std::size_t n = 0;  // unchanged (the usual case, "" every cycle): nothing to write
  while (n + 1 < kCapacity && text[n] != '\0' && chars_[n].load(std::memory_order_relaxed) == text[n]) ++n;
  const bool text_ends = n + 1 >= kCapacity || text[n] == '\0';
  if (text_ends && chars_[n].load(std::memory_order_relaxed) == '\0') return;
  // No fences (ThreadSanitizer does not model them): each character is a release store, so that a reader that sees
  // it sees the odd version before it; the even version after them is a release store too.
  const std::uint32_t v = version_.load(std::memory_order_relaxed);
  version_.store(v + 1, std::memory_order_relaxed);  // odd: a store is under way
  std::size_t i = 0;
  for (; i + 1 < kCapacity && text[i] != '\0'; ++i) chars_[i].store(text[i], std::memory_order_release);
  chars_[i].store('\0', std::memory_order_release);
  version_.store(v + 2, std::memory_order_release);
}

std::string LiveText::load() const {
  for (;;) {
    const std::uint32_t v = version_.load(std::memory_order_acquire);
    if ((v & 1u) == 0) {
      std::string out;
      for (std::size_t i = 0; i < kCapacity; ++i) {
        const char c = chars_[i].load(std::memory_order_acquire);  // the version below is read after it
        if (c == '\0') break;
        out.push_back(c);
      }
      if (version_.load(std::memory_order_relaxed) == v) return out;
    }
    std::this_thread::yield();
  }
}

// ---- clocks -----------------------------------------------------------------------------------------------------

std::int64_t MonotonicClock::now_ns() noexcept { return detail::monotonic_ns(); }

void MonotonicClock::sleep_until_ns(std::int64_t deadline) noexcept {
  const timespec ts = detail::to_timespec(deadline);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

std::int64_t period_ns(double period_s) noexcept {
  const double ns = period_s * 1e9;
  if (!(ns >= 1.0)) return 1;
  if (!(ns < 9e18)) return static_cast<std::int64_t>(9e18);
  return static_cast<std::int64_t>(std::llround(ns));
}

namespace {
void copy_name(const char* src, std::array<char, 64>* dst) noexcept {
  std::size_t i = 0;
  if (src != nullptr) {
    for (; i + 1 < dst->size() && src[i] != '\0'; ++i) (*dst)[i] = src[i];
  }
  (*dst)[i] = '\0';
}

template <std::size_t N, typename V>
void put(std::array<double, N>* dst, const V& v) noexcept {
  for (std::size_t i = 0; i < N; ++i) (*dst)[i] = v[static_cast<Eigen::Index>(i)];
}
}  // namespace

// ---- histogram --------------------------------------------------------------------------------------------------

DurationHistogram::DurationHistogram(double bin_s, double max_s)
    : bin_s_(bin_s > 0.0 ? bin_s : 1e-7),
      bins_(static_cast<std::size_t>(std::max(1.0, std::ceil(max_s / bin_s_))) + 1, 0u) {}

void DurationHistogram::add(double d_s) noexcept {
  if (!(d_s >= 0.0)) d_s = 0.0;
  const double k = std::floor(d_s / bin_s_);
  const std::size_t last = bins_.size() - 1;
  const std::size_t i = k >= static_cast<double>(last) ? last : static_cast<std::size_t>(k);
  if (bins_[i] < UINT32_MAX) ++bins_[i];
  ++count_;
  max_ = std::max(max_, d_s);
}

void DurationHistogram::clear() noexcept {
  std::fill(bins_.begin(), bins_.end(), 0u);
  count_ = 0;
  max_ = 0.0;
}

double DurationHistogram::quantile(double q) const noexcept {
  if (count_ == 0) return 0.0;
  q = std::clamp(q, 0.0, 1.0);
  const auto target = static_cast<std::uint64_t>(std::ceil(q * static_cast<double>(count_)));
  std::uint64_t seen = 0;
  for (std::size_t i = 0; i < bins_.size(); ++i) {
    seen += bins_[i];
    if (seen >= std::max<std::uint64_t>(target, 1)) {
      return i + 1 == bins_.size() ? max_ : std::min(max_, static_cast<double>(i + 1) * bin_s_);
    }
  }
  return max_;
}

// ---- real-time setup --------------------------------------------------------------------------------------------

std::vector<int> thread_cpus() {
  cpu_set_t set;
  CPU_ZERO(&set);
  std::vector<int> out;
  if (pthread_getaffinity_np(pthread_self(), sizeof set, &set) != 0) return out;
  for (int c = 0; c < CPU_SETSIZE; ++c) {
    if (CPU_ISSET(c, &set)) out.push_back(c);
  }
  return out;
}

bool set_thread_cpus(const std::vector<int>& cpus) noexcept {
  cpu_set_t set;
  CPU_ZERO(&set);
  for (const int c : cpus) {
    if (c >= 0 && c < CPU_SETSIZE) CPU_SET(c, &set);
  }
  const int rc = pthread_setaffinity_np(pthread_self(), sizeof set, &set);
  if (rc != 0) errno = rc;
  return rc == 0;
}

namespace {
// The CPU a live CpuReservation keeps for the loop (-1: none): a thread started under it (a console's session) may
// still take it although its own mask leaves it out.
std::atomic<int> g_reserved_cpu{-1};
}  // namespace

void check_loop_cpu(int cpu, const std::string& option) {
  if (cpu == -1) return;
  std::vector<int> cpus = thread_cpus();
  if (cpu >= 0 && cpu == g_reserved_cpu.load() && std::find(cpus.begin(), cpus.end(), cpu) == cpus.end()) {
    cpus.insert(std::upper_bound(cpus.begin(), cpus.end(), cpu), cpu);
  }
  std::string list;
  for (const int c : cpus) list += (list.empty() ? "" : ", ") + std::to_string(c);
  const bool known = std::find(cpus.begin(), cpus.end(), cpu) != cpus.end();
  if (!known || cpus.size() < 2) {
    throw Error(Problem{"", option, std::to_string(cpu),
                        cpus.size() < 2 ? "a CPU of the loop's own, beside at least one for the other threads"
                                        : "one of the CPUs this process may use: " + list,
                        0,
                        cpus.size() < 2 ? "this process may use CPU " + list + " only: there is none to give the loop"
                                        : "not a CPU this process may use"});
  }
}

CpuReservation::CpuReservation(int cpu) {
  if (cpu < 0) return;
  check_loop_cpu(cpu);
  saved_ = thread_cpus();
  std::vector<int> rest;
  for (const int c : saved_) {
    if (c != cpu) rest.push_back(c);
  }
  if (rest.size() == saved_.size()) return;  // this thread is off it already (a reservation around this one)
  if (!set_thread_cpus(rest)) {
    throw Error(std::string("cannot keep the process's threads off CPU ") + std::to_string(cpu) + ": " +
                std::strerror(errno));
  }
  g_reserved_cpu.store(cpu);
  owner_ = true;
}

CpuReservation::~CpuReservation() {
  if (!saved_.empty()) set_thread_cpus(saved_);
  if (owner_) g_reserved_cpu.store(-1);
}

RealtimeSetup enable_realtime(bool lock_memory, int priority, int cpu) {
  RealtimeSetup r;
  std::string refused;
  if (cpu >= 0) {
    if (set_thread_cpus({cpu})) {
      r.cpu = cpu;
    } else {
      refused += "CPU " + std::to_string(cpu) + " refused (" + std::strerror(errno) + ")";
    }
  }
  if (lock_memory) {
    if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.memory_locked = true;
    } else {
      refused += std::string("mlockall refused (") + std::strerror(errno) +
                 "; needs CAP_IPC_LOCK or a larger RLIMIT_MEMLOCK, see `ulimit -l`)";
    }
  }
  if (priority > 0) {
    sched_param sp{};
    sp.sched_priority = std::clamp(priority, sched_get_priority_min(SCHED_FIFO), sched_get_priority_max(SCHED_FIFO));
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc == 0) {
      r.fifo = true;
      r.priority = sp.sched_priority;
    } else {
      if (!refused.empty()) refused += "; ";
      refused += "SCHED_FIFO priority " + std::to_string(sp.sched_priority) + " refused (" + std::strerror(rc) +
                 "; needs CAP_SYS_NICE or an rtprio limit, e.g. '@realtime - rtprio 90' in "
                 "/etc/security/limits.conf)";
    }
  }
  {  // pre-fault some stack so that the first cycles do not page-fault on it
    volatile char stack[64 * 1024];
    for (std::size_t i = 0; i < sizeof stack; i += 4096) stack[i] = 0;
  }
  if (refused.empty()) {
    r.message = std::string("real time: ") + (r.memory_locked ? "memory locked" : "memory not locked (not asked)") +
                ", " + (r.fifo ? "SCHED_FIFO priority " + std::to_string(r.priority) : "normal scheduling (not asked)") +
                (r.cpu >= 0 ? ", CPU " + std::to_string(r.cpu) + " to itself" : "");
  } else {
    r.message = "real time not available: " + refused +
                "; running on with what was granted (expect more jitter and overruns)";
  }
  return r;
}

void restore_normal_scheduling() noexcept {
  sched_param sp{};
  sp.sched_priority = 0;
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);
}

// ---- loop -------------------------------------------------------------------------------------------------------

const char* to_string(StopReason r) noexcept {
  switch (r) {
    case StopReason::kNone: return "running";
    case StopReason::kDuration: return "end of the run";
    case StopReason::kRequested: return "stop requested";
    case StopReason::kFault: return "fault";
    case StopReason::kNotReady: return "not prepared";
  }
  return "unknown";
}

Loop::Loop(const LoopConfig& config, Clock& clock, HardwareInterface& hw, control::Controller& controller,
           const SupervisorConfig& supervisor, const control::Trajectory* trajectory, RecordSink* sink,
           Estimator* estimator)
    : config_(config),
      clock_(clock),
      hw_(hw),
      controller_(controller),
      supervisor_(supervisor),
      trajectory_(trajectory),
      sink_(sink),
      estimator_(estimator),
      home_lengths_(model::home_lengths(config.geometry)),
      latency_(1e-7, config.collect_timing ? 0.02 : 1e-7),
      jitter_(1e-7, config.collect_timing ? 0.02 : 1e-7) {
  if (!(config_.period_s > 0.0)) config_.period_s = 1e-3;
  if (!(config_.stop_ramp_s >= 0.0)) config_.stop_ramp_s = 0.3;
  if (!(config_.reapproach_s >= 0.0)) config_.reapproach_s = 0.0;
  if (!(config_.pause_ramp_s > 0.0)) config_.pause_ramp_s = 0.5;
}

bool Loop::prepare(std::string* error) {
  if (hw_.state() == HardwareState::kUnconfigured && !hw_.configure()) {
    if (error != nullptr) *error = std::string("cannot configure the ") + hw_.name() + " backend: " + hw_.error();
    return false;
  }
  if (hw_.state() == HardwareState::kConfigured) {
    if (!hw_.activate()) {
      if (error != nullptr) *error = std::string("cannot activate the ") + hw_.name() + " backend: " + hw_.error();
      return false;
    }
    ++stats_.activations;
  }
  if (hw_.state() != HardwareState::kActive) {
    if (error != nullptr) *error = std::string("the ") + hw_.name() + " backend is " + to_string(hw_.state());
    return false;
  }
  prepared_ = true;
  return true;
}

void Loop::reset_stages(const Measurements& m) noexcept {
  controller_.reset(m);
  supervisor_.reset(m);
  hold_q_ = m.angles_rad.allFinite() ? m.angles_rad : Vec2::Zero();
}

void Loop::handle_requests() noexcept {
  // A plain load first: the locked exchange only when a request is there (most cycles have none).
  if (ack_request_.load(std::memory_order_relaxed) && ack_request_.exchange(false, std::memory_order_relaxed) &&
      fault_latched_) {
    bool ok = supervisor_.acknowledge();
    if (ok) ok = hw_.state() != HardwareState::kFaulted || hw_.acknowledge();
    if (ok) {
      fault_latched_ = false;
      fault_open_ = false;
      ++stats_.acknowledged;
    } else {
      ++stats_.acknowledge_refused;
    }
  }
  if (activate_request_.load(std::memory_order_relaxed) &&
      activate_request_.exchange(false, std::memory_order_relaxed) && !fault_latched_ && !stopping_ &&
      hw_.state() == HardwareState::kConfigured && hw_.activate()) {
    ++stats_.activations;
    first_cycle_ = true;  // reset the controller and the supervisor's histories from this cycle's sample
    reapproach_ = trajectory_ != nullptr && config_.reapproach_s > 0.0;
  }
}

void Loop::open_fault(double t, FaultCode rule, const char* text) noexcept {
  fault_open_ = true;
  ++stats_.detections;
  current_ = FaultEvent{};
  current_.rule = rule;
  copy_name(text, &current_.text);
  current_.detect_t_s = t;
  current_.detect_cycle = cycle_;
  FaultEvent& ev = stopping_ ? stats_.stop_fault : stats_.first_fault;
  if (!ev.any()) ev = current_;
}

void Loop::reference(double t, double dt) noexcept {
  // Pause: the path's time tau = t - lost runs at the rate r = 1 - smoothstep(pause progress), so the reference
  // slows along the planned path (never off it) and rests on it; qd = r dq/dtau, qdd = r^2 d2q/dtau2 + dr/dt dq/dtau.
  // Never paused: lost = 0 and tau = t exactly (bit-identical runs).
  const bool pause = pause_.load(std::memory_order_relaxed);
  double rate = 1.0, rate_dot = 0.0;
  if (pause || pause_s_ > 0.0) {
    const double step = std::isfinite(dt) && dt > 0.0 ? dt / config_.pause_ramp_s : 0.0;
    pause_s_ = std::clamp(pause_s_ + (pause ? step : -step), 0.0, 1.0);
    const double s = pause_s_;
    rate = 1.0 - s * s * (3.0 - 2.0 * s);
    const double ds = pause_s_ > 0.0 && pause_s_ < 1.0 ? (pause ? 1.0 : -1.0) / config_.pause_ramp_s : 0.0;
    rate_dot = -6.0 * s * (1.0 - s) * ds;
    if (std::isfinite(dt) && dt > 0.0) lost_s_ += (1.0 - rate) * dt;
  }
  live_.path_t_s.store(t - lost_s_, std::memory_order_relaxed);
  if (trajectory_ == nullptr) {
    ref_.q = hold_q_;
    ref_.qd.setZero();
    ref_.qdd.setZero();
    return;
  }
  trajectory_->evaluate(t - lost_s_, &ref_);
  if (rate < 1.0) {
    ref_.qdd = rate * rate * ref_.qdd + rate_dot * ref_.qd;
    ref_.qd *= rate;
  }
  if (reapproach_) {
    const double elapsed = t - reapproach_t0_;
    if (elapsed < config_.reapproach_s) {
      ref_ = control::blend_from_rest(reapproach_q0_, ref_, elapsed, config_.reapproach_s);
    } else {
      reapproach_ = false;
    }
  }
}

void Loop::cycle(double t, double dt) noexcept {
  if (finished_) return;
  const std::int64_t work_start = clock_.now_ns();
  if (script_ != nullptr) script_->on_cycle(t, *this);
  handle_requests();
  std::uint32_t flags = overran_ ? kLoopFlagOverrun : kLoopFlagNone;

  // 1. read
  const bool fresh = hw_.read(&raw_);
  if (!fresh) {
    flags |= kLoopFlagStale;
    ++stats_.stale_reads;
  }
  // 2. estimate
  if (estimator_ != nullptr) {
    if (first_cycle_) estimator_->reset(raw_);
    estimator_->update(raw_, dt, &meas_);
  } else {
    meas_ = raw_;
  }
  if (first_cycle_) {
    reset_stages(meas_);
    if (reapproach_) {
      reapproach_t0_ = t;
      reapproach_q0_ = hold_q_;
    }
    first_cycle_ = false;
  }
  // 3. control
  reference(t, dt);
  if (script_ != nullptr) script_->shape_reference(t, meas_, &ref_);
  if (reapproach_) flags |= kLoopFlagReapproach;
  if (pause_s_ > 0.0) flags |= kLoopFlagPaused;
  if (controller_.step(meas_, ref_, dt, &ctrl_) != Status::kOk) {
    ++stats_.controller_errors;
    flags |= kLoopFlagControllerError;
  }
  // protective stop: the ramp replaces the controller's command
  const bool requested = stop_request_.load(std::memory_order_relaxed);
  if (!stopping_ && (requested || !(t - lost_s_ + 1e-9 < config_.duration_s))) {
    stopping_ = true;
    stop_t_s_ = t;
    stats_.stop_started_s = t;
    const ValveCommand& last = hw_.last_written();
    stop_from_v_ = last.vent ? Vec3::Zero() : last.voltage_v;
    if (reason_ == StopReason::kNone) reason_ = requested ? StopReason::kRequested : StopReason::kDuration;
  }
  bool ramp_done = false;
  if (stopping_) {
    flags |= kLoopFlagStopping;
    // The vent goes out in the cycle due one period before stop_ramp_s, so that a cycle up to one period late
    // still vents within stop_ramp_s; the ramp reaches 0 V there.
    const double elapsed = t - stop_t_s_;
    const double ramp = std::max(0.0, config_.stop_ramp_s - config_.period_s);
    ramp_done = !(elapsed + 0.5 * config_.period_s < ramp);
    const double f = ramp_done ? 0.0 : std::clamp(1.0 - elapsed / ramp, 0.0, 1.0);
    stop_ctrl_ = ctrl_;  // the controller's own output stays in the record; the supervisor sees the ramp
    stop_ctrl_.command.voltage_v = stop_from_v_ * f;
    stop_ctrl_.command.vent = ramp_done;
  }
  // 4. supervisor
  const bool estop = estop_.load(std::memory_order_relaxed);
  if (estop) flags |= kLoopFlagEstop;
  const bool record_ok = sink_ == nullptr || sink_->healthy();
  const SupervisorInput in{meas_, ref_, stopping_ ? stop_ctrl_ : ctrl_, t, dt, estop, fresh,
                           hw_.health().lost_cycles, record_ok};
  ValveCommand cmd = supervisor_.check(in, &report_);
  if (stopping_) {  // the supervisor may lower the ramp, never raise it
    cmd.voltage_v = cmd.voltage_v.cwiseMin(stop_ctrl_.command.voltage_v);
    if (ramp_done) cmd = vent_command();
  }
  if (report_.state == SafetyState::kOk) {
    if ((report_.clipped & kClipRate) != 0u) ++stats_.clipped_cycles[0];
    if ((report_.clipped & kClipPressure) != 0u) ++stats_.clipped_cycles[1];
    if ((report_.clipped & kClipForce) != 0u) ++stats_.clipped_cycles[2];
    if (report_.held) ++stats_.held_cycles;
  }
  if (!fault_open_ && report_.state != SafetyState::kOk) {  // detected in this cycle
    open_fault(t, report_.fault, supervisor_.fault_text());
    flags |= kLoopFlagFaultDetected;
  }
  const bool hw_faulted = hw_.state() == HardwareState::kFaulted;
  if (!fault_latched_ && (report_.state == SafetyState::kVented || hw_faulted)) {
    fault_latched_ = true;
    fault_t_s_ = t;
    ++stats_.faults;
    flags |= kLoopFlagFaultLatched;
    if (!fault_open_) {  // the hardware faulted by itself: that is the detection
      open_fault(t, FaultCode::kNone, hw_.fault_reason());
      flags |= kLoopFlagFaultDetected;
    }
    if (!hw_faulted) hw_.fault(supervisor_.fault_text()[0] != '\0' ? supervisor_.fault_text() : "supervisor");
    if (!stopping_) reason_ = StopReason::kFault;
  }
  // 5. write
  if (!hw_.write(cmd)) {
    ++stats_.write_failures;
    flags |= kLoopFlagWriteFailed;
  }
  const ValveCommand& written = hw_.last_written();
  if (fault_latched_ && written.vent && fault_open_ && current_.vented_t_s < 0.0) {
    current_.vented_t_s = t;
    for (FaultEvent* ev : {&stats_.first_fault, &stats_.stop_fault}) {
      if (ev->any() && ev->detect_cycle == current_.detect_cycle) ev->vented_t_s = t;
    }
  }
  if ((ramp_done || fault_latched_) && written.vent && stats_.vented_at_s < 0.0) stats_.vented_at_s = t;
  if (stopping_ && (ramp_done || fault_latched_)) finished_ = true;
  if (fault_latched_ && config_.after_fault_s >= 0.0 &&
      !(t - fault_t_s_ + 0.5 * config_.period_s < config_.after_fault_s)) {
    finished_ = true;
  }
  // 6. record
  record(t, dt, written, flags);
  ++cycle_;
  ++stats_.cycles;
  if (!clock_.simulated()) {
    const double work_s = static_cast<double>(clock_.now_ns() - work_start) * 1e-9;
    stats_.max_work_s = std::max(stats_.max_work_s, work_s);
    stats_.total_work_s += work_s;
    work_.add(work_s);
  }
}

void Loop::record(double t, double dt, const ValveCommand& written, std::uint32_t flags) noexcept {
  LogRecord& r = record_;
  r.cycle = cycle_;
  r.t_s = t;
  r.sample_t_s = meas_.t_s;
  r.period_s = dt;
  r.latency_s = latency_s_;
  r.hw_state = static_cast<std::uint8_t>(hw_.state());
  r.safety_state = static_cast<std::uint8_t>(report_.state);
  r.vent = written.vent ? 1 : 0;
  r.loop_flags = flags;
  r.ctrl_flags = ctrl_.flags;
  r.clip_flags = report_.clipped;
  r.lost_cycles = hw_.health().lost_cycles;
  r.overruns = stats_.overruns;
  put(&r.q, meas_.angles_rad);
  put(&r.q_d, ref_.q);
  put(&r.x, meas_.actuator_m);
  put(&r.x_d, Vec3(home_lengths_ - model::wire_lengths(config_.geometry, ref_.q)));
  put(&r.p, meas_.pressure_pa);
  put(&r.u_ctrl, ctrl_.command.voltage_v);
  put(&r.u, written.voltage_v);
  put(&r.p_cmd, ctrl_.pressure_cmd_pa);
  put(&r.f_cmd, ctrl_.force_n);
  put(&r.s, ctrl_.s);
  put(&r.tau, ctrl_.tau);
  put(&r.tau_achieved, ctrl_.tau_achieved);
  put(&r.tau_d_hat, ctrl_.tau_d_hat);
  put(&r.beta_hat, ctrl_.beta_hat);
  r.has_truth = hw_.ground_truth(&truth_) ? 1 : 0;
  if (r.has_truth != 0) {
    put(&r.q_true, truth_.q_rad);
    put(&r.p_true, truth_.pressure_pa);
    put(&r.f_true, truth_.muscle_force_n);
    put(&r.tau_human, truth_.human_torque_nm);
    put(&r.tau_voluntary, truth_.voluntary_torque_nm);
    put(&r.tau_ext, truth_.external_torque_nm);
    r.f_ext = truth_.external_force_n;
  }
  const bool faulted = fault_open_ || hw_.state() == HardwareState::kFaulted;
  const char* fault = "";
  if (faulted) fault = supervisor_.fault_text()[0] != '\0' ? supervisor_.fault_text() : hw_.fault_reason();
  copy_name(fault, &r.fault);
  r.fault_t_s = faulted && fault_open_ ? current_.detect_t_s : -1.0;
  r.fault_cycle = faulted && fault_open_ ? current_.detect_cycle : 0;
  if (sink_ != nullptr) sink_->record(r);

  const double err = (meas_.angles_rad - ref_.q).cwiseAbs().maxCoeff();
  if (hw_.state() == HardwareState::kActive && !stopping_ && std::isfinite(err)) {
    stats_.max_abs_error_rad = std::max(stats_.max_abs_error_rad, err);
  }
  live_.t_s.store(t, std::memory_order_relaxed);
  live_.hw_state.store(r.hw_state, std::memory_order_relaxed);
  live_.safety_state.store(r.safety_state, std::memory_order_relaxed);
  live_.stopping.store(stopping_, std::memory_order_relaxed);
  live_.paused.store(pause_.load(std::memory_order_relaxed), std::memory_order_relaxed);
  live_.error_rad.store(err, std::memory_order_relaxed);
  live_.max_error_rad.store(stats_.max_abs_error_rad, std::memory_order_relaxed);
  for (int i = 0; i < 3; ++i) live_.p_pa[i].store(meas_.pressure_pa[i], std::memory_order_relaxed);
  live_.cycles.store(cycle_ + 1, std::memory_order_relaxed);
  live_.overruns.store(stats_.overruns, std::memory_order_relaxed);
  live_.fault.store(fault);
  if (cycle_ > 0) {
    stats_.min_period_s = std::min(stats_.min_period_s, dt);
    stats_.max_period_s = std::max(stats_.max_period_s, dt);
  }
}

StopReason Loop::run() {
  if (!prepared_) return StopReason::kNotReady;
  const std::int64_t period = period_ns(config_.period_s);
  const bool simulated = clock_.simulated();
  // The clock starts with the first cycle (t = 0 at the first read), whenever it gets the CPU.
  const std::int64_t start = clock_.now_ns();
  std::int64_t deadline = start;
  std::int64_t prev_wake = start;
  std::int64_t index = 0, prev_index = 0;  // deadlines since the start
  double prev_latency = 0.0, prev_t = 0.0;
  while (!finished_) {
    clock_.sleep_until_ns(deadline);
    const std::int64_t wake = clock_.now_ns();
    latency_s_ = static_cast<double>(std::max<std::int64_t>(0, wake - deadline)) * 1e-9;
    double t = 0.0, dt = config_.period_s;
    if (simulated) {
      // On time, t is exactly index x period (the same figures as t = k period); late, the latency adds on.
      t = static_cast<double>(index) * config_.period_s + latency_s_;
      if (cycle_ > 0) {
        dt = latency_s_ == 0.0 && prev_latency == 0.0
                 ? static_cast<double>(index - prev_index) * config_.period_s
                 : t - prev_t;
      }
    } else {
      t = static_cast<double>(wake - start) * 1e-9;
      if (cycle_ > 0) dt = static_cast<double>(wake - prev_wake) * 1e-9;
    }
    prev_wake = wake;
    prev_index = index;
    prev_latency = latency_s_;
    prev_t = t;
    const std::uint64_t before = cycle_;
    cycle(t, dt);
    if (!simulated && config_.collect_timing && before > 0) {
      latency_.add(latency_s_);
      jitter_.add(std::abs(dt - config_.period_s));
    }
    stats_.max_latency_s = std::max(stats_.max_latency_s, latency_s_);
    const std::int64_t end = clock_.now_ns();
    deadline += period;
    ++index;
    overran_ = end > deadline;
    if (overran_) {
      ++stats_.overruns;
      const std::int64_t missed = (end - deadline) / period;  // deadlines already past: skipped
      deadline += missed * period;
      index += missed;
      stats_.missed_deadlines += static_cast<std::uint64_t>(missed);
    }
  }
  if (work_.count() > 0) {
    stats_.median_work_s = work_.quantile(0.5);
    stats_.p99_work_s = work_.quantile(0.99);
  }
  if (hw_.state() == HardwareState::kActive) hw_.deactivate();
  return reason_;
}

}  // namespace softankle::runtime
