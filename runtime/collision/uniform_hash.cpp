#include "runtime/collision/uniform_hash.h"

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/detect_common.h"

namespace vessel::collision {

TetGridBlock uniform_tet_block(const double* lo, const double* hi, double inv_cell) {
  TetGridBlock b;
  b.level = 0;
  b.cells = 1;
  for (int k = 0; k < 3; ++k) {
    b.lowest[k] = floor_to_cell(lo[k] * inv_cell);
    b.count[k] = floor_to_cell(hi[k] * inv_cell) - b.lowest[k] + 1;
    b.cells *= b.count[k];
  }
  return b;
}

void hash_tets_uniform(const CollisionScene& scene, CollisionState& state) {
  // The same expression as in query_grid, so tets and vertices use the identical factor.
  const double inv_cell = 1.0 / state.uniform_cell_mm;
  detail::hash_tets_with_rule(
      scene, state,
      [inv_cell](const double* lo, const double* hi) { return uniform_tet_block(lo, hi, inv_cell); },
      [](const TetGridBlock&) { return 0u; }, [inv_cell](const TetGridBlock&) { return inv_cell; });
}

}  // namespace vessel::collision
