#include "runtime/collision/brute_force.h"

#include <limits>

#include "runtime/collision/detect_common.h"

namespace vessel::collision {

void detect_brute_force(const CollisionScene& scene, CollisionState& state) {
  DetectStats& st = state.stats;
  const size_t ntet = static_cast<size_t>(scene.ntet);
  // Bounding boxes of all tets, structure of arrays, so the inner loop below vectorizes. An
  // unusable tet gets an empty box (lo = +inf > hi = -inf) and is never hit.
  double* lo[3] = {&state.brute_boxes[0 * ntet], &state.brute_boxes[1 * ntet],
                   &state.brute_boxes[2 * ntet]};
  double* hi[3] = {&state.brute_boxes[3 * ntet], &state.brute_boxes[4 * ntet],
                   &state.brute_boxes[5 * ntet]};
  int64_t usable_tets_of[CollisionScene::kMaxObjects] = {};
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
      double l[3], h[3];
      if (obj.partners && detail::tet_usable(scene, state, t)) {
        detail::tet_box(scene, state, t, l, h);
        ++usable_tets_of[o];
      } else {
        l[0] = l[1] = l[2] = std::numeric_limits<double>::infinity();
        h[0] = h[1] = h[2] = -std::numeric_limits<double>::infinity();
      }
      for (int k = 0; k < 3; ++k) {
        lo[k][t] = l[k];
        hi[k][t] = h[k];
      }
    }
  }

  detail::ContactSink sink(state);
  const int32_t* tet_nodes = scene.tet_nodes.data();
  const double* x = state.positions.data();
  constexpr int32_t kBlock = 256;
  uint8_t hit[kBlock];
  for (size_t ov = 0; ov < scene.objects.size(); ++ov) {
    const CollisionScene::Object& vobj = scene.objects[ov];
    if (!vobj.partners) continue;
    for (int32_t q = vobj.query_begin; q < vobj.query_end; ++q) {
      const int32_t v = scene.query_vertices[static_cast<size_t>(q)];
      if (!state.vertex_valid[static_cast<size_t>(v)]) continue;
      ++st.vertices_queried;
      const double* p = detail::node_position(state, v);
      const double px = p[0], py = p[1], pz = p[2];
      for (size_t ot = 0; ot < scene.objects.size(); ++ot) {
        if (!(vobj.partners >> ot & 1u)) continue;
        const CollisionScene::Object& tobj = scene.objects[ot];
        st.candidate_pairs += usable_tets_of[ot];
        const int32_t end = tobj.tet_offset + tobj.ntet;
        for (int32_t base = tobj.tet_offset; base < end; base += kBlock) {
          const int32_t n = end - base < kBlock ? end - base : kBlock;
          const double *lx = lo[0] + base, *ly = lo[1] + base, *lz = lo[2] + base;
          const double *hx = hi[0] + base, *hy = hi[1] + base, *hz = hi[2] + base;
          uint8_t any = 0;
          for (int32_t i = 0; i < n; ++i) {
            hit[i] = static_cast<uint8_t>((px >= lx[i]) & (px <= hx[i]) & (py >= ly[i]) &
                                          (py <= hy[i]) & (pz >= lz[i]) & (pz <= hz[i]));
            any |= hit[i];
          }
          if (!any) continue;
          for (int32_t i = 0; i < n; ++i) {
            if (!hit[i]) continue;
            const int32_t t = base + i;
            if (ot == ov && detail::skip_same_object(scene, v, t)) continue;
            // The box test above is exact; test_candidate repeats it (cheaply) so that every
            // method runs literally the same narrow phase and counts tests the same way.
            detail::test_candidate(tet_nodes, x, v, t, sink);
          }
        }
      }
    }
  }
  sink.flush(state);
}

}  // namespace vessel::collision
