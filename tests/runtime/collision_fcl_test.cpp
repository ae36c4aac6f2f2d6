// The collision methods checked against FCL 0.7 (tools/fcl_reference.h), on every frame of the
// small scenes of tools/collision_scenes.h:
//  (b) FCL's DynamicAABBTreeCollisionManager with a Convex per tet and a box per vertex, plus the
//      shared exact narrow phase, finds exactly brute force's (vertex, tet) set;
//  (a) FCL's BVH models of the boundary surfaces (AABB and OBBRSS, refit every frame) report a
//      contact on exactly the frames where the hash finds a penetration, except frames where one
//      object is wholly inside the other, which FCL misses (fcl#418).
#include <gtest/gtest.h>

#include <algorithm>
#include <set>
#include <utility>
#include <vector>

#include "runtime/collision/collision_world.h"
#include "tools/collision_scenes.h"
#include "tools/fcl_reference.h"

// Debian's libfcl is not built with AddressSanitizer: FCL destructors inlined into this (sanitized)
// executable free memory that the uninstrumented library allocated, which ASan would report as an
// allocation/deallocation mismatch. Only this executable turns that one check off (the hook is
// read by ASan alone; without it the function is never called).
extern "C" __attribute__((used)) const char* __asan_default_options() { return "alloc_dealloc_mismatch=0"; }

namespace vessel::collision {
namespace {

using ContactSet = std::set<std::pair<int32_t, int32_t>>;

ContactSet contact_set(const CollisionState& state) {
  ContactSet s;
  for (int32_t i = 0; i < state.ncontact; ++i) s.insert({state.contact_vertex[i], state.contact_tet[i]});
  return s;
}

std::vector<const double*> pointers(const std::vector<MatrixX3d>& x) {
  std::vector<const double*> p;
  for (const auto& m : x) p.push_back(m.data());
  return p;
}

TEST(CollisionFcl, BroadphaseManagerFindsTheBruteForceSet) {
  for (const std::string& name : collision_scenes::scene_names()) {
    SCOPED_TRACE(name);
    const collision_scenes::Scene scene = collision_scenes::make_named_scene(name);
    const CollisionScene cs = collision_scenes::make_scene(scene);
    CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    fcl_reference::FclBroadphase fcl(cs, collision_scenes::rest_pointers(scene));
    std::vector<MatrixX3d> x;
    std::vector<std::pair<int32_t, int32_t>> fcl_pairs;
    int64_t total = 0;
    for (int f = 0; f < scene.frames; ++f) {
      SCOPED_TRACE("frame " + std::to_string(f));
      scene.pose(f, x);
      const auto p = pointers(x);
      detect(cs, st, p.data(), Method::brute_force);
      const ContactSet truth = contact_set(st);
      fcl.update_and_collide(p.data(), fcl_pairs);
      const ContactSet found(fcl_pairs.begin(), fcl_pairs.end());
      EXPECT_EQ(found.size(), fcl_pairs.size()) << "FCL reported a pair twice";
      EXPECT_EQ(found, truth);
      // And the hash agrees with both.
      detect(cs, st, p.data(), Method::adaptive_hash);
      EXPECT_EQ(contact_set(st), truth);
      total += static_cast<int64_t>(truth.size());
    }
    EXPECT_GT(total, 0);
  }
}

// True when every boundary vertex of object `inner` lies in some tet of the other object:
// the surfaces cannot intersect, one object is inside the other.
bool wholly_inside(const CollisionScene& cs, const ContactSet& contacts, int inner) {
  const auto& obj = cs.objects[static_cast<size_t>(inner)];
  std::set<int32_t> covered;
  for (const auto& [v, t] : contacts)
    if (cs.vertex_object[static_cast<size_t>(v)] == inner) covered.insert(v - obj.vertex_offset);
  for (int32_t v : obj.boundary_vertices)
    if (!covered.count(v)) return false;
  return true;
}

TEST(CollisionFcl, SurfaceModelsReportContactOnTheSameFrames) {
  for (const std::string& name : collision_scenes::scene_names()) {
    const collision_scenes::Scene scene = collision_scenes::make_named_scene(name);
    if (scene.objects.size() != 2) continue;  // (a) compares two distinct surfaces
    SCOPED_TRACE(name);
    const CollisionScene cs = collision_scenes::make_scene(scene);
    CollisionState st = make_collision_state(cs, collision_scenes::rest_pointers(scene));
    for (auto bv : {fcl_reference::SurfaceBv::aabb, fcl_reference::SurfaceBv::obbrss}) {
      SCOPED_TRACE(fcl_reference::surface_bv_name(bv));
      fcl_reference::FclSurfacePair fcl(cs, 0, 1, bv, collision_scenes::rest_pointers(scene));
      std::vector<MatrixX3d> x;
      int agree_contact = 0, agree_free = 0, contained = 0;
      for (int f = 0; f < scene.frames; ++f) {
        SCOPED_TRACE("frame " + std::to_string(f));
        scene.pose(f, x);
        const auto p = pointers(x);
        detect(cs, st, p.data(), Method::adaptive_hash);
        const bool hash_contact = st.ncontact > 0;
        const bool fcl_contact = fcl.update_and_collide(p.data()) > 0;
        if (hash_contact && !fcl_contact) {
          // Allowed only for containment (fcl#418).
          const ContactSet c = contact_set(st);
          EXPECT_TRUE(wholly_inside(cs, c, 0) || wholly_inside(cs, c, 1))
              << "FCL found no contact but the surfaces should intersect";
          ++contained;
        } else {
          EXPECT_EQ(fcl_contact, hash_contact);
          (hash_contact ? agree_contact : agree_free)++;
        }
      }
      EXPECT_GT(agree_contact, 0);
      if (name != "stretched" && name != "mixed-sizes") {
        EXPECT_GT(agree_free, 0);  // the moving scenes also have frames without contact
      }
      // Only the containment scene holds frames with one object wholly inside the other.
      if (name == "containment") {
        EXPECT_GT(contained, 0);
      } else {
        EXPECT_EQ(contained, 0);
      }
    }
  }
}

}  // namespace
}  // namespace vessel::collision
