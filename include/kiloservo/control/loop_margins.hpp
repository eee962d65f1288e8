// SPDX-License-Identifier: MIT
// Loop margins: the stability margins of one axis's sampled loop, plant × delay × controller.
//
// The loop: the camera samples the position at the frame's time stamp t_k = k·T; the force
// computed from that frame is applied τ later (read-out + computation) and held until the next
// one (zero-order hold). With τ = ℓ·T + τ', 0 ≤ τ' < T, the plant m·ẍ = u − c·ẋ sampled at t_k is
//   x_{k+1} = Φ·x_k + Γ₁·u_{k−ℓ−1} + Γ₀·u_{k−ℓ}
//   Φ = e^{A·T},  Γ₀ = ∫₀^{T−τ'} e^{A·η} dη·B,  Γ₁ = e^{A·(T−τ')} ∫₀^{τ'} e^{A·η} dη·B
// (exact, the modified z-transform of the ZOH plant with a fractional delay), so
// P(z) = C·(zI − Φ)⁻¹·(Γ₀·z + Γ₁) / z^{ℓ+1}. The controller is pid.hpp's C(z). From
// L(e^{jωT}) = C·P on a dense logarithmic grid up to Nyquist: the gain crossover and phase
// margin, the (upper) gain margin at the first phase crossover above it, the peak of the
// sensitivity |1/(1 + L)|; and from the closed-loop characteristic polynomial
// D_P·D_C + N_P·N_C, the largest pole radius (stable: < 1) — the margins alone do not prove
// stability of a conditionally stable loop (the integral makes the low-frequency phase −180°).
//
// Default tuning (control_config.hpp), derived against the one-frame delay τ = T = 1 ms:
// a double integrator needs phase lead at crossover; the PD zero at ω_c/3 gives atan 3 = 71.6°,
// the integral corner at ω_c/10 costs 5.7°, the derivative filter at 8·ω_c costs 7.1°, the
// delay τ plus the hold's T/2 cost ω_c·1.5 ms. At ω_c = 2π·30 Hz that is 16.2°, leaving
// PM ≈ 71.6 − 5.7 − 7.1 − 16.2 ≈ 43° by this sum; the exact discrete analysis gives
// PM 47.6°, GM 11.9 dB, sensitivity peak 3.8 dB (the test proves PM ≥ 40°, GM ≥ 8 dB,
// |S| ≤ 6 dB and all closed-loop poles inside the unit circle, at the design delay and at the
// default read-out + compute delay, 0.8 ms). 40 Hz would leave only 41° and 9.3 dB at the design
// delay, 50 Hz 34°: 30 Hz is the fastest round figure with comfortable margins.
//
// Set-up / analysis only: allocates.
#pragma once

#include <vector>

#include "kiloservo/control/pid.hpp"
#include "kiloservo/core/expected.hpp"

namespace kiloservo::control {

struct LoopMargins {
  double crossover_hz = 0.0;        // |L| = 1
  double phase_margin_deg = 0.0;    // 180° + arg L at the crossover
  double gain_margin_db = 0.0;      // −20 log |L| at the first phase crossover above it
  double phase_crossover_hz = 0.0;  // where arg L = −180° above the crossover (0: none)
  double sensitivity_peak_db = 0.0;
  double max_pole_radius = 0.0;  // of the closed loop
  [[nodiscard]] bool stable() const noexcept { return max_pole_radius < 1.0; }
};

// The axis's loop with `gains`, plant mass and viscous friction, frame period T and delay τ
// (from the sample to the force, ≥ 0).
Expected<LoopMargins> loop_margins(const PidGains& gains, double mass_kg, double viscous_n_s_per_m,
                                   double frame_period_s, double delay_s);

// The open-loop frequency response L(e^{jωT}) at `frequency_hz` (for plots and tests).
struct FrequencyPoint {
  double magnitude = 0.0;
  double phase_deg = 0.0;  // principal value
};
FrequencyPoint open_loop_response(const PidGains& gains, double mass_kg, double viscous_n_s_per_m,
                                  double frame_period_s, double delay_s, double frequency_hz);

}  // namespace kiloservo::control
