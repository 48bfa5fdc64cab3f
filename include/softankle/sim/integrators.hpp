#pragma once
// Integrators for fixed-size Eigen state vectors: fixed-step classical RK4 (the plant's default) and an adaptive
// Dormand-Prince 5(4) reference for accuracy tests. Header-only, allocation-free.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace softankle::sim {

template <int N>
using StateVec = Eigen::Matrix<double, N, 1>;

/// One classical Runge-Kutta step of x' = f(t, x).
template <int N, typename F>
StateVec<N> rk4_step(F&& f, double t, const StateVec<N>& x, double h) {
  const StateVec<N> k1 = f(t, x);
  const StateVec<N> k2 = f(t + 0.5 * h, StateVec<N>(x + 0.5 * h * k1));
  const StateVec<N> k3 = f(t + 0.5 * h, StateVec<N>(x + 0.5 * h * k2));
  const StateVec<N> k4 = f(t + h, StateVec<N>(x + h * k3));
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

/// The same step with the first stage k1 = f(t, x) already known (first same as last).
template <int N, typename F>
StateVec<N> rk4_step_given_k1(F&& f, double t, const StateVec<N>& x, double h, const StateVec<N>& k1) {
  const StateVec<N> k2 = f(t + 0.5 * h, StateVec<N>(x + 0.5 * h * k1));
  const StateVec<N> k3 = f(t + 0.5 * h, StateVec<N>(x + 0.5 * h * k2));
  const StateVec<N> k4 = f(t + h, StateVec<N>(x + h * k3));
  return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

struct AdaptiveOptions {
  double rel_tol = 1e-10;
  double abs_tol = 1e-12;
  double h_initial = 1e-4;
  double h_min = 1e-12;
  double h_max = 1e-2;
  long max_steps = 10'000'000;
};

struct AdaptiveReport {
  long accepted = 0;
  long rejected = 0;
  bool ok = true;
};

/// Integrates x' = f(t, x) from t0 to t1 with Dormand-Prince 5(4) and error control; returns x(t1).
template <int N, typename F>
StateVec<N> integrate_adaptive(F&& f, double t0, const StateVec<N>& x0, double t1, const AdaptiveOptions& opt = {},
                               AdaptiveReport* report = nullptr) {
  static constexpr double c2 = 1.0 / 5, c3 = 3.0 / 10, c4 = 4.0 / 5, c5 = 8.0 / 9;
  static constexpr double a21 = 1.0 / 5;
  static constexpr double a31 = 3.0 / 40, a32 = 9.0 / 40;
  static constexpr double a41 = 44.0 / 45, a42 = -56.0 / 15, a43 = 32.0 / 9;
  static constexpr double a51 = 19372.0 / 6561, a52 = -25360.0 / 2187, a53 = 64448.0 / 6561, a54 = -212.0 / 729;
  static constexpr double a61 = 9017.0 / 3168, a62 = -355.0 / 33, a63 = 46732.0 / 5247, a64 = 49.0 / 176,
                          a65 = -5103.0 / 18656;
  static constexpr double b1 = 35.0 / 384, b3 = 500.0 / 1113, b4 = 125.0 / 192, b5 = -2187.0 / 6784, b6 = 11.0 / 84;
  static constexpr double e1 = 71.0 / 57600, e3 = -71.0 / 16695, e4 = 71.0 / 1920, e5 = -17253.0 / 339200,
                          e6 = 22.0 / 525, e7 = -1.0 / 40;
  AdaptiveReport rep;
  StateVec<N> x = x0;
  double t = t0;
  double h = std::min(opt.h_initial, t1 - t0);
  StateVec<N> k1 = f(t, x);
  while (t < t1 && rep.accepted + rep.rejected < opt.max_steps) {
    h = std::min(h, t1 - t);
    const StateVec<N> k2 = f(t + c2 * h, StateVec<N>(x + h * a21 * k1));
    const StateVec<N> k3 = f(t + c3 * h, StateVec<N>(x + h * (a31 * k1 + a32 * k2)));
    const StateVec<N> k4 = f(t + c4 * h, StateVec<N>(x + h * (a41 * k1 + a42 * k2 + a43 * k3)));
    const StateVec<N> k5 = f(t + c5 * h, StateVec<N>(x + h * (a51 * k1 + a52 * k2 + a53 * k3 + a54 * k4)));
    const StateVec<N> k6 =
        f(t + h, StateVec<N>(x + h * (a61 * k1 + a62 * k2 + a63 * k3 + a64 * k4 + a65 * k5)));
    const StateVec<N> xn = x + h * (b1 * k1 + b3 * k3 + b4 * k4 + b5 * k5 + b6 * k6);
    const StateVec<N> k7 = f(t + h, xn);
    const StateVec<N> err = h * (e1 * k1 + e3 * k3 + e4 * k4 + e5 * k5 + e6 * k6 + e7 * k7);
    const StateVec<N> scale = (opt.abs_tol + opt.rel_tol * x.cwiseAbs().cwiseMax(xn.cwiseAbs()).array()).matrix();
    const double en = std::sqrt((err.cwiseQuotient(scale)).squaredNorm() / N);
    if (en <= 1.0 || h <= opt.h_min) {
      t += h;
      x = xn;
      k1 = k7;  // first-same-as-last
      ++rep.accepted;
    } else {
      ++rep.rejected;
    }
    const double fac = (en > 0.0) ? 0.9 * std::pow(en, -0.2) : 5.0;
    h = std::clamp(h * std::clamp(fac, 0.2, 5.0), opt.h_min, opt.h_max);
  }
  rep.ok = t >= t1;
  if (report != nullptr) *report = rep;
  return x;
}

}  // namespace softankle::sim
