#include "runtime/collision/collision_world.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <ctime>
#include <limits>
#include <map>
#include <string>
#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "common/error.h"
#include "runtime/collision/brute_force.h"
#include "runtime/collision/detect_common.h"
#include "runtime/collision/spatial_hash.h"
#include "runtime/collision/uniform_hash.h"

namespace vessel::collision {

const char* method_name(Method m) {
  switch (m) {
    case Method::adaptive_hash: return "adaptive-hash";
    case Method::uniform_hash: return "uniform-hash";
    case Method::brute_force: return "brute-force";
  }
  return "unknown";
}

MatrixX3i extract_boundary_triangles(const MatrixX4i& tets) {
  // Outward faces of a positively oriented tet (a, b, c, d): (b, c, d), (a, d, c), (a, b, d),
  // (a, c, b). A face is on the boundary when no other tet uses it.
  static constexpr int kFace[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  std::map<std::array<int32_t, 3>, std::pair<int, std::array<int32_t, 3>>> faces;
  for (Eigen::Index t = 0; t < tets.rows(); ++t) {
    for (const auto& f : kFace) {
      std::array<int32_t, 3> face = {tets(t, f[0]), tets(t, f[1]), tets(t, f[2])};
      std::array<int32_t, 3> key = face;
      std::sort(key.begin(), key.end());
      auto [it, inserted] = faces.try_emplace(key, 0, face);
      ++it->second.first;
    }
  }
  std::vector<std::array<int32_t, 3>> boundary;
  for (const auto& [key, use] : faces)
    if (use.first == 1) boundary.push_back(use.second);
  MatrixX3i out(static_cast<Eigen::Index>(boundary.size()), 3);
  for (size_t i = 0; i < boundary.size(); ++i)
    for (int k = 0; k < 3; ++k) out(static_cast<Eigen::Index>(i), k) = boundary[i][static_cast<size_t>(k)];
  return out;
}

CollisionScene make_collision_scene(const std::vector<CollisionObjectDesc>& objects,
                                    const std::vector<CollisionPair>& pairs,
                                    const SceneOptions& options, const std::string& where) {
  if (objects.size() > static_cast<size_t>(CollisionScene::kMaxObjects))
    throw InputError(where, "objects", std::to_string(objects.size()) + " objects, at most " +
                                           std::to_string(CollisionScene::kMaxObjects) + " supported");
  if (options.self_neighbour_rings < 0 || options.self_neighbour_rings > 8)
    throw InputError(where, "options", "self_neighbour_rings must be in 0..8, got " +
                                           std::to_string(options.self_neighbour_rings));
  CollisionScene scene;
  scene.self_neighbour_rings = options.self_neighbour_rings;
  scene.objects.resize(objects.size());
  for (size_t p = 0; p < pairs.size(); ++p) {
    const CollisionPair& pr = pairs[p];
    const int32_t n = static_cast<int32_t>(objects.size());
    if (pr.a < 0 || pr.a >= n || pr.b < 0 || pr.b >= n)
      throw InputError(where, "pair " + std::to_string(p),
                       "names object " + std::to_string(pr.a < 0 || pr.a >= n ? pr.a : pr.b) +
                           " but the scene has " + std::to_string(n));
    scene.objects[static_cast<size_t>(pr.a)].partners |= uint32_t(1) << pr.b;
    scene.objects[static_cast<size_t>(pr.b)].partners |= uint32_t(1) << pr.a;
    if (pr.a == pr.b) scene.objects[static_cast<size_t>(pr.a)].self = true;
    scene.pairs.push_back(pr);
  }

  int64_t nvertex = 0, ntet = 0;
  for (size_t o = 0; o < objects.size(); ++o) {
    const CollisionObjectDesc& d = objects[o];
    const std::string what = "object '" + d.name + "'";
    if (d.nvertex < 0) throw InputError(where, what, "negative vertex count");
    for (Eigen::Index t = 0; t < d.tets.rows(); ++t)
      for (int k = 0; k < 4; ++k)
        if (d.tets(t, k) < 0 || d.tets(t, k) >= d.nvertex)
          throw InputError(where, what, "tet " + std::to_string(t) + " names node " +
                                            std::to_string(d.tets(t, k)) + " but the object has " +
                                            std::to_string(d.nvertex));
    MatrixX3i tris = d.boundary_triangles.rows() > 0 ? d.boundary_triangles
                                                      : extract_boundary_triangles(d.tets);
    for (Eigen::Index f = 0; f < tris.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (tris(f, k) < 0 || tris(f, k) >= d.nvertex)
          throw InputError(where, what, "boundary triangle " + std::to_string(f) + " names node " +
                                            std::to_string(tris(f, k)) + " but the object has " +
                                            std::to_string(d.nvertex));
    CollisionScene::Object& obj = scene.objects[o];
    obj.name = d.name;
    obj.vertex_offset = static_cast<int32_t>(nvertex);
    obj.nvertex = d.nvertex;
    obj.tet_offset = static_cast<int32_t>(ntet);
    obj.ntet = static_cast<int32_t>(d.tets.rows());
    obj.kinematic = d.kinematic;
    obj.triangles.assign(tris.data(), tris.data() + tris.size());
    std::vector<int32_t> bv(obj.triangles);
    std::sort(bv.begin(), bv.end());
    bv.erase(std::unique(bv.begin(), bv.end()), bv.end());
    obj.boundary_vertices = std::move(bv);
    nvertex += d.nvertex;
    ntet += d.tets.rows();
    if (nvertex > std::numeric_limits<int32_t>::max() / 4 || ntet > std::numeric_limits<int32_t>::max() / 8)
      throw InputError(where, what, "too many vertices or tets for 32-bit indices");
  }
  scene.nvertex = static_cast<int32_t>(nvertex);
  scene.ntet = static_cast<int32_t>(ntet);
  scene.vertex_object.resize(static_cast<size_t>(nvertex));
  scene.tet_object.resize(static_cast<size_t>(ntet));
  scene.tet_nodes.resize(static_cast<size_t>(4 * ntet));
  for (size_t o = 0; o < objects.size(); ++o) {
    CollisionScene::Object& obj = scene.objects[o];
    const CollisionObjectDesc& d = objects[o];
    std::fill_n(scene.vertex_object.begin() + obj.vertex_offset, obj.nvertex, static_cast<int32_t>(o));
    std::fill_n(scene.tet_object.begin() + obj.tet_offset, obj.ntet, static_cast<int32_t>(o));
    for (int32_t t = 0; t < obj.ntet; ++t)
      for (int k = 0; k < 4; ++k)
        scene.tet_nodes[static_cast<size_t>(4 * (obj.tet_offset + t) + k)] = d.tets(t, k) + obj.vertex_offset;
    obj.query_begin = static_cast<int32_t>(scene.query_vertices.size());
    if (d.query == QueryVertices::all) {
      for (int32_t v = 0; v < obj.nvertex; ++v) scene.query_vertices.push_back(obj.vertex_offset + v);
    } else {
      for (int32_t v : obj.boundary_vertices) scene.query_vertices.push_back(obj.vertex_offset + v);
    }
    obj.query_end = static_cast<int32_t>(scene.query_vertices.size());
  }

  // Clusters (two-level culling): per object, tets grown breadth-first over shared nodes from
  // the lowest unassigned tet until cluster_tets are collected (deterministic, topology only).
  if (options.cluster_tets < 1)
    throw InputError(where, "options", "cluster_tets must be positive, got " + std::to_string(options.cluster_tets));
  if (options.group_clusters < 1)
    throw InputError(where, "options", "group_clusters must be positive, got " + std::to_string(options.group_clusters));
  {
    std::vector<int32_t> node_tet_offsets(static_cast<size_t>(nvertex) + 1, 0), node_tets(static_cast<size_t>(4 * ntet));
    for (size_t i = 0; i < scene.tet_nodes.size(); ++i) ++node_tet_offsets[static_cast<size_t>(scene.tet_nodes[i]) + 1];
    for (size_t v = 0; v < static_cast<size_t>(nvertex); ++v) node_tet_offsets[v + 1] += node_tet_offsets[v];
    {
      std::vector<int32_t> fill(node_tet_offsets.begin(), node_tet_offsets.end() - 1);
      for (size_t i = 0; i < scene.tet_nodes.size(); ++i)
        node_tets[static_cast<size_t>(fill[static_cast<size_t>(scene.tet_nodes[i])]++)] = static_cast<int32_t>(i / 4);
    }
    std::vector<int32_t> tet_cluster(static_cast<size_t>(ntet), -1), queue;
    std::vector<int32_t> node_mark(static_cast<size_t>(ntet) + static_cast<size_t>(nvertex) + 1, -1);  // per cluster
    std::vector<std::vector<int32_t>> queries_of, owned_of;  // per cluster, its query vertices, owned nodes
    std::vector<int32_t> query_cluster(static_cast<size_t>(nvertex), -1);
    for (size_t o = 0; o < objects.size(); ++o) {
      const CollisionScene::Object& obj = scene.objects[o];
      const size_t first_cluster = scene.clusters.size();
      for (int32_t seed = obj.tet_offset; seed < obj.tet_offset + obj.ntet; ++seed) {
        if (tet_cluster[static_cast<size_t>(seed)] >= 0) continue;
        const int32_t c = static_cast<int32_t>(scene.clusters.size());
        CollisionScene::Cluster cl;
        cl.object = static_cast<int32_t>(o);
        cl.tet_begin = static_cast<int32_t>(scene.cluster_tets.size());
        queue.assign(1, seed);
        tet_cluster[static_cast<size_t>(seed)] = c;
        int32_t taken = 0;
        for (size_t head = 0; head < queue.size() && taken < options.cluster_tets; ++head) {
          const int32_t t = queue[head];
          scene.cluster_tets.push_back(t);
          ++taken;
          for (int k = 0; k < 4; ++k) {
            const int32_t v = scene.tet_nodes[4 * static_cast<size_t>(t) + static_cast<size_t>(k)];
            for (int32_t i = node_tet_offsets[static_cast<size_t>(v)]; i < node_tet_offsets[static_cast<size_t>(v) + 1]; ++i) {
              const int32_t u = node_tets[static_cast<size_t>(i)];
              if (tet_cluster[static_cast<size_t>(u)] >= 0) continue;
              tet_cluster[static_cast<size_t>(u)] = c;
              queue.push_back(u);
            }
          }
        }
        // Tets queued but not taken go back to the pool.
        for (size_t head = static_cast<size_t>(taken); head < queue.size(); ++head) tet_cluster[static_cast<size_t>(queue[head])] = -1;
        cl.tet_end = static_cast<int32_t>(scene.cluster_tets.size());
        scene.clusters.push_back(cl);
      }
      // Owners: the cluster of a node's first tet; query vertices in no tet, tet-less clusters.
      for (int32_t v = obj.vertex_offset; v < obj.vertex_offset + obj.nvertex; ++v)
        if (node_tet_offsets[static_cast<size_t>(v)] < node_tet_offsets[static_cast<size_t>(v) + 1])
          query_cluster[static_cast<size_t>(v)] = tet_cluster[static_cast<size_t>(node_tets[static_cast<size_t>(node_tet_offsets[static_cast<size_t>(v)])])];
      int32_t loose_cluster = -1, loose_count = 0;
      for (int32_t q = obj.query_begin; q < obj.query_end; ++q) {
        const int32_t v = scene.query_vertices[static_cast<size_t>(q)];
        if (query_cluster[static_cast<size_t>(v)] >= 0) continue;
        if (loose_cluster < 0 || loose_count >= options.cluster_tets) {
          loose_cluster = static_cast<int32_t>(scene.clusters.size());
          CollisionScene::Cluster cl;
          cl.object = static_cast<int32_t>(o);
          cl.tet_begin = cl.tet_end = static_cast<int32_t>(scene.cluster_tets.size());
          scene.clusters.push_back(cl);
          loose_count = 0;
        }
        query_cluster[static_cast<size_t>(v)] = loose_cluster;
        ++loose_count;
      }
      queries_of.resize(scene.clusters.size());
      owned_of.resize(scene.clusters.size());
      for (int32_t q = obj.query_begin; q < obj.query_end; ++q) {
        const int32_t v = scene.query_vertices[static_cast<size_t>(q)];
        queries_of[static_cast<size_t>(query_cluster[static_cast<size_t>(v)])].push_back(v);
      }
      for (int32_t v = obj.vertex_offset; v < obj.vertex_offset + obj.nvertex; ++v)
        if (query_cluster[static_cast<size_t>(v)] >= 0) owned_of[static_cast<size_t>(query_cluster[static_cast<size_t>(v)])].push_back(v);
      (void)first_cluster;
    }
    queries_of.resize(scene.clusters.size());
    owned_of.resize(scene.clusters.size());
    for (size_t c = 0; c < scene.clusters.size(); ++c) {
      CollisionScene::Cluster& cl = scene.clusters[c];
      cl.query_begin = static_cast<int32_t>(scene.cluster_queries.size());
      scene.cluster_queries.insert(scene.cluster_queries.end(), queries_of[c].begin(), queries_of[c].end());
      cl.query_end = static_cast<int32_t>(scene.cluster_queries.size());
      cl.node_begin = static_cast<int32_t>(scene.cluster_nodes.size());
      scene.cluster_nodes.insert(scene.cluster_nodes.end(), owned_of[c].begin(), owned_of[c].end());
      cl.node_end = static_cast<int32_t>(scene.cluster_nodes.size());
      cl.touch_begin = static_cast<int32_t>(scene.cluster_touch.size());
      const int32_t mark = static_cast<int32_t>(c);
      for (int32_t i = cl.tet_begin; i < cl.tet_end; ++i)
        for (int k = 0; k < 4; ++k) {
          const int32_t owner = query_cluster[static_cast<size_t>(scene.tet_nodes[4 * static_cast<size_t>(scene.cluster_tets[static_cast<size_t>(i)]) + static_cast<size_t>(k)])];
          if (node_mark[static_cast<size_t>(owner)] == mark) continue;
          node_mark[static_cast<size_t>(owner)] = mark;
          scene.cluster_touch.push_back(owner);
        }
      cl.touch_end = static_cast<int32_t>(scene.cluster_touch.size());
    }
    for (int32_t v = 0; v < scene.nvertex; ++v)
      if (query_cluster[static_cast<size_t>(v)] < 0) scene.unowned_nodes.push_back(v);
    // Groups: up to group_clusters clusters of one object grown breadth-first over the touch
    // lists from the lowest unassigned cluster (compact, like the clusters themselves); a
    // group's touch list is its clusters and their touch lists, each cluster once.
    std::vector<int32_t> group_of(scene.clusters.size(), -1), group_mark(scene.clusters.size(), -1), frontier;
    for (size_t seed = 0; seed < scene.clusters.size(); ++seed) {
      if (group_of[seed] >= 0) continue;
      const int32_t g = static_cast<int32_t>(scene.cluster_groups.size());
      const int32_t object = scene.clusters[seed].object;
      CollisionScene::ClusterGroup gr;
      gr.cluster_begin = static_cast<int32_t>(scene.group_clusters.size());
      gr.touch_begin = static_cast<int32_t>(scene.group_touch.size());
      frontier.assign(1, static_cast<int32_t>(seed));
      group_of[seed] = g;
      for (size_t head = 0; head < frontier.size(); ++head) {
        const int32_t c = frontier[head];
        scene.group_clusters.push_back(c);
        if (static_cast<int>(scene.group_clusters.size()) - gr.cluster_begin >= options.group_clusters) break;
        const CollisionScene::Cluster& cl = scene.clusters[static_cast<size_t>(c)];
        for (int32_t i = cl.touch_begin; i < cl.touch_end; ++i) {
          const int32_t n = scene.cluster_touch[static_cast<size_t>(i)];
          if (group_of[static_cast<size_t>(n)] >= 0 || scene.clusters[static_cast<size_t>(n)].object != object) continue;
          group_of[static_cast<size_t>(n)] = g;
          frontier.push_back(n);
        }
      }
      gr.cluster_end = static_cast<int32_t>(scene.group_clusters.size());
      // Queued but not taken: back to the pool.
      for (size_t head = static_cast<size_t>(gr.cluster_end - gr.cluster_begin); head < frontier.size(); ++head)
        group_of[static_cast<size_t>(frontier[head])] = -1;
      for (int32_t m = gr.cluster_begin; m < gr.cluster_end; ++m) {
        const int32_t c = scene.group_clusters[static_cast<size_t>(m)];
        auto add = [&](int32_t member) {
          if (group_mark[static_cast<size_t>(member)] == g) return;
          group_mark[static_cast<size_t>(member)] = g;
          scene.group_touch.push_back(member);
        };
        add(c);
        const CollisionScene::Cluster& cl = scene.clusters[static_cast<size_t>(c)];
        for (int32_t i = cl.touch_begin; i < cl.touch_end; ++i) add(scene.cluster_touch[static_cast<size_t>(i)]);
      }
      gr.touch_end = static_cast<int32_t>(scene.group_touch.size());
      scene.cluster_groups.push_back(gr);
    }
    scene.cluster_group = std::move(group_of);
    scene.cluster_tet_nodes.resize(scene.tet_nodes.size());
    for (size_t i = 0; i < scene.cluster_tets.size(); ++i)
      for (size_t k = 0; k < 4; ++k)
        scene.cluster_tet_nodes[4 * i + k] = scene.tet_nodes[4 * static_cast<size_t>(scene.cluster_tets[i]) + k];
  }

  // Self-collision neighbourhoods: breadth-first over the tet edge graph (two nodes are joined
  // when they share a tet), to self_neighbour_rings rings.
  scene.neighbour_offsets.assign(static_cast<size_t>(nvertex) + 1, 0);
  std::vector<std::vector<int32_t>> rows(static_cast<size_t>(nvertex));
  for (size_t o = 0; o < objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.self || scene.self_neighbour_rings == 0) continue;
    std::vector<std::vector<int32_t>> adjacent(static_cast<size_t>(obj.nvertex));
    const MatrixX4i& tets = objects[o].tets;
    for (Eigen::Index t = 0; t < tets.rows(); ++t)
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
          if (i != j) adjacent[static_cast<size_t>(tets(t, i))].push_back(tets(t, j));
    for (auto& a : adjacent) {
      std::sort(a.begin(), a.end());
      a.erase(std::unique(a.begin(), a.end()), a.end());
    }
    std::vector<int32_t> seen(static_cast<size_t>(obj.nvertex), -1);
    std::vector<int32_t> frontier, next;
    for (int32_t v = 0; v < obj.nvertex; ++v) {
      std::vector<int32_t>& row = rows[static_cast<size_t>(obj.vertex_offset + v)];
      seen[static_cast<size_t>(v)] = v;
      frontier.assign(1, v);
      for (int ring = 0; ring < scene.self_neighbour_rings && !frontier.empty(); ++ring) {
        next.clear();
        for (int32_t u : frontier)
          for (int32_t w : adjacent[static_cast<size_t>(u)])
            if (seen[static_cast<size_t>(w)] != v) {
              seen[static_cast<size_t>(w)] = v;
              next.push_back(w);
              row.push_back(w + obj.vertex_offset);
            }
        frontier.swap(next);
      }
      std::sort(row.begin(), row.end());
    }
  }
  for (size_t v = 0; v < rows.size(); ++v)
    scene.neighbour_offsets[v + 1] = scene.neighbour_offsets[v] + static_cast<int32_t>(rows[v].size());
  scene.neighbours.reserve(static_cast<size_t>(scene.neighbour_offsets.back()));
  for (const auto& row : rows) scene.neighbours.insert(scene.neighbours.end(), row.begin(), row.end());
  return scene;
}

namespace {

// Frame input: copies the positions into the state and marks the finite ones.
void load_positions(const CollisionScene& scene, CollisionState& state, const double* const* positions) {
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    const double* src = positions[o];
    double* dst = state.positions.data() + 3 * static_cast<size_t>(obj.vertex_offset);
    uint8_t* valid = state.vertex_valid.data() + obj.vertex_offset;
    for (int32_t v = 0; v < obj.nvertex; ++v) {
      const double x = src[3 * v], y = src[3 * v + 1], z = src[3 * v + 2];
      dst[3 * v] = x;
      dst[3 * v + 1] = y;
      dst[3 * v + 2] = z;
      // x - x is 0 for finite x and NaN for Inf or NaN: one test for all three coordinates.
      valid[v] = ((x - x) + (y - y) + (z - z)) == 0.0;
    }
  }
}

// The union of the own boxes (ncluster x 6) of the clusters list[begin..end), written to out
// (lo xyz, hi xyz; lo > hi when the list is empty or holds only empty boxes).
inline void union_of_own_boxes(const double* own, const int32_t* list, int32_t begin, int32_t end, double* out) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
#if defined(__SSE2__)
  // The box as three lane pairs (lo x, lo y), (lo z, hi x), (hi y, hi z): the middle pair
  // takes the min in lane 0 and the max in lane 1.
  __m128d lo_xy = _mm_set1_pd(kInf), mid = _mm_set_pd(-kInf, kInf), hi_yz = _mm_set1_pd(-kInf);
  for (int32_t i = begin; i < end; ++i) {
    const double* b = own + 6 * static_cast<size_t>(list[i]);
    const __m128d m = _mm_loadu_pd(b + 2);
    lo_xy = _mm_min_pd(lo_xy, _mm_loadu_pd(b));
    mid = _mm_move_sd(_mm_max_pd(mid, m), _mm_min_pd(mid, m));
    hi_yz = _mm_max_pd(hi_yz, _mm_loadu_pd(b + 4));
  }
  _mm_storeu_pd(out, lo_xy);
  _mm_storeu_pd(out + 2, mid);
  _mm_storeu_pd(out + 4, hi_yz);
#else
  double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
  for (int32_t i = begin; i < end; ++i) {
    const double* b = own + 6 * static_cast<size_t>(list[i]);
    for (int k = 0; k < 3; ++k) {
      lo[k] = b[k] < lo[k] ? b[k] : lo[k];
      hi[k] = b[3 + k] > hi[k] ? b[3 + k] : hi[k];
    }
  }
  for (int k = 0; k < 3; ++k) {
    out[k] = lo[k];
    out[3 + k] = hi[k];
  }
#endif
}

// One node's frame input: its position copied from src into dst (3 each) and its validity.
inline bool load_node(const double* src, double* dst) {
  const double x = src[0], y = src[1], z = src[2];
  dst[0] = x;
  dst[1] = y;
  dst[2] = z;
  return ((x - x) + (y - y) + (z - z)) == 0.0;
}

// The region of interest (detect_common.h): cluster boxes, the region where a partner's query
// vertex can lie in a tet, the clusters that meet it, and the fine grid's vertex marks. It also
// loads the frame's positions (load_positions' work): the own boxes read every owned node
// anyway, so the copy and the validity test are done in that same pass, and the nodes owned by
// no cluster are copied after it.
void build_region_of_interest(const CollisionScene& scene, CollisionState& state, const double* const* positions) {
  const size_t nc = scene.clusters.size();
  const size_t nobject = scene.objects.size();
  const double* x = state.positions.data();
  const uint8_t* valid = state.vertex_valid.data();
  double* box = state.cluster_box.data();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Per object: the box of its valid nodes (union of its cluster boxes) and of its valid
  // query vertices.
  double node_lo[CollisionScene::kMaxObjects][3], node_hi[CollisionScene::kMaxObjects][3];
  double query_lo[CollisionScene::kMaxObjects][3], query_hi[CollisionScene::kMaxObjects][3];
  for (size_t o = 0; o < nobject; ++o)
    for (int k = 0; k < 3; ++k) {
      node_lo[o][k] = query_lo[o][k] = kInf;
      node_hi[o][k] = query_hi[o][k] = -kInf;
    }
  double* own = state.cluster_own_box.data();
#if defined(__SSE2__)
  // Per object, in lanes: node box lo xy, lo z, hi xy, hi z, then the query box the same way.
  __m128d object_acc[CollisionScene::kMaxObjects][8];
  for (size_t o = 0; o < nobject; ++o)
    for (int k = 0; k < 8; ++k) object_acc[o][k] = _mm_set1_pd(k % 4 < 2 ? kInf : -kInf);
#endif
  double* dst = state.positions.data();
  uint8_t* valid_out = state.vertex_valid.data();
  const int32_t* nodes = scene.cluster_nodes.data();
  for (size_t c = 0; c < nc; ++c) {
    const CollisionScene::Cluster& cl = scene.clusters[c];
    const size_t o = static_cast<size_t>(cl.object);
    double lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf};
    // Object o's input: its node v (global) is at src + 3 (v - vertex_offset).
    const double* src = positions[o];
    const int32_t offset = scene.objects[o].vertex_offset;
    if (!scene.objects[o].partners) {
      for (int32_t i = cl.node_begin; i < cl.node_end; ++i) {
        const int32_t v = nodes[i];
        valid_out[v] = load_node(src + 3 * static_cast<size_t>(v - offset), dst + 3 * static_cast<size_t>(v));
      }
    } else {
#if defined(__SSE2__)
      // Two lanes (x, y) and one (z): half the min / max instructions of the scalar loop.
      // Validity in aggregate: the sum over the cluster's nodes of (x - x) + (y - y) + (z - z)
      // is 0 exactly when every coordinate is finite (a non-finite one makes it NaN), so the
      // pass marks every node valid and, only when the sum says otherwise (rare), redoes the
      // cluster node by node with load_positions' test, the box over the valid nodes only.
      __m128d lo_xy = _mm_set1_pd(kInf), hi_xy = _mm_set1_pd(-kInf), lo_z = lo_xy, hi_z = hi_xy;
      __m128d finite_xy = _mm_setzero_pd(), finite_z = _mm_setzero_pd();
      for (int32_t i = cl.node_begin; i < cl.node_end; ++i) {
        const int32_t v = nodes[i];
        const double* s = src + 3 * static_cast<size_t>(v - offset);
        const __m128d xy = _mm_loadu_pd(s), z = _mm_load_sd(s + 2);
        double* p = dst + 3 * static_cast<size_t>(v);
        _mm_storeu_pd(p, xy);
        _mm_store_sd(p + 2, z);
        valid_out[v] = 1;
        finite_xy = _mm_add_pd(finite_xy, _mm_sub_pd(xy, xy));
        finite_z = _mm_add_sd(finite_z, _mm_sub_sd(z, z));
        lo_xy = _mm_min_pd(lo_xy, xy);
        hi_xy = _mm_max_pd(hi_xy, xy);
        lo_z = _mm_min_sd(lo_z, z);
        hi_z = _mm_max_sd(hi_z, z);
      }
      if (_mm_cvtsd_f64(_mm_add_sd(_mm_add_sd(finite_xy, _mm_unpackhi_pd(finite_xy, finite_xy)), finite_z)) != 0.0) {
        lo_xy = lo_z = _mm_set1_pd(kInf);
        hi_xy = hi_z = _mm_set1_pd(-kInf);
        for (int32_t i = cl.node_begin; i < cl.node_end; ++i) {
          const int32_t v = nodes[i];
          const double* p = dst + 3 * static_cast<size_t>(v);
          valid_out[v] = load_node(p, dst + 3 * static_cast<size_t>(v));
          if (!valid_out[v]) continue;
          const __m128d xy = _mm_loadu_pd(p), z = _mm_load_sd(p + 2);
          lo_xy = _mm_min_pd(lo_xy, xy);
          hi_xy = _mm_max_pd(hi_xy, xy);
          lo_z = _mm_min_sd(lo_z, z);
          hi_z = _mm_max_sd(hi_z, z);
        }
      }
      // The own box and the object's node and query boxes, in lanes.
      _mm_storeu_pd(own + 6 * c, lo_xy);
      _mm_store_sd(own + 6 * c + 2, lo_z);
      _mm_storeu_pd(own + 6 * c + 3, hi_xy);
      _mm_store_sd(own + 6 * c + 5, hi_z);
      __m128d* acc = object_acc[o];
      acc[0] = _mm_min_pd(acc[0], lo_xy);
      acc[1] = _mm_min_sd(acc[1], lo_z);
      acc[2] = _mm_max_pd(acc[2], hi_xy);
      acc[3] = _mm_max_sd(acc[3], hi_z);
      if (cl.query_begin < cl.query_end) {
        acc[4] = _mm_min_pd(acc[4], lo_xy);
        acc[5] = _mm_min_sd(acc[5], lo_z);
        acc[6] = _mm_max_pd(acc[6], hi_xy);
        acc[7] = _mm_max_sd(acc[7], hi_z);
      }
      continue;
#else
      for (int32_t i = cl.node_begin; i < cl.node_end; ++i) {
        const int32_t v = nodes[i];
        double* p = dst + 3 * static_cast<size_t>(v);
        valid_out[v] = load_node(src + 3 * static_cast<size_t>(v - offset), p);
        if (!valid_out[v]) continue;
        for (int k = 0; k < 3; ++k) {
          lo[k] = p[k] < lo[k] ? p[k] : lo[k];
          hi[k] = p[k] > hi[k] ? p[k] : hi[k];
        }
      }
#endif
      // The query box: of the clusters owning query vertices (their own box holds them).
      if (cl.query_begin < cl.query_end)
        for (int k = 0; k < 3; ++k) {
          query_lo[o][k] = std::min(query_lo[o][k], lo[k]);
          query_hi[o][k] = std::max(query_hi[o][k], hi[k]);
        }
    }
    for (int k = 0; k < 3; ++k) {
      own[6 * c + static_cast<size_t>(k)] = lo[k];
      own[6 * c + 3 + static_cast<size_t>(k)] = hi[k];
      node_lo[o][k] = std::min(node_lo[o][k], lo[k]);
      node_hi[o][k] = std::max(node_hi[o][k], hi[k]);
    }
  }
#if defined(__SSE2__)
  for (size_t o = 0; o < nobject; ++o) {
    const __m128d* acc = object_acc[o];
    double b[8][2];
    for (int k = 0; k < 8; ++k) _mm_storeu_pd(b[k], acc[k]);
    for (int k = 0; k < 3; ++k) {
      const int lane = k < 2 ? k : 0;
      node_lo[o][k] = std::min(node_lo[o][k], b[k < 2 ? 0 : 1][lane]);
      node_hi[o][k] = std::max(node_hi[o][k], b[k < 2 ? 2 : 3][lane]);
      query_lo[o][k] = std::min(query_lo[o][k], b[k < 2 ? 4 : 5][lane]);
      query_hi[o][k] = std::max(query_hi[o][k], b[k < 2 ? 6 : 7][lane]);
    }
  }
#endif
  for (int32_t v : scene.unowned_nodes) {
    const size_t o = static_cast<size_t>(scene.vertex_object[static_cast<size_t>(v)]);
    valid_out[v] = load_node(positions[o] + 3 * static_cast<size_t>(v - scene.objects[o].vertex_offset),
                             dst + 3 * static_cast<size_t>(v));
  }
  // The region: the union, over ordered pairs (a, b), of box(a's query vertices) and
  // box(b's nodes) intersected; a vertex of a inside a tet of b lies in both.
  double* rlo = state.region_lo;
  double* rhi = state.region_hi;
  for (int k = 0; k < 3; ++k) {
    rlo[k] = kInf;
    rhi[k] = -kInf;
  }
  for (const CollisionPair& pr : scene.pairs)
    for (int dir = 0; dir < 2; ++dir) {
      const size_t a = static_cast<size_t>(dir ? pr.b : pr.a), b = static_cast<size_t>(dir ? pr.a : pr.b);
      double lo[3], hi[3];
      bool empty = false;
      for (int k = 0; k < 3; ++k) {
        lo[k] = std::max(query_lo[a][k], node_lo[b][k]);
        hi[k] = std::min(query_hi[a][k], node_hi[b][k]);
        empty = empty || !(lo[k] <= hi[k]);
      }
      if (empty) continue;
      for (int k = 0; k < 3; ++k) {
        rlo[k] = std::min(rlo[k], lo[k]);
        rhi[k] = std::max(rhi[k], hi[k]);
      }
    }
  state.nactive = 0;
  state.roi_active = true;
  state.fine_dims[0] = state.fine_dims[1] = state.fine_dims[2] = 0;
  if (!(rlo[0] <= rhi[0] && rlo[1] <= rhi[1] && rlo[2] <= rhi[2])) return;  // no pair can touch

  // The fine grid: cells of fine_min_cell_mm (roi_cell_edges mean rest edges), doubled until the
  // region and a margin of one unmarked cell per side fit (detect_common.h fine_coordinate),
  // with fewer than 2^15 cells per axis (packed_fine_node). Any positive factor keeps the fine
  // coordinate monotone; doubling multiplies it by an exact power of two.
  constexpr int kMaxExponent = 1000;  // power_of_two() is exact up to 2^+-1022
  constexpr double kMaxCellsPerAxis = 32000.0;
  int exponent = std::clamp(ceil_log2(state.fine_min_cell_mm), -kMaxExponent, kMaxExponent);
  int64_t ncell = 1;
  double span[3];
  for (double inv = 1.0 / state.fine_min_cell_mm;; ++exponent, inv *= 0.5) {
    state.fine_inv = inv;
    double cells = 1.0;
    bool axis_fits = true;
    for (int k = 0; k < 3; ++k) {
      span[k] = (rhi[k] - rlo[k]) * state.fine_inv;
      const double axis = std::floor(std::min(span[k], 1e12)) + 3.0;
      axis_fits = axis_fits && axis <= kMaxCellsPerAxis;
      cells *= axis;
    }
    if (axis_fits && cells <= static_cast<double>(state.capacity.max_grid_cells)) break;
    if (exponent >= kMaxExponent) {  // cannot fit (coordinates near the double range): no culling
      state.roi_active = false;
      return;
    }
  }
  for (int k = 0; k < 3; ++k) {
    state.fine_dims[k] = static_cast<int64_t>(std::min(span[k], 1e12)) + 3;
    state.fine_top[k] = static_cast<double>(state.fine_dims[k] - 1);
    ncell *= state.fine_dims[k];
  }
  // A new frame for the packed node cells (all stale); on wrap-around, clear the stamps.
  if (++state.node_fine_frame == 0) {
    std::fill(state.node_fine_stamp.begin(), state.node_fine_stamp.end(), 0u);
    state.node_fine_frame = 1;
  }
  state.stats.roi_cell_mm = 1.0 / state.fine_inv;
  std::memset(state.fine_vertices.data(), 0, static_cast<size_t>(ncell) * sizeof(uint32_t));
  std::memset(state.fine_tets.data(), 0, static_cast<size_t>(ncell) * sizeof(uint32_t));
  std::memset(state.fine_levels.data(), 0, static_cast<size_t>(ncell));

  // Clusters that meet the region; their query vertices inside it mark their cells. Group by
  // group (CollisionScene::cluster_groups): the group's box, the union of the own boxes of its
  // touch list, holds its clusters' tet boxes and own boxes, so a group missing the region is
  // skipped whole and only the clusters of the other groups get their tet box this frame.
  uint32_t* fine_vertices = state.fine_vertices.data();
  int64_t* active_tets = state.active_tets.data();
  for (size_t o = 0; o < nobject; ++o) active_tets[o] = 0;
  const int32_t* touch = scene.cluster_touch.data();
  int32_t* query_cell = state.query_fine_cell.data();
  const int32_t* group_touch = scene.group_touch.data();
  double* group_box = state.group_box.data();
  uint8_t* group_near = state.group_near.data();
  for (size_t g = 0; g < scene.cluster_groups.size(); ++g) {
    const CollisionScene::ClusterGroup& gr = scene.cluster_groups[g];
    union_of_own_boxes(own, group_touch, gr.touch_begin, gr.touch_end, group_box + 6 * g);
    group_near[g] = detail::boxes_overlap(rlo, rhi, group_box + 6 * g);
  }
  // The clusters of the groups that meet the region, in cluster order (the order of the
  // hashed tets and of the contacts does not depend on the grouping).
  const int32_t* cluster_group = scene.cluster_group.data();
  {
    for (size_t c = 0; c < nc; ++c) {
      if (!group_near[cluster_group[c]]) continue;
      const CollisionScene::Cluster& cl = scene.clusters[c];
      union_of_own_boxes(own, touch, cl.touch_begin, cl.touch_end, box + 6 * c);
      if (!detail::boxes_overlap(rlo, rhi, box + 6 * c) && !detail::boxes_overlap(rlo, rhi, own + 6 * c)) continue;
      state.active_clusters[static_cast<size_t>(state.nactive++)] = static_cast<int32_t>(c);
      active_tets[cl.object] += cl.tet_end - cl.tet_begin;
      const uint32_t bit = uint32_t(1) << cl.object;
      for (int32_t i = cl.query_begin; i < cl.query_end; ++i) {
        const int32_t v = scene.cluster_queries[static_cast<size_t>(i)];
        const double* p = x + 3 * static_cast<size_t>(v);
        if (!valid[v] || !detail::boxes_overlap(p, p, rlo, rhi)) {
          query_cell[i] = -1;
          continue;
        }
        const size_t cell = detail::fine_cell(state, p);
        query_cell[i] = static_cast<int32_t>(cell);  // for query_grid (fewer than 2^24 cells)
        fine_vertices[cell] |= bit;
      }
    }
  }
  state.stats.clusters_near = state.nactive;
}

double mean_edge_length_impl(const CollisionScene& scene, const double* const* positions) {
  double sum = 0.0;
  int64_t count = 0;
  static constexpr int kEdge[6][2] = {{0, 1}, {0, 2}, {0, 3}, {1, 2}, {1, 3}, {2, 3}};
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    const double* x = positions[o];
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
      const int32_t* n = scene.tet_nodes.data() + 4 * static_cast<size_t>(t);
      for (const auto& e : kEdge) {
        const double* a = x + 3 * (n[e[0]] - obj.vertex_offset);
        const double* b = x + 3 * (n[e[1]] - obj.vertex_offset);
        const double d = std::sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                                   (a[2] - b[2]) * (a[2] - b[2]));
        if (std::isfinite(d)) {
          sum += d;
          ++count;
        }
      }
    }
  }
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

}  // namespace

double mean_edge_length(const CollisionScene& scene, const double* const* positions) {
  return mean_edge_length_impl(scene, positions);
}

CollisionState make_collision_state(const CollisionScene& scene,
                                    const std::vector<const double*>& rest_positions,
                                    const CollisionCapacity& capacity) {
  const std::string where = "collision state";
  if (rest_positions.size() != scene.objects.size())
    throw InputError(where, "rest positions", std::to_string(rest_positions.size()) +
                                                  " arrays for " + std::to_string(scene.objects.size()) +
                                                  " objects");
  for (size_t o = 0; o < rest_positions.size(); ++o)
    if (!rest_positions[o] && scene.objects[o].nvertex > 0)
      throw InputError(where, "rest positions", "no array for object '" + scene.objects[o].name + "'");
  if (capacity.entries_per_bucket < 1 || capacity.max_grid_cells < 1 || capacity.max_contacts < 0 ||
      capacity.max_hash_entries < 0 || !(capacity.roi_cell_edges > 0.0))
    throw InputError(where, "capacity", "every capacity must be positive");

  CollisionState state;
  state.capacity = capacity;
  const size_t nv = static_cast<size_t>(scene.nvertex), nt = static_cast<size_t>(scene.ntet);
  state.positions.assign(3 * nv, 0.0);
  state.vertex_valid.assign(nv, 0);
  state.tet_enabled.assign(nt, 1);
  state.hashed.resize(nt);
  state.brute_boxes.assign(6 * nt, 0.0);

  const double edge = mean_edge_length_impl(scene, rest_positions.data());
  int64_t participating_tets = 0;
  for (const auto& obj : scene.objects)
    if (obj.partners) participating_tets += obj.ntet;
  if (participating_tets > 0 && !(edge > 0.0 && std::isfinite(edge)))
    throw InputError(where, "rest positions", "the tets have no finite, non-zero edge length");
  state.uniform_cell_mm = edge > 0.0 ? edge : 1.0;
  // Entry capacity: the adaptive rule's bound (8 per tet), or 4x the uniform grid's count on
  // the rest positions, whichever is larger.
  int64_t entries = capacity.max_hash_entries;
  if (entries == 0) {
    int64_t uniform_rest = 0;
    const double inv = 1.0 / state.uniform_cell_mm;
    for (size_t o = 0; o < scene.objects.size(); ++o) {
      const CollisionScene::Object& obj = scene.objects[o];
      if (!obj.partners) continue;
      const double* x = rest_positions[o];
      for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
        double lo[3], hi[3];
        for (int k = 0; k < 3; ++k) {
          lo[k] = std::numeric_limits<double>::infinity();
          hi[k] = -lo[k];
        }
        for (int i = 0; i < 4; ++i) {
          const double* p = x + 3 * (scene.tet_nodes[4 * static_cast<size_t>(t) + i] - obj.vertex_offset);
          for (int k = 0; k < 3; ++k) {
            lo[k] = std::min(lo[k], p[k]);
            hi[k] = std::max(hi[k], p[k]);
          }
        }
        const TetGridBlock b = uniform_tet_block(lo, hi, inv);
        uniform_rest += std::min<int64_t>(b.cells, 1 << 20);
      }
    }
    entries = std::max<int64_t>(8 * participating_tets, 4 * uniform_rest) + 1024;
  }
  entries = std::min<int64_t>(entries, std::numeric_limits<int32_t>::max() / 2);
  int bits = 1;
  while (bits < 28 && (int64_t(1) << bits) * capacity.entries_per_bucket < entries) ++bits;
  if (capacity.max_grid_cells > (1 << 24))
    throw InputError(where, "capacity", "max_grid_cells is at most 2^24");
  state.table = QuantizedCellTable(bits, static_cast<int32_t>(entries));
  state.pending.assign(static_cast<size_t>(entries), CollisionState::PendingEntry{});

  // Grids in use and the query's list of them: at most one grid per hashed tet, and per object
  // at most 128 levels x 64 per-axis deltas.
  state.grids_in_use.assign(128 * scene.objects.size(), 0);
  state.grid_refs.resize(std::min<size_t>(nt, 128 * 64 * scene.objects.size()) + 1);
  // Per-axis rule: each object's base cell per axis, 2^-phase mm with phase in [0, 1). A tet's
  // level on an axis is set by where log2 of its extent falls between two integers; the base
  // shifts those ends away from the mesh's tets: phase is the circular mean of frac(log2 e)
  // over the rest tets' extents e on that axis, plus 1/2 (a mesh generated at 0.5 mm would
  // otherwise split between the 0.5 and the 1 mm cell; with the base its tets share the cell
  // 0.71 mm). The mean is circular so that sizes a power of two apart (a fine part and a part
  // meshed 4x coarser) count as the same phase.
  state.level_inv_base.assign(3 * scene.objects.size(), 1.0);
  state.axis_delta.assign(3 * scene.objects.size(), 0);
  state.cell_scale_step.assign(scene.objects.size(), 0);
  state.cell_inv_scale.assign(scene.objects.size(), 1.0);
  state.object_entries.assign(scene.objects.size(), 0);
  state.object_candidates.assign(scene.objects.size(), 0);
  state.active_tets.assign(scene.objects.size(), 0);
  for (size_t o = 0; o < scene.objects.size(); ++o) {
    const CollisionScene::Object& obj = scene.objects[o];
    if (!obj.partners) continue;
    double sum_cos[3] = {0, 0, 0}, sum_sin[3] = {0, 0, 0};
    const double* x = rest_positions[o];
    constexpr double kTwoPi = 6.283185307179586;
    for (int32_t t = obj.tet_offset; t < obj.tet_offset + obj.ntet; ++t) {
      for (int k = 0; k < 3; ++k) {
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (int i = 0; i < 4; ++i) {
          const double v = x[3 * (scene.tet_nodes[4 * static_cast<size_t>(t) + static_cast<size_t>(i)] - obj.vertex_offset) + k];
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
        const double e = hi - lo;
        if (e > 0.0 && std::isfinite(e)) {
          const double angle = kTwoPi * std::log2(e);
          sum_cos[k] += std::cos(angle);
          sum_sin[k] += std::sin(angle);
        }
      }
    }
    for (int k = 0; k < 3; ++k) {
      if (sum_cos[k] == 0.0 && sum_sin[k] == 0.0) continue;
      double phase = std::atan2(sum_sin[k], sum_cos[k]) / kTwoPi + 0.5;  // in [-0.5, 1.5)
      phase -= std::floor(phase);
      state.level_inv_base[3 * o + static_cast<size_t>(k)] = std::exp2(phase);
    }
  }

  const size_t nc = scene.clusters.size();
  state.cluster_box.assign(6 * nc, 0.0);
  state.cluster_own_box.assign(6 * nc, 0.0);
  state.group_box.assign(6 * scene.cluster_groups.size(), 0.0);
  state.group_near.assign(scene.cluster_groups.size(), 0);
  state.query_fine_cell.assign(scene.cluster_queries.size(), -1);
  state.active_clusters.assign(nc, 0);
  state.fine_vertices.assign(static_cast<size_t>(capacity.max_grid_cells), 0u);
  state.fine_tets.assign(static_cast<size_t>(capacity.max_grid_cells), 0u);
  state.fine_levels.assign(static_cast<size_t>(capacity.max_grid_cells), 0);
  state.node_fine.assign(nv, 0);
  state.node_fine_stamp.assign(nc, 0u);
  // The smallest fine cell: roi_cell_edges mean rest edges (until session 11 rounded up to a
  // power of two, which put it anywhere between 1 and 2 times that, by mesh).
  state.fine_min_cell_mm = std::min(capacity.roi_cell_edges * state.uniform_cell_mm, 1e300);

  int64_t contacts = capacity.max_contacts;
  if (contacts == 0) contacts = 4 * static_cast<int64_t>(scene.query_vertices.size()) + 1024;
  contacts = std::min<int64_t>(contacts, std::numeric_limits<int32_t>::max() / 2);
  state.contact_vertex.assign(static_cast<size_t>(contacts), -1);
  state.contact_tet.assign(static_cast<size_t>(contacts), -1);
  return state;
}

#ifdef VESSEL_COLLISION_PROFILE
// Developer aid: per-stage thread CPU time of the last detect() (build with this macro defined).
double g_collision_stage_ms[8];
static double profile_now_ms() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}
#define VESSEL_PROFILE_MARK(i) g_collision_stage_ms[i] = profile_now_ms()
#else
#define VESSEL_PROFILE_MARK(i) (void)0
#endif

void detect(const CollisionScene& scene, CollisionState& state, const double* const* positions,
            Method method) {
  VESSEL_PROFILE_MARK(0);
  state.stats = DetectStats{};
  state.ncontact = 0;
  state.nhashed = 0;
  state.roi_active = false;
  std::fill(state.grids_in_use.begin(), state.grids_in_use.end(), uint64_t(0));
  std::fill(state.object_entries.begin(), state.object_entries.end(), int64_t(0));
  std::fill(state.object_candidates.begin(), state.object_candidates.end(), int64_t(0));
  for (size_t o = 0; o < scene.objects.size(); ++o) state.active_tets[o] = scene.objects[o].ntet;
  // With the region of interest, build_region_of_interest loads the positions in its pass over
  // the nodes; otherwise load_positions does.
  const bool roi = method != Method::brute_force && state.capacity.region_of_interest;
  if (!roi) load_positions(scene, state, positions);
  VESSEL_PROFILE_MARK(1);
  VESSEL_PROFILE_MARK(2);
  if (method == Method::brute_force) {
    detect_brute_force(scene, state);
  } else {
    if (roi) build_region_of_interest(scene, state, positions);
    VESSEL_PROFILE_MARK(3);
    if (method == Method::adaptive_hash) {
      hash_tets_adaptive(scene, state);
      VESSEL_PROFILE_MARK(4);
      query_grid(scene, state, true);
      if (state.capacity.level_rule == LevelRule::axis) update_axis_rule(scene, state);
    } else {
      hash_tets_uniform(scene, state);
      VESSEL_PROFILE_MARK(4);
      query_grid(scene, state, false);
    }
  }
  VESSEL_PROFILE_MARK(5);
  state.stats.contacts = state.ncontact;
}

}  // namespace vessel::collision
