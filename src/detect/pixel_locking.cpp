// SPDX-License-Identifier: MIT
#include "kiloservo/detect/pixel_locking.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace kiloservo::detect {
namespace {

constexpr double kMinSigma = 0.1;
constexpr double kMaxSigma = 4.0;
constexpr double kLevelPx = 2.0;  // the pass's level regions beyond each window end

// ∫ Φ: x·Φ(x) + φ(x).
double integral_of_cdf(double x) noexcept {
  const double cdf = 0.5 * std::erfc(-x / std::numbers::sqrt2);
  const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * std::numbers::pi);
  return x * cdf + pdf;
}

// Pixel u of a unit step at e blurred by a Gaussian of σ: the mean of Φ((x - e)/σ) over
// [u - ½, u + ½].
double pixel(int u, double e, double sigma) noexcept {
  return sigma * (integral_of_cdf((u + 0.5 - e) / sigma) - integral_of_cdf((u - 0.5 - e) / sigma));
}

// The sum over [a, c] of those pixels, each taken as uniform: what the pass sums.
double region(double a, double c, double e, double sigma) noexcept {
  double total = 0.0;
  for (int u = static_cast<int>(std::floor(a + 0.5)); u - 0.5 < c; ++u) {
    const double part = std::min(c, u + 0.5) - std::max(a, u - 0.5);
    if (part > 0.0) total += part * pixel(u, e, sigma);
  }
  return total;
}

// ∫_0^u x·(Φ(x/σ) - ½) dx, the first moment of a step blurred by a Gaussian of σ px (σ not
// positive: the sharp step's u²/4).
double step_moment(double u, double sigma) noexcept {
  if (!(sigma > 0.0)) return 0.25 * u * u;
  const double a = u / sigma;
  const double odd = 0.5 * std::erf(a / std::numbers::sqrt2);  // Φ(a) - ½
  const double pdf = std::exp(-0.5 * a * a) / std::sqrt(2.0 * std::numbers::pi);
  return 0.5 * u * u * odd - 0.5 * sigma * sigma * (odd - a * pdf);
}

}  // namespace

double PixelLocking::model_error(double sigma_px, double window_px, double w) noexcept {
  const double h = window_px;
  const double t = h + 0.5 - w;  // the window [t - h, t + h] starts in pixel 0 with weight w
  const double window = region(t - h, t + h, t, sigma_px);
  const double substrate = region(t - h - kLevelPx, t - h, t, sigma_px) / kLevelPx;
  const double feature = region(t + h, t + h + kLevelPx, t, sigma_px) / kLevelPx;
  const double excess = window - (substrate + feature) * h;
  return -excess / (feature - substrate);  // the feature on the +t side: t' = t - excess / C
}

double PixelLocking::model_ratio(double sigma_px, int reach_px, double phase) noexcept {
  double sum_sq = 0.0;
  double previous = pixel(-reach_px, phase, sigma_px);
  for (int k = -reach_px + 1; k <= reach_px; ++k) {
    const double v = pixel(k, phase, sigma_px);
    sum_sq += (v - previous) * (v - previous);
    previous = v;
  }
  const double span = pixel(reach_px, phase, sigma_px) - pixel(-reach_px, phase, sigma_px);
  return sum_sq / (span * span);
}

double PixelLocking::model_shading(double sigma_px, double window_px) noexcept {
  const double sigma =
      std::isfinite(sigma_px) && sigma_px > 0.0 ? std::sqrt(sigma_px * sigma_px + 1.0 / 12.0) : 0.0;
  const double h = window_px;
  const double gh = step_moment(h, sigma);
  return 2.0 * h / kLevelPx * (step_moment(h + kLevelPx, sigma) - gh) - 2.0 * gh;
}

PixelLocking::PixelLocking(double window_px) noexcept
    : h_(window_px),
      reach_(0),
      applies_(window_px >= kMinWindowPx && window_px <= kMaxWindowPx &&
               std::abs(2.0 * window_px - std::round(2.0 * window_px)) < 1e-9) {
  if (!applies_) return;  // a window outside the detector's bounds (validate()) too: no tables
  reach_ = static_cast<int>(std::ceil(window_px)) + 1;
  constexpr int kPhases = 32;
  const double lo = std::log(kMinSigma);
  const double hi = std::log(kMaxSigma);
  for (int i = 0; i < kSigmas; ++i) {
    const double log_sigma = lo + (hi - lo) * i / (kSigmas - 1);
    const double sigma = std::exp(log_sigma);
    log_sigma_[static_cast<std::size_t>(i)] = log_sigma;
    gain_[static_cast<std::size_t>(i)] = model_error(sigma, h_, 0.25) / shape(0.25);
    shading_[static_cast<std::size_t>(i)] = model_shading(sigma, h_);
    double ratio = 0.0;
    for (int k = 0; k < kPhases; ++k)
      ratio += model_ratio(sigma, reach_, -0.5 + (k + 0.5) / kPhases);
    ratio_[static_cast<std::size_t>(i)] = ratio / kPhases;
  }
}

double PixelLocking::blur_from_ratio(double ratio) const noexcept {
  if (!applies_) return std::numeric_limits<double>::quiet_NaN();
  if (!(ratio < ratio_.front())) return kMinSigma;
  if (!(ratio > ratio_.back())) return kMaxSigma;
  // ratio_ falls: the last entry at or above the ratio, by bisection.
  std::size_t i = 0, j = ratio_.size() - 1;  // ratio_[i] >= ratio > ratio_[j]
  while (j - i > 1) {
    const std::size_t mid = (i + j) / 2;
    if (ratio_[mid] >= ratio) {
      i = mid;
    } else {
      j = mid;
    }
  }
  const double f = (ratio_[i] - ratio) / (ratio_[i] - ratio_[i + 1]);
  return std::exp(log_sigma_[i] + f * (log_sigma_[i + 1] - log_sigma_[i]));
}

PixelLocking::Gains PixelLocking::gains(double sigma_px) const noexcept {
  if (!applies_ || std::isnan(sigma_px)) return {0.0, model_shading(0.0, h_)};
  const double x =
      std::clamp(std::log(std::max(sigma_px, kMinSigma)), log_sigma_.front(), log_sigma_.back());
  const double step = (log_sigma_.back() - log_sigma_.front()) / (kSigmas - 1);
  const auto i = std::min(static_cast<std::size_t>((x - log_sigma_.front()) / step),
                          static_cast<std::size_t>(kSigmas - 2));
  const double f = (x - log_sigma_[i]) / step;
  return {gain_[i] + f * (gain_[i + 1] - gain_[i]),
          shading_[i] + f * (shading_[i + 1] - shading_[i])};
}

}  // namespace kiloservo::detect
