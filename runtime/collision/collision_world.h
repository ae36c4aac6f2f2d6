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
  // Tets listed under their first node, CSR: owned_tets[owned_tet_offsets[v] .. [v+1]) are the
  // global tets whose node 0 is global vertex v (nvertex + 1; ntet, each tet once).
  std::vector<int32_t> owned_tet_offsets;
  std::vector<int32_t> owned_tets;
  std::vector<int32_t> owned_tet_nodes;  // tet_nodes of owned_tets, in that order (ntet x 4): the
                                         // enumeration reads them contiguously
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

struct CollisionCapacity {
  int32_t max_contacts = 0;      // 0: 4 x queried vertices + 1024
  int32_t max_hash_entries = 0;  // 0: 8 x tets (the adaptive rule's bound) or, for the uniform
                                 //    grid, 4 x its count on the rest positions, whichever is larger
  int buckets_per_entry = 1;     // hash table size relative to the entries of a frame
  int32_t max_roi_cells = 1 << 18;  // coarse region-of-interest grid (see region_of_interest)
  bool region_of_interest = true;   // visit only tets and vertices near a partner (exact)
  double roi_cell_edges = 1.0;      // smallest region-of-interest cell: this many mean rest edge
                                    // lengths, rounded up to a power of two; it also grows to the
                                    // largest tet box and until the grid fits max_roi_cells
};

// What one detect() call did. Counters are per frame.
struct DetectStats {
  int64_t tets_visited = 0;        // tets looked at (near a partner, or all without the region of interest)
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
  double roi_cell_mm = 0.0;        // region-of-interest cell this frame (0: not used)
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
    CellHashTable::Box box;  // bounding box rounded outward to float: a conservative quick reject
    int32_t tet;             // global tet
    int32_t object;          // its object
    int32_t nodes[4];        // its global nodes (a copy, so the narrow phase makes one random
                             // access instead of two dependent ones)
  };
  struct TetBlock {      // the tet's block of grid cells
    int32_t cell[3];     // lowest cell per axis (wrapped to 32 bits)
    int32_t count[3];    // cells per axis
    uint32_t code;       // grid_code(level + 64 (adaptive) or 0 (uniform), object)
  };
  std::vector<HashedTet> hashed;     // (ntet) capacity, first nhashed used
  std::vector<TetBlock> blocks;      // (ntet) capacity, first nhashed used
  int32_t nhashed = 0;
  CellHashTable table;
  // Bucket and cell key of each entry of the frame, in the order the tets' cells are
  // enumerated (table capacity each): hashed once, then placed from here.
  std::vector<uint32_t> entry_bucket;
  std::vector<uint64_t> entry_key;
  double uniform_cell_mm = 0.0;      // uniform grid: mean edge length of the rest positions
  // Per object, bit (level + 64) of the levels holding its tets this frame (nobject x 2 words).
  std::array<std::array<uint64_t, 2>, CollisionScene::kMaxObjects> levels_in_use{};

  std::vector<double> brute_boxes;   // brute force: tet boxes, rows lo x, y, z, hi x, y, z (6 x ntet)

  // Region of interest (see detect_common.h): a dense coarse grid of power-of-two cells, at
  // least as large as any tet's box, over the participating nodes. A cell records which objects
  // have query vertices in it, in it or a neighbouring cell ("near"), and whose hashed tets'
  // blocks cover it, at which grid levels. A cell whose stamp is not the frame's is empty
  // (Teschner's timestamps), so nothing is cleared.
  struct RoiCell {
    uint32_t stamp = 0;
    uint32_t vertices = 0;  // objects with query vertices here
    uint32_t near = 0;      // objects with query vertices here or in a neighbouring cell
    uint32_t tets = 0;      // objects whose hashed tets' blocks cover this cell
    uint32_t levels = 0;    // level_bit() of those tets' grid levels
  };
  std::vector<RoiCell> roi_cells;            // (max_roi_cells)
  std::vector<int32_t> roi_vertex_list;      // cells with query vertices this frame (max_roi_cells)
  int32_t nroi_vertex_list = 0;
  int roi_exponent = 0;                      // cell = 2^roi_exponent mm
  uint32_t frame_stamp = 0;                  // this frame's stamp (never 0)
  // Packed coarse cell of each node (x << 21 | y << 10 | z), or kNoCell when the node is not
  // valid or not in a pair this frame (nvertex).
  std::vector<uint32_t> vertex_coarse;
  static constexpr uint32_t kNoCell = 0xFFFFFFFFu;
  bool roi_active = false;
  double roi_min_cell_mm = 0.0;              // smallest region-of-interest cell (power of two)
  double roi_cell_mm = 0.0;                  // this frame's cell (power of two)
  double roi_inv_cell = 0.0;
  int64_t roi_base[3] = {0, 0, 0};
  int64_t roi_dims[3] = {0, 0, 0};
  // Bound on the largest box extent (any axis) of any tet of each object, mm, carried from frame
  // to frame: grown by twice the object's largest node displacement relative to its first node
  // (a rigid translation changes no extent), recomputed exactly when it has grown 3-fold.
  std::array<double, CollisionScene::kMaxObjects> extent_bound{};
  std::array<double, CollisionScene::kMaxObjects> extent_exact{};
  bool has_previous = false;                 // positions hold the previous frame
  int64_t exact_extent_passes = 0;           // how often the bound was recomputed (for tests)

  // --- output: the contact set of the last detect() ---
  int32_t ncontact = 0;
  std::vector<int32_t> contact_vertex;  // global vertex of each contact (max_contacts)
  std::vector<int32_t> contact_tet;     // global tet containing it (max_contacts)
  DetectStats stats;

  CollisionCapacity capacity;
};

// Sizes every buffer. rest_positions[k] points at object k's (nvertex x 3) rest positions, mm:
// they fix the uniform grid's cell (their mean edge length) and the region-of-interest cell.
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
