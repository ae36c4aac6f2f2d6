#include "runtime/step.h"

#include <array>
#include <cmath>

#include "runtime/integrator.h"
#include "runtime/local_patch.h"

namespace vessel::runtime {
namespace {

bool valid_force(const Model& model, const PointForce& f) {
  return f.vertex >= 0 && f.vertex < model.nvert && f.force_mN.allFinite();
}

int32_t clamp_count(int32_t n, int32_t capacity) { return n < 0 ? 0 : (n > capacity ? capacity : n); }

// Stage 1 for a mass-spring model: the held flags (pins + Inputs::held) and, unless
// `forces_to_node` is null, the external forces. node_of_vertex maps a surface vertex to a node.
template <typename NodeOfVertex>
void apply_holds(const MassSpringSystem& sys, MassSpringState& st, const Model& model, const Inputs& inputs,
                 NodeOfVertex node_of_vertex, StepStats& stats) {
  for (int32_t i = 0; i < sys.nnode; ++i) st.held[size_t(i)] = sys.inv_mass[i] == 0.0;
  const int32_t nheld = clamp_count(inputs.nheld, kMaxHeldVertices);
  for (int32_t k = 0; k < nheld; ++k) {
    const int32_t v = inputs.held[size_t(k)];
    if (v < 0 || v >= model.nvert) {
      ++stats.ignored_inputs;
      continue;
    }
    st.held[size_t(node_of_vertex(v))] = 1;
  }
}

// Sleeping (ModelOptions::sleep_*): after a step without force, a system at rest is snapped to
// rest and skipped until a force arrives.
void update_sleep(const MassSpringSystem& sys, MassSpringState& st, const ModelOptions& options, bool forced) {
  if (forced) {
    st.asleep = false;
    return;
  }
  const double d2 = options.sleep_distance_mm * options.sleep_distance_mm;
  const double v2 = options.sleep_speed_mm_per_s * options.sleep_speed_mm_per_s;
  for (int32_t i = 0; i < sys.nnode; ++i)
    if ((st.position.row(i) - sys.rest_position.row(i)).squaredNorm() > d2 || st.velocity.row(i).squaredNorm() > v2)
      return;
  st.position = sys.rest_position;
  st.velocity.setZero();
  st.dv.setZero();
  st.asleep = true;
}

// One mass-spring model through stages 1-2: forces (already in st.external), holds,
// integration unless asleep, sleep update.
template <typename NodeOfVertex>
void run_mass_spring(const Model& model, const MassSpringSystem& sys, MassSpringState& st, const Inputs& inputs,
                     NodeOfVertex node_of_vertex, bool forced, double dt, StepStats& stats) {
  apply_holds(sys, st, model, inputs, node_of_vertex, stats);
  if (!forced && st.asleep) return;
  advance_mass_spring(sys, st, integrator_settings(model.options), dt, stats);
  update_sleep(sys, st, model.options, forced);
}

// run_mass_spring with the local patch step (runtime/local_patch.h) in place of the full one;
// `loaded` lists the nloaded nodes with a force this step.
void run_local_patch(const Model& model, const MassSpringSystem& sys, const LocalPatchTopology& topology,
                     const LocalPatchOptions& options, MassSpringState& st, LocalPatchState& patch,
                     const Inputs& inputs, const int32_t* loaded, int32_t nloaded, bool forced, double dt,
                     StepStats& stats) {
  auto identity = [](int32_t v) { return v; };
  apply_holds(sys, st, model, inputs, identity, stats);
  if (!forced && st.asleep) return;
  advance_local_patch(sys, topology, options, st, patch, loaded, nloaded, integrator_settings(model.options), dt,
                      stats);
  update_sleep(sys, st, model.options, forced);
}

// Stage 1 forces for a mass-spring model, straight from the inputs. Returns whether any applies.
// When `loaded` is given, the nodes with a non-zero force go there (*nloaded of them).
template <typename NodeOfVertex>
bool gather_forces(const Model& model, MassSpringState& st, const Inputs& inputs, NodeOfVertex node_of_vertex,
                   StepStats& stats, std::array<int32_t, kMaxPointForces>* loaded = nullptr,
                   int32_t* nloaded = nullptr) {
  if (nloaded) *nloaded = 0;
  st.external.setZero();
  bool any = false;
  const int32_t nforce = clamp_count(inputs.nforce, kMaxPointForces);
  for (int32_t k = 0; k < nforce; ++k) {
    const PointForce& f = inputs.forces[size_t(k)];
    if (!valid_force(model, f)) {
      ++stats.ignored_inputs;
      continue;
    }
    st.external.row(node_of_vertex(f.vertex)) += f.force_mN.transpose();
    if (loaded && f.force_mN.squaredNorm() > 0.0) (*loaded)[size_t((*nloaded)++)] = node_of_vertex(f.vertex);
    any = any || f.force_mN.squaredNorm() > 0.0;
  }
  return any;
}

// Global mode's fade of the local displacement (MMOptions::global_local_fade_s): the local part
// is moved toward rest, not integrated; once within the sleep distance it is snapped to rest and
// sleeps.
// Call only while the local part is awake.
void fade_local_displacement(const MassSpringSystem& sys, MassSpringState& st, const ModelOptions& options,
                             double fade_s, double dt) {
  const double keep = std::exp(-dt / fade_s);
  const double d2 = options.sleep_distance_mm * options.sleep_distance_mm;
  double* x = st.position.data();
  const double* x0 = sys.rest_position.data();
  bool settled = true, finite = true;
  for (int32_t k = 0; k < 3 * sys.nnode; k += 3) {
    double e2 = 0.0;
    for (int c = 0; c < 3; ++c) {
      x[k + c] = x0[k + c] + keep * (x[k + c] - x0[k + c]);
      e2 += (x[k + c] - x0[k + c]) * (x[k + c] - x0[k + c]);
    }
    settled = settled && e2 <= d2;
    finite = finite && std::isfinite(e2);
  }
  st.velocity.setZero();
  st.dv.setZero();
  if (settled || !finite) {  // a non-finite node would never fade: back to rest, like the guard
    st.position = sys.rest_position;
    st.asleep = true;
  }
}

void step_mm(const Model& model, State& state, const Inputs& inputs, double dt) {
  const CenterlineModel& mm = *model.mm;
  const MassSpringSystem& local = model.surface_ms->system;
  auto identity = [](int32_t v) { return v; };
  // The step's valid forces, copied so that the MM-Model never sees a bad index.
  int32_t count = 0;
  const int32_t nforce = clamp_count(inputs.nforce, kMaxPointForces);
  for (int32_t k = 0; k < nforce; ++k) {
    if (!valid_force(model, inputs.forces[size_t(k)])) {
      ++state.stats.ignored_inputs;
      continue;
    }
    state.mm_forces[size_t(count++)] = inputs.forces[size_t(k)];
  }
  const MMForces forces{state.mm_forces.data(), count};
  // Switching (paper section 2.2): above the threshold the force moves the centerline (inside
  // mm_step); below it the surface mass-spring takes it, in rest space, as a local displacement.
  const bool global = mm_is_global(mm, forces);
  // The local part's external forces are read only when it is stepped: not in global mode with
  // the fade (MMOptions::global_local_fade_s), which moves it without forces (saves clearing
  // 3 nvert values every global update).
  const bool fade_local = global && mm.options.global_local_fade_s > 0.0;
  if (!fade_local) state.mm_local.external.setZero();
  bool local_forced = false;
  std::array<int32_t, kMaxPointForces> loaded{};  // the locally loaded nodes (for the local patch)
  int32_t nloaded = 0;
  if (!global)
    for (int32_t k = 0; k < count; ++k) {
      const PointForce& f = state.mm_forces[size_t(k)];
      state.mm_local.external.row(f.vertex) += mm_force_to_rest_space(mm, state.mm, f.vertex, f.force_mN).transpose();
      if (f.force_mN.squaredNorm() > 0.0) loaded[size_t(nloaded++)] = f.vertex;
      local_forced = local_forced || f.force_mN.squaredNorm() > 0.0;
    }
  if (fade_local) {
    if (!state.mm_local.asleep) {
      fade_local_displacement(local, state.mm_local, model.options, mm.options.global_local_fade_s, dt);
      reset_local_patch_state(state.mm_patch);  // nothing awake: local mode starts from a resync
    }
  } else if (mm.options.local_patch.enabled) {
    // The local patch (runtime/local_patch.h): only the moving part of the surface is stepped.
    run_local_patch(model, local, model.surface_ms->patch, mm.options.local_patch, state.mm_local, state.mm_patch,
                    inputs, loaded.data(), nloaded, local_forced, dt, state.stats);
  } else {
    run_mass_spring(model, local, state.mm_local, inputs, identity, local_forced, dt, state.stats);
  }
  // A sleeping local part sits exactly at rest (update_sleep snaps it): no local displacement to
  // compose, so the surface is the reconstruction itself (saves a pass over every node).
  if (state.mm_local.asleep)
    mm_step(mm, state.mm, forces, dt, state.surface);
  else
    mm_step(mm, state.mm, forces, dt, state.mm_local.position, state.surface);
}

}  // namespace

void step(const Model& model, State& state, const Inputs& inputs, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt) || !model.has(inputs.model)) {
    ++state.stats.rejected_steps;
    return;
  }
  switch (inputs.model) {
    case ModelKind::surface_ms: {
      const MassSpringSystem& sys = model.surface_ms->system;
      auto identity = [](int32_t v) { return v; };
      std::array<int32_t, kMaxPointForces> loaded{};  // the loaded nodes (for the local patch)
      int32_t nloaded = 0;
      const bool forced = gather_forces(model, state.surface_ms, inputs, identity, state.stats, &loaded, &nloaded);
      if (model.options.surface_local_patch.enabled) {
        // The local patch (runtime/local_patch.h): only the moving part of the surface is stepped.
        run_local_patch(model, sys, model.surface_ms->patch, model.options.surface_local_patch, state.surface_ms,
                        state.surface_patch, inputs, loaded.data(), nloaded, forced, dt, state.stats);
      } else {
        run_mass_spring(model, sys, state.surface_ms, inputs, identity, forced, dt, state.stats);
      }
      state.surface = state.surface_ms.position;
      break;
    }
    case ModelKind::volume_ms: {
      const VolumeMassSpring& vol = *model.volume_ms;
      auto node_of = [&vol](int32_t v) { return vol.surface_node[v]; };
      const bool forced = gather_forces(model, state.volume_ms, inputs, node_of, state.stats);
      run_mass_spring(model, vol.system, state.volume_ms, inputs, node_of, forced, dt, state.stats);
      for (int32_t v = 0; v < model.nvert; ++v) state.surface.row(v) = state.volume_ms.position.row(vol.surface_node[v]);
      break;
    }
    case ModelKind::mm:
      step_mm(model, state, inputs, dt);
      break;
  }
  state.last_model = inputs.model;
  state.time += dt;
  ++state.stats.steps;
}

}  // namespace vessel::runtime
