// Internal to datasets/: the zero level set of an implicit function as a closed triangle mesh,
// by marching tetrahedra on a regular grid. Units: mm.
#pragma once

#include <functional>

#include "datasets/planar_cap.h"

namespace vessel::datasets::detail {

// Negative inside, positive outside, zero on the surface; mm. Should be 1-Lipschitz (a signed
// distance or a smooth union of them) where volume_inside relies on it.
using ImplicitFunction = std::function<double(const Vector3d&)>;

// Samples f on the grid lower + spacing * (i, j, k) covering [lower, upper], splits every cell
// into the 6 tetrahedra of the Kuhn (Freudenthal) triangulation, which neighbouring cells share
// face for face, and takes the zero set of the piecewise-linear interpolant in each tetrahedron.
// Grid values are classified inside (< 0) or outside (>= 0), so no vertex lies on the surface:
// the result is then the level set of a PL function at a regular value, a closed 2-manifold
// without self-intersections, with one vertex per crossed grid edge (welded by edge). Triangles
// are oriented with their normals towards the outside. Throws std::logic_error if f is not
// positive on the whole grid boundary (the surface would be cut open).
MeshBuilder marching_tetrahedra(const ImplicitFunction& f, const Vector3d& lower,
                                const Vector3d& upper, double spacing);

// Volume of {f < 0} inside the box [lower, upper] by adaptive octree quadrature: a cell whose
// centre value exceeds its half-diagonal is wholly in or out (f is 1-Lipschitz); the others are
// split down to cells of `finest` size, whose inside fraction is taken from the centre value
// (0.5 - f / size, clamped). Within 2.5e-4 of the exact volume at finest = 0.1 mm on a sphere
// of radius 3, a flat-cut cylinder and a torus. mm^3.
double volume_inside(const ImplicitFunction& f, const Vector3d& lower, const Vector3d& upper,
                     double finest);

}  // namespace vessel::datasets::detail
