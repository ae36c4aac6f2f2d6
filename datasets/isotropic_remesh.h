// Internal to datasets/: isotropic remeshing of a triangle mesh lying on an implicit surface,
// after Botsch and Kobbelt 2004 ("A remeshing approach to multiresolution modeling", SGP):
// split long edges, collapse short ones, flip towards valence 6, relax tangentially, project
// back onto the surface. Every operation keeps the mesh a 2-manifold (link condition) and is
// refused if it would flip or squash a triangle. Boundary vertices stay on given circles, so
// the open ends of the Y-bifurcation stay exactly round and in their cut planes. Units: mm.
#pragma once

#include <vector>

#include "datasets/marching_tetrahedra.h"

namespace vessel::datasets::detail {

// A circle that boundary vertices are held on, and the half-space that free vertices must stay
// in: (x - centre) . normal < 0.
struct BoundaryCircle {
  Vector3d centre;  // mm
  Vector3d normal;  // unit, pointing out of the kept part
  double radius;    // mm
};

Vector3d project_to_circle(const BoundaryCircle& circle, const Vector3d& x);

// Moves x onto {f = 0} by Newton steps along the (central-difference) gradient; `normal`, if
// given, receives the unit gradient near the result.
Vector3d project_to_surface(const ImplicitFunction& f, const Vector3d& x, Vector3d* normal = nullptr);

// Remeshes `mesh` in place towards edges of `target_edge` mm. `vertex_circle` gives, for each
// vertex, the circle it is held on (-1 = free, on the surface f = 0); every boundary vertex must
// be held on a circle, and the vector is updated with the mesh. Deterministic.
void isotropic_remesh(MeshBuilder& mesh, std::vector<int32_t>& vertex_circle,
                      const std::vector<BoundaryCircle>& circles, const ImplicitFunction& f,
                      double target_edge, int iterations);

// Cuts `mesh` by the plane through circle.centre with normal circle.normal, keeping the part
// with (x - centre) . normal < 0. First, vertices nearer than `separation` to the plane are
// moved along the normal to exactly `separation` from it (on their own side; meant for a surface
// parallel to the normal there, such as a tube cut across), so the cut passes no vertex and
// leaves no sliver. The new boundary vertices are put on the circle and held on it as
// circle index `circle_index` in vertex_circle. Unused vertices are dropped.
void clip_by_plane(MeshBuilder& mesh, std::vector<int32_t>& vertex_circle,
                   const BoundaryCircle& circle, int32_t circle_index, double separation);

}  // namespace vessel::datasets::detail
