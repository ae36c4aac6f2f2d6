// The stepper (STYLE.md section 4): one free function that orders the stages of a time step.
#pragma once

#include "runtime/inputs.h"
#include "runtime/model.h"
#include "runtime/state.h"

namespace vessel::runtime {

// Advances `state` by dt seconds with the model named by inputs.model:
//   1. apply inputs: map the point forces and held vertices onto the model's nodes (a force or
//      hold naming a missing vertex, or a non-finite force, is skipped and counted);
//   2. decide the model per region: for the MM-Model, a total force above
//      MaterialSection::switch_force_mN goes to the centerline, a smaller one to the surface
//      mass-spring in rest space (paper section 2.2; runtime/mm_model.h);
//   3. integrate (runtime/integrator.h; model.options choose the integrator and substeps),
//      with the blow-up guard; a model at rest without force sleeps (ModelOptions::sleep_*);
//   4. reconstruct: write the deformed simulation surface into state.surface (for the MM-Model,
//      spokes from the moved centerline plus the local displacement).
// Held vertices (Inputs::held) hold the surface mass-spring's nodes (for the MM-Model, its
// local part); they do not hold the centerline.
// A dt that is not finite and positive, or a model that was not built, leaves the state
// unchanged and counts a rejected step. Never allocates, never throws, deterministic.
void step(const Model& model, State& state, const Inputs& inputs, double dt);

}  // namespace vessel::runtime
