// The return spring (RS) of paper section 2.1: "utilized to prevent the model from escaping
// from the initial position". Each medial atom is tied to its rest position. Pure functions.
// Units: mm; stiffness mN/mm; forces mN; energies mN·mm.
#pragma once

#include <Eigen/Core>

namespace vessel::runtime::kernels {

/// Energy of a return spring: E = ½ k |x − x0|²  [mN·mm], x0 the rest position (mm), k mN/mm.
inline double return_spring_energy(const Eigen::Vector3d& x, const Eigen::Vector3d& x0, double k) {
  return 0.5 * k * (x - x0).squaredNorm();
}

/// Force of a return spring, f = −∂E/∂x = −k (x − x0)  [mN]. Its stiffness block is k I, so it
/// adds k to the Gershgorin bound of its node.
inline Eigen::Vector3d return_spring_force(const Eigen::Vector3d& x, const Eigen::Vector3d& x0,
                                           double k) {
  return -k * (x - x0);
}

}  // namespace vessel::runtime::kernels
