// Internal to datasets/: a growable triangle list, and flat caps that close a planar boundary
// loop (a tube's end ring, or the cut of the Y-bifurcation). Units: mm.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Geometry>

#include "common/types.h"
#include "datasets/tube_mesh.h"

namespace vessel::datasets::detail {

// A mesh under construction; the same data as SurfaceMesh, but appendable.
struct MeshBuilder {
  std::vector<Vector3d> vertices;                 // position of each vertex, mm (nvert)
  std::vector<std::array<int32_t, 3>> triangles;  // vertex indices, outward CCW (ntri)

  int32_t add_vertex(const Vector3d& p) {
    vertices.push_back(p);
    return int32_t(vertices.size() - 1);
  }
  void add_triangle(int32_t a, int32_t b, int32_t c) { triangles.push_back({a, b, c}); }
  SurfaceMesh to_surface_mesh() const;
};

// Adds the triangle (a, b, c), swapped to (a, c, b) when its normal would point against
// `outward`. For triangles in a plane with a known outward normal (caps).
void add_oriented_triangle(MeshBuilder& mesh, int32_t a, int32_t b, int32_t c,
                           const Vector3d& outward);

// Triangulates the annulus between two closed loops that are star-shaped about `centre` in the
// plane normal to `axis` (e.g. concentric rings): a monotone merge by angle about the centre, so
// the triangles never overlap. Produces outer.size() + inner.size() triangles oriented along
// `outward`. The loops may run either way round and start anywhere.
void zip_loops(MeshBuilder& mesh, const std::vector<int32_t>& outer,
               const std::vector<int32_t>& inner, const Vector3d& centre, const Vector3d& axis,
               const Vector3d& outward);

// Closes the planar boundary loop `loop` (vertex indices already in `mesh`) with a flat cap in
// its plane: a centre vertex at `centre`, and either one fan (CapStyle::fan) or concentric rings
// spaced about `target_edge` apart with a small fan in the middle (CapStyle::concentric).
// Triangles are oriented along `outward_normal`. Returns the index of the centre vertex.
int32_t append_planar_cap(MeshBuilder& mesh, const std::vector<int32_t>& loop,
                          const Vector3d& centre, const Vector3d& outward_normal,
                          double target_edge, CapStyle style);

}  // namespace vessel::datasets::detail
