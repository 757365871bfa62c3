// SPDX-License-Identifier: Apache-2.0
// Explicit instantiations for double: the cycle's code is compiled once here, and the
// headers stay usable with any scalar (the op counter instantiates its own).
#include "pkmd/dynamics/direct_mass_matrix.hpp"
#include "pkmd/dynamics/inverse_dynamics.hpp"
#include "pkmd/dynamics/mass_matrix.hpp"

namespace pkmd {
template void mass_matrix<double>(const Model&, const IkData<double>&, MassMatrixData<double>&, Mat6&);
template void direct_mass_matrix<double>(const Model&, const IkData<double>&, Mat6&);
template void mass_matrix<double>(const Model&, const IkData<double>&, Mat6&);
template Vec6 inverse_dynamics<double>(const Model&, const IkData<double>&, const Twist&, const Vec6&);
template Vec6 gravity_force<double>(const Model&, const IkData<double>&);
}  // namespace pkmd
