#include "softankle/experiment/metrics.hpp"

#include "softankle/core/types.hpp"

#include <algorithm>
#include <cmath>
#include <Eigen/Dense>
#include <fftw3.h>

#include <mutex>
#include <limits>

namespace softankle::experiment {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool in_window(double t, double from_s, double to_s) { return t >= from_s && t < to_s; }

// FFTW's planner is not thread-safe (the experiments run in parallel); executing a plan is.
std::mutex& fftw_planner_mutex() {
  static std::mutex m;
  return m;
}

double mean_of(std::span<const double> x) {
  double s = 0.0;
  for (double v : x) s += v;
  return x.empty() ? 0.0 : s / static_cast<double>(x.size());
}
}  // namespace

ErrorStats error_stats(std::span<const double> e) {
  ErrorAccumulator acc;
  for (double x : e) acc.add(x);
  return acc.stats();
}

void ErrorAccumulator::add(double e) noexcept {
  const double a = std::abs(e);
  me = std::max(me, a);
  sum_abs += a;
  sum_sq += e * e;
  ++n;
}

ErrorStats ErrorAccumulator::stats() const noexcept {
  ErrorStats s;
  if (n == 0) return s;
  const auto k = static_cast<double>(n);
  s.me = me;
  s.ae = sum_abs / k;
  s.rmsd = std::sqrt(sum_sq / k);
  return s;
}

TrackingAccumulator::TrackingAccumulator(double from_s, double to_s) noexcept : from_s_(from_s), to_s_(to_s) {}

TrackingAccumulator::TrackingAccumulator(double from_s, double to_s, double sine_frequency_hz,
                                         double sine_origin_s) noexcept
    : from_s_(from_s), to_s_(to_s), fit_(sine_frequency_hz > 0.0), origin_s_(sine_origin_s) {
  sine_.w = 2.0 * kPi * sine_frequency_hz;
}

void TrackingAccumulator::add(const runtime::LogRecord& r) noexcept {
  if (!in_window(r.t_s, from_s_, to_s_) || !runtime::controlled(r)) return;
  for (std::size_t i = 0; i < 3; ++i) err_[i].add((r.x[i] - r.x_d[i]) * 1e3);
  for (std::size_t j = 0; j < 2; ++j) {
    err_[3 + j].add(rad2deg(r.q[j] - r.q_d[j]));
    const double qd = rad2deg(r.q_d[j]);
    if (err_[3 + j].n == 1) {
      qd_lo_[j] = qd_hi_[j] = qd;
    } else {
      qd_lo_[j] = std::min(qd_lo_[j], qd);
      qd_hi_[j] = std::max(qd_hi_[j], qd);
    }
  }
  if (fit_) sine_.add(r.t_s - origin_s_, {r.q_d[0], r.q_d[1], r.q[0], r.q[1]});
}

TrackingMetrics TrackingAccumulator::metrics() const noexcept {
  TrackingMetrics m;
  m.from_s = from_s_;
  m.to_s = to_s_;
  m.samples = static_cast<std::size_t>(err_[0].n);
  for (std::size_t i = 0; i < 3; ++i) {
    const ErrorStats s = err_[i].stats();
    m.actuator_me_mm[i] = s.me;
    m.actuator_ae_mm[i] = s.ae;
    m.actuator_rmsd_mm[i] = s.rmsd;
  }
  for (std::size_t j = 0; j < 2; ++j) {
    const ErrorStats s = err_[3 + j].stats();
    m.angle_me_deg[j] = s.me;
    m.angle_ae_deg[j] = s.ae;
    m.angle_rmsd_deg[j] = s.rmsd;
    m.desired_range_deg[j] = qd_hi_[j] - qd_lo_[j];
  }
  if (fit_ && sine_.s11 >= 3.0) {
    for (std::size_t j = 0; j < 2; ++j) {
      const auto& f = sine_;
      const SineFit fd = solve_sine_fit(f.s11, f.s1s, f.s1c, f.sss, f.ssc, f.scc, f.b1[j], f.bs[j], f.bc[j]);
      const SineFit fq = solve_sine_fit(f.s11, f.s1s, f.s1c, f.sss, f.ssc, f.scc, f.b1[2 + j], f.bs[2 + j], f.bc[2 + j]);
      m.amplitude_ratio[j] = fd.amplitude > 0.0 ? fq.amplitude / fd.amplitude : 0.0;
      double lag = rad2deg(fd.phase_rad - fq.phase_rad);
      while (lag > 180.0) lag -= 360.0;
      while (lag <= -180.0) lag += 360.0;
      m.phase_lag_deg[j] = lag;
    }
  }
  return m;
}

TrackingMetrics tracking_metrics(std::span<const runtime::LogRecord> rows, double from_s, double to_s) {
  TrackingAccumulator acc(from_s, to_s);
  for (const auto& r : rows) acc.add(r);
  return acc.metrics();
}

double peak_to_peak(std::span<const double> x) {
  if (x.empty()) return 0.0;
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  return *hi - *lo;
}

std::array<double, 2> desired_range_deg(std::span<const runtime::LogRecord> rows, double from_s, double to_s) {
  return tracking_metrics(rows, from_s, to_s).desired_range_deg;
}

PercentMetrics percent_metrics(std::span<const TrackingMetrics> runs, std::span<const std::array<double, 2>> range_deg) {
  PercentMetrics p;
  const std::size_t n = std::min(runs.size(), range_deg.size());
  for (std::size_t r = 0; r < n; ++r) {
    for (std::size_t j = 0; j < 2; ++j) {
      const double range = range_deg[r][j];
      if (!(range > 0.0)) continue;
      const double me = 100.0 * runs[r].angle_me_deg[j] / range;
      const double ae = 100.0 * runs[r].angle_ae_deg[j] / range;
      const double rmsd = runs[r].angle_rmsd_deg[j];
      p.me_pct = std::max(p.me_pct, me);
      p.ae_pct = std::max(p.ae_pct, ae);
      p.rmsd_deg = std::max(p.rmsd_deg, rmsd);
      p.mean_me_pct += me;
      p.mean_ae_pct += ae;
      p.mean_rmsd_deg += rmsd;
      ++p.terms;
    }
  }
  if (p.terms > 0) {
    const auto k = static_cast<double>(p.terms);
    p.mean_me_pct /= k;
    p.mean_ae_pct /= k;
    p.mean_rmsd_deg /= k;
  }
  return p;
}

StepMetrics step_metrics(std::span<const double> t, std::span<const double> y, double t_step, double y0, double y1,
                         const StepOptions& o) {
  StepMetrics m;
  const std::size_t n = std::min(t.size(), y.size());
  const double delta = y1 - y0;
  const double size = std::abs(delta);
  const double dir = delta >= 0.0 ? 1.0 : -1.0;
  m.band = o.band_fraction * (o.band_reference > 0.0 ? o.band_reference : size);
  if (n == 0) return m;
  const double t_end = t[n - 1];
  std::size_t first = n;
  for (std::size_t k = 0; k < n; ++k) {
    if (t[k] >= t_step) {
      first = k;
      break;
    }
  }
  if (first == n) return m;

  // Delay: the first sample at delay_fraction of the way.
  m.delay_s = t_end - t_step;
  for (std::size_t k = first; k < n; ++k) {
    if ((y[k] - y0) * dir >= o.delay_fraction * size) {
      m.delay_s = t[k] - t_step;
      m.reached = true;
      break;
    }
  }
  // First entry into the band.
  m.first_in_band_s = t_end - t_step;
  for (std::size_t k = first; k < n; ++k) {
    if (std::abs(y[k] - y1) <= m.band) {
      m.first_in_band_s = t[k] - t_step;
      m.entered = true;
      break;
    }
  }
  // Response time: the start of the final run of samples inside the band.
  std::size_t last_out = n;  // index of the last sample outside the band
  for (std::size_t k = n; k-- > first;) {
    if (!(std::abs(y[k] - y1) <= m.band)) {
      last_out = k;
      break;
    }
  }
  if (last_out == n) {
    m.response_time_s = 0.0;
    m.settled = true;
  } else if (last_out + 1 < n) {
    m.response_time_s = t[last_out + 1] - t_step;
    m.settled = true;
  } else {
    m.response_time_s = t_end - t_step;
    m.settled = false;
  }
  // Overshoot and steady-state error.
  for (std::size_t k = first; k < n; ++k) {
    m.overshoot = std::max(m.overshoot, (y[k] - y1) * dir);
    if (t[k] >= t_end - o.steady_window_s) m.steady_max_error = std::max(m.steady_max_error, std::abs(y[k] - y1));
  }
  return m;
}

PhaseMetrics phase_metrics(std::span<const double> t, std::span<const double> e, double onset_s, double end_s,
                           double band) {
  PhaseMetrics m;
  const std::size_t n = std::min(t.size(), e.size());
  std::size_t first = n, last = n;  // [first, last) inside the window
  for (std::size_t k = 0; k < n; ++k) {
    if (in_window(t[k], onset_s, end_s)) {
      if (first == n) first = k;
      last = k + 1;
    }
  }
  if (first == n) return m;
  for (std::size_t k = first; k < last; ++k) m.max_error = std::max(m.max_error, std::abs(e[k]));
  std::size_t last_out = last;
  for (std::size_t k = last; k-- > first;) {
    if (!(std::abs(e[k]) <= band)) {
      last_out = k;
      break;
    }
  }
  if (last_out == last) {
    m.recovery_time_s = 0.0;
    m.recovered = true;
  } else if (last_out + 1 < last) {
    m.recovery_time_s = t[last_out + 1] - onset_s;
    m.recovered = true;
  } else {
    m.recovery_time_s = end_s - onset_s;
    m.recovered = false;
  }
  return m;
}

double percent_change(double from, double to) {
  if (!(std::isfinite(from) && std::isfinite(to)) || from == 0.0) return kNaN;
  return 100.0 * (to - from) / from;
}

double mean_abs_second_difference(std::span<const double> x) {
  if (x.size() < 3) return 0.0;
  double s = 0.0;
  for (std::size_t k = 1; k + 1 < x.size(); ++k) s += std::abs(x[k + 1] - 2.0 * x[k] + x[k - 1]);
  return s / static_cast<double>(x.size() - 2);
}

double high_frequency_power(std::span<const double> x, double dt_s, double cutoff_hz) {
  const std::size_t n = x.size();
  if (n < 4 || !(dt_s > 0.0)) return 0.0;
  std::size_t m = 1;
  while (m < n) m <<= 1;
  const double mu = mean_of(x);
  // The Hann-windowed signal, zero-padded to m, through FFTW's real-input transform (bins 0 .. m/2).
  double* in = fftw_alloc_real(m);
  fftw_complex* out = fftw_alloc_complex(m / 2 + 1);
  fftw_plan plan = nullptr;
  {
    std::lock_guard<std::mutex> lock(fftw_planner_mutex());
    plan = fftw_plan_dft_r2c_1d(static_cast<int>(m), in, out, FFTW_ESTIMATE);
  }
  double sum_w2 = 0.0;
  for (std::size_t k = 0; k < n; ++k) {
    const double w = 0.5 - 0.5 * std::cos(2.0 * kPi * (static_cast<double>(k) + 0.5) / static_cast<double>(n));
    in[k] = (x[k] - mu) * w;
    sum_w2 += w * w;
  }
  std::fill(in + n, in + m, 0.0);
  fftw_execute(plan);
  // Parseval: sum over all m bins |X_k|^2 = m sum_n |x_n w_n|^2; mean power of x ~ sum |x w|^2 / sum w^2. The
  // bins above m/2 mirror those below: each bin 1 .. m/2-1 counts twice, the Nyquist bin once.
  const double df = 1.0 / (static_cast<double>(m) * dt_s);
  double p = 0.0;
  for (std::size_t k = 1; k <= m / 2; ++k) {
    if (!(static_cast<double>(k) * df > cutoff_hz)) continue;
    const double power = out[k][0] * out[k][0] + out[k][1] * out[k][1];
    p += k == m / 2 ? power : 2.0 * power;
  }
  {
    std::lock_guard<std::mutex> lock(fftw_planner_mutex());
    fftw_destroy_plan(plan);
  }
  fftw_free(out);
  fftw_free(in);
  return p / (static_cast<double>(m) * sum_w2);
}

ChatteringIndex chattering_index(std::span<const runtime::LogRecord> rows, double from_s, double to_s,
                                 double cutoff_hz) {
  ChatteringIndex c;
  std::array<std::vector<double>, 3> u, p;
  double t_first = 0.0, t_last = 0.0;
  std::size_t count = 0;
  for (const auto& r : rows) {
    if (!in_window(r.t_s, from_s, to_s) || !runtime::controlled(r)) continue;
    if (count == 0) t_first = r.t_s;
    t_last = r.t_s;
    ++count;
    for (std::size_t i = 0; i < 3; ++i) {
      u[i].push_back(r.u_ctrl[i]);
      p[i].push_back(pa2bar(r.p_cmd[i]));
    }
  }
  if (count < 4) return c;
  const double dt = (t_last - t_first) / static_cast<double>(count - 1);
  for (std::size_t i = 0; i < 3; ++i) {
    c.valve_second_difference_v[i] = mean_abs_second_difference(u[i]);
    c.pressure_hf_power_bar2[i] = high_frequency_power(p[i], dt, cutoff_hz);
    c.mean_valve_second_difference_v += c.valve_second_difference_v[i] / 3.0;
    c.mean_pressure_hf_power_bar2 += c.pressure_hf_power_bar2[i] / 3.0;
  }
  return c;
}

SineFit solve_sine_fit(double s11, double s1s, double s1c, double sss, double ssc, double scc, double b1, double bs,
                       double bc) {
  SineFit f;
  if (s11 < 3.0) return f;
  // Normal equations of [1, sin, cos] (3 x 3), solved by an LDL^T of the symmetric matrix.
  const Eigen::Matrix3d A{{s11, s1s, s1c}, {s1s, sss, ssc}, {s1c, ssc, scc}};
  const Eigen::Vector3d b{b1, bs, bc};
  const Eigen::Vector3d x = A.ldlt().solve(b);
  if (!x.allFinite()) return f;
  f.offset = x[0];
  f.amplitude = std::hypot(x[1], x[2]);
  f.phase_rad = std::atan2(x[2], x[1]);
  return f;
}

SineFit fit_sine(std::span<const double> t, std::span<const double> y, double frequency_hz) {
  const std::size_t n = std::min(t.size(), y.size());
  SineFitSums<1> sums;
  sums.w = 2.0 * kPi * frequency_hz;
  for (std::size_t k = 0; k < n; ++k) sums.add(t[k], {y[k]});
  return solve_sine_fit(sums.s11, sums.s1s, sums.s1c, sums.sss, sums.ssc, sums.scc, sums.b1[0], sums.bs[0],
                        sums.bc[0]);
}

double correlation(std::span<const double> x, std::span<const double> y) {
  const std::size_t n = std::min(x.size(), y.size());
  if (n < 2) return 0.0;
  const double mx = mean_of(x.first(n)), my = mean_of(y.first(n));
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t k = 0; k < n; ++k) {
    sxy += (x[k] - mx) * (y[k] - my);
    sxx += (x[k] - mx) * (x[k] - mx);
    syy += (y[k] - my) * (y[k] - my);
  }
  if (!(sxx > 0.0 && syy > 0.0)) return 0.0;
  return sxy / std::sqrt(sxx * syy);
}

double regression_gain(std::span<const double> x, std::span<const double> y) {
  const std::size_t n = std::min(x.size(), y.size());
  if (n < 2) return 0.0;
  const double mx = mean_of(x.first(n)), my = mean_of(y.first(n));
  double sxy = 0, sxx = 0;
  for (std::size_t k = 0; k < n; ++k) {
    sxy += (x[k] - mx) * (y[k] - my);
    sxx += (x[k] - mx) * (x[k] - mx);
  }
  return sxx > 0.0 ? sxy / sxx : 0.0;
}

}  // namespace softankle::experiment
