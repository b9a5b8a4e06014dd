// Neumaier's compensated summation for osteon_metrics (statistics, mass properties, curvature
// integrals, coverage areas). Private to osteon_metrics.
//
// Why: a bone has 10^5-10^6 triangles; plain index-order summation of their areas or
// divergence terms loses about log2(n) bits, compensation keeps the error at one rounding
// whatever n is, and summing in index order keeps results independent of thread count.
#pragma once

#include <cmath>

namespace osteon::metrics::detail {

class NeumaierSum {
 public:
  void add(double x) {
    const double t = sum_ + x;
    compensation_ += (std::abs(sum_) >= std::abs(x)) ? (sum_ - t) + x : (x - t) + sum_;
    sum_ = t;
  }
  double value() const { return sum_ + compensation_; }

 private:
  double sum_ = 0, compensation_ = 0;
};

}  // namespace osteon::metrics::detail
