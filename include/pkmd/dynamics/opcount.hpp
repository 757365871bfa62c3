// SPDX-License-Identifier: Apache-2.0
#pragma once
// An operation-counting scalar: a double that counts every +/-, x, /, sqrt and trigonometric
// call made on it, so that the templated model code reports its own cost (paper Table 1).
// Negation counts as an addition. Comparisons and copies are free. Counts are per thread.
#include <Eigen/Core>
#include <cmath>
#include <cstdint>

namespace pkmd {

struct OpCounts {
  std::uint64_t add = 0, mul = 0, div = 0, sqrt = 0, trig = 0;
  std::uint64_t arithmetic() const { return add + mul + div; }  // the paper's +/- and x/÷
  OpCounts operator-(const OpCounts& o) const {
    return {add - o.add, mul - o.mul, div - o.div, sqrt - o.sqrt, trig - o.trig};
  }
  OpCounts& operator+=(const OpCounts& o) {
    add += o.add;
    mul += o.mul;
    div += o.div;
    sqrt += o.sqrt;
    trig += o.trig;
    return *this;
  }
  bool operator==(const OpCounts&) const = default;
};

inline OpCounts& op_counts() {
  thread_local OpCounts counts;
  return counts;
}

class Counted {
 public:
  Counted() = default;
  Counted(double v) : v_(v) {}  // NOLINT: implicit, like a double literal (costs nothing)
  double value() const { return v_; }

  friend Counted operator+(Counted a, Counted b) {
    ++op_counts().add;
    return a.v_ + b.v_;
  }
  friend Counted operator-(Counted a, Counted b) {
    ++op_counts().add;
    return a.v_ - b.v_;
  }
  friend Counted operator*(Counted a, Counted b) {
    ++op_counts().mul;
    return a.v_ * b.v_;
  }
  friend Counted operator/(Counted a, Counted b) {
    ++op_counts().div;
    return a.v_ / b.v_;
  }
  friend Counted operator-(Counted a) {
    ++op_counts().add;
    return -a.v_;
  }
  friend Counted operator+(Counted a) { return a; }
  Counted& operator+=(Counted b) { return *this = *this + b; }
  Counted& operator-=(Counted b) { return *this = *this - b; }
  Counted& operator*=(Counted b) { return *this = *this * b; }
  Counted& operator/=(Counted b) { return *this = *this / b; }
  friend bool operator==(Counted a, Counted b) { return a.v_ == b.v_; }
  friend bool operator!=(Counted a, Counted b) { return a.v_ != b.v_; }
  friend bool operator<(Counted a, Counted b) { return a.v_ < b.v_; }
  friend bool operator>(Counted a, Counted b) { return a.v_ > b.v_; }
  friend bool operator<=(Counted a, Counted b) { return a.v_ <= b.v_; }
  friend bool operator>=(Counted a, Counted b) { return a.v_ >= b.v_; }

  friend Counted sqrt(Counted a) {
    ++op_counts().sqrt;
    return std::sqrt(a.v_);
  }
  friend Counted sin(Counted a) {
    ++op_counts().trig;
    return std::sin(a.v_);
  }
  friend Counted cos(Counted a) {
    ++op_counts().trig;
    return std::cos(a.v_);
  }
  friend Counted atan2(Counted a, Counted b) {
    ++op_counts().trig;
    return std::atan2(a.v_, b.v_);
  }
  friend Counted abs(Counted a) { return std::abs(a.v_); }
  friend bool isfinite(Counted a) { return std::isfinite(a.v_); }

 private:
  double v_ = 0.0;
};

}  // namespace pkmd

namespace Eigen {
template <>
struct NumTraits<pkmd::Counted> : NumTraits<double> {
  using Real = pkmd::Counted;
  using NonInteger = pkmd::Counted;
  using Nested = pkmd::Counted;
  using Literal = pkmd::Counted;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 1,
    MulCost = 1
  };
};
}  // namespace Eigen
