#include "tools/fcl_reference.h"

#include <fcl/broadphase/broadphase_dynamic_AABB_tree.h>
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/shape/box.h>
#include <fcl/geometry/shape/convex.h>
#include <fcl/math/bv/AABB.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>

#include <stdexcept>

#include "runtime/collision/detect_common.h"
#include "runtime/collision/point_in_tet.h"

namespace vessel::fcl_reference {

using collision::CollisionScene;

const char* surface_bv_name(SurfaceBv bv) { return bv == SurfaceBv::aabb ? "fcl-aabb" : "fcl-obbrss"; }

namespace {

// One object's boundary surface with compact vertex numbering.
struct Surface {
  std::vector<int32_t> local_vertex;  // object-local node of each surface vertex
  std::vector<fcl::Triangle> triangles;
  std::vector<fcl::Vector3d> points;  // scratch for replaceSubModel
};

Surface make_surface(const CollisionScene::Object& obj) {
  Surface s;
  s.local_vertex = obj.boundary_vertices;  // sorted
  auto compact = [&](int32_t v) {
    return static_cast<size_t>(std::lower_bound(s.local_vertex.begin(), s.local_vertex.end(), v) -
                               s.local_vertex.begin());
  };
  for (size_t f = 0; f + 2 < obj.triangles.size(); f += 3)
    s.triangles.emplace_back(compact(obj.triangles[f]), compact(obj.triangles[f + 1]),
                             compact(obj.triangles[f + 2]));
  s.points.resize(s.local_vertex.size());
  return s;
}

void gather(const Surface& s, const double* x, std::vector<fcl::Vector3d>& out) {
  for (size_t i = 0; i < s.local_vertex.size(); ++i) {
    const double* p = x + 3 * static_cast<size_t>(s.local_vertex[i]);
    out[i] = fcl::Vector3d(p[0], p[1], p[2]);
  }
}

class SurfaceModels {
 public:
  virtual ~SurfaceModels() = default;
  virtual int64_t update_and_collide(const double* xa, const double* xb) = 0;
};

template <class BV>
class TypedSurfaceModels : public SurfaceModels {
 public:
  TypedSurfaceModels(const CollisionScene::Object& a, const CollisionScene::Object& b,
                     const double* rest_a, const double* rest_b)
      : surface_{make_surface(a), make_surface(b)} {
    const double* rest[2] = {rest_a, rest_b};
    for (int k = 0; k < 2; ++k) {
      model_[k] = std::make_shared<fcl::BVHModel<BV>>();
      gather(surface_[k], rest[k], surface_[k].points);
      model_[k]->beginModel(static_cast<int>(surface_[k].triangles.size()),
                            static_cast<int>(surface_[k].points.size()));
      model_[k]->addSubModel(surface_[k].points, surface_[k].triangles);
      model_[k]->endModel();
      object_[k] = std::make_unique<fcl::CollisionObjectd>(model_[k], fcl::Transform3d::Identity());
    }
  }

  int64_t update_and_collide(const double* xa, const double* xb) override {
    const double* x[2] = {xa, xb};
    for (int k = 0; k < 2; ++k) {
      gather(surface_[k], x[k], surface_[k].points);
      model_[k]->beginReplaceModel();
      model_[k]->replaceSubModel(surface_[k].points);
      model_[k]->endReplaceModel(true, true);
      object_[k]->computeAABB();
    }
    // All contacts: FCL stops at num_max_contacts (default 1).
    fcl::CollisionRequestd request(100000000, true);
    fcl::CollisionResultd result;
    fcl::collide(object_[0].get(), object_[1].get(), request, result);
    return static_cast<int64_t>(result.numContacts());
  }

 private:
  Surface surface_[2];
  std::shared_ptr<fcl::BVHModel<BV>> model_[2];
  std::unique_ptr<fcl::CollisionObjectd> object_[2];
};

}  // namespace

struct FclSurfacePair::Impl {
  int a = 0, b = 0;
  std::unique_ptr<SurfaceModels> models;
};

FclSurfacePair::FclSurfacePair(const CollisionScene& scene, int a, int b, SurfaceBv bv,
                               const std::vector<const double*>& rest)
    : impl_(std::make_unique<Impl>()) {
  if (a == b) throw std::invalid_argument("FclSurfacePair: needs two different objects");
  impl_->a = a;
  impl_->b = b;
  const auto& oa = scene.objects[static_cast<size_t>(a)];
  const auto& ob = scene.objects[static_cast<size_t>(b)];
  if (bv == SurfaceBv::aabb)
    impl_->models = std::make_unique<TypedSurfaceModels<fcl::AABBd>>(oa, ob, rest[static_cast<size_t>(a)], rest[static_cast<size_t>(b)]);
  else
    impl_->models = std::make_unique<TypedSurfaceModels<fcl::OBBRSSd>>(oa, ob, rest[static_cast<size_t>(a)], rest[static_cast<size_t>(b)]);
}

FclSurfacePair::~FclSurfacePair() = default;

int64_t FclSurfacePair::update_and_collide(const double* const* positions) {
  return impl_->models->update_and_collide(positions[impl_->a], positions[impl_->b]);
}

// ---------------------------------------------------------------------------------------------

struct FclBroadphase::Impl {
  const CollisionScene* scene = nullptr;
  // Tets: one Convex each, its vertices in a vector we rewrite every frame.
  std::vector<std::shared_ptr<std::vector<fcl::Vector3d>>> tet_points;
  std::vector<std::shared_ptr<fcl::Convexd>> tet_shapes;
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> tet_objects;
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> vertex_objects;
  std::vector<int64_t> tags;  // user data: tet t -> t, vertex v -> -(v + 1)
  std::vector<int32_t> tet_ids, vertex_ids;
  fcl::DynamicAABBTreeCollisionManagerd tet_manager, vertex_manager;
  std::vector<double> positions;  // global (nvertex x 3) copy for the exact test
  collision::CollisionState state;  // only positions / validity are used by the shared rules
  std::vector<std::pair<int32_t, int32_t>>* out = nullptr;
  int64_t candidates = 0, narrow = 0;
};

namespace {

bool broadphase_callback(fcl::CollisionObjectd* o1, fcl::CollisionObjectd* o2, void* data) {
  auto* impl = static_cast<FclBroadphase::Impl*>(data);
  int64_t t1 = *static_cast<const int64_t*>(o1->getUserData());
  int64_t t2 = *static_cast<const int64_t*>(o2->getUserData());
  if ((t1 >= 0) == (t2 >= 0)) return false;  // tet-tet or vertex-vertex: cannot happen here
  if (t1 < 0) std::swap(t1, t2);
  const int32_t t = static_cast<int32_t>(t1), v = static_cast<int32_t>(-t2 - 1);
  ++impl->candidates;
  const CollisionScene& scene = *impl->scene;
  const int32_t ov = scene.vertex_object[static_cast<size_t>(v)];
  const int32_t ot = scene.tet_object[static_cast<size_t>(t)];
  const auto& obj = scene.objects[static_cast<size_t>(ov)];
  if (!(obj.partners >> ot & 1u)) return false;
  if (ov == ot && collision::detail::skip_same_object(scene, v, t)) return false;
  ++impl->narrow;
  const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
  const double* x = impl->state.positions.data();
  if (collision::point_in_closed_tet(x + 3 * v, x + 3 * n[0], x + 3 * n[1], x + 3 * n[2], x + 3 * n[3]))
    impl->out->emplace_back(v, t);
  return false;  // never stop early
}

}  // namespace

FclBroadphase::FclBroadphase(const CollisionScene& scene, const std::vector<const double*>& rest,
                             double box_mm)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.scene = &scene;
  m.state = collision::make_collision_state(scene, rest);
  // Faces of a positive tet, FCL's encoding: count, then the indices, outward (counter-clockwise).
  auto faces = std::make_shared<const std::vector<int>>(std::vector<int>{
      3, 1, 2, 3, 3, 0, 3, 2, 3, 0, 1, 3, 3, 0, 2, 1});
  // Tags first (their addresses must stay put), then objects.
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const auto& obj = scene.objects[o];
    if (!obj.partners) continue;
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) m.tet_ids.push_back(t);
    for (int32_t q = obj.query_begin; q < obj.query_end; ++q)
      m.vertex_ids.push_back(scene.query_vertices[static_cast<size_t>(q)]);
  }
  m.tags.reserve(m.tet_ids.size() + m.vertex_ids.size());
  for (int32_t t : m.tet_ids) m.tags.push_back(t);
  for (int32_t v : m.vertex_ids) m.tags.push_back(-int64_t(v) - 1);
  auto point_of = [&](int32_t v) {
    const int32_t o = scene.vertex_object[static_cast<size_t>(v)];
    const double* p = rest[static_cast<size_t>(o)] + 3 * static_cast<size_t>(v - scene.objects[static_cast<size_t>(o)].vertex_offset);
    return fcl::Vector3d(p[0], p[1], p[2]);
  };
  std::vector<fcl::CollisionObjectd*> tet_raw, vertex_raw;
  for (size_t i = 0; i < m.tet_ids.size(); ++i) {
    const int32_t t = m.tet_ids[i];
    auto pts = std::make_shared<std::vector<fcl::Vector3d>>(4);
    for (int k = 0; k < 4; ++k) (*pts)[static_cast<size_t>(k)] = point_of(scene.tet_nodes[4 * static_cast<size_t>(t) + static_cast<size_t>(k)]);
    auto shape = std::make_shared<fcl::Convexd>(pts, 4, faces);
    auto object = std::make_unique<fcl::CollisionObjectd>(shape, fcl::Transform3d::Identity());
    object->setUserData(&m.tags[i]);
    tet_raw.push_back(object.get());
    m.tet_points.push_back(std::move(pts));
    m.tet_shapes.push_back(std::move(shape));
    m.tet_objects.push_back(std::move(object));
  }
  auto box = std::make_shared<fcl::Boxd>(box_mm, box_mm, box_mm);
  for (size_t i = 0; i < m.vertex_ids.size(); ++i) {
    fcl::Transform3d tf = fcl::Transform3d::Identity();
    tf.translation() = point_of(m.vertex_ids[i]);
    auto object = std::make_unique<fcl::CollisionObjectd>(box, tf);
    object->setUserData(&m.tags[m.tet_ids.size() + i]);
    vertex_raw.push_back(object.get());
    m.vertex_objects.push_back(std::move(object));
  }
  m.tet_manager.registerObjects(tet_raw);
  m.tet_manager.setup();
  m.vertex_manager.registerObjects(vertex_raw);
  m.vertex_manager.setup();
}

FclBroadphase::~FclBroadphase() = default;

void FclBroadphase::update_and_collide(const double* const* positions,
                                       std::vector<std::pair<int32_t, int32_t>>& contacts) {
  Impl& m = *impl_;
  const CollisionScene& scene = *m.scene;
  // Global copy of the positions (the exact test and the skip rules read it).
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const auto& obj = scene.objects[o];
    std::copy(positions[o], positions[o] + 3 * static_cast<size_t>(obj.nvertex),
              m.state.positions.begin() + 3 * static_cast<ptrdiff_t>(obj.vertex_offset));
  }
  const double* x = m.state.positions.data();
  for (size_t i = 0; i < m.tet_ids.size(); ++i) {
    const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(m.tet_ids[i]);
    auto& pts = *m.tet_points[i];
    for (int k = 0; k < 4; ++k) {
      const double* p = x + 3 * n[k];
      pts[static_cast<size_t>(k)] = fcl::Vector3d(p[0], p[1], p[2]);
    }
    m.tet_shapes[i]->computeLocalAABB();
    m.tet_objects[i]->computeAABB();
  }
  for (size_t i = 0; i < m.vertex_ids.size(); ++i) {
    const double* p = x + 3 * m.vertex_ids[i];
    m.vertex_objects[i]->setTranslation(fcl::Vector3d(p[0], p[1], p[2]));
    m.vertex_objects[i]->computeAABB();
  }
  m.tet_manager.update();
  m.vertex_manager.update();
  contacts.clear();
  m.out = &contacts;
  m.candidates = m.narrow = 0;
  m.tet_manager.collide(&m.vertex_manager, &m, broadphase_callback);
}

int64_t FclBroadphase::candidate_pairs() const { return impl_->candidates; }
int64_t FclBroadphase::narrow_phase_tests() const { return impl_->narrow; }

}  // namespace vessel::fcl_reference
