// Brute-force vertex-in-tet detection: every query vertex against every tet of its partner
// objects. The reference for the hash methods' exactness: it applies the same skip rules and
// the same narrow phase (point_in_tet.h), so equal contact sets are expected bit for bit.
#pragma once

#include "runtime/collision/collision_world.h"

namespace vessel::collision {

// Stage of detect() for Method::brute_force. O(query vertices x tets) per pair of objects.
void detect_brute_force(const CollisionScene& scene, CollisionState& state);

}  // namespace vessel::collision
