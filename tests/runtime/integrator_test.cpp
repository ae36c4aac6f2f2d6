// Tests of runtime/integrator.h on small systems with analytic answers, and of the whole-system
// forces against the whole-system energy.
#include "runtime/integrator.h"

#include <gtest/gtest.h>

#include <cmath>

#include "runtime/kernels/implicit_passes.h"
#include "runtime/kernels/system_matrix.h"
#include "runtime/scenes.h"

namespace vessel::runtime {
namespace {

constexpr double kPi = 3.14159265358979323846;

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
    for (int32_t i = 0; i < sys->nnode; ++i)
      st.position.row(i) += 0.3 * Eigen::RowVector3d(std::sin(0.9 * i), std::cos(1.7 * i), std::sin(0.4 * i + 2));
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
    for (int32_t i = 0; i < sys->nnode; ++i) {
      gathered.position.row(i) += 0.3 * Eigen::RowVector3d(std::sin(0.9 * i), std::cos(1.7 * i), std::sin(0.4 * i + 2));
      gathered.velocity.row(i) = 20.0 * Eigen::RowVector3d(std::cos(1.3 * i), std::sin(0.7 * i), std::cos(0.2 * i));
      gathered.external.row(i) = Eigen::RowVector3d(0.01 * i, -0.02, 0.005 * (i % 7));
    }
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
    for (int32_t i = 0; i < sys->nnode; ++i) {
      st.position.row(i) += 0.3 * Eigen::RowVector3d(std::sin(0.9 * i), std::cos(1.7 * i), std::sin(0.4 * i + 2));
      st.velocity.row(i) = 20.0 * Eigen::RowVector3d(std::cos(1.3 * i), std::sin(0.7 * i), std::cos(0.2 * i));
    }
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
  // The same steps with either CG product, and with the fill deferred to a later iteration: the
  // same motion up to the solver's round-off.
  const Model model = build_model(scenes::small_tube_package(8, 8), scenes::scene_model_options());
  const MassSpringSystem& sys = model.surface_ms->system;
  MassSpringState reference;
  make_mass_spring_state(sys, reference, CgProduct::matrix_free);
  EXPECT_EQ(reference.matrix_block.rows(), 0);
  MassSpringState assembled = reference, deferred = reference;
  make_mass_spring_state(sys, assembled, CgProduct::assembled);
  make_mass_spring_state(sys, deferred, CgProduct::assembled);
  IntegratorSettings s = settings(Integrator::implicit_euler);
  StepStats stats;
  double largest = 0.0, difference = 0.0, deferred_difference = 0.0;
  for (int k = 0; k < 40; ++k) {
    for (MassSpringState* st : {&reference, &assembled, &deferred}) st->external.setZero(), st->external(sys.nnode / 2, 1) = 2.0;
    s.product = CgProduct::matrix_free;
    advance_mass_spring(sys, reference, s, 1e-3, stats);
    s.product = CgProduct::assembled;
    s.assemble_from_iteration = 0;
    advance_mass_spring(sys, assembled, s, 1e-3, stats);
    s.assemble_from_iteration = 3;
    advance_mass_spring(sys, deferred, s, 1e-3, stats);
    largest = std::max(largest, (reference.position - sys.rest_position).cwiseAbs().maxCoeff());
    difference = std::max(difference, (reference.position - assembled.position).cwiseAbs().maxCoeff());
    deferred_difference = std::max(deferred_difference, (reference.position - deferred.position).cwiseAbs().maxCoeff());
  }
  ASSERT_GT(largest, 1e-3);
  EXPECT_LT(difference, 1e-8 * largest);
  EXPECT_LT(deferred_difference, 1e-8 * largest);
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
