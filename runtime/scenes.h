// Registered scenes shared by the runtime tests and vessel-bench (Box2D's shared/ scenes):
// each is {name, make, step, nsteps}. Also the vessels and loads they are made of, so a test or
// a benchmark builds exactly the same thing. Units: mm, s, kg, mN.
//
// Lives in the vessel_scenes library (it uses datasets/ to sweep the tubes); vessel_runtime does
// not depend on it.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "common/package.h"
#include "datasets/synthetic_vessels.h"
#include "runtime/inputs.h"
#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime::scenes {

// ---- vessels -------------------------------------------------------------------------------

// The material of the scenes, chosen (and checked by tests/runtime/scenes_test.cpp) so that on
// the paper's artificial vessel LF(10) dents the wall by about a tenth of the radius and GF(400)
// bends the vessel by about one diameter, with both ends held. Values in /work/notes/runtime.md.
MaterialSection scene_material();
// The model options of the scenes (implicit Euler, both ends held, volume terms on).
ModelOptions scene_model_options();

// A package for a ring-structured capped tube: datasets::sweep_tube's vertex layout (ring k
// holds vertices k*ring_points .. (k+1)*ring_points - 1) with fan caps (one centre vertex per
// cap after the rings). Fills
//   surface    the tube's surface;
//   centerline one branch: the true centre curve, its radius, both ends capped with their
//              outward cap normals (so ModelOptions::hold_ends pins the cap rings);
//   tet_mesh   ring_tube_tets(surface, ..., radial_layers), surface_node[v] = v;
//   medial_atoms, spokes  one atom at the centroid of every ring but the end rings (a spring
//              between consecutive atoms, frames by parallel transport); every vertex's spoke
//              hangs on its ring's atom (end rings and cap centres on the end atoms), encoded
//              with common/spoke_geometry.h as prep does;
//   material   scene_material().
// Throws std::invalid_argument when the vessel is not laid out like that.
Package ring_tube_package(const datasets::SyntheticVessel& vessel, int ring_count, int ring_points,
                          int radial_layers);

// A structured mesh filling a ring tube. radial_layers - 1 inner copies of every ring (at
// 1 - l/radial_layers of the radius) and one axis node per interior ring (the end rings use
// their cap centres) are added after the surface vertices. Between consecutive copies of the
// side triangulation each triangle sweeps a prism, split into 3 tets by the smallest-index
// diagonal rule (conforming); the innermost layer is split around the axis: a tet per side
// triangle and one per edge joining two rings. The side boundary is exactly the surface; at the
// ends the cap planes also hold the inner-ring nodes. Positively oriented.
// Per slab between two rings: (6 (radial_layers − 1) + 4) x ring_points tets.
TetMeshSection ring_tube_tets(const SurfaceMesh& surface, int ring_count, int ring_points, int radial_layers);

// The paper's artificial vessel (datasets::paper_artificial_vessel: radius 4 mm, a 60 mm arc,
// 38 rings of 30 points + 2 cap centres = 1,142 points, 2,280 triangles) as a ring-tube package
// with 3 radial layers: 3,458 tet nodes (1,142 on the surface) and 17,760 tets, against the
// paper's 3,564 and 17,887.
Package artificial_vessel_package();

// A small straight capped tube for fast tests: radius 4 mm, length 40 mm, `rings` rings of
// `ring_points` points (defaults: 12 x 12 = 146 surface points).
Package small_tube_package(int rings = 12, int ring_points = 12);

// ---- loads (paper Table 1) ---------------------------------------------------------------

// LF(f): force f on one surface point; GF(f): f spread evenly over 10 points (paper section 4).
struct Table1Load {
  const char* name;  // "LF(10)", "LF(20)", "GF(100)", "GF(200)", "GF(400)"
  double force_mN;   // total
  int points;        // 1 or 10
};
const std::vector<Table1Load>& table1_loads();

// The loaded vertices: the surface vertex nearest to the +z side of the tube's middle (the
// point of the middle ring with the largest z, away from the pinned ends), then for a
// 10-point load its 9 nearest unpinned neighbours by rest distance.
std::vector<int32_t> load_vertices(const Model& model, int points);

// Sets inputs.forces to a Table1Load pushing along the inward normal of the first loaded vertex
// (into the wall there, and sideways for the tube as a whole; −z on the scene tubes). Clears
// previous forces.
void apply_load(const Model& model, const Table1Load& load, Inputs& inputs);
// The rest surface's inward unit normal at a vertex (area-weighted over its triangles).
Eigen::Vector3d inward_normal(const Model& model, int32_t vertex);
// The same with any total force and direction (unit), for the stability tests.
void apply_load(const Model& model, double total_force_mN, int points, const Eigen::Vector3d& direction,
                Inputs& inputs);

// How the loaded region moved, mm: the displacement of the first loaded vertex (dent + bend),
// and that of the middle ring's centroid (the bend of the vessel as a whole).
struct LoadResponse {
  double point_displacement = 0;
  double ring_displacement = 0;   // centroid of the surface vertices within a radius of the load's ring
  double dent = 0;                // the point's displacement relative to that centroid
};
LoadResponse load_response(const Model& model, const MatrixX3d& surface, const std::vector<int32_t>& loaded);

// ---- a trainer's probe (vessel-bench haptic) -----------------------------------------------
// Table 1's loads are step loads held still. A trainer's haptic probe is not: it is pressed in,
// trembles with the hand, slides along the wall, is pushed past the switching threshold (paper
// section 2.2: the MM-Model goes global) and released. The force is a function of time only, so
// runs at any time step see the same interaction.
struct ProbePhase {
  const char* name;  // "press", "tremor", "slide", "push", "release", "rest"
  double begin_s, end_s;
};
const std::vector<ProbePhase>& probe_phases();  // back to back from 0 to probe_duration_s()
double probe_duration_s();                      // 2 s
// The probe's force magnitude at time t, mN: 10 mN pressed in over 0.1 s (smoothstep), ±10 %
// tremor at 4 Hz for 0.5 s, 10 mN while sliding for 0.5 s, pushed to 150 mN (above the 50 mN
// switch) and held, then released over 0.1 s; 0 before 0 and from 1.5 s on.
double probe_force_mN(double t);
// The vertices the probe slides over, from load_vertices(model, 1)[0]: each next one the unpinned
// edge neighbour farthest along the wall's tangent closest to +x (at most `length` vertices).
std::vector<int32_t> probe_path(const Model& model, int length = 8);
// Sets inputs.forces to the probe at time t: probe_force_mN(t) along the inward normal of the
// contact, which moves along `path` during the slide phase (the force split linearly between
// the two path vertices it lies between). Clears previous forces.
void apply_probe(const Model& model, const std::vector<int32_t>& path, double t, Inputs& inputs);

// ---- registered scenes -------------------------------------------------------------------

struct SceneInstance {
  Model model;
  State state;
  Inputs inputs;
  double dt = 1e-3;  // s
};

struct Scene {
  std::string name;
  std::string description;
  std::function<SceneInstance()> make;
  // Sets the inputs for step `index` (0-based) and calls runtime::step once.
  std::function<void(SceneInstance&, int index)> step;
  int nsteps = 0;
};

// Every registered scene: "small-tube-poke", "small-tube-bend", "artificial-<load>-<model>"
// for each Table 1 load and model, e.g. "artificial-GF(400)-surface-ms".
const std::vector<Scene>& registered_scenes();
const Scene* find_scene(const std::string& name);  // nullptr when unknown

}  // namespace vessel::runtime::scenes
