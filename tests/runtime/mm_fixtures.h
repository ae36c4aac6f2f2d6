// Small in-code packages for the MM-Model tests: medial atoms on a given centerline, rings of
// surface nodes around them, and spokes encoded with common/spoke_geometry.h exactly as prep does
// (A = previous atom of the branch, D = next, missing ones mirrored; reference normal from the
// atom frame). Units: mm.
#pragma once

#include <cmath>
#include <vector>

#include <Eigen/Geometry>

#include "common/package.h"
#include "common/spoke_geometry.h"

namespace vessel::mm_test {

using Vec3 = Eigen::Vector3d;
constexpr double kPi = 3.14159265358979323846;

struct CenterlineFixture {
  std::vector<Vec3> atoms;                 // atom positions, mm
  std::vector<double> radius;              // per atom, mm
  std::vector<std::vector<int>> branches;  // atom indices in order; a junction atom appears in each of its branches
};

struct RingOptions {
  int ring_points = 12;
  int rings_per_segment = 1;  // rings between atom k and k+1 (the first sits at atom k)
  bool caps = true;           // a node on the axis beyond each free end, as the cap centres
  double cap_offset = 0.5;    // cap node distance beyond the end atom, x radius
};

// Frames by parallel transport along the branches (first branch that contains an atom wins).
inline void fixture_frames(const CenterlineFixture& fx, std::vector<Vec3>& t, std::vector<Vec3>& n) {
  const int na = int(fx.atoms.size());
  t.assign(na, Vec3::Zero());
  n.assign(na, Vec3::Zero());
  std::vector<char> done(na, 0);
  for (const auto& br : fx.branches) {
    Vec3 prev_t = Vec3::Zero(), prev_n = Vec3::Zero();
    for (size_t k = 0; k < br.size(); ++k) {
      const int a = br[k];
      const Vec3 p = fx.atoms[br[k > 0 ? k - 1 : k]], q = fx.atoms[br[k + 1 < br.size() ? k + 1 : k]];
      const Vec3 tk = (q - p).normalized();
      if (done[a]) {
        prev_t = t[a];
        prev_n = n[a];
        continue;
      }
      Vec3 nk;
      if (prev_t.squaredNorm() == 0) {
        nk = tk.unitOrthogonal();
      } else {
        nk = spoke::transport(prev_t, tk, prev_n);
        nk = (nk - nk.dot(tk) * tk).normalized();
      }
      t[a] = tk;
      n[a] = nk;
      done[a] = 1;
      prev_t = tk;
      prev_n = nk;
    }
  }
}

// Builds surface, centerline-free medial atoms and spokes sections (plus default material).
inline Package make_fixture_package(const CenterlineFixture& fx, const RingOptions& ro = {}) {
  const int na = int(fx.atoms.size());
  std::vector<Vec3> t, n;
  fixture_frames(fx, t, n);
  Package pkg;
  MedialAtomsSection atoms;
  atoms.position.resize(na, 3);
  atoms.radius.resize(na);
  atoms.frame.resize(na, 9);
  atoms.branch.setConstant(na, -1);
  atoms.junction.setZero(na);
  std::vector<int> branch_count(na, 0);
  for (size_t b = 0; b < fx.branches.size(); ++b)
    for (int a : fx.branches[b]) {
      if (atoms.branch[a] < 0) atoms.branch[a] = int(b);
      ++branch_count[a];
    }
  std::vector<std::array<int, 2>> springs;
  for (const auto& br : fx.branches)
    for (size_t k = 0; k + 1 < br.size(); ++k) springs.push_back({br[k], br[k + 1]});
  for (int a = 0; a < na; ++a) {
    atoms.position.row(a) = fx.atoms[a].transpose();
    atoms.radius[a] = fx.radius[a];
    const Vec3 b = t[a].cross(n[a]);
    for (int c = 0; c < 3; ++c) {
      atoms.frame(a, c) = t[a][c];
      atoms.frame(a, 3 + c) = n[a][c];
      atoms.frame(a, 6 + c) = b[c];
    }
    atoms.junction[a] = branch_count[a] >= 3 ? 1 : 0;
  }
  atoms.springs.resize(int(springs.size()), 2);
  for (size_t s = 0; s < springs.size(); ++s) {
    atoms.springs(s, 0) = springs[s][0];
    atoms.springs(s, 1) = springs[s][1];
  }

  std::vector<Vec3> verts;
  std::vector<std::array<int, 3>> tris;
  struct SpokeRec { int b, a, d, v; };
  std::vector<SpokeRec> recs;
  std::vector<char> ringed(na, 0);
  const int rp = ro.ring_points;
  for (const auto& br : fx.branches) {
    int prev_ring = -1;  // first vertex of the previous ring of this branch
    for (size_t k = 0; k < br.size(); ++k) {
      const int a = br[k];
      const int pa = k > 0 ? br[k - 1] : -1, da = k + 1 < br.size() ? br[k + 1] : -1;
      if (ringed[a]) { prev_ring = -1; continue; }  // a junction already ringed by another branch
      ringed[a] = 1;
      const int nring = da >= 0 ? ro.rings_per_segment : 1;
      for (int r = 0; r < nring; ++r) {
        const double f = double(r) / ro.rings_per_segment;
        Vec3 centre = fx.atoms[a], tt = t[a], nn = n[a];
        double rad = fx.radius[a];
        if (f > 0) {
          centre = (1 - f) * fx.atoms[a] + f * fx.atoms[da];
          tt = ((1 - f) * t[a] + f * t[da]).normalized();
          nn = spoke::transport(t[a], tt, n[a]);
          rad = (1 - f) * fx.radius[a] + f * fx.radius[da];
        }
        const Vec3 bb = tt.cross(nn);
        const int first = int(verts.size());
        for (int i = 0; i < rp; ++i) {
          const double psi = 2 * kPi * i / rp;
          verts.push_back(centre + rad * (std::cos(psi) * nn + std::sin(psi) * bb));
          recs.push_back({a, pa, da, first + i});
        }
        if (prev_ring >= 0)
          for (int i = 0; i < rp; ++i) {
            const int j = (i + 1) % rp;
            tris.push_back({prev_ring + i, prev_ring + j, first + j});
            tris.push_back({prev_ring + i, first + j, first + i});
          }
        prev_ring = first;
      }
    }
  }
  if (ro.caps) {
    // Cap nodes beyond free ends (atoms in one branch only, at a branch end).
    for (const auto& br : fx.branches) {
      for (int end = 0; end < 2; ++end) {
        const int a = end == 0 ? br.front() : br.back();
        if (branch_count[a] != 1) continue;
        const int other = end == 0 ? br[1] : br[br.size() - 2];
        const Vec3 out = (fx.atoms[a] - fx.atoms[other]).normalized();
        const int v = int(verts.size());
        verts.push_back(fx.atoms[a] + ro.cap_offset * fx.radius[a] * out);
        recs.push_back({a, end == 0 ? -1 : other, end == 0 ? other : -1, v});
      }
    }
  }
  SurfaceSection surf;
  surf.vertices.resize(int(verts.size()), 3);
  for (size_t i = 0; i < verts.size(); ++i) surf.vertices.row(i) = verts[i].transpose();
  surf.triangles.resize(int(tris.size()), 3);
  for (size_t i = 0; i < tris.size(); ++i)
    for (int c = 0; c < 3; ++c) surf.triangles(i, c) = tris[i][c];

  SpokesSection sp;
  const int ns = int(recs.size());
  sp.atom.resize(ns); sp.atom_prev.resize(ns); sp.atom_next.resize(ns); sp.vertex.resize(ns);
  sp.rest_length.resize(ns); sp.theta.resize(ns); sp.azimuth.resize(ns); sp.lambda.resize(ns);
  sp.plane_normal.resize(ns, 3);
  for (int s = 0; s < ns; ++s) {
    const SpokeRec& r = recs[s];
    const Vec3 bpos = fx.atoms[r.b];
    const Vec3 apos = r.a >= 0 ? fx.atoms[r.a] : spoke::mirrored_neighbour(bpos, fx.atoms[r.d]);
    const Vec3 dpos = r.d >= 0 ? fx.atoms[r.d] : spoke::mirrored_neighbour(bpos, apos);
    const Vec3 u = (apos - bpos).normalized();
    const Vec3 fb = t[r.b].cross(n[r.b]);
    const Vec3 refn = spoke::reference_normal(u, n[r.b], fb);
    const spoke::Coords c = spoke::encode(apos, bpos, refn, verts[r.v]);
    sp.atom[s] = r.b; sp.atom_prev[s] = r.a; sp.atom_next[s] = r.d; sp.vertex[s] = r.v;
    sp.rest_length[s] = c.r; sp.theta[s] = c.theta; sp.azimuth[s] = c.azimuth;
    sp.lambda[s] = c.theta / spoke::angle_between(apos - bpos, dpos - bpos);
    Vec3 pn = u.cross(verts[r.v] - bpos);
    if (pn.norm() < 1e-12) pn = refn.cross(u);
    sp.plane_normal.row(s) = pn.normalized().transpose();
  }
  pkg.surface = surf;
  pkg.medial_atoms = atoms;
  pkg.spokes = sp;
  pkg.material = MaterialSection{};
  return pkg;
}

// A straight centerline along x: natom atoms at `spacing`, constant radius.
inline CenterlineFixture straight_centerline(int natom = 21, double spacing = 2.5, double radius = 4.0) {
  CenterlineFixture fx;
  std::vector<int> br;
  for (int i = 0; i < natom; ++i) {
    fx.atoms.push_back(Vec3(i * spacing, 0, 0));
    fx.radius.push_back(radius);
    br.push_back(i);
  }
  fx.branches.push_back(br);
  return fx;
}

// A circular arc of `angle` rad and bend radius R in the xy plane.
inline CenterlineFixture curved_centerline(int natom = 21, double bend_radius = 40.0, double angle = 1.2,
                                           double radius = 4.0) {
  CenterlineFixture fx;
  std::vector<int> br;
  for (int i = 0; i < natom; ++i) {
    const double a = angle * i / (natom - 1);
    fx.atoms.push_back(Vec3(bend_radius * std::sin(a), bend_radius * (1 - std::cos(a)), 0));
    fx.radius.push_back(radius);
    br.push_back(i);
  }
  fx.branches.push_back(br);
  return fx;
}

// A Y: a trunk along +x ending at the junction, two daughters at ±angle from +x in the xy plane.
inline CenterlineFixture y_centerline(int per_branch = 8, double spacing = 2.5, double radius = 3.0,
                                      double angle = 0.6) {
  CenterlineFixture fx;
  std::vector<int> trunk;
  for (int i = 0; i < per_branch; ++i) {
    fx.atoms.push_back(Vec3((i - (per_branch - 1)) * spacing, 0, 0));
    fx.radius.push_back(radius);
    trunk.push_back(i);
  }
  const int junction = per_branch - 1;
  fx.branches.push_back(trunk);
  for (int side = -1; side <= 1; side += 2) {
    std::vector<int> br{junction};
    const Vec3 dir(std::cos(angle), side * std::sin(angle), 0);
    for (int i = 1; i < per_branch; ++i) {
      br.push_back(int(fx.atoms.size()));
      fx.atoms.push_back(fx.atoms[junction] + i * spacing * dir);
      fx.radius.push_back(radius * 0.8);
    }
    fx.branches.push_back(br);
  }
  return fx;
}

}  // namespace vessel::mm_test
