// Collision detection between deformable tetrahedral objects (paper section 3.1): the scene
// (which objects, which pairs), the state (all memory, sized once), and detect().
//
// The API is on flat arrays so it depends on nothing but Eigen: a collision object is a
// tetrahedral mesh (its tets, its boundary triangles) whose node positions arrive every frame
// as an (nvertex x 3) row-major array of doubles in mm, e.g. a runtime State's positions.
//
//   CollisionScene scene = make_collision_scene({vessel, tool}, {{0, 1}, {0, 0}});
//   CollisionState state = make_collision_state(scene, {vessel_rest.data(), tool_rest.data()});
//   every frame:  detect(scene, state, {vessel_x.data(), tool_x.data()}, Method::adaptive_hash);
//                 state.contact_vertex[i], state.contact_tet[i] for i < state.ncontact
//
// A contact is a pair (vertex v, tet t): v, a vertex of one object, lies inside the closed tet t
// of another object of a listed pair (or of the same object, for a self pair, when t is not a
// topological neighbour of v). Vertex and tet indices are GLOBAL: objects are numbered in the
// order given, and object k's vertices (tets) follow those of objects 0..k-1; see
// CollisionScene::Object::vertex_offset / tet_offset.
//
// Setup functions (make_collision_scene, make_collision_state) allocate and throw
// vessel::InputError on bad input. detect() never allocates and never throws: positions that are
// not finite exclude their vertex (and every tet using it) for that frame, and a capacity that
// would be exceeded sets `overflowed` and drops what did not fit.
#pragma once

#include <array>
#include <initializer_list>
#include <cstdint>
#include <string>
#include <vector>

#include "common/types.h"
#include "runtime/collision/cell_hash.h"

namespace vessel::collision {

// Which vertices of an object look themselves up in the grid (Teschner tests all of them).
enum class QueryVertices : uint8_t {
  all,       // every node: also finds a deeply buried interior node
  boundary,  // only nodes of the boundary surface: cheaper, enough for surface response
};

enum class Method : uint8_t {
  adaptive_hash,  // the paper's adaptive multi-resolution hash (spatial_hash.h)
  uniform_hash,   // Teschner's uniform grid, cell = mean rest edge length (uniform_hash.h)
  brute_force,    // every vertex against every tet of its partner objects (brute_force.h)
};
const char* method_name(Method m);  // "adaptive-hash", "uniform-hash", "brute-force"

// Input description of one object (copied into the scene).
struct CollisionObjectDesc {
  std::string name;
  int32_t nvertex = 0;            // number of nodes
  MatrixX4i tets;                 // node indices of each tet (ntet x 4), positive orientation
  MatrixX3i boundary_triangles;   // boundary surface (nface x 3), outward; empty = derive from tets
  QueryVertices query = QueryVertices::all;
  bool kinematic = false;         // a tool driven by script: contact response moves nothing of it
};

// A pair of objects to test, both ways (a's vertices in b's tets and b's in a's). a == b is a
// self-collision test of one object. Objects in no pair cost nothing.
struct CollisionPair {
  int32_t a = 0;
  int32_t b = 0;
};

struct SceneOptions {
  // Self-collision skips tets that are topological neighbours of the vertex: a tet is skipped
  // when one of its nodes is within this many rings of the vertex in the tet mesh's edge graph
  // (0: only the vertex's own tets; 1: also tets touching a node that shares a tet with it).
  // Without it, a compressed fold of neighbouring tets would report spurious self-contacts.
  int self_neighbour_rings = 1;
  // Tets per cluster of the two-level culling (CollisionScene::clusters): clusters are grown on
  // the mesh topology, so they stay compact however the mesh deforms.
  int cluster_tets = 32;
  // Clusters (of one object) per group: a group whose box misses the region of
  // interest skips its clusters' tet boxes (CollisionScene::cluster_groups).
  int group_clusters = 16;
};

// Immutable after make_collision_scene (MuJoCo-style model): topology and pairs.
struct CollisionScene {
  struct Object {
    std::string name;
    int32_t vertex_offset = 0;  // global index of the first vertex
    int32_t nvertex = 0;
    int32_t tet_offset = 0;     // global index of the first tet
    int32_t ntet = 0;
    int32_t query_begin = 0;    // range of this object's entries in query_vertices
    int32_t query_end = 0;
    std::vector<int32_t> triangles;          // boundary triangles, local node indices (nface x 3)
    std::vector<int32_t> boundary_vertices;  // local indices of the boundary nodes, sorted (nboundary)
    bool kinematic = false;
    bool self = false;          // has a self pair
    uint32_t partners = 0;      // bit j set when (this, j) or (j, this) is a pair
  };
  static constexpr int kMaxObjects = 32;

  std::vector<Object> objects;          // (nobject)
  std::vector<CollisionPair> pairs;     // (npair)
  int32_t nvertex = 0;                  // total over objects
  int32_t ntet = 0;                     // total over objects
  std::vector<int32_t> vertex_object;   // object of each global vertex (nvertex)
  std::vector<int32_t> tet_object;      // object of each global tet (ntet)
  std::vector<int32_t> tet_nodes;       // global node indices of each tet (ntet x 4)
  std::vector<int32_t> query_vertices;  // global vertices that look themselves up, by object (nquery)
  // Self-collision neighbourhoods: for each global vertex of an object with a self pair, the
  // sorted global vertices within self_neighbour_rings rings (itself excluded). CSR:
  // neighbours[neighbour_offsets[v] .. neighbour_offsets[v+1]) (nvertex + 1; nneighbour).
  std::vector<int32_t> neighbour_offsets;
  std::vector<int32_t> neighbours;
  int self_neighbour_rings = 1;
  // Two-level culling (detect_common.h "region of interest"). Each object's tets are split
  // into clusters of about SceneOptions::cluster_tets tets, grown breadth-first over tets
  // sharing a node (a compact piece of the mesh whatever its shape). A node is OWNED by the
  // cluster of its first tet (nodes in no tet that look themselves up by extra tet-less
  // clusters), so every node is owned once. Per frame a cluster's own box is the box of its
  // owned nodes, and its tet box the union of the own boxes of the clusters owning its tets'
  // nodes (its "touch" list): it contains its tets' boxes.
  struct Cluster {
    int32_t object = 0;
    int32_t tet_begin = 0, tet_end = 0;      // range in cluster_tets
    int32_t node_begin = 0, node_end = 0;    // range in cluster_nodes (owned nodes)
    int32_t query_begin = 0, query_end = 0;  // range in cluster_queries (owned query vertices)
    int32_t touch_begin = 0, touch_end = 0;  // range in cluster_touch
  };
  std::vector<Cluster> clusters;           // (ncluster), by object
  std::vector<int32_t> cluster_tets;       // global tets, cluster by cluster (ntet)
  std::vector<int32_t> cluster_tet_nodes;  // tet_nodes of cluster_tets, in that order (ntet x 4)
  std::vector<int32_t> cluster_nodes;      // owned nodes, cluster by cluster (each node at most once)
  std::vector<int32_t> cluster_queries;    // query vertices, cluster by cluster (nquery)
  std::vector<int32_t> cluster_touch;      // clusters owning the nodes of each cluster's tets
  std::vector<int32_t> unowned_nodes;      // global nodes owned by no cluster (in no tet, not queried)
  // Groups of up to SceneOptions::group_clusters clusters of one object, grown breadth-first
  // over the touch lists (compact). A group's touch list holds its clusters and the clusters of
  // their touch lists, each once, so the union of their own boxes (the group box) holds every
  // tet box and own box of its clusters.
  struct ClusterGroup {
    int32_t cluster_begin = 0, cluster_end = 0;  // range in group_clusters
    int32_t touch_begin = 0, touch_end = 0;      // range in group_touch
  };
  std::vector<ClusterGroup> cluster_groups;  // (ngroup)
  std::vector<int32_t> group_clusters;       // clusters, group by group (each cluster once; ncluster)
  std::vector<int32_t> cluster_group;        // group of each cluster (ncluster)
  std::vector<int32_t> group_touch;          // the groups' touch lists, group by group
};

// Builds the scene; throws vessel::InputError on an index out of range, a bad pair, or more
// than kMaxObjects objects. `where` names the caller in messages (e.g. a package path).
CollisionScene make_collision_scene(const std::vector<CollisionObjectDesc>& objects,
                                    const std::vector<CollisionPair>& pairs,
                                    const SceneOptions& options = {},
                                    const std::string& where = "collision scene");

// Boundary faces of a tet mesh: faces used by exactly one tet, oriented outward for positively
// oriented tets (nface x 3). Setup-time helper (allocates).
MatrixX3i extract_boundary_triangles(const MatrixX4i& tets);

// How the adaptive hash picks a tet's grid level (spatial_hash.h).
enum class LevelRule : uint8_t {
  paper,   // the paper's: the finest power-of-two level mapping the box into fewer than 8 cells
  extent,  // ours: the cell is the smallest power of two >= the box's largest extent (1..8 cells)
  axis,    // ours: a level per axis, each the smallest power of two (times the object's base
           // cell on that axis) >= the box's extent on that axis (1..8 cells)
};

struct CollisionCapacity {
  int32_t max_contacts = 0;      // 0: 4 x queried vertices + 1024
  int32_t max_hash_entries = 0;  // 0: 8 x tets (the adaptive rule's bound) or, for the uniform
                                 //    grid, 4 x its count on the rest positions, whichever is larger
  int entries_per_bucket = 2;    // hash table size: about this many (cell, tet) entries per
                                 // bucket (a cell holds several tets, and all share its bucket)
  LevelRule level_rule = LevelRule::axis;  // adaptive hash only (LevelRule::paper: the paper's rule)
  bool region_of_interest = true;   // visit only tets and vertices near a partner (exact;
                                    // the two-level cluster culling of detect_common.h)
  int32_t max_grid_cells = 1 << 18;  // cells of the region's fine grid, its margin of one cell per
                                     // side included (the cell grows to fit; below 27 no region)
  double roi_cell_edges = 1.4;       // smallest fine cell: this many mean rest edge lengths
                                     // (session 12; until then 1.0 rounded up to a power of two)
};

// What one detect() call did. Counters are per frame.
struct DetectStats {
  int64_t tets_visited = 0;        // tets looked at (in clusters near a partner's cluster, or all
                                   // without the region of interest)
  int64_t clusters_near = 0;       // clusters whose box meets the region of interest
  int64_t tets_hashed = 0;         // tets mapped into the grid (after region-of-interest culling)
  int64_t hash_entries = 0;        // (cell, tet) entries inserted
  int64_t vertices_queried = 0;    // vertices that looked themselves up
  int64_t cell_lookups = 0;        // bucket probes (vertices x levels in use)
  int64_t candidate_pairs = 0;     // (vertex, tet) pairs proposed by the broad phase: the tet
                                   // was hashed into the vertex's cell (brute force: every pair
                                   // of a query vertex and a usable tet of a partner object)
  int64_t narrow_phase_tests = 0;  // candidates of partner objects, not skipped as own or
                                   // neighbouring tets, whose point lies in the tet's bounding
                                   // box: the exact orientation tests ran
  int32_t contacts = 0;
  int32_t levels_used = 0;         // grid levels holding at least one tet
  double roi_cell_mm = 0.0;        // fine cell of the region of interest this frame (0: not used)
  // cells_per_tet[k]: tets mapped into k cells, k = 1..8; [9]: 9..64 cells; [10]: more than 64.
  std::array<int64_t, 11> cells_per_tet{};
  bool overflowed = false;         // a capacity was exceeded: the contact set is incomplete
};

// Everything that changes per frame (MuJoCo-style data). Sized by make_collision_state; the
// fields are public for inspection, but only detect() and contact response write them.
struct CollisionState {
  // --- frame input, copied by detect() ---
  std::vector<double> positions;     // node positions, mm (nvertex x 3)
  std::vector<uint8_t> vertex_valid; // 1 when the position is finite (nvertex)
  std::vector<uint8_t> tet_enabled;  // 0 removes a tet from detection, e.g. after a cut (ntet);
                                     // written by the caller, 1 by default

  // --- broad phase scratch ---
  // The tets mapped into the grid this frame, in the order they were found. A table entry's
  // item is an index into these arrays.
  struct HashedTet {
    int32_t nodes[4];  // its global nodes (a copy: the narrow phase makes one random access)
    int32_t tet;       // global tet
    int32_t object;    // its object
  };
  // One (cell, tet) entry between enumerating it and placing it.
  struct PendingEntry {
    uint64_t key;    // cell_key()
    uint64_t box;    // quantized box word in that cell
    uint32_t hash;   // top 32 bits of the finished cell hash: the bucket is its top table-bits bits
    int32_t item;    // index of the hashed tet
  };
  std::vector<HashedTet> hashed;     // (ntet) capacity, first nhashed used
  int32_t nhashed = 0;
  QuantizedCellTable table;
  std::vector<PendingEntry> pending; // (table capacity) the frame's entries in enumeration order
  double uniform_cell_mm = 0.0;      // uniform grid: mean edge length of the rest positions
  // The grids holding tets this frame: per object and level code & 127 (the level), one word
  // whose bit (level code >> 7) is set when that grid holds a tet of the object (nobject x 128).
  std::vector<uint64_t> grids_in_use;
  // A grid a query vertex visits (spatial_hash.cpp query_grid), listed per object and frame.
  struct GridRef {
    double inv[3];     // factor per axis: the cell of x is floor(x * inv[k])
    uint32_t code;     // grid_code()
    uint32_t bit;      // its bit in fine_levels
    uint32_t object;   // whose tets it holds
  };
  std::vector<GridRef> grid_refs;    // (min(ntet, nobject x 128 x 64) + 1) scratch
  // Per-axis rule: each object's base cell per axis as a factor (1 / base cell, 1/mm), from its
  // rest tets (nobject x 3; the other rules use 1), and the object's per-axis deltas for the
  // next frame (nobject x 3, 0..3): the rounded mean anisotropy of the tets it hashed last.
  std::vector<double> level_inv_base;
  std::vector<int32_t> axis_delta;
  // Per-axis rule: each object's cell scale for the next frame in quarter octaves (nobject;
  // -4..8: its cells are 2^(step / 4) times the level's), set from this frame's cost balance:
  // the candidates its grids gave against the entries its tets made (spatial_hash.cpp), and
  // the factor used this frame, 2^(-step / 4) (nobject).
  std::vector<int32_t> cell_scale_step;
  std::vector<double> cell_inv_scale;
  std::vector<int64_t> object_entries;     // entries of each object's tets this frame (nobject)
  std::vector<int64_t> object_candidates;  // candidates found in each object's grids (nobject)
  std::vector<int64_t> active_tets;        // tets in each object's clusters meeting the region (nobject)

  std::vector<double> brute_boxes;   // brute force: tet boxes, rows lo x, y, z, hi x, y, z (6 x ntet)

  // Two-level culling (see detect_common.h "region of interest").
  std::vector<double> cluster_own_box;       // box of each cluster's valid owned nodes, lo xyz, hi xyz,
                                             // mm (ncluster x 6); lo > hi when it has none
  std::vector<double> cluster_box;           // its tet box: union of its touch list's own boxes (ncluster x 6);
                                             // written only for clusters of groups meeting the region
  std::vector<int32_t> query_fine_cell;      // fine cell of each query vertex, by cluster_queries index, or -1
                                             // (not valid, outside the region); written for active clusters
  std::vector<double> group_box;             // each group's box: union of its touch list's own boxes (ngroup x 6)
  std::vector<uint8_t> group_near;           // 1 when the group's box meets the region this frame (ngroup)
  std::vector<int32_t> active_clusters;      // clusters whose box meets the region this frame (ncluster)
  int32_t nactive = 0;
  // The fine grid over the region: power-of-two cells, per cell the objects with query vertices
  // there, the objects whose hashed tets' boxes cover it, and those tets' grid levels (bit
  // level code & 7). Cleared per frame over the region's cells only.
  std::vector<uint32_t> fine_vertices;       // (max_grid_cells)
  std::vector<uint32_t> fine_tets;           // (max_grid_cells)
  std::vector<uint8_t> fine_levels;          // (max_grid_cells)
  double region_lo[3] = {0, 0, 0};           // the region: where a partner's query vertex can be
  double region_hi[3] = {0, 0, 0};           //   inside a tet, mm
  double fine_inv = 1.0;                     // 1 / fine cell
  int64_t fine_dims[3] = {0, 0, 0};          // cells per axis, the one-cell margins included (cell 1
                                             //   starts at region_lo; cells 0 and fine_dims - 1 are margins)
  double fine_top[3] = {0, 0, 0};            // fine_dims - 1, as doubles
  double fine_min_cell_mm = 1.0;             // smallest fine cell (roi_cell_edges x mean rest edge)
  // Each node's fine cell packed for the per-tet culling (detect_common.h packed_fine_node),
  // written per frame only for the nodes owned by clusters whose tets are visited: node v's
  // value is current when node_fine_stamp[its owner] == node_fine_frame.
  std::vector<uint64_t> node_fine;           // (nvertex)
  std::vector<uint32_t> node_fine_stamp;     // frame each cluster's owned nodes were packed (ncluster)
  uint32_t node_fine_frame = 0;
  bool roi_active = false;

  // --- output: the contact set of the last detect() ---
  int32_t ncontact = 0;
  std::vector<int32_t> contact_vertex;  // global vertex of each contact (max_contacts)
  std::vector<int32_t> contact_tet;     // global tet containing it (max_contacts)
  DetectStats stats;

  CollisionCapacity capacity;
};

// Sizes every buffer. rest_positions[k] points at object k's (nvertex x 3) rest positions, mm:
// they fix the uniform grid's cell (their mean edge length).
CollisionState make_collision_state(const CollisionScene& scene,
                                    const std::vector<const double*>& rest_positions,
                                    const CollisionCapacity& capacity = {});

// One frame of detection. positions[k] points at object k's (nvertex x 3) node positions, mm
// (an array of nobject pointers). Fills state.contact_* and state.stats. No allocation, no throw.
void detect(const CollisionScene& scene, CollisionState& state, const double* const* positions,
            Method method);
inline void detect(const CollisionScene& scene, CollisionState& state,
                   std::initializer_list<const double*> positions, Method method) {
  detect(scene, state, positions.begin(), method);
}

// Mean edge length of the tets, mm, over every object that takes part in a pair.
double mean_edge_length(const CollisionScene& scene, const double* const* positions);

}  // namespace vessel::collision
