// Place the medial atoms along the centerline graph (issue 3, stage 4; paper section 2.1:
// "media atoms are selected evenly and automatically" along the extracted centerline).
// Units: millimetres.
#pragma once

#include <string>

#include "common/package.h"
#include "common/types.h"

namespace vessel::prep {

struct PlaceMedialAtomsOptions {
  // Target arc length between consecutive atoms of a branch, mm. 0 = automatic:
  // auto_spacing_factor x the length-weighted mean centerline radius (see default_atom_spacing).
  // Each branch (or each stretch between two junctions on it) is cut into
  // max(1, round(length / spacing)) equal pieces, so the spacing actually used on a stretch is
  // within a factor 2/3..2 of the target, and exactly even along it.
  double atom_spacing_mm = 0.0;
  double auto_spacing_factor = 0.5;
};

// The atoms and, for every branch, the atoms along it in order: what assign_spokes needs to
// find a spoke's neighbours A and D, and what a caller needs to walk the atom graph per branch.
struct PlacedMedialAtoms {
  MedialAtomsSection atoms;
  VectorXi branch_offsets;  // branch b's atoms are branch_atoms[offsets[b] .. offsets[b+1]) (nbranch + 1)
  VectorXi branch_atoms;    // atom indices in order along each branch; a junction or shared end atom
                            // appears in every branch that meets there (sum of per-branch counts)
  double spacing_mm = 0.0;  // the target spacing used (after resolving 0 = automatic), mm
};

// Length-weighted mean radius of the centerline times `factor`, mm: the automatic atom spacing.
// On the VMTK aorta (length-weighted mean radius 5.1 mm with prep's centerline) factor 0.5 gives
// 2.6 mm and 59 atoms on 3 branches: a spacing comparable to the default tet size, so each atom
// carries one or two rings of surface nodes, and theta stays within ~15 degrees of 90.
double default_atom_spacing(const CenterlineSection& centerline, double factor = 0.5);

// Places atoms evenly (by arc length) along each branch of `centerline`, always including the
// branch's first and last points and any junction point on it. A centerline point shared by
// several branches (a junction, or an end shared by two branches) becomes ONE atom, shared by
// those branches, so the atom graph is connected wherever the centerline graph is.
//
// Each atom gets
//   position  : on the centerline polyline, mm;
//   radius    : the centerline radius interpolated linearly in arc length, mm;
//   frame     : (tangent, normal, binormal), orthonormal and right-handed (b = t x n). The
//               tangent is the central difference of the neighbouring atoms (one-sided at a
//               branch end); the normal is carried from atom to atom by parallel transport, the
//               smallest rotation taking one tangent to the next (spoke::transport), so the frame
//               does not twist about the centerline (rotation-minimizing, discrete: the twist
//               error against the exact rotation-minimizing frame of a helix is O(spacing^2),
//               4e-3 rad over 1.5 turns at 1 mm). Branches are framed in index order, and the
//               first branch that reaches an atom sets its frame. A branch with an end atom that
//               already has a frame (a junction) is walked from that end, starting from that
//               frame transported onto its own tangent, so frames continue through junctions;
//               any other branch starts at its first atom from the world axis least aligned with
//               its tangent, projected (deterministic).
//   branch    : the first branch (lowest index) the atom lies on;
//   junction  : 1 if the atom is a centerline junction point;
//   springs   : one per pair of consecutive atoms of a branch (no duplicates).
// Throws InputError (naming `source_name`) on an empty or malformed graph (offsets or point
// indices out of range, a branch of fewer than 2 points or of zero length, non-finite values,
// non-positive radius) or a non-positive / non-finite spacing.
PlacedMedialAtoms place_medial_atoms(const CenterlineSection& centerline,
                                     const PlaceMedialAtomsOptions& options = {},
                                     const std::string& source_name = "");

}  // namespace vessel::prep
