#include "prep/weld_vertices.h"

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <vector>

namespace vessel::prep {

SurfaceMesh weld_vertices(const SurfaceMesh& mesh, VectorXi* new_index) {
  const Eigen::Index nvertex = mesh.vertices.rows();
  const auto& V = mesh.vertices;
  if (mesh.triangles.size() > 0 && (mesh.triangles.minCoeff() < 0 || mesh.triangles.maxCoeff() >= nvertex))
    throw std::invalid_argument("weld_vertices: a triangle names a vertex out of range");

  // Sort vertex ids by position (ties by id, so the first of a group is its first appearance).
  // Comparing doubles with < and == treats -0.0 and +0.0 as equal, which is what we want.
  std::vector<int32_t> order(static_cast<size_t>(nvertex));
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&V](int32_t a, int32_t b) {
    for (int k = 0; k < 3; ++k) {
      if (V(a, k) < V(b, k)) return true;
      if (V(b, k) < V(a, k)) return false;
    }
    return a < b;
  });

  // representative (smallest id) of each vertex's group of equal positions (#V)
  std::vector<int32_t> representative(static_cast<size_t>(nvertex));
  for (size_t i = 0; i < order.size();) {
    size_t j = i + 1;
    while (j < order.size() && V.row(order[j]) == V.row(order[i])) ++j;
    for (size_t k = i; k < j; ++k) representative[order[k]] = order[i];
    i = j;
  }

  // Number the representatives in order of first appearance.
  std::vector<int32_t> remap(static_cast<size_t>(nvertex), -1);
  int32_t nwelded = 0;
  for (Eigen::Index v = 0; v < nvertex; ++v)
    if (representative[v] == v) remap[v] = nwelded++;
  for (Eigen::Index v = 0; v < nvertex; ++v) remap[v] = remap[representative[v]];

  SurfaceMesh out;
  out.vertices.resize(nwelded, 3);
  for (Eigen::Index v = 0; v < nvertex; ++v)
    if (representative[v] == v) out.vertices.row(remap[v]) = V.row(v);
  out.triangles.resize(mesh.triangles.rows(), 3);
  for (Eigen::Index f = 0; f < mesh.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) out.triangles(f, k) = remap[mesh.triangles(f, k)];

  if (new_index) *new_index = Eigen::Map<const VectorXi>(remap.data(), nvertex);
  return out;
}

}  // namespace vessel::prep
