// The soak run of issue 6, shared by `vessel-bench soak` (tools/bench_soak.cpp, 10^6 steps on
// the heaviest vessel that exists) and tests/reliability/soak_test.cpp (10^4 steps in CI).
//
// The scene: a vessel (runtime Model, normally the MM-Model) held at its ends, under
//  - a moving global load: `load_mN` spread over the 10 surface points of Table 1's GF load
//    (runtime/scenes.h load_vertices), whose direction turns once around the vessel's local
//    axis every `load_period_s` (it pushes the wall in, sideways, out and back);
//  - collision against a second vessel: a kinematic tube (scenes::small_tube_package's tets,
//    scaled to the first vessel's local radius) lying across the loaded region, that presses
//    into the wall by up to `probe_depth` radii and withdraws, twice per load period. Contacts
//    come from runtime/collision (adaptive hash, the vessel's surface vertices against the
//    probe's tets) and their penalty forces (contact_response.h) are fed to the next step as
//    point forces, the largest first, in the Inputs' capacity left by the load.
// Units: mm, s, kg, mN; energies mN·mm.
//
// Figures (SoakReport): NaN steps, blow-up guard resets, rejected steps and dropped inputs; the
// total energy of the running model sampled `samples_per_period` times per load period; its
// drift: the mean over the last `drift_periods` whole periods minus the mean over the first
// ones after the warm-up, relative to the overall mean (the motion is periodically forced but
// not exactly periodic, because contacts switch the MM-Model between its local and global
// paths, so single samples scatter); the resident set size from /proc/self/statm at the same
// samples; thread CPU time and wall time per step over the first and last of those periods.
#pragma once

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <vector>

#include <Eigen/Eigenvalues>

#include "common/package.h"
#include "runtime/collision/collision_world.h"
#include "runtime/collision/contact_response.h"
#include "runtime/deformable_centerline.h"
#include "runtime/integrator.h"
#include "runtime/model.h"
#include "runtime/scenes.h"
#include "runtime/state.h"
#include "runtime/step.h"

namespace vessel::reliability {

struct SoakOptions {
  int64_t steps = 1000000;
  double dt = 1e-3;                 // s
  runtime::ModelKind model = runtime::ModelKind::mm;
  double load_mN = 200.0;           // total of the moving global load (GF(200) of Table 1)
  int load_points = 10;
  double load_period_s = 1.0;       // one turn of the load's direction
  double probe_depth = 0.4;         // deepest press of the second vessel, in local radii
  double probe_radius = 0.6;        // second vessel's radius, in local radii
  collision::ContactResponseParams contact{200.0, 0.0, 0.3, 1.0, 8};  // mN/mm; see contact_response.h
  int64_t warmup_periods = 1;       // periods before the drift windows
  int samples_per_period = 10;
};

struct SoakSample {
  int64_t step = 0;
  double energy_mN_mm = 0;    // total energy of the running model
  double rss_mb = 0;          // resident set size
  double cpu_us_per_step = 0; // thread CPU time per step over the window ending here
  double wall_us_per_step = 0;
  double max_displacement_mm = 0;  // largest surface displacement from rest at this sample
};

struct SoakReport {
  int64_t steps = 0;
  int64_t nan_steps = 0;            // steps after which the surface held a NaN or infinity
  int64_t first_nan_step = -1;
  int64_t node_resets = 0;          // blow-up guard (State::stats)
  int64_t rejected_steps = 0;
  int64_t ignored_inputs = 0;
  int64_t contact_steps = 0;        // steps with at least one contact
  int64_t contact_forces_dropped = 0;  // contact forces beyond the Inputs' capacity
  int32_t max_contacts = 0;
  double max_depth_mm = 0;
  double max_displacement_mm = 0;   // over every sample
  double energy_max_mN_mm = 0;      // over the samples after the warm-up
  double energy_min_mN_mm = 0;
  double energy_mean_mN_mm = 0;
  double energy_drift = 0;          // (mean of the last periods − mean of the first) / mean
  int64_t drift_periods = 0;        // whole periods in each drift window
  double rss_first_mb = 0, rss_last_mb = 0, rss_max_mb = 0;
  double cpu_us_first = 0, cpu_us_last = 0;  // per step, first and last window after warm-up
  double wall_us_first = 0, wall_us_last = 0;
  std::vector<SoakSample> samples;
};

inline double resident_set_mb() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0.0;
  long size = 0, resident = 0;
  const int read = std::fscanf(f, "%ld %ld", &size, &resident);
  std::fclose(f);
  return read == 2 ? double(resident) * double(::sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0) : 0.0;
}

inline double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// Total energy of the model the inputs run, mN·mm.
inline double model_energy(const runtime::Model& model, const runtime::State& state, runtime::ModelKind kind) {
  using runtime::ModelKind;
  if (kind == ModelKind::mm && model.mm && model.surface_ms)
    return runtime::centerline_energy(*model.mm, state.mm).total() +
           runtime::mass_spring_energy(model.surface_ms->system, state.mm_local).total();
  if (kind == ModelKind::volume_ms && model.volume_ms)
    return runtime::mass_spring_energy(model.volume_ms->system, state.volume_ms).total();
  if (kind == ModelKind::surface_ms && model.surface_ms)
    return runtime::mass_spring_energy(model.surface_ms->system, state.surface_ms).total();
  return 0.0;
}

// The scene, built once; run() steps it. Construction allocates, run() does not (past its
// sample vector, reserved up front).
class SoakScene {
 public:
  // `vessel` needs the surface and tet_mesh sections (and medial_atoms, spokes for the MM-Model).
  SoakScene(const Package& vessel, const runtime::ModelOptions& model_options, const SoakOptions& options)
      : options_(options),
        model_(runtime::build_model(vessel, model_options, "<soak vessel>")),
        state_(runtime::make_state(model_)) {
    if (!vessel.tet_mesh) throw std::invalid_argument("soak: the vessel package has no tet mesh");
    if (!model_.has(options.model)) throw std::invalid_argument("soak: the vessel's model was not built");
    const TetMeshSection& tets = *vessel.tet_mesh;
    surface_node_ = tets.surface_node;
    inputs_.model = options.model;

    // The loaded region, its local axis (principal direction of the rest surface within three
    // radii of the load) and its local radius (mean distance of the middle ring's points).
    loaded_ = runtime::scenes::load_vertices(model_, options.load_points);
    const Vector3d p = model_.surface_rest.row(loaded_[0]);
    inward_ = runtime::scenes::inward_normal(model_, loaded_[0]);
    double radius_guess = 0;
    {
      // Distance from p along the inward normal to the opposite wall, halved.
      double far = 0;
      for (int v = 0; v < model_.nvert; ++v) {
        const Vector3d d = Vector3d(model_.surface_rest.row(v)) - p;
        const double along = d.dot(inward_);
        if ((d - along * inward_).norm() < 0.5 * along) far = std::max(far, along);
      }
      radius_guess = far > 0 ? 0.5 * far : 1.0;
    }
    Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
    Vector3d mean = Vector3d::Zero();
    int near = 0;
    for (int v = 0; v < model_.nvert; ++v)
      if ((Vector3d(model_.surface_rest.row(v)) - p).norm() < 3.0 * radius_guess) {
        mean += Vector3d(model_.surface_rest.row(v));
        ++near;
      }
    mean /= std::max(near, 1);
    for (int v = 0; v < model_.nvert; ++v) {
      const Vector3d d = Vector3d(model_.surface_rest.row(v)) - mean;
      if ((Vector3d(model_.surface_rest.row(v)) - p).norm() < 3.0 * radius_guess) covariance += d * d.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(covariance);
    axis_ = eig.eigenvectors().col(2);
    axis_ = (axis_ - axis_.dot(inward_) * inward_).normalized();
    side_ = axis_.cross(inward_).normalized();
    radius_ = radius_guess;

    // The second vessel: the small test tube (along +x, radius 4 mm, length 40 mm), scaled to
    // probe_radius local radii, its axis along side_ (across the first vessel, tangent to its
    // wall at the load), centred outside the wall above p.
    const Package probe = runtime::scenes::small_tube_package(12, 12);
    const double scale = options.probe_radius * radius_ / 4.0;
    probe_rest_.resize(probe.tet_mesh->nodes.rows(), 3);
    Eigen::Matrix3d rotation;
    rotation.col(0) = side_;
    rotation.col(1) = axis_;
    rotation.col(2) = -inward_;
    const Vector3d probe_centre(20.0, 0.0, 0.0);
    for (Eigen::Index i = 0; i < probe_rest_.rows(); ++i)
      probe_rest_.row(i) = (scale * (rotation * (Vector3d(probe.tet_mesh->nodes.row(i)) - probe_centre))).transpose();
    probe_positions_ = probe_rest_;
    probe_radius_mm_ = options.probe_radius * radius_;
    contact_point_ = p;

    collision::CollisionObjectDesc vessel_object;
    vessel_object.name = "vessel";
    vessel_object.nvertex = int32_t(tets.nodes.rows());
    vessel_object.tets = tets.tets;
    // The simulation surface is the collision surface; the runtime does not move the interior
    // tet nodes of the MM-Model, so the vessel's tets are disabled below and only its surface
    // vertices look themselves up in the probe's tets.
    vessel_object.boundary_triangles.resize(model_.ntri, 3);
    for (int f = 0; f < model_.ntri; ++f)
      for (int k = 0; k < 3; ++k) vessel_object.boundary_triangles(f, k) = surface_node_[model_.triangles(f, k)];
    vessel_object.query = collision::QueryVertices::boundary;
    collision::CollisionObjectDesc probe_object;
    probe_object.name = "probe";
    probe_object.nvertex = int32_t(probe_rest_.rows());
    probe_object.tets = probe.tet_mesh->tets;
    probe_object.kinematic = true;
    probe_object.query = collision::QueryVertices::boundary;
    scene_ = collision::make_collision_scene({vessel_object, probe_object}, {{0, 1}}, {}, "soak");
    vessel_positions_ = tets.nodes;
    place_probe(0.0);
    detection_ = collision::make_collision_state(scene_, {vessel_positions_.data(), probe_positions_.data()});
    for (int32_t t = 0; t < int32_t(tets.tets.rows()); ++t) detection_.tet_enabled[size_t(t)] = 0;
    response_ = collision::make_contact_response_state(scene_, detection_);
    contact_force_.setZero(vessel_positions_.rows(), 3);
    contact_vertex_.resize(size_t(model_.nvert));
    node_vertex_.assign(size_t(vessel_positions_.rows()), -1);
    for (int v = 0; v < model_.nvert; ++v) node_vertex_[size_t(surface_node_[v])] = v;
  }

  const runtime::Model& model() const { return model_; }
  const runtime::State& state() const { return state_; }
  double local_radius_mm() const { return radius_; }

  // Steps the scene `options.steps` times; `progress` (may be empty) is called at every sample.
  SoakReport run(const std::function<void(const SoakSample&)>& progress = {}) {
    SoakReport report;
    const int64_t period = std::max<int64_t>(
        1, int64_t(std::llround(options_.load_period_s / options_.dt)) / std::max(1, options_.samples_per_period));
    report.samples.reserve(size_t(options_.steps / period + 2));
    double cpu0 = thread_cpu_seconds();
    auto wall0 = std::chrono::steady_clock::now();
    int64_t window_start = 0;
    for (int64_t i = 0; i < options_.steps; ++i) {
      const double t = double(i) * options_.dt;
      set_inputs(t);
      runtime::step(model_, state_, inputs_, options_.dt);
      if (!state_.surface.allFinite()) {
        if (report.first_nan_step < 0) report.first_nan_step = i;
        ++report.nan_steps;
      }
      if (detection_.ncontact > 0) ++report.contact_steps;
      report.max_contacts = std::max(report.max_contacts, detection_.ncontact);
      report.max_depth_mm = std::max(report.max_depth_mm, response_.stats.max_depth_mm);
      if ((i + 1) % period == 0 || i + 1 == options_.steps) {
        const double cpu1 = thread_cpu_seconds();
        const auto wall1 = std::chrono::steady_clock::now();
        const double n = double(i + 1 - window_start);
        SoakSample s;
        s.step = i + 1;
        s.energy_mN_mm = model_energy(model_, state_, options_.model);
        s.rss_mb = resident_set_mb();
        s.cpu_us_per_step = 1e6 * (cpu1 - cpu0) / n;
        s.wall_us_per_step = 1e6 * std::chrono::duration<double>(wall1 - wall0).count() / n;
        s.max_displacement_mm = (state_.surface - model_.surface_rest).rowwise().norm().maxCoeff();
        report.samples.push_back(s);
        if (progress) progress(s);
        cpu0 = thread_cpu_seconds();
        wall0 = std::chrono::steady_clock::now();
        window_start = i + 1;
      }
    }
    report.steps = options_.steps;
    report.node_resets = state_.stats.node_resets;
    report.rejected_steps = state_.stats.rejected_steps;
    report.ignored_inputs = state_.stats.ignored_inputs;
    report.contact_forces_dropped = dropped_;
    summarize(report);
    return report;
  }

 private:
  // The probe's centre at time t: outside the wall, pressing in by up to probe_depth radii
  // twice per load period (smoothly: depth ∝ sin²).
  void place_probe(double t) {
    const double phase = std::sin(2.0 * M_PI * t / options_.load_period_s);
    const double press = options_.probe_depth * radius_ * phase * phase;
    const Vector3d centre = contact_point_ - inward_ * (probe_radius_mm_ + 0.05 * radius_ - press);
    for (Eigen::Index i = 0; i < probe_rest_.rows(); ++i) probe_positions_.row(i) = probe_rest_.row(i) + centre.transpose();
  }

  void set_inputs(double t) {
    inputs_.clear_forces();
    // The moving global load, turning about the local axis.
    const double angle = 2.0 * M_PI * t / options_.load_period_s;
    const Vector3d direction = std::cos(angle) * inward_ + std::sin(angle) * side_;
    const double each = options_.load_mN / double(loaded_.size());
    for (int32_t v : loaded_) inputs_.add_force(v, each * direction);
    // Collision with the probe at its pose for this step, against the surface of the last step.
    place_probe(t);
    for (int v = 0; v < model_.nvert; ++v) vessel_positions_.row(surface_node_[v]) = state_.surface.row(v);
    const double* positions[2] = {vessel_positions_.data(), probe_positions_.data()};
    collision::detect(scene_, detection_, positions, collision::Method::adaptive_hash);
    if (detection_.ncontact == 0) return;
    contact_force_.setZero();
    double* forces[2] = {contact_force_.data(), nullptr};
    const double* velocities[2] = {nullptr, nullptr};
    collision::compute_contact_forces(scene_, detection_, response_, velocities, options_.contact, forces);
    int32_t ncontact_vertex = 0;
    for (int32_t k = 0; k < response_.npair; ++k) {
      const int32_t node = response_.pair_vertex[size_t(k)] - scene_.objects[0].vertex_offset;
      if (node < 0 || node >= int32_t(node_vertex_.size()) || node_vertex_[size_t(node)] < 0) continue;
      contact_vertex_[size_t(ncontact_vertex++)] = node_vertex_[size_t(node)];
    }
    std::sort(contact_vertex_.begin(), contact_vertex_.begin() + ncontact_vertex);
    ncontact_vertex = int32_t(std::unique(contact_vertex_.begin(), contact_vertex_.begin() + ncontact_vertex) -
                              contact_vertex_.begin());
    const int32_t room = runtime::kMaxPointForces - inputs_.nforce;
    if (ncontact_vertex > room) {
      // Keep the largest forces (no allocation: nth_element in place).
      auto magnitude = [&](int32_t v) { return contact_force_.row(surface_node_[v]).squaredNorm(); };
      std::nth_element(contact_vertex_.begin(), contact_vertex_.begin() + room, contact_vertex_.begin() + ncontact_vertex,
                       [&](int32_t a, int32_t b) { return magnitude(a) > magnitude(b); });
      dropped_ += ncontact_vertex - room;
      ncontact_vertex = room;
    }
    for (int32_t k = 0; k < ncontact_vertex; ++k) {
      const int32_t v = contact_vertex_[size_t(k)];
      inputs_.add_force(v, contact_force_.row(surface_node_[v]).transpose());
    }
  }

  void summarize(SoakReport& r) const {
    for (const SoakSample& s : r.samples) {
      r.max_displacement_mm = std::max(r.max_displacement_mm, s.max_displacement_mm);
      r.rss_max_mb = std::max(r.rss_max_mb, s.rss_mb);
    }
    const int64_t per = std::max(1, options_.samples_per_period);
    const int64_t first = options_.warmup_periods * per;           // first sample after warm-up
    const int64_t periods = (int64_t(r.samples.size()) - first) / per;  // whole periods after it
    if (periods < 2) return;
    r.drift_periods = std::min<int64_t>(periods / 2, 10);
    auto window = [&](int64_t begin, int64_t count, auto field) {
      double sum = 0;
      for (int64_t k = begin; k < begin + count; ++k) sum += field(r.samples[size_t(k)]);
      return sum / double(count);
    };
    auto energy = [](const SoakSample& s) { return s.energy_mN_mm; };
    auto cpu = [](const SoakSample& s) { return s.cpu_us_per_step; };
    auto wall = [](const SoakSample& s) { return s.wall_us_per_step; };
    const int64_t end = first + periods * per;
    const int64_t n = r.drift_periods * per;
    r.energy_min_mN_mm = r.energy_max_mN_mm = r.samples[size_t(first)].energy_mN_mm;
    for (int64_t k = first; k < end; ++k) {
      r.energy_max_mN_mm = std::max(r.energy_max_mN_mm, r.samples[size_t(k)].energy_mN_mm);
      r.energy_min_mN_mm = std::min(r.energy_min_mN_mm, r.samples[size_t(k)].energy_mN_mm);
    }
    r.energy_mean_mN_mm = window(first, end - first, energy);
    const double e0 = window(first, n, energy), e1 = window(end - n, n, energy);
    r.energy_drift = r.energy_mean_mN_mm != 0 ? (e1 - e0) / std::abs(r.energy_mean_mN_mm) : 0.0;
    r.rss_first_mb = r.samples[size_t(first)].rss_mb;
    r.rss_last_mb = r.samples[size_t(end - 1)].rss_mb;
    r.cpu_us_first = window(first, per, cpu);
    r.cpu_us_last = window(end - per, per, cpu);
    r.wall_us_first = window(first, per, wall);
    r.wall_us_last = window(end - per, per, wall);
  }

  SoakOptions options_;
  runtime::Model model_;
  runtime::State state_;
  runtime::Inputs inputs_;
  VectorXi surface_node_;          // tet node of each surface vertex (nvert)
  std::vector<int32_t> node_vertex_;  // surface vertex of each tet node, -1 inside (nnode)
  std::vector<int32_t> loaded_;    // the load's vertices (load_points)
  Vector3d inward_, axis_, side_, contact_point_;
  double radius_ = 1.0;            // local radius at the load, mm
  double probe_radius_mm_ = 1.0;
  MatrixX3d probe_rest_;           // probe nodes about its centre, mm (nprobe x 3)
  MatrixX3d probe_positions_;      // (nprobe x 3)
  MatrixX3d vessel_positions_;     // vessel tet nodes; surface nodes follow the state (nnode x 3)
  MatrixX3d contact_force_;        // contact force on each vessel tet node, mN (nnode x 3)
  std::vector<int32_t> contact_vertex_;  // scratch: surface vertices in contact (nvert)
  int64_t dropped_ = 0;
  collision::CollisionScene scene_;
  collision::CollisionState detection_;
  collision::ContactResponseState response_;
};

}  // namespace vessel::reliability
