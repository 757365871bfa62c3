// SPDX-License-Identifier: Apache-2.0
#pragma once
// Shared helpers of the dynamics tests that compare the fast code with the brute-force oracle.
#include <algorithm>
#include <array>
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "oracle/brute_force.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/model.hpp"

namespace pkmd::test {

inline IkData<double> ik_of(const Model& model, const Pose& pose) {
  IkData<double> d;
  inverse_kinematics(model, pose, d);
  return d;
}

// ||A - B||_F / ||B||_F
inline double rel_frobenius(const Mat6& a, const Mat6& b) { return (a - b).norm() / b.norm(); }

// Largest component error of a generalised force, relative per block: the three force
// components [N] against |Q_force|, the three moment components [N m] against |Q_moment|.
// The moment block is an order of magnitude smaller than the force block, so one norm for
// both would hardly test the moments. Its scale has a floor of |Q_force| x 1 cm so that a
// moment passing through zero does not demand agreement below the force's resolution.
inline double rel_blockwise(const Vec6& q, const Vec6& ref) {
  const double sf = ref.head<3>().norm();
  const double sm = std::max(ref.tail<3>().norm(), 0.01 * sf);
  const Vec6 d = q - ref;
  return std::max(d.head<3>().cwiseAbs().maxCoeff() / sf, d.tail<3>().cwiseAbs().maxCoeff() / sm);
}

// The machines every comparison runs on: the default one, and one with non-axisymmetric
// stator and slider, unequal ring inertias and the platform's COM off-axis in x and y.
struct NamedMachine {
  const char* name;
  Machine machine;
};
// The default machine, an asymmetric one, and one whose platform has products of inertia (an
// identified or payload-laden platform).
inline std::array<NamedMachine, 3> test_machines() {
  return {{{"default", default_machine()},
           {"asymmetric", oracle::asymmetric_machine()},
           {"inertia_products", oracle::inertia_products_machine()}}};
}

// Measured figures go to the test report (--gtest_output=xml) as properties; nothing is
// printed on success.
inline void record(const std::string& key, double value) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", value);
  ::testing::Test::RecordProperty(key, buf);
}

}  // namespace pkmd::test
