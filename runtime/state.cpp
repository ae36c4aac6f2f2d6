#include "runtime/state.h"

#include "runtime/integrator.h"

namespace vessel::runtime {

State make_state(const Model& model) {
  State state;
  state.surface = model.surface_rest;
  if (model.surface_ms) {
    make_mass_spring_state(model.surface_ms->system, state.surface_ms, model.options.cg_product);
    make_local_patch_state(model.surface_ms->system, model.options.surface_local_patch, state.surface_patch);
  }
  if (model.volume_ms) make_mass_spring_state(model.volume_ms->system, state.volume_ms, model.options.cg_product);
  if (model.has(ModelKind::mm)) {
    state.mm = make_centerline_state(*model.mm);
    make_mass_spring_state(model.surface_ms->system, state.mm_local, model.options.cg_product);
    make_local_patch_state(model.surface_ms->system, model.mm->options.local_patch, state.mm_patch);
  }
  return state;
}

void reset_state(const Model& model, State& state) {
  state.time = 0.0;
  state.surface = model.surface_rest;
  if (model.surface_ms) {
    reset_mass_spring_state(model.surface_ms->system, state.surface_ms);
    reset_local_patch_state(state.surface_patch);
  }
  if (model.volume_ms) reset_mass_spring_state(model.volume_ms->system, state.volume_ms);
  if (model.has(ModelKind::mm)) {
    reset_centerline_state(*model.mm, state.mm);
    reset_mass_spring_state(model.surface_ms->system, state.mm_local);
    reset_local_patch_state(state.mm_patch);
  }
}

}  // namespace vessel::runtime
