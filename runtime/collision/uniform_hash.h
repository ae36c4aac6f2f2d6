// Teschner et al. (2003) uniform spatial hash, the baseline of paper section 3.1: one cell size
// for every tet, the mean tet edge length of the rest positions ("a cell size near the mean
// edge length works best"). It is fixed when the state is made, as the paper describes a
// "pre-defined grid-resolution": when tets grow (a stretched mesh) they cover many cells, when
// they differ in size (a mixed mesh) the large ones do, which is what the adaptive grid fixes.
// Shares the table, key, lookup and narrow phase with the adaptive hash (spatial_hash.h).
#pragma once

#include "runtime/collision/collision_world.h"
#include "runtime/collision/spatial_hash.h"

namespace vessel::collision {

// The block of uniform cells (size 1 / inv_cell mm) that a box [lo, hi] overlaps. Pure.
TetGridBlock uniform_tet_block(const double* lo, const double* hi, double inv_cell);

// Stage of detect() for Method::uniform_hash; query_grid(scene, state, false) follows it.
void hash_tets_uniform(const CollisionScene& scene, CollisionState& state);

}  // namespace vessel::collision
