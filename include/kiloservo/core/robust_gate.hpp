// SPDX-License-Identifier: MIT
// robust_gate(): the outlier gate of the project's robust fits (the edge lines, the encoder's
// features). A residual is an outlier beyond max(k·σ̂, floor), σ̂ = 1.4826 × the median absolute
// residual: the standard deviation of a normal distribution with that median, so that k counts
// standard deviations whatever the outliers do to the spread; the floor keeps noise-free data,
// whose median is near zero, from losing points to rounding.
//
// Real-time contract: constexpr, noexcept.
#pragma once

#include <algorithm>

namespace kiloservo {

// σ̂ per median absolute residual of a normal distribution.
inline constexpr double kSigmaPerMedianAbs = 1.4826;

// max(k·1.4826·median_abs, floor), k = `reject_sigmas`.
constexpr double robust_gate(double median_abs, double reject_sigmas, double floor) noexcept {
  return std::max(reject_sigmas * kSigmaPerMedianAbs * median_abs, floor);
}

}  // namespace kiloservo
