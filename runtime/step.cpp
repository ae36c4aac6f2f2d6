#include "runtime/step.h"

#include <cmath>

#include "runtime/integrator.h"

namespace vessel::runtime {
namespace {

// Stage 1 for a mass-spring model: node = node_of_vertex(vertex).
template <typename NodeOfVertex>
void apply_inputs(const MassSpringSystem& sys, MassSpringState& st, const Model& model,
                  const Inputs& inputs, NodeOfVertex node_of_vertex, StepStats& stats) {
  st.external.setZero();
  for (int32_t i = 0; i < sys.nnode; ++i) st.held[size_t(i)] = sys.inv_mass[i] == 0.0;
  const int32_t nforce = inputs.nforce < 0 ? 0 : (inputs.nforce > kMaxPointForces ? kMaxPointForces : inputs.nforce);
  for (int32_t k = 0; k < nforce; ++k) {
    const PointForce& f = inputs.forces[size_t(k)];
    if (f.vertex < 0 || f.vertex >= model.nvert || !f.force_mN.allFinite()) {
      ++stats.ignored_inputs;
      continue;
    }
    const int32_t node = node_of_vertex(f.vertex);
    st.external.row(node) += f.force_mN.transpose();
  }
  const int32_t nheld = inputs.nheld < 0 ? 0 : (inputs.nheld > kMaxHeldVertices ? kMaxHeldVertices : inputs.nheld);
  for (int32_t k = 0; k < nheld; ++k) {
    const int32_t v = inputs.held[size_t(k)];
    if (v < 0 || v >= model.nvert) {
      ++stats.ignored_inputs;
      continue;
    }
    st.held[size_t(node_of_vertex(v))] = 1;
  }
}

}  // namespace

void step(const Model& model, State& state, const Inputs& inputs, double dt) {
  if (!(dt > 0.0) || !std::isfinite(dt) || !model.has(inputs.model)) {
    ++state.stats.rejected_steps;
    return;
  }
  const IntegratorSettings settings = integrator_settings(model.options);
  switch (inputs.model) {
    case ModelKind::surface_ms: {
      const MassSpringSystem& sys = model.surface_ms->system;
      apply_inputs(sys, state.surface_ms, model, inputs, [](int32_t v) { return v; }, state.stats);
      advance_mass_spring(sys, state.surface_ms, settings, dt, state.stats);
      state.surface = state.surface_ms.position;
      break;
    }
    case ModelKind::volume_ms: {
      const VolumeMassSpring& vol = *model.volume_ms;
      apply_inputs(vol.system, state.volume_ms, model, inputs,
                   [&vol](int32_t v) { return vol.surface_node[v]; }, state.stats);
      advance_mass_spring(vol.system, state.volume_ms, settings, dt, state.stats);
      for (int32_t v = 0; v < model.nvert; ++v) state.surface.row(v) = state.volume_ms.position.row(vol.surface_node[v]);
      break;
    }
    case ModelKind::mm:
      // MM-Model integration point: mm_step(...) from runtime/mm_model.h. Model::has() is false
      // for mm until then, so this branch is not reached.
      break;
  }
  state.last_model = inputs.model;
  state.time += dt;
  ++state.stats.steps;
}

}  // namespace vessel::runtime
