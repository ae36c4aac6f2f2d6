// Checks every spoke section must pass, shared by the spoke tests. Units: mm.
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <set>
#include <string>
#include <vector>

#include "common/spoke_geometry.h"
#include "prep/place_medial_atoms.h"
#include "tests/prep/atoms_test_shapes.h"

namespace vessel::test {

using prep::PlacedMedialAtoms;

// Selectors for check_spokes: every spoke, every n-th one, none.
inline std::function<bool(Eigen::Index)> every(int n) {
  return [n](Eigen::Index s) { return s % n == 0; };
}
inline std::function<bool(Eigen::Index)> no_inside_check() { return {}; }

inline Vec3 atom_position(const MedialAtomsSection& a, int32_t i) { return a.position.row(i).transpose(); }

// Rebuilds node C of spoke s from the atoms as the runtime does: the missing neighbour mirrored
// through B, the reference normal from B's frame, then paper eq. (2) with theta, or with
// lambda x the included angle ABD (the advanced mechanism's rule, which at rest is the same).
struct Rebuilt {
  Vec3 basic, advanced;
};
inline Rebuilt rebuild_node(const MedialAtomsSection& atoms, const SpokesSection& spokes, Eigen::Index s) {
  const Vec3 b = atom_position(atoms, spokes.atom[s]);
  const Vec3 a = spokes.atom_prev[s] >= 0 ? atom_position(atoms, spokes.atom_prev[s])
                                          : spoke::mirrored_neighbour(b, atom_position(atoms, spokes.atom_next[s]));
  const Vec3 d = spokes.atom_next[s] >= 0 ? atom_position(atoms, spokes.atom_next[s])
                                          : spoke::mirrored_neighbour(b, atom_position(atoms, spokes.atom_prev[s]));
  const Vec3 u = (a - b).normalized();
  const Vec3 n = spoke::reference_normal(u, atoms.frame.block<1, 3>(spokes.atom[s], 3).transpose(),
                                         atoms.frame.block<1, 3>(spokes.atom[s], 6).transpose());
  const double theta_i = spoke::angle_between(a - b, d - b);
  return {spoke::decode(a, b, n, spokes.rest_length[s], spokes.theta[s], spokes.azimuth[s]),
          spoke::decode(a, b, n, spokes.rest_length[s], spokes.lambda[s] * theta_i, spokes.azimuth[s])};
}

struct Checked {
  double max_rest_error_mm = 0;
  int64_t outside_samples = 0;  // sampled points of spokes outside the vessel
  std::vector<int32_t> outside_spokes;
};

// Everything a spoke section must satisfy. The spokes for which `check_inside(spoke index)` is
// true are also sampled at `samples` points strictly between B and C, each of which must be inside
// by the winding number (cost: checked spokes x samples x ntri).
inline Checked check_spokes(const SurfaceMesh& surface, const PlacedMedialAtoms& placed, const SpokesSection& spokes,
                            const std::function<bool(Eigen::Index)>& check_inside, int samples = 8) {
  const MedialAtomsSection& atoms = placed.atoms;
  const Eigen::Index nvert = surface.vertices.rows();
  Checked out;
  EXPECT_EQ(spokes.vertex.size(), nvert);
  EXPECT_EQ(spokes.atom.size(), nvert);
  const WindingNumber winding_number(surface);
  std::set<int32_t> vertices(spokes.vertex.data(), spokes.vertex.data() + spokes.vertex.size());
  EXPECT_EQ(Eigen::Index(vertices.size()), nvert) << "a node has no spoke or two";
  EXPECT_EQ(*vertices.begin(), 0);
  EXPECT_EQ(*vertices.rbegin(), nvert - 1);
  for (Eigen::Index s = 0; s < spokes.vertex.size(); ++s) {
    SCOPED_TRACE("spoke " + std::to_string(s));
    const int32_t hub = spokes.atom[s], prev = spokes.atom_prev[s], next = spokes.atom_next[s];
    const bool valid = hub >= 0 && hub < atoms.position.rows() && !(prev < 0 && next < 0) &&
                       prev < atoms.position.rows() && next < atoms.position.rows();
    EXPECT_TRUE(valid) << "atom indices out of range";
    if (!valid) continue;
    // A, B, D are consecutive atoms of one branch, -1 exactly where B ends it.
    bool on_a_branch = false;
    for (Eigen::Index b = 0; b + 1 < placed.branch_offsets.size() && !on_a_branch; ++b) {
      const int32_t first = placed.branch_offsets[b], last = placed.branch_offsets[b + 1] - 1;
      for (int32_t i = first; i <= last; ++i)
        if (placed.branch_atoms[i] == hub && (i == first ? prev == -1 : prev == placed.branch_atoms[i - 1]) &&
            (i == last ? next == -1 : next == placed.branch_atoms[i + 1]))
          on_a_branch = true;
    }
    EXPECT_TRUE(on_a_branch) << "atom_prev/atom_next are not hub's neighbours on one branch";

    const Vec3 b = atom_position(atoms, hub), c = surface.vertices.row(spokes.vertex[s]).transpose();
    const Rebuilt rebuilt = rebuild_node(atoms, spokes, s);
    const double err = std::max((rebuilt.basic - c).norm(), (rebuilt.advanced - c).norm());
    out.max_rest_error_mm = std::max(out.max_rest_error_mm, err);
    EXPECT_LE(err, 1e-6) << "rest node not rebuilt";
    EXPECT_NEAR(spokes.rest_length[s], (c - b).norm(), 1e-12);

    const Vec3 a = prev >= 0 ? atom_position(atoms, prev) : spoke::mirrored_neighbour(b, atom_position(atoms, next));
    const Vec3 d = next >= 0 ? atom_position(atoms, next) : spoke::mirrored_neighbour(b, atom_position(atoms, prev));
    const double theta_i = spoke::angle_between(a - b, d - b);
    EXPECT_NEAR(spokes.lambda[s] * theta_i, spokes.theta[s], 1e-12);
    const Vec3 pn = spokes.plane_normal.row(s).transpose();
    EXPECT_NEAR(pn.norm(), 1.0, 1e-12);
    EXPECT_NEAR(pn.dot((a - b).normalized()), 0.0, 1e-12);
    if (spokes.rest_length[s] > 1e-9) {
      EXPECT_NEAR(pn.dot((c - b).normalized()), 0.0, 1e-9);
      EXPECT_GE(pn.dot((a - b).cross(c - b)), -1e-12);
      EXPECT_NEAR(spokes.theta[s], spoke::angle_between(a - b, c - b), 1e-9);
    }
    if (check_inside && check_inside(s) && spokes.rest_length[s] > 1e-9) {
      bool outside = false;
      for (int k = 0; k < samples; ++k) {
        const double t = (k + 0.5) / double(samples);
        if (winding_number(b + t * (c - b)) < 0.5) {
          ++out.outside_samples;
          outside = true;
        }
      }
      if (outside) out.outside_spokes.push_back(int32_t(s));
    }
  }
  return out;
}

}  // namespace vessel::test
