#include "runtime/volume_mass_spring.h"

#include <algorithm>
#include <vector>

#include "common/error.h"
#include "runtime/coarse_correction.h"
#include "runtime/kernels/implicit_passes.h"
#include "runtime/kernels/tet_volume.h"

namespace vessel::runtime {

VolumeMassSpring build_volume_mass_spring(const TetMeshSection& mesh, int32_t nvert,
                                          const MaterialSection& material,
                                          const ModelOptions& options, const VectorXi& pinned_node,
                                          const std::string& file) {
  const std::string where = "section 'tet_mesh'";
  const int32_t nnode = int32_t(mesh.nodes.rows());
  const int32_t ntet = int32_t(mesh.tets.rows());
  if (nnode == 0 || ntet == 0) throw InputError(file, where, "the tet mesh has no nodes or no tets");
  if (mesh.surface_node.size() != nvert)
    throw InputError(file, where, "array 'surface_node' has " + std::to_string(mesh.surface_node.size()) +
                                      " entries but the surface has " + std::to_string(nvert) + " vertices");
  for (int32_t v = 0; v < nvert; ++v)
    if (mesh.surface_node[v] < 0 || mesh.surface_node[v] >= nnode)
      throw InputError(file, where, "array 'surface_node' names node " + std::to_string(mesh.surface_node[v]) +
                                        " for vertex " + std::to_string(v) + " but the mesh has " +
                                        std::to_string(nnode) + " nodes");

  VolumeMassSpring out;
  out.surface_node = mesh.surface_node;
  MassSpringSystem& sys = out.system;
  sys.nnode = nnode;
  sys.rest_position = mesh.nodes;
  sys.mass.setZero(nnode);
  sys.tet_rest_volume.resize(ntet);
  std::vector<int64_t> edge_keys;
  edge_keys.reserve(size_t(6) * size_t(ntet));
  for (int32_t t = 0; t < ntet; ++t) {
    for (int c = 0; c < 4; ++c) {
      const int32_t n = mesh.tets(t, c);
      if (n < 0 || n >= nnode)
        throw InputError(file, where, "tet " + std::to_string(t) + " names node " + std::to_string(n) +
                                          " but the mesh has " + std::to_string(nnode));
    }
    const Eigen::Vector3d x0 = mesh.nodes.row(mesh.tets(t, 0)), x1 = mesh.nodes.row(mesh.tets(t, 1)),
                          x2 = mesh.nodes.row(mesh.tets(t, 2)), x3 = mesh.nodes.row(mesh.tets(t, 3));
    const double volume = kernels::tet_volume(x0, x1, x2, x3);
    if (!(volume > 0.0))
      throw InputError(file, where, "tet " + std::to_string(t) + " has volume " + std::to_string(volume) +
                                        " mm^3 (inverted or flat; tets must be positively oriented)");
    sys.tet_rest_volume[t] = volume;
    for (int c = 0; c < 4; ++c) sys.mass[mesh.tets(t, c)] += material.density_kg_per_mm3 * volume / 4.0;
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) {
        int32_t i = mesh.tets(t, a), j = mesh.tets(t, b);
        if (i > j) std::swap(i, j);
        edge_keys.push_back((int64_t(i) << 32) | uint32_t(j));
      }
  }
  std::sort(edge_keys.begin(), edge_keys.end());
  edge_keys.erase(std::unique(edge_keys.begin(), edge_keys.end()), edge_keys.end());

  sys.nspring = int32_t(edge_keys.size());
  sys.spring_node.resize(sys.nspring, 2);
  sys.spring_rest_length.resize(sys.nspring);
  sys.spring_stiffness.setConstant(sys.nspring, material.volume_stiffness_mN_per_mm);
  sys.spring_damping.setConstant(sys.nspring, options.stiffness_damping_s * material.volume_stiffness_mN_per_mm);
  for (int32_t s = 0; s < sys.nspring; ++s) {
    const int32_t i = int32_t(edge_keys[size_t(s)] >> 32), j = int32_t(edge_keys[size_t(s)] & 0xffffffff);
    sys.spring_node(s, 0) = i;
    sys.spring_node(s, 1) = j;
    sys.spring_rest_length[s] = (mesh.nodes.row(i) - mesh.nodes.row(j)).norm();
  }

  const double mean_mass = sys.mass.sum() / nnode;
  sys.inv_mass.resize(nnode);
  for (int32_t n = 0; n < nnode; ++n) {
    const bool unreferenced = !(sys.mass[n] > 0.0);
    if (unreferenced) sys.mass[n] = mean_mass;
    const bool pin = unreferenced || (n < pinned_node.size() && pinned_node[n] != 0);
    sys.inv_mass[n] = pin ? 0.0 : 1.0 / sys.mass[n];
  }
  sys.anchor_stiffness.setZero(nnode);
  for (int32_t v = 0; v < nvert; ++v) sys.anchor_stiffness[mesh.surface_node[v]] = options.anchor_stiffness_mN_per_mm;
  sys.mass_damping = material.damping_per_s;

  sys.nhinge = 0;
  sys.hinge_rest_angle.resize(0);
  sys.hinge_rest_cos.resize(0);
  sys.hinge_rest_sin.resize(0);
  sys.hinge_stiffness.resize(0);
  sys.term_damping = options.stiffness_damping_s;
  if (options.tet_volume_stiffness_mN_per_mm > 0.0) {
    sys.ntet = ntet;
    sys.term_node = mesh.tets;
    sys.tet_stiffness.setConstant(ntet, options.tet_volume_stiffness_mN_per_mm);
    sys.tet_force_coef.resize(ntet);
    sys.tet_hessian_coef.resize(ntet);
    for (int32_t t = 0; t < ntet; ++t) {
      // kernels/tet_volume.h with V0 fixed: c = k V0^(2/3) (V/V0 − 1)/V0, s = k V0^(2/3)/V0².
      sys.tet_force_coef[t] = kernels::tet_volume_force_factor(2.0 * sys.tet_rest_volume[t], sys.tet_rest_volume[t], sys.tet_stiffness[t]);
      sys.tet_hessian_coef[t] = kernels::tet_volume_stiffness_factor(sys.tet_rest_volume[t], sys.tet_stiffness[t]);
    }
  } else {
    sys.ntet = 0;
    sys.term_node.resize(0, 4);
    sys.tet_rest_volume.resize(0);
    sys.tet_stiffness.resize(0);
    sys.tet_force_coef.resize(0);
    sys.tet_hessian_coef.resize(0);
  }
  build_node_incidence(sys);
  build_coarse_space(sys);
  return out;
}

}  // namespace vessel::runtime
