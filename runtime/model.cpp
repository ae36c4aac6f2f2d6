#include "runtime/model.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "common/error.h"
#include "runtime/surface_mass_spring.h"
#include "runtime/volume_mass_spring.h"

namespace vessel::runtime {

const char* model_kind_name(ModelKind kind) {
  switch (kind) {
    case ModelKind::surface_ms: return "surface-ms";
    case ModelKind::volume_ms: return "volume-ms";
    case ModelKind::mm: return "mm";
  }
  return "unknown";
}

const char* integrator_name(Integrator integrator) {
  switch (integrator) {
    case Integrator::implicit_euler: return "implicit-euler";
    case Integrator::semi_implicit_euler: return "semi-implicit-euler";
  }
  return "unknown";
}

bool Model::has(ModelKind kind) const {
  switch (kind) {
    case ModelKind::surface_ms: return surface_ms.has_value();
    case ModelKind::volume_ms: return volume_ms.has_value();
    case ModelKind::mm: return mm.has_value() && surface_ms.has_value();
  }
  return false;
}

namespace {

// Marks the points of each capped end's cap: on its plane (through the capped end point, normal
// = the end's cap normal, within a tolerance) or beyond it, and within twice the end radius of
// that point. A flat cap is its plane; a rounded cap (prep/find_rounded_caps.h: the VMTK aorta's
// smoothed ends) bulges up to a radius beyond the plane of its rim, and is held whole.
// Returns a 0/1 flag per point.
VectorXi points_on_caps(const MatrixX3d& points, const CenterlineSection& centerline) {
  VectorXi on_cap = VectorXi::Zero(points.rows());
  const Eigen::Index nend = centerline.end_points.size();
  for (Eigen::Index e = 0; e < nend; ++e) {
    if (e >= centerline.end_kind.size() || centerline.end_kind[e] == 2) continue;  // free end
    if (e >= centerline.end_normals.rows()) continue;
    const int32_t p = centerline.end_points[e];
    if (p < 0 || p >= centerline.points.rows()) continue;
    const Eigen::Vector3d centre = centerline.points.row(p);
    Eigen::Vector3d normal = centerline.end_normals.row(e);
    if (!(normal.norm() > 0.0)) continue;
    normal.normalize();
    const double radius = p < centerline.radius.size() ? centerline.radius[p] : 0.0;
    if (!(radius > 0.0)) continue;
    const double plane_tolerance = 0.02 * radius;
    for (Eigen::Index i = 0; i < points.rows(); ++i) {
      const Eigen::Vector3d d = points.row(i).transpose() - centre;
      if (d.dot(normal) >= -plane_tolerance && d.norm() <= 2.0 * radius) on_cap[i] = 1;
    }
  }
  return on_cap;
}

// The medial atom nearest to each capped (held) end point of the centerline: hold_ends holds
// the vessel's cap rings in the mass-spring models, and the MM-Model's centerline is held at the
// same places (its end atoms carry the cap rings' spokes), so that a global force bends all
// three models between the same supports. Free ends (end_kind 2) are not held.
std::vector<int32_t> atoms_at_held_ends(const CenterlineSection& centerline, const MedialAtomsSection& atoms) {
  std::vector<int32_t> held;
  const Eigen::Index natom = atoms.position.rows();
  if (natom == 0) return held;
  for (Eigen::Index e = 0; e < centerline.end_points.size(); ++e) {
    if (e >= centerline.end_kind.size() || centerline.end_kind[e] == 2) continue;
    const int32_t p = centerline.end_points[e];
    if (p < 0 || p >= centerline.points.rows()) continue;
    Eigen::Index nearest = 0;
    (atoms.position.rowwise() - centerline.points.row(p)).rowwise().squaredNorm().minCoeff(&nearest);
    if (std::find(held.begin(), held.end(), int32_t(nearest)) == held.end()) held.push_back(int32_t(nearest));
  }
  return held;
}

}  // namespace

SectionMask sections_needed(const ModelOptions& options) {
  SectionMask mask = section_bit(SectionKind::surface) | section_bit(SectionKind::material);
  if (options.hold_ends) mask |= section_bit(SectionKind::centerline);
  if (options.build_volume_ms) mask |= section_bit(SectionKind::tet_mesh);
  if (options.build_mm) mask |= section_bit(SectionKind::medial_atoms) | section_bit(SectionKind::spokes);
  return mask;
}

Model build_model(const Package& package, const ModelOptions& options, const std::string& package_name) {
  if (!package.surface)
    throw InputError(package_name, "section 'surface'", "missing: every model needs the simulation surface");
  Model model;
  model.options = options;
  model.source = package_name;
  if (options.material) {
    // A caller's material gets the checks the package reader gives a package's: finite, and
    // positive (or non-negative where zero makes sense).
    Package material_only;
    material_only.material = *options.material;
    validate_package(material_only, package_name + " (ModelOptions::material)");
  }
  model.material = options.material ? *options.material : (package.material ? *package.material : MaterialSection{});
  const SurfaceSection& surface = *package.surface;
  model.nvert = int32_t(surface.vertices.rows());
  model.ntri = int32_t(surface.triangles.rows());
  model.surface_rest = surface.vertices;
  model.triangles = surface.triangles;

  model.vertex_pinned = VectorXi::Zero(model.nvert);
  if (options.hold_ends && package.centerline) model.vertex_pinned = points_on_caps(surface.vertices, *package.centerline);
  for (const int32_t v : options.pinned_vertices) {
    if (v < 0 || v >= model.nvert)
      throw InputError(package_name, "options 'pinned_vertices'",
                       "vertex " + std::to_string(v) + " is not on the surface (it has " +
                           std::to_string(model.nvert) + " vertices)");
    model.vertex_pinned[v] = 1;
  }

  if (options.build_surface_ms)
    model.surface_ms = build_surface_mass_spring(surface.vertices, surface.triangles, model.material,
                                                 options, model.vertex_pinned, package_name);

  if (options.build_volume_ms && package.tet_mesh) {
    const TetMeshSection& mesh = *package.tet_mesh;
    VectorXi pinned_node = VectorXi::Zero(mesh.nodes.rows());
    if (options.hold_ends && package.centerline) pinned_node = points_on_caps(mesh.nodes, *package.centerline);
    // Surface pins carry over to the tet nodes they sit on (checked by the builder too).
    if (mesh.surface_node.size() == model.nvert)
      for (int32_t v = 0; v < model.nvert; ++v) {
        const int32_t n = mesh.surface_node[v];
        if (model.vertex_pinned[v] && n >= 0 && n < pinned_node.size()) pinned_node[n] = 1;
      }
    model.volume_ms = build_volume_mass_spring(mesh, model.nvert, model.material, options, pinned_node, package_name);
  }

  if (options.build_mm && model.surface_ms && package.medial_atoms && package.spokes) {
    Package mm_package;  // the sections build_centerline_model reads, with the model's material
    mm_package.surface = package.surface;
    mm_package.medial_atoms = package.medial_atoms;
    mm_package.spokes = package.spokes;
    mm_package.centerline = package.centerline;
    mm_package.material = model.material;
    MMOptions mm_options = options.mm;
    if (options.hold_ends && package.centerline)
      for (const int32_t a : atoms_at_held_ends(*package.centerline, *package.medial_atoms)) mm_options.pinned_atoms.push_back(a);
    model.mm = build_centerline_model(mm_package, mm_options, package_name);
  }
  return model;
}

Model load_model(const std::string& path, const ModelOptions& options) {
  return build_model(read_package(path, sections_needed(options)), options, path);
}

}  // namespace vessel::runtime
