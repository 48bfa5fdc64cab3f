#pragma once
// Metrics of the paper's experiments (docs/experiments.md, EXPERIMENTS.md): tracking errors (ME, AE, RMSD) and the
// Table 7 percentages, step-response figures, per-phase disturbance figures, a chattering index, and a sine fit for
// the frequency sweep. Everything here is a pure function of signals; outside the real-time path.
#include <array>
#include <cmath>
#include <limits>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "softankle/runtime/record.hpp"

namespace softankle::experiment {

// ---------------------------------------------------------------------------------------------------------------
// Tracking errors

/// ME = max |e|, AE = mean |e|, RMSD = sqrt(mean e^2) of one signal. Empty input gives zeros.
struct ErrorStats {
  double me = 0.0;
  double ae = 0.0;
  double rmsd = 0.0;
};
ErrorStats error_stats(std::span<const double> error);

/// ME, AE and RMSD of a signal fed one sample at a time (what error_stats() computes, in the same order).
struct ErrorAccumulator {
  double me = 0.0, sum_abs = 0.0, sum_sq = 0.0;
  std::uint64_t n = 0;
  void add(double e) noexcept;
  ErrorStats stats() const noexcept;
};

inline constexpr double kNoFit = std::numeric_limits<double>::quiet_NaN();

struct TrackingMetrics {
  std::array<double, 3> actuator_me_mm{}, actuator_ae_mm{}, actuator_rmsd_mm{};
  std::array<double, 2> angle_me_deg{}, angle_ae_deg{}, angle_rmsd_deg{};
  /// Peak-to-peak range of the desired angles over the same rows [deg] (as desired_range_deg()); Table 7 divides ME
  /// and AE by it.
  std::array<double, 2> desired_range_deg{};
  /// A sine's frequency response over the same rows, when the accumulator was given the sine's frequency (else
  /// NaN): the fitted amplitude of q over that of q_d per axis [-], and the phase of q_d minus that of q, in
  /// (-180, 180] [deg] (the frequency sweep's figures).
  std::array<double, 2> amplitude_ratio{kNoFit, kNoFit}, phase_lag_deg{kNoFit, kNoFit};
  double from_s = 0.0, to_s = 0.0;
  std::size_t samples = 0;
};

/// Metrics of the measured angles and actuator positions against the desired ones over [from_s, to_s), of the rows
/// the controller drove (runtime::controlled(): the protective stop and the supervisor's ramp-down left out).
TrackingMetrics tracking_metrics(std::span<const runtime::LogRecord> rows, double from_s, double to_s);

/// The same, one record at a time and without keeping any (a run's metrics on the fly).
/// The normal equations of the least-squares fit y(t) ~ c + a sin(2 pi f t) + b cos(2 pi f t) of N signals at one
/// frequency, summed one sample at a time (fit_sine's, in the same order of operations).
template <std::size_t N>
struct SineFitSums {
  double w = 0.0;  ///< 2 pi f [rad/s]
  double s11 = 0, s1s = 0, s1c = 0, sss = 0, ssc = 0, scc = 0;
  std::array<double, N> b1{}, bs{}, bc{};
  void add(double t, const std::array<double, N>& y) noexcept {
    const double sn = std::sin(w * t), cs = std::cos(w * t);
    s11 += 1.0;
    s1s += sn;
    s1c += cs;
    sss += sn * sn;
    ssc += sn * cs;
    scc += cs * cs;
    for (std::size_t i = 0; i < N; ++i) {
      b1[i] += y[i];
      bs[i] += y[i] * sn;
      bc[i] += y[i] * cs;
    }
  }
};
struct SineFit;
/// Solves the normal equations for signal i; a zero fit when there are fewer than 3 samples or they are singular.
SineFit solve_sine_fit(double s11, double s1s, double s1c, double sss, double ssc, double scc, double b1, double bs,
                       double bc);

class TrackingAccumulator {
 public:
  TrackingAccumulator(double from_s, double to_s) noexcept;
  /// Also fits q_d and q of each axis to a sine of `sine_frequency_hz` over the window, time counted from
  /// `sine_origin_s` (the amplitude ratio and phase lag of TrackingMetrics).
  TrackingAccumulator(double from_s, double to_s, double sine_frequency_hz, double sine_origin_s) noexcept;
  void add(const runtime::LogRecord& r) noexcept;
  TrackingMetrics metrics() const noexcept;

 private:
  double from_s_, to_s_;
  std::array<ErrorAccumulator, 5> err_{};  // x1..x3 [mm], theta, phi [deg]
  std::array<double, 2> qd_lo_{}, qd_hi_{};  // desired angles' extremes [deg]
  bool fit_ = false;
  double origin_s_ = 0.0;
  SineFitSums<4> sine_{};  // q_d theta, q_d phi, q theta, q phi [rad]
};

/// A record sink that computes a run's tracking metrics on the fly and keeps no rows (a study's task).
class TrackingMetricsSink final : public runtime::RecordSink {
 public:
  TrackingMetricsSink(double from_s, double to_s) noexcept : acc_(from_s, to_s) {}
  TrackingMetricsSink(double from_s, double to_s, double sine_frequency_hz, double sine_origin_s) noexcept
      : acc_(from_s, to_s, sine_frequency_hz, sine_origin_s) {}
  void record(const runtime::LogRecord& r) noexcept override { acc_.add(r); }
  TrackingMetrics metrics() const noexcept { return acc_.metrics(); }

 private:
  TrackingAccumulator acc_;
};

/// max - min of a signal; 0 for an empty one.
double peak_to_peak(std::span<const double> x);

/// Peak-to-peak range of the desired angles [theta, phi] over [from_s, to_s) [deg].
std::array<double, 2> desired_range_deg(std::span<const runtime::LogRecord> rows, double from_s, double to_s);

/// Table 7's figures of a set of runs: ME and AE of each angle divided by that angle's desired peak-to-peak range
/// (in %), and the RMSD [deg]; the worst over the runs and both axes, and the mean over them. Axes whose range is
/// not positive are left out (their percentage is undefined).
struct PercentMetrics {
  double me_pct = 0.0, ae_pct = 0.0, rmsd_deg = 0.0;                  ///< worst
  double mean_me_pct = 0.0, mean_ae_pct = 0.0, mean_rmsd_deg = 0.0;   ///< mean over runs and axes
  std::size_t terms = 0;                                              ///< run-axis pairs counted
};
PercentMetrics percent_metrics(std::span<const TrackingMetrics> runs, std::span<const std::array<double, 2>> range_deg);

// ---------------------------------------------------------------------------------------------------------------
// Step response

struct StepOptions {
  double delay_fraction = 0.10;  ///< delay: time to reach this fraction of the step [-]
  double band_fraction = 0.05;   ///< response time: the band is +- this fraction of band_reference [-]
  double band_reference = 0.0;   ///< size the band is a fraction of (signal units); <= 0: the signal's own |step|
  double steady_window_s = 5.0;  ///< steady-state max error: over the last this many seconds [s]
};

struct StepMetrics {
  double delay_s = 0.0;          ///< from the step to the first sample at delay_fraction of the step [s]
  double response_time_s = 0.0;  ///< from the step until the signal enters the band and stays in it [s]
  double first_in_band_s = 0.0;  ///< from the step to the first sample inside the band [s] (time to the end if none):
                                 ///< for a controller that chatters across the band's edge, the time to get there
  double overshoot = 0.0;        ///< largest excursion beyond the target in the step's direction, >= 0 (signal units)
  double steady_max_error = 0.0; ///< max |y - y1| over the steady window (signal units)
  double band = 0.0;             ///< half-width of the band used (signal units)
  bool reached = false;          ///< delay threshold reached (else delay_s = time to the end)
  bool settled = false;          ///< in the band at the end (else response_time_s = time to the end)
  bool entered = false;          ///< some sample after the step was inside the band (else first_in_band_s = to the end)
};

/// Step figures of a signal y(t) (t increasing) that should jump from y0 to y1 at t_step.
StepMetrics step_metrics(std::span<const double> t, std::span<const double> y, double t_step, double y0, double y1,
                         const StepOptions& options = {});

// ---------------------------------------------------------------------------------------------------------------
// Sudden resistance (per phase)

struct PhaseMetrics {
  double max_error = 0.0;        ///< max |e| over [onset, end) (signal units)
  double recovery_time_s = 0.0;  ///< from the onset until |e| is within the band and stays there to the end [s]
  bool recovered = false;        ///< within the band at the end (else recovery_time_s = end - onset)
};

/// Phase figures of an error signal e(t) over [onset_s, end_s): |e| is compared with `band` (> 0).
PhaseMetrics phase_metrics(std::span<const double> t, std::span<const double> error, double onset_s, double end_s,
                           double band);

/// 100 (to - from) / from [%]; NaN when from is 0 or either value is not finite.
double percent_change(double from, double to);

// ---------------------------------------------------------------------------------------------------------------
// Chattering

/// Mean |x[k+1] - 2 x[k] + x[k-1]| (0 for fewer than 3 samples).
double mean_abs_second_difference(std::span<const double> x);

/// Mean-square power of x (mean removed) in the frequencies above cutoff_hz, x sampled every dt_s: Hann-windowed,
/// zero-padded FFT, normalised so that a sine of amplitude A above the cutoff gives A^2 / 2.
double high_frequency_power(std::span<const double> x, double dt_s, double cutoff_hz);

struct ChatteringIndex {
  std::array<double, 3> valve_second_difference_v{};    ///< mean |second difference| of each valve voltage [V]
  std::array<double, 3> pressure_hf_power_bar2{};       ///< power > cutoff of each pressure command [bar^2]
  double mean_valve_second_difference_v = 0.0;          ///< mean over the three valves [V]
  double mean_pressure_hf_power_bar2 = 0.0;             ///< mean over the three valves [bar^2]
};

/// Chattering of the valve commands over [from_s, to_s): lower is better.
ChatteringIndex chattering_index(std::span<const runtime::LogRecord> rows, double from_s, double to_s,
                                 double cutoff_hz = 5.0);

// ---------------------------------------------------------------------------------------------------------------
// Sine fit and agreement of two signals

/// Least-squares y(t) ~ c + a sin(2 pi f t) + b cos(2 pi f t): amplitude sqrt(a^2 + b^2), phase atan2(b, a)
/// (y = c + amplitude sin(2 pi f t + phase)).
struct SineFit {
  double amplitude = 0.0;
  double phase_rad = 0.0;
  double offset = 0.0;
};
SineFit fit_sine(std::span<const double> t, std::span<const double> y, double frequency_hz);

/// Pearson correlation of two equally long signals (0 when either is constant or they are empty).
double correlation(std::span<const double> x, std::span<const double> y);

/// Least-squares slope of y on x (mean removed): how much of x is in y (0 when x is constant).
double regression_gain(std::span<const double> x, std::span<const double> y);

}  // namespace softankle::experiment
