// Collision response for the contacts that detect() found (paper section 3.1; the paper gives
// no response model, so this is our choice, after Teschner et al.'s penalty approach):
//
// A vertex p of object A inside a tet of object B is pushed out of B along the shortest
// direction to B's surface: q is the closest point to p on B's boundary triangles, and a
// PENALTY force acts on p (a projection would fight the integrator and give no force to
// report or to balance a load):
//
//   normal    f_n = k (q - p) - c (v_rel . n) n,   n = (q - p) / |q - p|,  clamped so that the
//             normal force never pulls (k (q-p) . n - c v_rel . n >= 0)
//   friction  f_t = -mu |f_n| v_t / sqrt(|v_t|^2 + v_eps^2)       (regularized Coulomb)
//
// with v_rel = v_p - v_q the velocity of p relative to the surface point (v_q interpolates the
// triangle's node velocities barycentrically) and v_t its part tangent to the surface. The
// reaction -(f_n + f_t) goes to the triangle's three nodes with the barycentric weights of q,
// so momentum is conserved. Kinematic objects (tools) receive their reactions too: that is the
// force a haptic device would render; the caller does not integrate them.
//
// Closest point: B's boundary triangles are put in a uniform grid (power-of-two cell at least
// as large as every triangle's box, so a triangle covers at most 8 cells) in the same counting-
// sort table as detection, built only for objects that are penetrated this frame. The search
// visits rings of cells around p; after ring r, any triangle not yet seen is at least r cells
// away, so the search stops once the best distance is <= r cells: the closest point is exact.
// A vertex deeper than max_search_rings cells keeps the best point found so far (uncertified,
// counted in ResponseStats::uncertified), or gets no force if none was found (unresolved).
//
// Units: mm, s, kg; forces in mN, stiffness mN/mm, damping mN s/mm, velocities mm/s.
// No allocation and no throw per call; non-finite positions were excluded by detect().
#pragma once

#include <cstdint>
#include <vector>

#include "runtime/collision/cell_hash.h"
#include "runtime/collision/collision_world.h"

namespace vessel::collision {

struct ContactResponseParams {
  double stiffness = 1000.0;        // penalty stiffness k, mN/mm
  double damping = 0.0;             // normal damping c, mN s/mm
  double friction = 0.3;            // Coulomb coefficient mu (0: frictionless)
  double friction_velocity = 1.0;   // regularization speed v_eps, mm/s
  int max_search_rings = 8;         // closest-point search radius, in grid cells
};

struct ResponseStats {
  int32_t penetrating = 0;          // (vertex, object) pairs pushed out this call
  int32_t uncertified = 0;          // of them, deeper than the search radius (best point kept)
  int32_t unresolved = 0;           // (vertex, object) pairs with no surface within the radius
  double max_depth_mm = 0.0;        // largest |q - p|
  double total_normal_force_mN = 0.0;  // sum of |f_n|
};

// Scratch of the response, sized once (MuJoCo-style data).
struct ContactResponseState {
  CellHashTable table;              // boundary triangles of the penetrated objects this call
  std::vector<double> cell_mm;      // triangle grid cell of each object this call, mm (nobject)
  std::vector<uint8_t> gridded;     // 1 when the object's triangles are in the table (nobject)
  std::vector<uint32_t> vertex_done;  // objects a vertex was already pushed out of (nvertex)
  std::vector<int32_t> touched;     // vertices with vertex_done set (nvertex), first ntouched
  int32_t ntouched = 0;
  std::vector<uint32_t> triangle_stamp;  // last search that saw each triangle (total faces)
  std::vector<int32_t> triangle_offset;  // global index of each object's first triangle (nobject)
  uint32_t search = 0;              // search counter for triangle_stamp
  // Output of the last call, per penetrating (vertex, object) pair, in order:
  std::vector<int32_t> pair_vertex;     // global vertex (max_pairs)
  std::vector<int32_t> pair_object;     // the object it was inside (max_pairs)
  std::vector<double> pair_depth;       // |q - p|, mm (max_pairs)
  std::vector<double> pair_point;       // q, mm (max_pairs x 3)
  int32_t npair = 0;
  ResponseStats stats;
};

ContactResponseState make_contact_response_state(const CollisionScene& scene,
                                                 const CollisionState& detection);

// Penalty and friction forces for the contacts of detection's last detect() call.
// velocities[k]: object k's node velocities (nvertex x 3, mm/s), or nullptr (treated as 0:
// no damping, static friction only through the penalty). forces[k]: object k's force array
// (nvertex x 3, mN); the contact forces are ADDED to it. An entry of forces may be nullptr
// to discard that object's forces.
void compute_contact_forces(const CollisionScene& scene, const CollisionState& detection,
                            ContactResponseState& response, const double* const* velocities,
                            const ContactResponseParams& params, double* const* forces);

// Closest point to p on triangle (a, b, c) (Ericson, Real-Time Collision Detection, 5.1.5):
// writes q and its barycentric weights w (w0 a + w1 b + w2 c). Pure.
void closest_point_on_triangle(const double* p, const double* a, const double* b,
                               const double* c, double* q, double* w);

}  // namespace vessel::collision
