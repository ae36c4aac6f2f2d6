#include "runtime/collision/uniform_hash.h"

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/detect_common.h"

namespace vessel::collision {

TetGridBlock uniform_tet_block(const double* lo, const double* hi, double inv_cell) {
  return tet_block_at_factor(lo, hi, inv_cell, 0);
}

void hash_tets_uniform(const CollisionScene& scene, CollisionState& state) {
  // The same expression as in query_grid, so tets and vertices use the identical factor.
  const double inv_cell = 1.0 / state.uniform_cell_mm;
  detail::hash_tets_with_rule(
      scene, state,
      [inv_cell](const double* lo, const double* hi, uint32_t) { return uniform_tet_block(lo, hi, inv_cell); },
      [](const TetGridBlock&, uint32_t) { return 0u; });
}

}  // namespace vessel::collision
