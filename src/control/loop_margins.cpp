// SPDX-License-Identifier: MIT
#include "kiloservo/control/loop_margins.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <complex>
#include <numbers>

#include "kiloservo/io/config_schema.hpp"

namespace kiloservo::control {
namespace {

using Complex = std::complex<double>;
using Poly = std::vector<double>;  // coefficients, lowest power first

Poly multiply(const Poly& a, const Poly& b) {
  Poly r(a.size() + b.size() - 1, 0.0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (std::size_t j = 0; j < b.size(); ++j) r[i + j] += a[i] * b[j];
  }
  return r;
}

Poly add(Poly a, const Poly& b) {
  if (a.size() < b.size()) a.resize(b.size(), 0.0);
  for (std::size_t i = 0; i < b.size(); ++i) a[i] += b[i];
  return a;
}

Complex evaluate(const Poly& p, Complex z) {
  Complex r = 0.0;
  for (std::size_t i = p.size(); i-- > 0;) r = r * z + p[i];
  return r;
}

// ∫₀^h e^{A·η} dη·B for A = [[0, 1], [0, −a]], B = [0, 1/m]: {position, velocity} parts.
std::pair<double, double> input_integral(double a, double m, double h) {
  if (a * h < 1e-8) return {h * h / (2.0 * m), h / m};
  const double one_minus = -std::expm1(-a * h);  // 1 − e^{−ah}
  return {(a * h - one_minus) / (a * a * m), one_minus / (a * m)};
}

struct Rational {
  Poly num, den;
};

// The sampled plant with its delay, P(z) = N/D.
Rational plant(double m, double c, double T, double tau) {
  const double a = c / m;
  const auto l = static_cast<std::size_t>(std::floor(tau / T + 1e-12));
  const double tp = std::max(0.0, tau - static_cast<double>(l) * T);
  const double e = std::exp(-a * T);
  const double phi12 = a * T < 1e-8 ? T : -std::expm1(-a * T) / a;
  const auto g0 = input_integral(a, m, T - tp);
  const auto gi = input_integral(a, m, tp);
  const double E = std::exp(-a * (T - tp));
  const double P12 = a * (T - tp) < 1e-8 ? (T - tp) : -std::expm1(-a * (T - tp)) / a;
  const double g1x = gi.first + P12 * gi.second;
  const double g1v = E * gi.second;
  // C·adj(zI − Φ) = [z − e, φ12]; numerator (z − e)·Γx + φ12·Γv for Γ₀·z + Γ₁.
  Rational r;
  r.num = {phi12 * g1v - e * g1x, phi12 * g0.second - e * g0.first + g1x, g0.first};
  Poly den = multiply({-1.0, 1.0}, {-e, 1.0});
  Poly shift(l + 2, 0.0);
  shift[l + 1] = 1.0;
  r.den = multiply(den, shift);
  return r;
}

Rational controller(const PidGains& g, double T) {
  const double alpha = std::exp(-g.filter_rad_s * T);
  const Poly z_minus_1 = {-1.0, 1.0};
  const Poly z_minus_alpha = {-alpha, 1.0};
  Rational r;
  r.den = multiply(z_minus_1, z_minus_alpha);
  Poly p = r.den;
  for (double& v : p) v *= g.kp_n_per_m;
  Poly i = multiply({0.0, 1.0}, z_minus_alpha);
  for (double& v : i) v *= g.ki_n_per_m_s * T;
  Poly d = multiply(z_minus_1, z_minus_1);
  for (double& v : d) v *= g.kd_n_s_per_m * (1.0 - alpha) / T;
  r.num = add(add(p, i), d);
  return r;
}

Error check(const PidGains& gains, double m, double c, double T, double tau) {
  Error errors;
  auto bad = [&](const char* name, double v, const char* rule) {
    errors.add(std::string("loop margins: ") + name + " = " + io::format_number(v) + ": " + rule);
  };
  if (!(m > 0.0) || !std::isfinite(m)) bad("mass_kg", m, "must be positive");
  if (!(c >= 0.0) || !std::isfinite(c)) bad("viscous_n_s_per_m", c, "must be non-negative");
  if (!(T > 0.0) || !std::isfinite(T)) bad("frame_period_s", T, "must be positive");
  if (!(tau >= 0.0) || !(tau < 100.0 * T)) bad("delay_s", tau, "must be in [0, 100 frames)");
  if (!(gains.kp_n_per_m > 0.0)) bad("kp", gains.kp_n_per_m, "must be positive");
  if (!(gains.filter_rad_s > 0.0)) bad("filter_rad_s", gains.filter_rad_s, "must be positive");
  return errors;
}

}  // namespace

FrequencyPoint open_loop_response(const PidGains& gains, double mass_kg, double viscous_n_s_per_m,
                                  double frame_period_s, double delay_s, double frequency_hz) {
  const Rational p = plant(mass_kg, viscous_n_s_per_m, frame_period_s, delay_s);
  const Rational c = controller(gains, frame_period_s);
  const Complex z = std::polar(1.0, 2.0 * std::numbers::pi * frequency_hz * frame_period_s);
  const Complex L =
      evaluate(c.num, z) * evaluate(p.num, z) / (evaluate(c.den, z) * evaluate(p.den, z));
  return {std::abs(L), std::arg(L) * 180.0 / std::numbers::pi};
}

Expected<LoopMargins> loop_margins(const PidGains& gains, double mass_kg, double viscous_n_s_per_m,
                                   double frame_period_s, double delay_s) {
  if (Error e = check(gains, mass_kg, viscous_n_s_per_m, frame_period_s, delay_s); !e.empty()) {
    return e;
  }
  const double T = frame_period_s;
  const Rational p = plant(mass_kg, viscous_n_s_per_m, T, delay_s);
  const Rational c = controller(gains, T);
  LoopMargins out;
  // Frequency sweep, phase unwrapped from the lowest frequency (taken in (−360°, 0°]).
  const int n = 40000;
  const double f_lo = 1e-2, f_hi = 0.5 / T * (1.0 - 1e-6);
  double last_phase = 0.0, last_mag = 0.0, last_f = 0.0;
  double min_distance = 1e300;
  bool crossed = false, found_gm = false;
  for (int k = 0; k < n; ++k) {
    const double f = f_lo * std::pow(f_hi / f_lo, static_cast<double>(k) / (n - 1));
    const Complex z = std::polar(1.0, 2.0 * std::numbers::pi * f * T);
    const Complex L =
        evaluate(c.num, z) * evaluate(p.num, z) / (evaluate(c.den, z) * evaluate(p.den, z));
    double phase = std::arg(L);
    if (k == 0) {
      if (phase > 0.0) phase -= 2.0 * std::numbers::pi;
    } else {
      while (phase - last_phase > std::numbers::pi) phase -= 2.0 * std::numbers::pi;
      while (phase - last_phase < -std::numbers::pi) phase += 2.0 * std::numbers::pi;
    }
    const double mag = std::abs(L);
    min_distance = std::min(min_distance, std::abs(1.0 + L));
    if (k > 0) {
      if (!crossed && last_mag >= 1.0 && mag < 1.0) {
        const double s = (last_mag - 1.0) / (last_mag - mag);  // linear in the grid step
        out.crossover_hz = last_f + s * (f - last_f);
        out.phase_margin_deg =
            180.0 + (last_phase + s * (phase - last_phase)) * 180.0 / std::numbers::pi;
        crossed = true;
      } else if (crossed && !found_gm && last_phase > -std::numbers::pi &&
                 phase <= -std::numbers::pi) {
        const double s = (last_phase + std::numbers::pi) / (last_phase - phase);
        const double m = last_mag + s * (mag - last_mag);
        out.phase_crossover_hz = last_f + s * (f - last_f);
        out.gain_margin_db = -20.0 * std::log10(m);
        found_gm = true;
      }
    }
    last_phase = phase;
    last_mag = mag;
    last_f = f;
  }
  if (!found_gm) out.gain_margin_db = -20.0 * std::log10(last_mag);  // at Nyquist
  out.sensitivity_peak_db = -20.0 * std::log10(min_distance);
  // Closed-loop poles: roots of D_P·D_C + N_P·N_C.
  Poly chi = add(multiply(p.den, c.den), multiply(p.num, c.num));
  while (chi.size() > 1 && chi.back() == 0.0) chi.pop_back();
  const auto degree = static_cast<Eigen::Index>(chi.size() - 1);
  if (degree > 0) {
    Eigen::MatrixXd companion = Eigen::MatrixXd::Zero(degree, degree);
    for (Eigen::Index i = 1; i < degree; ++i) companion(i, i - 1) = 1.0;
    for (Eigen::Index i = 0; i < degree; ++i) {
      companion(i, degree - 1) = -chi[static_cast<std::size_t>(i)] / chi.back();
    }
    const Eigen::VectorXcd roots = companion.eigenvalues();
    for (Eigen::Index i = 0; i < roots.size(); ++i) {
      out.max_pole_radius = std::max(out.max_pole_radius, std::abs(roots[i]));
    }
  }
  return out;
}

}  // namespace kiloservo::control
