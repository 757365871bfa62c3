// The installed model library at work: the shipped machine's mass matrix at its home pose,
// by the chain decomposition, must be symmetric positive definite (kinetic energy), and the
// home pose's struts within their stroke. Exit 0 and one line when so.
#include <Eigen/Cholesky>
#include <cstdio>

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
  std::printf("consumer: M(home) symmetric positive definite, trace %.4f, struts %.4f..%.4f m\n", M.trace(),
              ik.q.minCoeff(), ik.q.maxCoeff());
  return 0;
}
