// FCL 0.7 as the reference for the collision tests and the benchmark (issue 5). Never part of
// vessel_runtime: only tests and tools link FCL.
//
// (a) FclSurfacePair: FCL's native job. A BVHModel of each object's boundary surface (AABB or
//     OBBRSS), updated every frame with beginReplaceModel / replaceSubModel /
//     endReplaceModel(refit = true, bottomup = true), then collide() asking for all contacts
//     (CollisionRequest(num_max_contacts large, enable_contact = true)). It answers "do the
//     surfaces intersect": it misses full containment (fcl#418) and, unlike vertex-in-tet, it
//     sees surfaces that cross with no vertex inside (edge-through-face).
// (b) FclBroadphase: the same vertex-in-tet work through FCL's DynamicAABBTreeCollisionManager:
//     one Convex (4 vertices, 4 faces) per tet, one small Box per query vertex, refreshed every
//     frame (computeLocalAABB, computeAABB, update: fcl#577), then manager-versus-manager
//     collide(); each reported (tet, vertex) pair gets the same skip rules and exact narrow
//     phase as vessel's methods, so its contact set must equal brute force's.
#pragma once

#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "runtime/collision/collision_world.h"

namespace vessel::fcl_reference {

enum class SurfaceBv { aabb, obbrss };
const char* surface_bv_name(SurfaceBv bv);  // "fcl-aabb", "fcl-obbrss"

class FclSurfacePair {
 public:
  // Objects `a` and `b` of the scene; rest[k] points at object k's rest positions (nvertex x 3).
  FclSurfacePair(const collision::CollisionScene& scene, int a, int b, SurfaceBv bv,
                 const std::vector<const double*>& rest);
  ~FclSurfacePair();
  FclSurfacePair(const FclSurfacePair&) = delete;
  FclSurfacePair& operator=(const FclSurfacePair&) = delete;

  // Replaces both models' vertices with positions[a], positions[b] (refit), collides, and
  // returns the number of contacts FCL reports (intersecting triangle pairs).
  int64_t update_and_collide(const double* const* positions);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class FclBroadphase {
 public:
  // box_mm: edge of the box standing for each query vertex.
  FclBroadphase(const collision::CollisionScene& scene, const std::vector<const double*>& rest,
                double box_mm = 1e-6);
  ~FclBroadphase();
  FclBroadphase(const FclBroadphase&) = delete;
  FclBroadphase& operator=(const FclBroadphase&) = delete;

  // Refreshes every object's geometry and box, updates both managers, collides them and runs
  // the exact narrow phase on each reported pair. Fills contacts with global (vertex, tet)
  // pairs. Non-finite positions are not handled (the reference runs on valid frames only).
  void update_and_collide(const double* const* positions,
                          std::vector<std::pair<int32_t, int32_t>>& contacts);

  int64_t candidate_pairs() const;     // pairs FCL's broad phase reported on the last call
  int64_t narrow_phase_tests() const;  // of them, partner pairs whose exact test ran

  struct Impl;  // public only so FCL's C-style callback can reach it

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace vessel::fcl_reference
