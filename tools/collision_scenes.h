// Collision scenes shared by the collision tests (tests/runtime/collision_*_test.cpp) and the
// benchmark (tools/bench_collision.cpp), STYLE.md section 8: one definition of each scene, a
// name, its objects, its pairs and a deterministic pose per frame. Everything here is built in
// code (structured tet grids); the benchmark adds the scenes that need prep (Mesh_3 tets of the
// aorta and of the paper's artificial vessel). Units: mm.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "common/types.h"
#include "runtime/collision/collision_world.h"

namespace vessel::collision_scenes {

// A solid round tube (a cylinder) of structured tets along +z from z = 0 to `length`: the square
// [-1, 1]^2 of n_cross x n_cross cells is mapped onto the disk of `radius` (a blend of the
// elliptical square-to-disk map and the square, so corner cells stay well shaped), stacked in
// n_axial layers; each hex is split into the 6 tets of its Kuhn subdivision (conforming).
// Tets are positively oriented. Nodes: (n_cross+1)^2 (n_axial+1); tets: 6 n_cross^2 n_axial.
TetMesh structured_tube(double radius, double length, int n_cross, int n_axial);

// Minimum signed volume (6 x tet volume, mm^3) over the tets: > 0 when all are positive.
double min_tet_volume6(const TetMesh& mesh);

// Applies an affine map x -> R x + t (R given row-major, 9 values) to every node.
void transform_nodes(MatrixX3d& nodes, const double* rotation, const Vector3d& translation);

// A smooth deterministic deformation field: x + amplitude * (sin(k y + w t), sin(k z + 1.3 w t
// + 1), sin(k x + 0.7 w t + 2)), with k = 2 pi / wavelength_mm. Keeps tets positive while
// amplitude * k is well below 1.
void smooth_deform(const MatrixX3d& rest, double time, double amplitude_mm, double wavelength_mm,
                   MatrixX3d& out);

struct SceneObject {
  std::string name;
  TetMesh rest;                   // rest nodes and tets
  bool kinematic = false;         // a tool
  collision::QueryVertices query = collision::QueryVertices::all;
};

struct Scene {
  std::string name;
  std::vector<SceneObject> objects;
  std::vector<collision::CollisionPair> pairs;
  int frames = 0;
  // Writes every object's node positions (nvertex x 3, mm) at `frame` into positions[k].
  std::function<void(int frame, std::vector<MatrixX3d>& positions)> pose;
};

// The collision scene (topology and pairs) of a Scene.
collision::CollisionScene make_scene(const Scene& s, const collision::SceneOptions& options = {});
// Rest-position pointers, one per object, for make_collision_state.
std::vector<const double*> rest_pointers(const Scene& s);

// Scenes built in code. `scale` multiplies the number of cells per axis (1 = test size, a few
// thousand tets; the benchmark uses larger ones).
//  "tubes-crossing": two tubes crossing at right angles, deforming, moving through each other
//      (frames without contact, with shallow and with deep penetration).
//  "tube-self-fold": one tube bent into a U whose arms are pressed together (self pair only).
//  "probe": a tube and a kinematic probe (a thin tube) pushed into its wall and back.
//  "stretched": two crossing tubes stretched from 1x to 4x along their axes over the frames.
//  "mixed-sizes": two objects, each a fine tube continued by a coarse one (edges 1:4, half as
//      many coarse tets), B's fine part pressed across A's coarse part (fine against coarse).
//  "containment": a small tube wholly inside a large one for part of the frames (FCL misses it).
std::vector<std::string> scene_names();
Scene make_named_scene(const std::string& name, int scale = 1);

}  // namespace vessel::collision_scenes
