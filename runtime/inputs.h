// What a caller drives the simulation with at each step: which model runs, the external point
// forces and the vertices held in place. Fixed capacity, so setting inputs never allocates.
// Units: forces in millinewtons (mN), positions in mm.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>

namespace vessel::runtime {

// The deformation model a step runs (paper section 4 compares these three).
enum class ModelKind : uint8_t {
  surface_ms = 0,  // surface mass-spring, paper eq. (1) on the simulation surface
  volume_ms = 1,   // volume mass-spring on the tet mesh, the paper's baseline
  mm = 2,          // the MM-Model of paper section 2 (deformable centerline + spokes)
};
constexpr int kModelKindCount = 3;
// "surface-ms", "volume-ms", "mm": the names used by the benchmark's JSON and the CLI.
const char* model_kind_name(ModelKind kind);

constexpr int kMaxPointForces = 64;
constexpr int kMaxHeldVertices = 64;

// A force applied at one vertex of the simulation surface (the same vertex index for every
// model: the volume model maps it to its tet node, the MM-Model to the spoke's atoms).
struct PointForce {
  int32_t vertex = -1;
  Eigen::Vector3d force_mN = Eigen::Vector3d::Zero();
};

struct Inputs {
  ModelKind model = ModelKind::surface_ms;

  int32_t nforce = 0;
  std::array<PointForce, kMaxPointForces> forces;  // the first nforce are applied (nforce)

  // Surface vertices held at their current position this step (a grasper), in addition to
  // the model's own pinned nodes.
  int32_t nheld = 0;
  std::array<int32_t, kMaxHeldVertices> held{};  // the first nheld are held (nheld)

  void clear_forces() { nforce = 0; }
  void clear_held() { nheld = 0; }
  // Both return false (and change nothing) when full.
  bool add_force(int32_t vertex, const Eigen::Vector3d& force_mN) {
    if (nforce >= kMaxPointForces) return false;
    forces[nforce].vertex = vertex;
    forces[nforce].force_mN = force_mN;
    ++nforce;
    return true;
  }
  bool add_held(int32_t vertex) {
    if (nheld >= kMaxHeldVertices) return false;
    held[nheld++] = vertex;
    return true;
  }
  Eigen::Vector3d total_force_mN() const {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int32_t i = 0; i < nforce; ++i) sum += forces[i].force_mN;
    return sum;
  }
};

}  // namespace vessel::runtime
