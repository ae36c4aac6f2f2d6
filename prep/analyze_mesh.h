// Diagnosis of a triangle surface: everything a scan-derived mesh can get wrong, measured
// without changing it.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "common/types.h"

namespace vessel::prep {

// A connected component: triangles linked through shared vertices.
struct MeshComponent {
  int64_t triangles = 0;      // triangles in it
  int64_t vertices = 0;       // vertices its triangles use
  Vector3d centroid = Vector3d::Zero();   // mean of those vertices, mm
  int32_t first_triangle = 0; // its smallest triangle index
};

struct MeshReport {
  int64_t vertices = 0;                    // #V
  int64_t triangles = 0;                   // #F
  int64_t unreferenced_vertices = 0;       // vertices no triangle uses

  // Triangles with a repeated vertex index or exactly collinear corners (zero area; exact
  // predicate of CGAL's Epick kernel), in increasing order.
  std::vector<int32_t> degenerate_triangles;
  // Triangles with the same three vertices as an earlier triangle (in any order or
  // orientation), in increasing order. The earliest copy is not listed.
  std::vector<int32_t> duplicate_triangles;
  // Edges {a, b} (a < b) used by more than two triangles, sorted.
  std::vector<std::array<int32_t, 2>> non_manifold_edges;
  // Vertices whose incident triangles form more than one fan (edge-connected around the
  // vertex): two cones touching at their tips, for example. Sorted.
  std::vector<int32_t> non_manifold_vertices;

  int64_t boundary_edges = 0;              // edges used by exactly one triangle
  // Each open end as its ordered vertex ids, in the direction in which its triangles run the
  // boundary edges (so a cap triangle (next, this, centre) matches the mesh's orientation).
  // The first vertex is not repeated at the end. Loops are listed in the order of their
  // first boundary edge in the sorted edge list (deterministic).
  std::vector<std::vector<int32_t>> boundary_loops;

  std::vector<MeshComponent> components;   // largest (most triangles) first
  VectorXi triangle_component;             // index into components of each triangle (#F)

  // Edges shared by two triangles that run them in the same direction: 0 when the
  // orientation is consistent.
  int64_t inconsistent_edges = 0;
  bool consistently_oriented = true;

  // Volume enclosed by the surface, mm^3, by the divergence theorem: sum of
  // v0 . (v1 x v2) / 6. Each boundary loop is closed by a fan from its centroid first, so the
  // sign says the orientation of an open tube too: positive = outward normals, negative =
  // inward. Triangles with a repeated index are left out.
  double signed_volume = 0.0;
  double area = 0.0;                       // total triangle area, mm^2

  bool is_closed = false;    // every edge used by exactly two triangles, and #F > 0
  bool is_manifold = false;  // no degenerate-index triangle, non-manifold edge or vertex

  // One line per problem found (empty for a clean closed mesh), e.g.
  // "3 boundary loops (251 boundary edges)". For logs; the fields above are the data.
  std::vector<std::string> summary() const;
};

// Measures `mesh` (vertices #V by 3 in mm, triangles #F by 3). Linear in the mesh size apart
// from one sort of the edges. Triangle indices must be in [0, #V); coordinates finite.
MeshReport analyze_mesh(const SurfaceMesh& mesh);

}  // namespace vessel::prep
