// Detection of a surface crossing itself.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

// Pairs of triangles (i < j) of `mesh` that intersect other than along the edge or at the
// vertex they share, by CGAL's Polygon_mesh_processing::self_intersections (box intersection
// of the triangles' bounding boxes, then exact predicates of the Epick kernel) on a
// CGAL::Surface_mesh built from `mesh`. Sorted. A degenerate (zero-area) triangle i is reported
// as (i, i), as CGAL does.
//
// Input: vertices #V by 3 (mm), triangles #F by 3. The triangles must form a manifold,
// consistently oriented surface (open or closed; analyze_mesh says) with no repeated index in
// a triangle, because a CGAL::Surface_mesh cannot hold anything else: throws std::invalid_argument naming the first
// triangle that cannot be added otherwise. repair_mesh calls it after the manifold checks.
//
// Cost: 0.10 to 0.15 s for the 12,932-triangle aorta on one core of this machine.
std::vector<std::pair<int32_t, int32_t>> find_self_intersections(const SurfaceMesh& mesh);

}  // namespace vessel::prep
