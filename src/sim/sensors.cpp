#include "softankle/sim/sensors.hpp"

#include <cmath>
#include <limits>

namespace softankle::sim {

namespace {

constexpr const char* kChannelNames[kChannelCount] = {
    "theta",    "phi",     "actuator1", "actuator2", "actuator3", "pressure1", "pressure2", "pressure3",
    "force_x",  "force_y", "force_z",   "torque_x",  "torque_y",  "torque_z",  "supply"};

constexpr FaultKind kFaultKinds[] = {FaultKind::kNone,   FaultKind::kDropout, FaultKind::kStuck,
                                     FaultKind::kNaN,    FaultKind::kPosInf,  FaultKind::kNegInf,
                                     FaultKind::kSpike,  FaultKind::kDrift};

std::size_t index(Channel c) noexcept { return static_cast<std::size_t>(c); }

/// 2^bits as a double, for bits in [1, 62]; 1 otherwise (no quantisation steps to speak of).
double levels(int bits) noexcept {
  if (!(1 <= bits && bits <= 62)) return 1.0;
  return std::ldexp(1.0, bits);
}

}  // namespace

bool parse_channel(const std::string& name, Channel* out) {
  for (std::size_t i = 0; i < kChannelCount; ++i) {
    if (name == kChannelNames[i]) {
      *out = static_cast<Channel>(i);
      return true;
    }
  }
  return false;
}

bool parse_fault_kind(const std::string& name, FaultKind* out) {
  for (FaultKind k : kFaultKinds) {
    if (name == to_string(k)) {
      *out = k;
      return true;
    }
  }
  return false;
}

const char* to_string(Channel c) noexcept {
  const std::size_t i = index(c);
  return i < kChannelCount ? kChannelNames[i] : "unknown";
}

const char* to_string(FaultKind k) noexcept {
  switch (k) {
    case FaultKind::kNone: return "none";
    case FaultKind::kDropout: return "dropout";
    case FaultKind::kStuck: return "stuck";
    case FaultKind::kNaN: return "nan";
    case FaultKind::kPosInf: return "+inf";
    case FaultKind::kNegInf: return "-inf";
    case FaultKind::kSpike: return "spike";
    case FaultKind::kDrift: return "drift";
  }
  return "unknown";
}

bool fault_active(const SensorFault& f, double t) noexcept {
  if (!(t >= f.start_s)) return false;
  return f.duration_s <= 0.0 || t < f.start_s + f.duration_s;
}

double quantize(double v, double lsb, double lo, double hi) noexcept {
  if (!std::isfinite(v)) return v;
  if (lsb > 0.0) v = std::round(v / lsb) * lsb;
  if (v < lo) v = lo;
  if (v > hi) v = hi;
  return v;
}

double goniometer_lsb(const model::SensorParams& p) noexcept {
  return 2.0 * p.goniometer_range_rad / levels(p.goniometer_bits);
}

double displacement_lsb(const model::SensorParams& p) noexcept {
  return p.displacement_stroke_m / levels(p.displacement_bits);
}

void SensorState::reset(std::uint64_t seed) noexcept {
  rng.reseed(seed);
  faults = {};
  fault_count = 0;
  held = {};
  held_valid = {};
}

bool SensorState::add_fault(const SensorFault& f) noexcept {
  if (fault_count >= kMaxFaults) return false;
  faults[fault_count++] = f;
  return true;
}

void measure(const model::SensorParams& p, const SensorTruth& truth, double t, std::uint64_t sequence,
             SensorState* state, Measurements* out) noexcept {
  // One draw per channel per sample, always in channel order, so the stream does not depend on the faults.
  std::array<double, kChannelCount> noise{};
  for (double& n : noise) n = state->rng.normal();
  const double on = state->noise ? 1.0 : 0.0;

  std::array<double, kChannelCount> v{};
  const double g_lsb = goniometer_lsb(p);
  const double g_lo = -p.goniometer_range_rad;
  const double g_hi = p.goniometer_range_rad - g_lsb;  // two's-complement converter: one code short on top
  for (std::size_t i = 0; i < 2; ++i) {
    const double raw = truth.angles_rad[static_cast<Eigen::Index>(i)] + on * p.goniometer_noise_rad * noise[i];
    v[i] = quantize(raw, g_lsb, g_lo, g_hi);
  }
  const double d_lsb = displacement_lsb(p);
  const double d_half = 0.5 * p.displacement_stroke_m;  // home at mid-stroke
  for (std::size_t i = 0; i < 3; ++i) {
    const auto e = static_cast<Eigen::Index>(i);
    const std::size_t a = index(Channel::kActuator1) + i;
    v[a] = quantize(truth.actuator_m[e] + on * p.displacement_noise_m * noise[a], d_lsb, -d_half, d_half - d_lsb);
    const std::size_t pr = index(Channel::kPressure1) + i;
    v[pr] = truth.pressure_pa[e] + on * p.pressure_noise_pa * noise[pr];
    const std::size_t f = index(Channel::kForceX) + i;
    v[f] = truth.force_n[e] + on * p.force_noise_n * noise[f];
    const std::size_t tq = index(Channel::kTorqueX) + i;
    v[tq] = truth.torque_nm[e] + on * p.torque_noise_nm * noise[tq];
  }
  const std::size_t s = index(Channel::kSupply);
  v[s] = truth.supply_pa + on * p.pressure_noise_pa * noise[s];

  std::array<bool, kChannelCount> stuck_now{};
  const std::size_t n_faults = state->fault_count < SensorState::kMaxFaults ? state->fault_count
                                                                             : SensorState::kMaxFaults;
  for (std::size_t k = 0; k < n_faults; ++k) {
    const SensorFault& f = state->faults[k];
    const std::size_t c = index(f.channel);
    if (c >= kChannelCount || f.kind == FaultKind::kNone || !fault_active(f, t)) continue;
    switch (f.kind) {
      case FaultKind::kDropout: v[c] = 0.0; break;
      case FaultKind::kStuck:
        if (!state->held_valid[c]) {
          state->held[c] = v[c];
          state->held_valid[c] = true;
        }
        v[c] = state->held[c];
        stuck_now[c] = true;
        break;
      case FaultKind::kNaN: v[c] = std::numeric_limits<double>::quiet_NaN(); break;
      case FaultKind::kPosInf: v[c] = std::numeric_limits<double>::infinity(); break;
      case FaultKind::kNegInf: v[c] = -std::numeric_limits<double>::infinity(); break;
      case FaultKind::kSpike: v[c] += f.magnitude; break;
      case FaultKind::kDrift: v[c] += f.magnitude * (t - f.start_s); break;
      case FaultKind::kNone: break;
    }
  }
  for (std::size_t c = 0; c < kChannelCount; ++c) {
    if (!stuck_now[c]) state->held_valid[c] = false;  // a later stuck fault latches afresh
  }

  out->t_s = t;
  out->sequence = sequence;
  // The channels in order (the Channel enum), assigned directly.
  out->angles_rad = Vec2(v[index(Channel::kTheta)], v[index(Channel::kPhi)]);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto e = static_cast<Eigen::Index>(i);
    out->actuator_m[e] = v[index(Channel::kActuator1) + i];
    out->pressure_pa[e] = v[index(Channel::kPressure1) + i];
    out->force_n[e] = v[index(Channel::kForceX) + i];
    out->torque_nm[e] = v[index(Channel::kTorqueX) + i];
  }
  out->supply_pa = v[index(Channel::kSupply)];
}

double channel_value(const Measurements& m, Channel c) noexcept {
  switch (c) {
    case Channel::kTheta: return m.angles_rad[0];
    case Channel::kPhi: return m.angles_rad[1];
    case Channel::kActuator1: return m.actuator_m[0];
    case Channel::kActuator2: return m.actuator_m[1];
    case Channel::kActuator3: return m.actuator_m[2];
    case Channel::kPressure1: return m.pressure_pa[0];
    case Channel::kPressure2: return m.pressure_pa[1];
    case Channel::kPressure3: return m.pressure_pa[2];
    case Channel::kForceX: return m.force_n[0];
    case Channel::kForceY: return m.force_n[1];
    case Channel::kForceZ: return m.force_n[2];
    case Channel::kTorqueX: return m.torque_nm[0];
    case Channel::kTorqueY: return m.torque_nm[1];
    case Channel::kTorqueZ: return m.torque_nm[2];
    case Channel::kSupply: return m.supply_pa;
    case Channel::kCount: break;
  }
  return std::numeric_limits<double>::quiet_NaN();
}

void set_channel_value(Measurements* m, Channel c, double v) noexcept {
  switch (c) {
    case Channel::kTheta: m->angles_rad[0] = v; break;
    case Channel::kPhi: m->angles_rad[1] = v; break;
    case Channel::kActuator1: m->actuator_m[0] = v; break;
    case Channel::kActuator2: m->actuator_m[1] = v; break;
    case Channel::kActuator3: m->actuator_m[2] = v; break;
    case Channel::kPressure1: m->pressure_pa[0] = v; break;
    case Channel::kPressure2: m->pressure_pa[1] = v; break;
    case Channel::kPressure3: m->pressure_pa[2] = v; break;
    case Channel::kForceX: m->force_n[0] = v; break;
    case Channel::kForceY: m->force_n[1] = v; break;
    case Channel::kForceZ: m->force_n[2] = v; break;
    case Channel::kTorqueX: m->torque_nm[0] = v; break;
    case Channel::kTorqueY: m->torque_nm[1] = v; break;
    case Channel::kTorqueZ: m->torque_nm[2] = v; break;
    case Channel::kSupply: m->supply_pa = v; break;
    case Channel::kCount: break;
  }
}

}  // namespace softankle::sim
