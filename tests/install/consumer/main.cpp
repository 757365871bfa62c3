// SPDX-License-Identifier: Apache-2.0
// The installed model library at work: the shipped machine's mass matrix at its home pose,
// by the chain decomposition, must be symmetric positive definite (kinetic energy), the home
// pose's struts within their stroke, and the controller, reset from the encoder counts of
// those struts, must find the home pose again by forward kinematics (to the encoder's
// resolution). Exit 0 and one line when so.
#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include "pkmd/control/controller.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"
#include "pkmd/kinematics/inverse_kinematics.hpp"
#include "pkmd/model/model.hpp"

int main() {
  const pkmd::Model model = pkmd::make_model(pkmd::default_machine());
  pkmd::IkData<double> ik;
  if (pkmd::inverse_kinematics_checked(model, model.machine.home_pose, ik) != pkmd::KinStatus::ok) {
    std::fprintf(stderr, "consumer: home pose refused: %s\n",
                 pkmd::pose_refusal(model, model.machine.home_pose).c_str());
    return 1;
  }
  pkmd::Mat6 M;
  pkmd::mass_matrix(model, ik, M);
  const double asym = (M - M.transpose()).norm() / M.norm();
  const Eigen::LLT<pkmd::Mat6> llt(M);
  if (!(asym < 1e-12) || llt.info() != Eigen::Success) {
    std::fprintf(stderr, "consumer: mass matrix not symmetric positive definite (asymmetry %.3g)\n", asym);
    return 1;
  }
  pkmd::Controller controller(model, *pkmd::parse_control_mode("decoupled"), pkmd::ControllerGains{},
                              pkmd::ControllerLimits{}, 5e-4);
  pkmd::EncoderCounts counts{};
  for (int j = 0; j < 6; ++j)
    counts[static_cast<std::size_t>(j)] =
        static_cast<std::int32_t>(std::lround(ik.q(j) / model.machine.drives.encoder_resolution));
  if (controller.reset(counts, model.machine.home_pose + pkmd::Pose::Constant(1e-3)) != pkmd::ControllerStatus::ok ||
      (controller.measured_pose() - model.machine.home_pose).norm() > 1e-4) {
    std::fprintf(stderr, "consumer: forward kinematics did not find the home pose from its counts\n");
    return 1;
  }
  std::printf("consumer: M(home) symmetric positive definite, trace %.4f, struts %.4f..%.4f m\n", M.trace(),
              ik.q.minCoeff(), ik.q.maxCoeff());
  return 0;
}
