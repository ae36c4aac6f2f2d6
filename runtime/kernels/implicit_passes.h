// The force evaluation of the implicit Euler step of a mass-spring system (runtime/integrator.h)
// as element passes followed by a per-node gather, shared by the full step
// (runtime/integrator.cpp) and the local patch step (runtime/local_patch.cpp).
//
// Why element passes and a gather instead of a scatter (issue 4, the mass-spring step's cost):
// the scatter (each spring adding into both nodes' rows of f, K v and the 3x3 diagonal block,
// each hinge into four) spends most of its instructions on read-modify-write of those rows, and
// the stores of one element feed the loads of the next one sharing a node. Here each element pass
// writes only its own element's results (MassSpringState::spring_*, term_*), and each node then
// sums its elements in registers through the node -> element lists of the Model
// (MassSpringSystem::node_spring_* / node_term_*, ascending: springs first, then four-node terms,
// exactly the order in which the scatter adds them, so both give the same bits; the local patch
// test checks the patch, which always gathers, against the full step bit for bit).
//
// The implicit step's passes run four elements at a time in vector lanes (session 11; see
// implicit_passes.cpp and runtime/README.md, "Lanes"), each lane doing the scalar kernels'
// operations in their order, so the results are the scalar form's bit for bit (a NaN result may
// differ in its sign bit).
//
// `list` = nullptr runs over every element (node) [0, count); otherwise over the `count` listed
// ones, which must be distinct (the node gather inverts its listed blocks after the node loop, so
// a node listed twice would be inverted twice). A gather reads only the elements of its nodes, so
// a patch step lists the elements that touch an awake node and the awake nodes. Nothing allocates
// or throws. Units: mm, s, kg, mN.
#pragma once

#include <cstdint>

namespace vessel::runtime {

struct MassSpringSystem;
struct MassSpringState;

// Fills system.node_spring_* and node_term_* from spring_node and term_node (allocates: call when
// the system is built; every builder does).
void build_node_incidence(MassSpringSystem& system);
// Whether build_node_incidence() has run for the system's current sizes.
bool has_node_incidence(const MassSpringSystem& system);

namespace kernels {

// Element passes of the force evaluation at st.position / st.velocity: each spring's direction,
// force and (implicit, h > 0) K v share, block and c1, c2; each four-node term's gradient, force
// factor, K v factor and block coefficient.
//
// `linearize` = false (implicit only; the lagged step of runtime/integrator.h,
// ModelOptions::relinearize_fraction): only what the right-hand side needs, the spring's
// direction, force and K v share, the term's gradient, force factor and K v factor (the same
// lanes and the same bits as with `linearize`); the block, c1, c2, the term coefficient and
// st.precond are not written, so the stored linearisation's coefficients and preconditioner stay
// (the directions and gradients are overwritten: the assembled matrix must be filled first).
void spring_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                       int32_t count, bool linearize = true);
void term_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                     int32_t count, bool linearize = true);
// The per-node gather: st.force (the total force, mN, with st.external) and, when h > 0, the
// right-hand side st.rhs = h f − h² K v and (with `linearize`) the inverted diagonal blocks st.precond.
void node_force_pass(const MassSpringSystem& sys, MassSpringState& st, double h, const int32_t* list,
                     int32_t count, bool linearize = true);

// Scatter or gather for the full step: the gather reads each element's results once per node, at
// scattered places in the element arrays, so it pays only while they stay in cache. Measured
// (/work/notes/mssimd.md; AMD Zen 5, 1 MB L2 per core): the artificial vessel's surface (0.75 MB
// of element results) evaluates ~9% faster as a gather, its volume (4.5 MB) ~12% slower, so
// systems with more than kGatherMaxElementBytes of element results use the scatter. Both give
// the same bits.
constexpr double kGatherMaxElementBytes = 2.0 * 1024 * 1024;
bool gather_force_evaluation(const MassSpringSystem& sys);
// The whole force evaluation (spring_force_pass, term_force_pass, node_force_pass over
// everything) as a scatter: each element adds into its nodes' rows, in element order.
// `linearize` = false: st.force and st.rhs only (as above; st.precond keeps its blocks, and the
// lanes' scatter writes no element output; the build without lanes runs the element passes, which
// overwrite the directions and gradients as the gather does).
void scatter_force_evaluation(const MassSpringSystem& sys, MassSpringState& st, double h, bool linearize = true);

}  // namespace kernels
}  // namespace vessel::runtime
