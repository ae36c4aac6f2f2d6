// The material constants prep writes into every package, and that the registered scenes use:
// calibrated on the paper's artificial vessel held at both ends (runtime/README.md, "Material"),
// so that LF(10) dents the wall by about a tenth of the radius (0.34 mm of 4 mm) and GF(400)
// bends the vessel by about one diameter (7.5 mm surface / 7.2 mm volume / ~8 mm MM-Model).
// The MM-Model's centerline (200 mN/mm) and angular (2000 mN·mm/rad) springs and the switch
// force (50 mN) are MaterialSection's defaults. Units: mm, s, kg; stiffness mN/mm.
#pragma once

#include "common/package.h"

namespace vessel {

inline MaterialSection calibrated_vessel_material() {
  MaterialSection m;
  m.density_kg_per_mm3 = 1.06e-6;         // vessel wall, 1060 kg/m³
  m.wall_thickness_mm = 1.0;
  m.surface_stiffness_mN_per_mm = 80.0;   // edge springs
  m.bending_stiffness_mN_per_mm = 40.0;   // hinges: E = ½ k ℓ² (θ − θ0)²
  m.volume_stiffness_mN_per_mm = 24.0;    // tet edge springs
  m.return_stiffness_mN_per_mm = 4.5;     // MM-Model: each medial atom to its rest position
  m.damping_per_s = 5.0;
  return m;
}

}  // namespace vessel
