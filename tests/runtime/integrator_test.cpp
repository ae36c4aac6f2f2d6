// Tests of runtime/integrator.h on small systems with analytic answers, and of the whole-system
// forces against the whole-system energy.
#include "runtime/integrator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <utility>

#include "runtime/kernels/bending.h"
#include "runtime/kernels/implicit_assembly.h"
#include "runtime/kernels/implicit_passes.h"
#include "runtime/kernels/system_matrix.h"
#include "runtime/scenes.h"

namespace vessel::runtime {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A deformed, moving test state: smooth per-node offsets (mm) and, with `moving`, velocities
// (mm/s) and small external forces (mN), the same for every test that needs one.
void deform_test_state(const MassSpringSystem& sys, MassSpringState& st, bool moving) {
  for (int32_t i = 0; i < sys.nnode; ++i) {
    st.position.row(i) += 0.3 * Eigen::RowVector3d(std::sin(0.9 * i), std::cos(1.7 * i), std::sin(0.4 * i + 2));
    if (!moving) continue;
    st.velocity.row(i) = 20.0 * Eigen::RowVector3d(std::cos(1.3 * i), std::sin(0.7 * i), std::cos(0.2 * i));
    st.external.row(i) = Eigen::RowVector3d(0.01 * i, -0.02, 0.005 * (i % 7));
  }
}

// A chain of n nodes along x, spacing 1 mm, springs of stiffness k between neighbours, node 0
// pinned, masses m.
MassSpringSystem chain(int n, double k, double m, double damping_per_s = 0.0) {
  MassSpringSystem sys;
  sys.nnode = n;
  sys.nspring = n - 1;
  sys.rest_position.setZero(n, 3);
  for (int i = 0; i < n; ++i) sys.rest_position(i, 0) = i;
  sys.mass.setConstant(n, m);
  sys.inv_mass.setConstant(n, 1.0 / m);
  sys.inv_mass[0] = 0.0;
  sys.anchor_stiffness.setZero(n);
  sys.spring_node.resize(n - 1, 2);
  for (int s = 0; s < n - 1; ++s) sys.spring_node.row(s) << s, s + 1;
  sys.spring_rest_length.setOnes(n - 1);
  sys.spring_stiffness.setConstant(n - 1, k);
  sys.spring_damping.setZero(n - 1);
  sys.term_node.resize(0, 4);
  sys.mass_damping = damping_per_s;
  build_node_incidence(sys);
  return sys;
}

IntegratorSettings settings(Integrator kind, int substeps = 1) {
  IntegratorSettings s;
  s.kind = kind;
  s.substeps = substeps;
  s.cg_tolerance = 1e-10;
  s.cg_force_tolerance_mN = 0.0;
  s.cg_max_iterations = 200;
  return s;
}

TEST(Integrator, SemiImplicitEulerOscillatesAtTheNaturalFrequency) {
  // One free mass on a spring to a pinned node: omega = sqrt(k/m).
  const double k = 50.0, m = 2e-6;
  MassSpringSystem sys = chain(2, k, m);
  MassSpringState st;
  make_mass_spring_state(sys, st);
  st.position(1, 0) = 1.1;  // stretched by 0.1 mm
  const double omega = std::sqrt(k / m), period = 2 * kPi / omega;
  const double h = period / 2000;
  StepStats stats;
  // Find the first return to maximum stretch (velocity sign change from + to -).
  double t = 0, previous_v = 0;
  int crossings = 0;
  double measured = 0;
  for (int i = 0; i < 5000 && crossings < 2; ++i) {
    advance_mass_spring(sys, st, settings(Integrator::semi_implicit_euler), h, stats);
    t += h;
    const double v = st.velocity(1, 0);
    if (previous_v < 0 && v >= 0) {  // passes through maximum compression
      ++crossings;
      if (crossings == 1) measured = t;
      else measured = t - measured;
    }
    previous_v = v;
  }
  ASSERT_EQ(crossings, 2);
  EXPECT_NEAR(measured, period, 2e-3 * period);
  // Symplectic: the energy stays near its start value (no drift).
  const double e = mass_spring_energy(sys, st).total();
  EXPECT_NEAR(e, 0.5 * k * 0.01, 0.01 * 0.5 * k * 0.01);
}

TEST(Integrator, SemiImplicitEulerBlowsUpAboveItsLimitAndImplicitDoesNot) {
  const double k = 50.0, m = 2e-6;
  const double h_limit = 2.0 / std::sqrt(k / m);  // explicit stability limit for one spring
  for (const Integrator kind : {Integrator::semi_implicit_euler, Integrator::implicit_euler}) {
    MassSpringSystem sys = chain(2, k, m);
    MassSpringState st;
    make_mass_spring_state(sys, st);
    st.position(1, 0) = 1.1;
    StepStats stats;
    IntegratorSettings s = settings(kind);
    s.max_displacement_mm = 1e3;
    double largest = 0;
    for (int i = 0; i < 200; ++i) {
      advance_mass_spring(sys, st, s, 1.5 * h_limit, stats);
      largest = std::max(largest, std::abs(st.position(1, 0) - 1.0));
    }
    if (kind == Integrator::semi_implicit_euler) {
      EXPECT_GT(stats.node_resets, 0) << "explicit at 1.5x its limit should trip the guard";
    } else {
      EXPECT_EQ(stats.node_resets, 0);
      EXPECT_LE(largest, 0.1 + 1e-12);  // backward Euler never grows the amplitude
    }
  }
}

TEST(Integrator, ImplicitEulerReachesTheStaticSolutionOfAChain) {
  // Springs in series: the end of a 5-spring chain under force F moves F * 5 / k.
  const double k = 20.0, m = 1e-6, force = 3.0;
  MassSpringSystem sys = chain(6, k, m, 20.0);
  MassSpringState st;
  make_mass_spring_state(sys, st);
  st.external(5, 0) = force;
  StepStats stats;
  for (int i = 0; i < 400; ++i) advance_mass_spring(sys, st, settings(Integrator::implicit_euler), 0.01, stats);
  for (int i = 1; i < 6; ++i) EXPECT_NEAR(st.position(i, 0) - i, i * force / k, 1e-6) << "node " << i;
  EXPECT_EQ(st.position(0, 0), 0.0);  // pinned
  EXPECT_EQ(stats.cg_unconverged, 0);
}

TEST(Integrator, ImplicitEulerDissipatesEnergyMonotonically) {
  const Model model = build_model(scenes::small_tube_package(), scenes::scene_model_options());
  const MassSpringSystem& sys = model.surface_ms->system;
  MassSpringState st;
  make_mass_spring_state(sys, st);
  // A random but deterministic initial velocity on the free nodes.
  for (int32_t i = 0; i < sys.nnode; ++i)
    if (sys.inv_mass[i] > 0)
      st.velocity.row(i) << std::sin(1.3 * i), std::cos(0.7 * i), std::sin(2.1 * i + 1.0);
  st.velocity *= 50.0;
  StepStats stats;
  double previous = mass_spring_energy(sys, st).total();
  for (int i = 0; i < 300; ++i) {
    advance_mass_spring(sys, st, settings(Integrator::implicit_euler), 2e-3, stats);
    const double e = mass_spring_energy(sys, st).total();
    EXPECT_LE(e, previous * (1 + 1e-9) + 1e-15) << "step " << i;
    previous = e;
  }
  EXPECT_LT(previous, 1e-3 * 0.5 * sys.mass.sum() * 50.0 * 50.0);
}

TEST(Integrator, SystemForcesAreMinusTheEnergyGradient) {
  // Surface (springs, hinges, anchors) and volume (springs, tet terms) of the small tube, in a
  // deformed state, zero velocity: f = −∂E/∂x node by node.
  const Model model = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
  for (const MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system}) {
    MassSpringState st;
    make_mass_spring_state(*sys, st);
    deform_test_state(*sys, st, false);
    compute_mass_spring_forces(*sys, st);
    const MatrixX3d force = st.force;
    const double h = 1e-6;
    double worst = 0, scale = 0;
    for (int32_t i = 0; i < sys->nnode; i += 3)
      for (int c = 0; c < 3; ++c) {
        const double x = st.position(i, c);
        st.position(i, c) = x + h;
        const double ep = mass_spring_energy(*sys, st).potential();
        st.position(i, c) = x - h;
        const double em = mass_spring_energy(*sys, st).potential();
        st.position(i, c) = x;
        worst = std::max(worst, std::abs(force(i, c) + (ep - em) / (2 * h)));
        scale = std::max(scale, std::abs(force(i, c)));
      }
    EXPECT_LT(worst, 1e-5 * scale) << "nnode " << sys->nnode;
  }
}

TEST(Integrator, DampersOnlyRemoveEnergy) {
  // With spring and hinge dampers, the force at zero deformation opposes the velocity.
  const Model model = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
  const MassSpringSystem& sys = model.surface_ms->system;
  MassSpringState st;
  make_mass_spring_state(sys, st);
  for (int32_t i = 0; i < sys.nnode; ++i) st.velocity.row(i) << std::sin(1.1 * i), std::cos(i), 0.5;
  compute_mass_spring_forces(sys, st);
  EXPECT_LT((st.force.array() * st.velocity.array()).sum(), 0.0);
}

TEST(Integrator, GuardResetsNonFiniteAndRunawayNodes) {
  MassSpringSystem sys = chain(4, 10.0, 1e-6);
  MassSpringState st;
  make_mass_spring_state(sys, st);
  st.position(2, 1) = std::nan("");
  st.velocity(3, 0) = 1e9;
  StepStats stats;
  advance_mass_spring(sys, st, settings(Integrator::semi_implicit_euler), 1e-5, stats);
  EXPECT_TRUE(st.position.allFinite());
  EXPECT_TRUE(st.velocity.allFinite());
  EXPECT_GE(stats.node_resets, 2);
  // The implicit integrator too: a NaN anywhere must not spread to the whole system.
  MassSpringState st2;
  make_mass_spring_state(sys, st2);
  st2.velocity(2, 0) = std::numeric_limits<double>::infinity();
  StepStats stats2;
  advance_mass_spring(sys, st2, settings(Integrator::implicit_euler), 1e-3, stats2);
  EXPECT_TRUE(st2.position.allFinite());
  EXPECT_TRUE(st2.velocity.allFinite());
  EXPECT_GE(stats2.node_resets, 1);
}

TEST(Integrator, HeldNodesStayPut) {
  MassSpringSystem sys = chain(4, 10.0, 1e-6);
  MassSpringState st;
  make_mass_spring_state(sys, st);
  st.held[2] = 1;
  st.position(2, 1) = 0.5;  // held where it is, not at rest
  st.external(3, 1) = 1.0;
  StepStats stats;
  for (int i = 0; i < 50; ++i) advance_mass_spring(sys, st, settings(Integrator::implicit_euler), 1e-3, stats);
  EXPECT_EQ(st.position(2, 1), 0.5);
  EXPECT_EQ(st.velocity.row(2).norm(), 0.0);
  EXPECT_GT(st.position(3, 1), 0.5);
}

TEST(Integrator, GatherAndScatterForceEvaluationsGiveTheSameBits) {
  // kernels/implicit_passes.h: the per-node gather adds each node's elements in the order the
  // scatter does, so forces, right-hand side and preconditioner are bit for bit the same, for
  // the surface (springs, hinges) and the volume (springs, tet terms), in a deformed, moving state.
  const Model model = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
  for (const MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system}) {
    MassSpringState gathered;
    make_mass_spring_state(*sys, gathered);
    deform_test_state(*sys, gathered, true);
    MassSpringState scattered = gathered;
    const double h = 1e-3;
    kernels::spring_force_pass(*sys, gathered, h, nullptr, sys->nspring);
    kernels::term_force_pass(*sys, gathered, h, nullptr, sys->nterm());
    kernels::node_force_pass(*sys, gathered, h, nullptr, sys->nnode);
    kernels::scatter_force_evaluation(*sys, scattered, h);
    EXPECT_EQ(gathered.force, scattered.force) << "nnode " << sys->nnode;
    EXPECT_EQ(gathered.rhs, scattered.rhs) << "nnode " << sys->nnode;
    EXPECT_EQ(gathered.precond, scattered.precond) << "nnode " << sys->nnode;
    EXPECT_GT(gathered.force.cwiseAbs().maxCoeff(), 0.0);
  }
}

// Bitwise equality of two double arrays of the same shape.
template <class A, class B>
bool same_bits(const A& a, const B& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * size_t(a.size())) == 0;
}

TEST(Integrator, ElementLanesAreTheScalarKernels) {
  // kernels/implicit_passes.cpp evaluates springs, hinges and tets four at a time in vector
  // lanes and sums each node's rows as 3-wide vectors; every lane must do the scalar kernels'
  // operations in their order. Reference: the scalar kernels of implicit_assembly.h and
  // bending.h called element by element here, in a deformed, moving state with degenerate
  // elements (coincident nodes: a zero-length spring, degenerate hinges), over every element and
  // over a partial list (the local patch's form). Two tube sizes: (8, 8) has element counts that
  // are multiples of four, (5, 7) leaves tails of springs, hinges, tets and lists.
  for (const auto& [ring, rings] : {std::pair<int, int>{8, 8}, std::pair<int, int>{5, 7}}) {
  SCOPED_TRACE(testing::Message() << "tube " << ring << " x " << rings);
  const Model model = build_model(scenes::small_tube_package(ring, rings), scenes::scene_model_options());
  for (const MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system}) {
    MassSpringState lanes;
    make_mass_spring_state(*sys, lanes);
    deform_test_state(*sys, lanes, true);
    for (int32_t s : {5, 22}) {  // coincident ends
      const int32_t i = sys->spring_node(s, 0), j = sys->spring_node(s, 1);
      lanes.position.row(j) = lanes.position.row(i);
    }
    const double h = 1e-3, h2 = h * h;
    MassSpringState scalar = lanes;
    const double* x = scalar.position.data();
    const double* v = scalar.velocity.data();
    int degenerate_springs = 0, degenerate_hinges = 0;
    for (int32_t s = 0; s < sys->nspring; ++s) {
      kernels::spring_element(sys->spring_node(s, 0), sys->spring_node(s, 1), sys->spring_stiffness[s],
                              sys->spring_damping[s], sys->spring_rest_length[s], x, v, h, h2, true,
                              scalar.spring_direction.data() + 3 * s, scalar.spring_force[s],
                              scalar.spring_kv.data() + 3 * s, scalar.spring_block.data() + 6 * s,
                              scalar.spring_coef_nn[s], scalar.spring_coef_id[s]);
      degenerate_springs += scalar.spring_coef_nn[s] == 0.0;
    }
    for (int32_t t = 0; t < sys->nterm(); ++t) {
      const int32_t* tv = sys->term_node.data() + 4 * t;
      double* g = scalar.term_gradient.data() + 12 * t;
      double force_factor, stiffness;
      if (t < sys->ntet) {
        const double volume = kernels::tet_volume_gradient_flat(x, tv, g);
        force_factor = sys->tet_force_coef[t] * (volume / sys->tet_rest_volume[t] - 1.0);
        stiffness = sys->tet_hessian_coef[t];
      } else {
        const int32_t hh = t - sys->ntet;
        double sin_diff, cos_diff;
        degenerate_hinges += !kernels::evaluate_hinge(x + 3 * tv[0], x + 3 * tv[1], x + 3 * tv[2], x + 3 * tv[3],
                                                      sys->hinge_rest_cos[hh], sys->hinge_rest_sin[hh], g, sin_diff,
                                                      cos_diff);
        stiffness = sys->hinge_stiffness[hh];
        force_factor = stiffness * sin_diff;
      }
      kernels::term_element(tv, g, force_factor, stiffness, sys->term_damping, v, h, h2, true, scalar.term_force[t],
                            scalar.term_kv[t], scalar.term_coef[t]);
    }
    for (int32_t i = 0; i < sys->nnode; ++i) {
      double f[3], kv[3], b[9];
      kernels::init_node(sys->mass[i], sys->anchor_stiffness[i], sys->mass_damping, scalar.external.data() + 3 * i,
                         x + 3 * i, sys->rest_position.data() + 3 * i, v + 3 * i, h, h2, true, f, kv, b);
      for (int32_t k = sys->node_spring_offsets[i]; k < sys->node_spring_offsets[i + 1]; ++k) {
        const int32_t e = sys->node_spring_entry[k], s = e >> 1;
        kernels::gather_spring_force((e & 1) ? -1.0 : 1.0, scalar.spring_direction.data() + 3 * s, scalar.spring_force[s],
                                     scalar.spring_kv.data() + 3 * s, scalar.spring_block.data() + 6 * s, true, f, kv, b);
      }
      for (int32_t k = sys->node_term_offsets[i]; k < sys->node_term_offsets[i + 1]; ++k) {
        const int32_t e = sys->node_term_entry[k], t = e >> 2;
        kernels::gather_term_force(scalar.term_gradient.data() + 12 * t + 3 * (e & 3), scalar.term_force[t],
                                   scalar.term_kv[t], scalar.term_coef[t], true, f, kv, b);
      }
      for (int c = 0; c < 3; ++c) scalar.force(i, c) = f[c], scalar.rhs(i, c) = h * f[c] - h2 * kv[c];
      kernels::invert_spd_block(b);
      for (int c = 0; c < 9; ++c) scalar.precond(i, c) = b[c];
    }
    EXPECT_GE(degenerate_springs, 2);
    if (sys->nhinge > 0) {
      EXPECT_GE(degenerate_hinges, 1);
    }

    MassSpringState partial = lanes;  // every other element and node, as a list
    // Unlisted elements must keep what they held: a sentinel in every element result.
    const double sentinel = -12345.678;
    partial.spring_direction.setConstant(sentinel), partial.spring_force.setConstant(sentinel);
    partial.spring_block.setConstant(sentinel), partial.term_gradient.setConstant(sentinel);
    partial.term_force.setConstant(sentinel), partial.term_coef.setConstant(sentinel);
    MassSpringState counted = partial;  // a full pass over only the first few elements
    kernels::spring_force_pass(*sys, lanes, h, nullptr, sys->nspring);
    kernels::term_force_pass(*sys, lanes, h, nullptr, sys->nterm());
    kernels::node_force_pass(*sys, lanes, h, nullptr, sys->nnode);
    EXPECT_TRUE(same_bits(lanes.spring_direction, scalar.spring_direction)) << "nnode " << sys->nnode;
    EXPECT_TRUE(same_bits(lanes.spring_force, scalar.spring_force));
    EXPECT_TRUE(same_bits(lanes.spring_kv, scalar.spring_kv));
    EXPECT_TRUE(same_bits(lanes.spring_block, scalar.spring_block));
    EXPECT_TRUE(same_bits(lanes.spring_coef_nn, scalar.spring_coef_nn));
    EXPECT_TRUE(same_bits(lanes.spring_coef_id, scalar.spring_coef_id));
    EXPECT_TRUE(same_bits(lanes.term_gradient, scalar.term_gradient));
    EXPECT_TRUE(same_bits(lanes.term_force, scalar.term_force));
    EXPECT_TRUE(same_bits(lanes.term_kv, scalar.term_kv));
    EXPECT_TRUE(same_bits(lanes.term_coef, scalar.term_coef));
    EXPECT_TRUE(same_bits(lanes.force, scalar.force));
    EXPECT_TRUE(same_bits(lanes.rhs, scalar.rhs));
    EXPECT_TRUE(same_bits(lanes.precond, scalar.precond));

    auto every_other = [](int32_t n, int32_t from) {
      std::vector<int32_t> list;
      for (int32_t k = from; k < n; k += 2) list.push_back(k);
      return list;
    };
    const std::vector<int32_t> springs = every_other(sys->nspring, 1), terms = every_other(sys->nterm(), 0),
                               nodes = every_other(sys->nnode, 1);
    kernels::spring_force_pass(*sys, partial, h, springs.data(), int32_t(springs.size()));
    kernels::term_force_pass(*sys, partial, h, terms.data(), int32_t(terms.size()));
    for (int32_t s : springs) {
      EXPECT_TRUE(same_bits(partial.spring_direction.row(s), scalar.spring_direction.row(s))) << s;
      EXPECT_TRUE(same_bits(partial.spring_block.row(s), scalar.spring_block.row(s))) << s;
      EXPECT_EQ(std::memcmp(&partial.spring_force[s], &scalar.spring_force[s], sizeof(double)), 0) << s;
    }
    for (int32_t t : terms) {
      EXPECT_TRUE(same_bits(partial.term_gradient.row(t), scalar.term_gradient.row(t))) << t;
      EXPECT_EQ(std::memcmp(&partial.term_force[t], &scalar.term_force[t], sizeof(double)), 0) << t;
      EXPECT_EQ(std::memcmp(&partial.term_coef[t], &scalar.term_coef[t], sizeof(double)), 0) << t;
    }
    for (int32_t s = 0; s < sys->nspring; s += 2) {  // the unlisted springs
      EXPECT_EQ(partial.spring_force[s], sentinel) << s;
      EXPECT_EQ(partial.spring_block(s, 5), sentinel) << s;
    }
    for (int32_t t = 1; t < sys->nterm(); t += 2) {  // the unlisted terms
      EXPECT_EQ(partial.term_force[t], sentinel) << t;
      EXPECT_EQ(partial.term_gradient(t, 11), sentinel) << t;
    }
    // list = nullptr runs over [0, count) only, also for count < ntet.
    const int32_t nfirst_spring = std::min<int32_t>(5, sys->nspring), nfirst_term = std::min<int32_t>(6, sys->nterm());
    kernels::spring_force_pass(*sys, counted, h, nullptr, nfirst_spring);
    kernels::term_force_pass(*sys, counted, h, nullptr, nfirst_term);
    for (int32_t s = 0; s < sys->nspring; ++s)
      if (s < nfirst_spring)
        EXPECT_TRUE(same_bits(counted.spring_block.row(s), scalar.spring_block.row(s))) << s;
      else
        EXPECT_EQ(counted.spring_force[s], sentinel) << s;
    for (int32_t t = 0; t < sys->nterm(); ++t)
      if (t < nfirst_term)
        EXPECT_TRUE(same_bits(counted.term_gradient.row(t), scalar.term_gradient.row(t))) << t;
      else
        EXPECT_EQ(counted.term_coef[t], sentinel) << t;
    // The listed nodes' sums from the full element results.
    MassSpringState listed = lanes;
    listed.force.setZero(), listed.rhs.setZero(), listed.precond.setZero();
    kernels::node_force_pass(*sys, listed, h, nodes.data(), int32_t(nodes.size()));
    for (int32_t i : nodes) {
      EXPECT_TRUE(same_bits(listed.force.row(i), scalar.force.row(i))) << i;
      EXPECT_TRUE(same_bits(listed.rhs.row(i), scalar.rhs.row(i))) << i;
      EXPECT_TRUE(same_bits(listed.precond.row(i), scalar.precond.row(i))) << i;
    }

    MassSpringState scattered = lanes;  // the scatter form (kernels::scatter_force_evaluation)
    kernels::scatter_force_evaluation(*sys, scattered, h);
    EXPECT_TRUE(same_bits(scattered.force, scalar.force));
    EXPECT_TRUE(same_bits(scattered.rhs, scalar.rhs));
    EXPECT_TRUE(same_bits(scattered.precond, scalar.precond));
    EXPECT_TRUE(same_bits(scattered.spring_direction, scalar.spring_direction));
    EXPECT_TRUE(same_bits(scattered.term_gradient, scalar.term_gradient));
    EXPECT_TRUE(same_bits(scattered.term_coef, scalar.term_coef));
    EXPECT_TRUE(same_bits(scattered.spring_coef_nn, scalar.spring_coef_nn));
    EXPECT_TRUE(same_bits(scattered.spring_coef_id, scalar.spring_coef_id));
  }
  }
}

TEST(Integrator, AssembledSystemMatrixAppliesTheMatrixFreeProduct) {
  // kernels/system_matrix.h: the BSR matrix filled from the stored linearisation is the
  // matrix-free product's matrix (up to round-off: the sums run in another order), for the
  // surface (springs, hinges) and the volume with tet volume terms, deformed, moving, one node held.
  ModelOptions options = scenes::scene_model_options();
  options.tet_volume_stiffness_mN_per_mm = 5.0;
  const Model model = build_model(scenes::small_tube_package(8, 8), options);
  for (const MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system}) {
    ASSERT_TRUE(has_system_matrix(*sys));
    ASSERT_GT(sys->nterm(), 0);
    MassSpringState st;
    make_mass_spring_state(*sys, st, CgProduct::assembled);
    ASSERT_EQ(st.matrix_block.rows(), system_matrix_value_rows(*sys));
    deform_test_state(*sys, st, true);
    st.held[3] = 1;
    const double h = 1e-3;
    linearize_mass_spring(*sys, st, h);
    MatrixX3d p(sys->nnode, 3), free_out(sys->nnode, 3), assembled_out(sys->nnode, 3);
    for (int32_t i = 0; i < sys->nnode; ++i)
      p.row(i) = Eigen::RowVector3d(std::sin(2.1 * i + 1), std::cos(0.3 * i), std::sin(1.1 * i) - 0.2);
    const double pap_free = apply_implicit_system(*sys, st, h, p, free_out);
    const double pap_assembled = apply_assembled_system(*sys, st, h, p, assembled_out);
    const double scale = free_out.cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0.0);
    EXPECT_LT((free_out - assembled_out).cwiseAbs().maxCoeff(), 1e-13 * scale) << "nnode " << sys->nnode;
    EXPECT_NEAR(pap_free, pap_assembled, 1e-12 * std::abs(pap_free));
    EXPECT_EQ(assembled_out.row(3).norm(), 0.0);
    // Symmetric: block (i, j) is the transpose of block (j, i).
    double asymmetry = 0.0;
    for (int32_t i = 0; i < sys->nnode; ++i)
      for (int32_t k = sys->matrix_row_offsets[i]; k < sys->matrix_row_offsets[i + 1]; ++k) {
        const int32_t j = sys->matrix_column[k];
        const int32_t* c = sys->matrix_column.data();
        const int32_t kt = int32_t(std::lower_bound(c + sys->matrix_row_offsets[j], c + sys->matrix_row_offsets[j + 1], i) - c);
        ASSERT_EQ(sys->matrix_column[kt], i);
        for (int r = 0; r < 3; ++r)
          for (int q = 0; q < 3; ++q)
            asymmetry = std::max(asymmetry, std::abs(st.matrix_block(k, 3 * r + q) - st.matrix_block(kt, 3 * q + r)));
      }
    EXPECT_LT(asymmetry, 1e-15 * st.matrix_block.cwiseAbs().maxCoeff());
  }
}

TEST(Integrator, AssembledAndMatrixFreeStepsAgree) {
  // The same steps with either CG product, and with the fill deferred to a later iteration (the
  // switch from the matrix-free product to the assembled one inside every solve): the same motion
  // up to the solver's round-off, in the same CG iterations (±1), with a held node besides the
  // pinned ends.
  const Model model = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
  const MassSpringSystem& sys = model.surface_ms->system;
  MassSpringState reference;
  make_mass_spring_state(sys, reference, CgProduct::matrix_free);
  EXPECT_EQ(reference.matrix_block.rows(), 0);
  MassSpringState assembled = reference, deferred = reference;
  make_mass_spring_state(sys, assembled, CgProduct::assembled);
  make_mass_spring_state(sys, deferred, CgProduct::assembled);
  for (MassSpringState* st : {&reference, &assembled, &deferred}) st->held[size_t(sys.nnode / 3)] = 1;
  IntegratorSettings s = settings(Integrator::implicit_euler);
  StepStats stats;
  double largest = 0.0, difference = 0.0, deferred_difference = 0.0;
  int switched_solves = 0;
  for (int k = 0; k < 40; ++k) {
    for (MassSpringState* st : {&reference, &assembled, &deferred}) st->external.setZero(), st->external(sys.nnode / 2, 1) = 2.0;
    s.product = CgProduct::matrix_free;
    advance_mass_spring(sys, reference, s, 1e-3, stats);
    const int reference_cg = stats.last_cg_iterations;
    s.product = CgProduct::assembled;
    s.assemble_from_iteration = 0;
    advance_mass_spring(sys, assembled, s, 1e-3, stats);
    s.assemble_from_iteration = 3;
    deferred.last_cg_iterations = 0;  // so that this solve starts matrix-free and fills at iteration 3
    advance_mass_spring(sys, deferred, s, 1e-3, stats);
    EXPECT_LE(std::abs(stats.last_cg_iterations - reference_cg), 1) << "step " << k;
    switched_solves += stats.last_cg_iterations > 3;
    largest = std::max(largest, (reference.position - sys.rest_position).cwiseAbs().maxCoeff());
    difference = std::max(difference, (reference.position - assembled.position).cwiseAbs().maxCoeff());
    deferred_difference = std::max(deferred_difference, (reference.position - deferred.position).cwiseAbs().maxCoeff());
  }
  ASSERT_GT(largest, 1e-3);
  EXPECT_GE(switched_solves, 20);
  EXPECT_LT(difference, 1e-8 * largest);
  EXPECT_LT(deferred_difference, 1e-8 * largest);
  EXPECT_EQ(deferred.position.row(sys.nnode / 3), sys.rest_position.row(sys.nnode / 3));  // held
}

TEST(Integrator, RightHandSidePassesAreTheLinearizingPassesWithoutTheLinearization) {
  // kernels/implicit_passes.h, linearize = false (the lagged step): the same lanes as the
  // linearising passes (ElementLanesAreTheScalarKernels checks those against the scalar kernels),
  // so every output they write has the same bits, and they leave the stored linearisation's
  // coefficients, the element blocks and the preconditioner alone. Gather (every element, and a
  // list) and scatter, surface and volume with tet terms, two tube sizes (tails), degenerate springs.
  ModelOptions options = scenes::scene_model_options();
  options.tet_volume_stiffness_mN_per_mm = 5.0;
  for (const auto& [ring, rings] : {std::pair<int, int>{8, 8}, std::pair<int, int>{5, 7}}) {
    SCOPED_TRACE(testing::Message() << "tube " << ring << " x " << rings);
    const Model model = build_model(scenes::small_tube_package(ring, rings), options);
    for (const MassSpringSystem* sys : {&model.surface_ms->system, &model.volume_ms->system}) {
      ASSERT_GT(sys->nterm(), 0);
      MassSpringState full;
      make_mass_spring_state(*sys, full);
      deform_test_state(*sys, full, true);
      for (int32_t s : {5, 22}) full.position.row(sys->spring_node(s, 1)) = full.position.row(sys->spring_node(s, 0));
      const double sentinel = -12345.678, h = 1e-3;
      MassSpringState rhs_only = full;
      for (auto* m : {&rhs_only.spring_coef_nn, &rhs_only.spring_coef_id, &rhs_only.term_coef})
        m->setConstant(sentinel);
      rhs_only.spring_block.setConstant(sentinel), rhs_only.precond.setConstant(sentinel);
      MassSpringState scattered = rhs_only, full_scattered = full;
      kernels::spring_force_pass(*sys, full, h, nullptr, sys->nspring);
      kernels::term_force_pass(*sys, full, h, nullptr, sys->nterm());
      kernels::node_force_pass(*sys, full, h, nullptr, sys->nnode);
      kernels::spring_force_pass(*sys, rhs_only, h, nullptr, sys->nspring, false);
      kernels::term_force_pass(*sys, rhs_only, h, nullptr, sys->nterm(), false);
      kernels::node_force_pass(*sys, rhs_only, h, nullptr, sys->nnode, false);
      EXPECT_TRUE(same_bits(rhs_only.spring_direction, full.spring_direction));
      EXPECT_TRUE(same_bits(rhs_only.spring_force, full.spring_force));
      EXPECT_TRUE(same_bits(rhs_only.spring_kv, full.spring_kv));
      EXPECT_TRUE(same_bits(rhs_only.term_gradient, full.term_gradient));
      EXPECT_TRUE(same_bits(rhs_only.term_force, full.term_force));
      EXPECT_TRUE(same_bits(rhs_only.term_kv, full.term_kv));
      EXPECT_TRUE(same_bits(rhs_only.force, full.force));
      EXPECT_TRUE(same_bits(rhs_only.rhs, full.rhs));
      EXPECT_EQ((rhs_only.spring_coef_nn.array() != sentinel).count(), 0);
      EXPECT_EQ((rhs_only.spring_coef_id.array() != sentinel).count(), 0);
      EXPECT_EQ((rhs_only.term_coef.array() != sentinel).count(), 0);
      EXPECT_EQ((rhs_only.spring_block.array() != sentinel).count(), 0);
      EXPECT_EQ((rhs_only.precond.array() != sentinel).count(), 0);
      EXPECT_GT((full.spring_coef_nn.array() == 0.0).count(), 0);  // the degenerate springs (scalar form)

      // A list (every other element and node, as the local patch's form).
      MassSpringState listed = rhs_only;
      std::vector<int32_t> springs, terms, nodes;
      for (int32_t k = 1; k < sys->nspring; k += 2) springs.push_back(k);
      for (int32_t k = 0; k < sys->nterm(); k += 2) terms.push_back(k);
      for (int32_t k = 1; k < sys->nnode; k += 2) nodes.push_back(k);
      listed.spring_force.setConstant(sentinel), listed.term_force.setConstant(sentinel);
      kernels::spring_force_pass(*sys, listed, h, springs.data(), int32_t(springs.size()), false);
      kernels::term_force_pass(*sys, listed, h, terms.data(), int32_t(terms.size()), false);
      for (int32_t s : springs) EXPECT_EQ(std::memcmp(&listed.spring_force[s], &full.spring_force[s], sizeof(double)), 0) << s;
      for (int32_t t : terms) EXPECT_EQ(std::memcmp(&listed.term_force[t], &full.term_force[t], sizeof(double)), 0) << t;
      EXPECT_EQ(listed.spring_force[0], sentinel);
      EXPECT_EQ(listed.term_force[1], sentinel);
      EXPECT_EQ((listed.spring_coef_nn.array() != sentinel).count(), 0);
      EXPECT_EQ((listed.term_coef.array() != sentinel).count(), 0);

      // The scatter: the same force and right-hand side; no element output, no block written.
      kernels::scatter_force_evaluation(*sys, full_scattered, h);
      const MatrixX3d directions = scattered.spring_direction;
      const MatrixX12d gradients = scattered.term_gradient;
      kernels::scatter_force_evaluation(*sys, scattered, h, false);
      EXPECT_TRUE(same_bits(scattered.force, full_scattered.force));
      EXPECT_TRUE(same_bits(scattered.rhs, full_scattered.rhs));
      EXPECT_TRUE(same_bits(scattered.force, full.force));
      EXPECT_EQ((scattered.precond.array() != sentinel).count(), 0);
      EXPECT_EQ((scattered.spring_coef_nn.array() != sentinel).count(), 0);
      EXPECT_EQ((scattered.term_coef.array() != sentinel).count(), 0);
      EXPECT_TRUE(same_bits(scattered.spring_direction, directions));
      EXPECT_TRUE(same_bits(scattered.term_gradient, gradients));
    }
  }
}

// A surface state under a load with one node held and the lag at `fraction`.
struct LagRig {
  Model model;
  const MassSpringSystem* sys;
  MassSpringState st;
  IntegratorSettings s;
  explicit LagRig(double fraction, bool volume = false)
      : model(build_model(scenes::small_tube_package(8, 8), [] {
          ModelOptions o = scenes::scene_model_options();
          o.tet_volume_stiffness_mN_per_mm = 5.0;
          return o;
        }())) {
    sys = volume ? &model.volume_ms->system : &model.surface_ms->system;
    make_mass_spring_state(*sys, st, CgProduct::assembled);
    st.held[size_t(sys->nnode / 3)] = 1;
    s = integrator_settings(scenes::scene_model_options());
    s.product = CgProduct::assembled;
    s.relinearize_fraction = fraction;
    // The coarse factor's refresh after a long solve relinearises too (it is assembled from the
    // stored linearisation); out of the way here, tested on its own below.
    s.coarse_refresh_iterations = 100000;
  }
  void load(double mN) { st.external.setZero(), st.external(sys->nnode / 2, 1) = mN; }
};

TEST(Integrator, LaggedStepAtItsLinearizationIsTheRelinearizingStep) {
  // A lagged step whose nodes sit exactly where the kept linearisation was evaluated solves the
  // same system as the step that relinearised there: the same right-hand side (forces exact every
  // step), the kept matrix, preconditioner and coarse factor, so the same bits (with the matrix
  // filled before the first iteration in both: the default fill at iteration 5 would run the
  // first iterations of the relinearising step matrix-free, which rounds otherwise).
  for (bool volume : {false, true}) {
    LagRig rig(0.05, volume);
    rig.s.assemble_from_iteration = 0;
    StepStats stats;
    rig.load(3.0);
    for (int k = 0; k < 5; ++k) advance_mass_spring(*rig.sys, rig.st, rig.s, 1e-3, stats);
    deform_test_state(*rig.sys, rig.st, true);  // far from the kept linearisation: relinearises
    for (int32_t i = 0; i < rig.sys->nnode; ++i)
      if (rig.st.held[size_t(i)] || rig.sys->inv_mass[i] == 0.0) rig.st.position.row(i) = rig.sys->rest_position.row(i), rig.st.velocity.row(i).setZero();
    const MassSpringState before = rig.st;
    const int64_t relinearizations = stats.relinearizations;
    advance_mass_spring(*rig.sys, rig.st, rig.s, 1e-3, stats);
    EXPECT_EQ(stats.relinearizations, relinearizations + 1);
    const MatrixX3d relinearized = rig.st.position, relinearized_v = rig.st.velocity;
    const int relinearized_cg = stats.last_cg_iterations;
    ASSERT_GT(relinearized_cg, 0);
    rig.st.position = before.position, rig.st.velocity = before.velocity, rig.st.dv = before.dv;
    const int64_t lagged = stats.lagged_steps;
    advance_mass_spring(*rig.sys, rig.st, rig.s, 1e-3, stats);
    EXPECT_EQ(stats.lagged_steps, lagged + 1) << "volume " << volume;
    EXPECT_EQ(stats.last_cg_iterations, relinearized_cg);
    EXPECT_TRUE(same_bits(rig.st.position, relinearized)) << "volume " << volume;
    EXPECT_TRUE(same_bits(rig.st.velocity, relinearized_v)) << "volume " << volume;
  }
}

TEST(Integrator, LaggedStepsRelinearizeWhenANodeMovesFarOrTheStepChanges) {
  LagRig rig(0.01);
  const MassSpringSystem& sys = *rig.sys;
  ASSERT_GT(sys.mean_spring_length, 0.0);
  const double d = 0.01 * sys.mean_spring_length;
  StepStats stats;
  rig.load(3.0);
  advance_mass_spring(sys, rig.st, rig.s, 1e-3, stats);
  EXPECT_EQ(stats.relinearizations, 1);
  EXPECT_EQ(stats.lagged_steps, 0);
  const int32_t node = sys.nnode / 2 + 1;
  auto step_after_moving = [&](double distance) {
    rig.st.velocity.setZero();
    rig.st.position = rig.st.lag_position;
    rig.st.position(node, 0) += distance;
    advance_mass_spring(sys, rig.st, rig.s, 1e-3, stats);
  };
  step_after_moving(0.5 * d);
  EXPECT_EQ(stats.relinearizations, 1);
  EXPECT_EQ(stats.lagged_steps, 1);
  step_after_moving(1.5 * d);  // beyond the distance: relinearises
  EXPECT_EQ(stats.relinearizations, 2);
  step_after_moving(0.5 * d);
  EXPECT_EQ(stats.lagged_steps, 2);
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);  // another h
  EXPECT_EQ(stats.relinearizations, 3);
  rig.st.held[size_t(node)] = 1;  // another held set
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.relinearizations, 4);
  rig.st.held[size_t(node)] = 0;
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.relinearizations, 5);
  const int64_t resets = stats.node_resets;
  rig.st.position(node, 1) = std::numeric_limits<double>::quiet_NaN();  // non-finite: relinearises, the guard resets it
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.relinearizations, 6);
  EXPECT_GT(stats.node_resets, resets);
  EXPECT_TRUE(rig.st.position.allFinite());
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);  // after a guard reset: relinearises
  EXPECT_EQ(stats.relinearizations, 7);
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.lagged_steps, 3);
  reset_mass_spring_state(sys, rig.st);
  rig.load(3.0);
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);  // after a reset: relinearises
  EXPECT_EQ(stats.relinearizations, 8);
  rig.s.coarse_refresh_iterations = 0;  // the coarse factor is due for a refresh: relinearises
  ASSERT_GT(stats.last_cg_iterations, 0);
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.relinearizations, 9);
  rig.s.coarse_refresh_iterations = 100000;
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.lagged_steps, 4);
  // A spring pulled into tension (its transverse stiffness 5 % of k, the kept one about 0): the
  // distance test alone would keep the linearisation at this fraction; the spring test does not.
  rig.s.relinearize_fraction = 1.0;
  advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  const int64_t before_pull = stats.relinearizations;
  int32_t spring = -1;
  for (int32_t s = 0; s < sys.nspring && spring < 0; ++s) {
    const int32_t i = sys.spring_node(s, 0), j = sys.spring_node(s, 1);
    const double l = (rig.st.lag_position.row(i) - rig.st.lag_position.row(j)).norm();
    if (!rig.st.held[size_t(i)] && sys.inv_mass[i] > 0 && l < sys.spring_rest_length[s]) spring = s;  // compressed
  }
  ASSERT_GE(spring, 0);
  {
    const int32_t i = sys.spring_node(spring, 0), j = sys.spring_node(spring, 1);
    const Eigen::RowVector3d xj = rig.st.lag_position.row(j);
    const Eigen::RowVector3d dir = (rig.st.lag_position.row(i) - xj).normalized();
    rig.st.position = rig.st.lag_position;
    rig.st.velocity.setZero();
    rig.st.position.row(i) = xj + 1.05 * sys.spring_rest_length[spring] * dir;
    ASSERT_LT((rig.st.position.row(i) - rig.st.lag_position.row(i)).norm(), sys.mean_spring_length);
    advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
    EXPECT_EQ(stats.relinearizations, before_pull + 1);
  }
  // Off: never lagged, every step relinearises.
  const int64_t relinearized = stats.relinearizations, kept = stats.lagged_steps;
  rig.s.relinearize_fraction = 0.0;
  for (int k = 0; k < 3; ++k) advance_mass_spring(sys, rig.st, rig.s, 0.5e-3, stats);
  EXPECT_EQ(stats.relinearizations, relinearized + 3);
  EXPECT_EQ(stats.lagged_steps, kept);
}

TEST(Integrator, LaggedStepsRelinearizeWhenASpringTurnsOrCgRunsLong) {
  // The distance out of the way (fraction 1e3): a rigid turn of the whole tube keeps every length,
  // so only the turn test can see it. 0.01 rad keeps the linearisation, 0.03 rad (beyond 0.02)
  // does not.
  LagRig rig(1e3);
  const MassSpringSystem& sys = *rig.sys;
  StepStats stats;
  rig.load(3.0);
  advance_mass_spring(sys, rig.st, rig.s, 1e-3, stats);
  ASSERT_EQ(stats.relinearizations, 1);
  const Eigen::RowVector3d centre = rig.st.lag_position.colwise().mean();
  auto step_after_turning = [&](double angle) {
    const Eigen::Matrix3d r = Eigen::AngleAxisd(angle, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()).toRotationMatrix();
    for (int32_t i = 0; i < sys.nnode; ++i)
      rig.st.position.row(i) = centre + (rig.st.lag_position.row(i) - centre) * r.transpose();
    rig.st.velocity.setZero();
    advance_mass_spring(sys, rig.st, rig.s, 1e-3, stats);
  };
  step_after_turning(0.01);
  EXPECT_EQ(stats.relinearizations, 1);
  EXPECT_EQ(stats.lagged_steps, 1);
  step_after_turning(0.03);
  EXPECT_EQ(stats.relinearizations, 2);
  step_after_turning(0.01);
  EXPECT_EQ(stats.lagged_steps, 2);
  // Without the coarse correction no factor refresh stands in for a long solve: a step after one
  // with more than coarse_refresh_iterations CG iterations relinearises by itself.
  rig.s.coarse_correction = false;
  rig.st.position = rig.st.lag_position, rig.st.velocity.setZero();
  advance_mass_spring(sys, rig.st, rig.s, 1e-3, stats);
  ASSERT_EQ(stats.relinearizations, 2);
  ASSERT_GT(stats.last_cg_iterations, 0);
  rig.s.coarse_refresh_iterations = stats.last_cg_iterations - 1;
  advance_mass_spring(sys, rig.st, rig.s, 1e-3, stats);
  EXPECT_EQ(stats.relinearizations, 3);
}

TEST(Integrator, LaggedLinearizationReachesTheSameEquilibrium) {
  // Forces are exact every step, so a held load's equilibrium does not depend on the kept
  // matrix: with CG converged tightly, runs that relinearise every step, at the default distance
  // and never for distance (fraction 1e3: only the first step and the spring tests
  // relinearise) settle to the same positions. Surface and volume (tet terms).
  for (bool volume : {false, true}) {
    MatrixX3d settled[3];
    int64_t lagged[3] = {0, 0, 0};
    const double fractions[3] = {0.0, ModelOptions{}.relinearize_fraction > 0 ? ModelOptions{}.relinearize_fraction : 0.02, 1e3};
    for (int r = 0; r < 3; ++r) {
      LagRig rig(fractions[r], volume);
      rig.s.cg_tolerance = 1e-12, rig.s.cg_force_tolerance_mN = 0.0, rig.s.cg_max_iterations = 400;
      rig.load(20.0);
      StepStats stats;
      for (int k = 0; k < 600; ++k) advance_mass_spring(*rig.sys, rig.st, rig.s, 1e-3, stats);
      settled[r] = rig.st.position;
      lagged[r] = stats.lagged_steps;
      EXPECT_EQ(stats.cg_unconverged, 0);
    }
    EXPECT_EQ(lagged[0], 0);
    EXPECT_GT(lagged[1], 300) << "volume " << volume;
    EXPECT_GT(lagged[2], 500) << "volume " << volume;
    const Model& m = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
    const MatrixX3d& rest = volume ? m.volume_ms->system.rest_position : m.surface_ms->system.rest_position;
    const double largest = (settled[0] - rest).rowwise().norm().maxCoeff();
    ASSERT_GT(largest, 0.05);
    EXPECT_LT((settled[1] - settled[0]).rowwise().norm().maxCoeff(), 1e-6 * largest) << "volume " << volume;
    EXPECT_LT((settled[2] - settled[0]).rowwise().norm().maxCoeff(), 1e-6 * largest) << "volume " << volume;
  }
}

TEST(Integrator, SystemWithoutNodeIncidenceIsNotStepped) {
  MassSpringSystem sys = chain(3, 10.0, 1e-6);
  sys.node_spring_offsets.resize(0);  // as a hand-made system without build_node_incidence()
  EXPECT_FALSE(has_node_incidence(sys));
  MassSpringState st;
  make_mass_spring_state(sys, st);
  st.external(2, 0) = 1.0;
  StepStats stats;
  advance_mass_spring(sys, st, settings(Integrator::implicit_euler), 1e-3, stats);
  EXPECT_EQ(stats.rejected_steps, 1);
  EXPECT_EQ(st.position, sys.rest_position);
  build_node_incidence(sys);
  EXPECT_TRUE(has_node_incidence(sys));
}

}  // namespace
}  // namespace vessel::runtime
