#include "tools/collision_scenes.h"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>

namespace vessel::collision_scenes {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

TetMesh structured_tube(double radius, double length, int n_cross, int n_axial) {
  if (n_cross < 1 || n_axial < 1 || !(radius > 0) || !(length > 0))
    throw std::invalid_argument("structured_tube: bad size");
  const int nc = n_cross + 1;
  TetMesh mesh;
  mesh.nodes.resize(static_cast<Eigen::Index>(nc) * nc * (n_axial + 1), 3);
  auto node = [&](int i, int j, int k) { return (k * nc + j) * nc + i; };
  constexpr double kBlend = 0.85;  // share of the elliptical disk map; the rest is the square
  for (int k = 0; k <= n_axial; ++k)
    for (int j = 0; j <= n_cross; ++j)
      for (int i = 0; i <= n_cross; ++i) {
        const double u = 2.0 * i / n_cross - 1.0, v = 2.0 * j / n_cross - 1.0;
        const double dx = u * std::sqrt(1.0 - 0.5 * v * v), dy = v * std::sqrt(1.0 - 0.5 * u * u);
        const double x = kBlend * dx + (1.0 - kBlend) * 0.8 * u;
        const double y = kBlend * dy + (1.0 - kBlend) * 0.8 * v;
        const Eigen::Index r = node(i, j, k);
        mesh.nodes(r, 0) = radius * x;
        mesh.nodes(r, 1) = radius * y;
        mesh.nodes(r, 2) = length * k / n_axial;
      }
  // Kuhn subdivision: for each permutation of the axes, the path 000 -> 111 along them.
  static constexpr int kPerm[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  mesh.tets.resize(6 * static_cast<Eigen::Index>(n_cross) * n_cross * n_axial, 4);
  Eigen::Index t = 0;
  for (int k = 0; k < n_axial; ++k)
    for (int j = 0; j < n_cross; ++j)
      for (int i = 0; i < n_cross; ++i)
        for (const auto& p : kPerm) {
          int c[3] = {i, j, k};
          int32_t ids[4];
          ids[0] = node(c[0], c[1], c[2]);
          for (int s = 0; s < 3; ++s) {
            ++c[p[s]];
            ids[s + 1] = node(c[0], c[1], c[2]);
          }
          // Odd permutations give negatively oriented paths: swap two nodes.
          const Vector3d a = mesh.nodes.row(ids[0]).transpose(), b = mesh.nodes.row(ids[1]).transpose();
          const Vector3d cc = mesh.nodes.row(ids[2]).transpose(), d = mesh.nodes.row(ids[3]).transpose();
          if ((b - a).dot((cc - a).cross(d - a)) < 0) std::swap(ids[2], ids[3]);
          for (int s = 0; s < 4; ++s) mesh.tets(t, s) = ids[s];
          ++t;
        }
  return mesh;
}

double min_tet_volume6(const TetMesh& mesh) {
  double lowest = INFINITY;
  for (Eigen::Index t = 0; t < mesh.tets.rows(); ++t) {
    const Vector3d a = mesh.nodes.row(mesh.tets(t, 0)).transpose();
    const Vector3d b = mesh.nodes.row(mesh.tets(t, 1)).transpose();
    const Vector3d c = mesh.nodes.row(mesh.tets(t, 2)).transpose();
    const Vector3d d = mesh.nodes.row(mesh.tets(t, 3)).transpose();
    lowest = std::min(lowest, (b - a).dot((c - a).cross(d - a)));
  }
  return lowest;
}

void transform_nodes(MatrixX3d& nodes, const double* r, const Vector3d& translation) {
  for (Eigen::Index i = 0; i < nodes.rows(); ++i) {
    const double x = nodes(i, 0), y = nodes(i, 1), z = nodes(i, 2);
    nodes(i, 0) = r[0] * x + r[1] * y + r[2] * z + translation.x();
    nodes(i, 1) = r[3] * x + r[4] * y + r[5] * z + translation.y();
    nodes(i, 2) = r[6] * x + r[7] * y + r[8] * z + translation.z();
  }
}

void smooth_deform(const MatrixX3d& rest, double time, double amplitude_mm, double wavelength_mm,
                   MatrixX3d& out) {
  const double k = 2.0 * kPi / wavelength_mm, w = 2.0 * kPi;
  out.resize(rest.rows(), 3);
  for (Eigen::Index i = 0; i < rest.rows(); ++i) {
    const double x = rest(i, 0), y = rest(i, 1), z = rest(i, 2);
    out(i, 0) = x + amplitude_mm * std::sin(k * y + w * time);
    out(i, 1) = y + amplitude_mm * std::sin(k * z + 1.3 * w * time + 1.0);
    out(i, 2) = z + amplitude_mm * std::sin(k * x + 0.7 * w * time + 2.0);
  }
}

collision::CollisionScene make_scene(const Scene& s, const collision::SceneOptions& options) {
  std::vector<collision::CollisionObjectDesc> descs;
  for (const SceneObject& o : s.objects) {
    collision::CollisionObjectDesc d;
    d.name = o.name;
    d.nvertex = static_cast<int32_t>(o.rest.nodes.rows());
    d.tets = o.rest.tets;
    d.query = o.query;
    d.kinematic = o.kinematic;
    descs.push_back(std::move(d));
  }
  return collision::make_collision_scene(descs, s.pairs, options, s.name);
}

std::vector<const double*> rest_pointers(const Scene& s) {
  std::vector<const double*> p;
  for (const SceneObject& o : s.objects) p.push_back(o.rest.nodes.data());
  return p;
}

namespace {

// Rotation matrices, row-major.
constexpr double kIdentity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
constexpr double kZtoX[9] = {0, 0, 1, 0, 1, 0, -1, 0, 0};   // maps +z to +x
constexpr double kZtoY[9] = {1, 0, 0, 0, 0, 1, 0, -1, 0};   // maps +z to +y

SceneObject tube_object(const std::string& name, double radius, double length, int n_cross,
                        int n_axial, const double* rotation, const Vector3d& translation) {
  SceneObject o;
  o.name = name;
  o.rest = structured_tube(radius, length, n_cross, n_axial);
  transform_nodes(o.rest.nodes, rotation, translation);
  return o;
}

// Appends mesh b to mesh a (disjoint components of one object).
void append_mesh(TetMesh& a, const TetMesh& b) {
  const Eigen::Index nv = a.nodes.rows(), nt = a.tets.rows();
  a.nodes.conservativeResize(nv + b.nodes.rows(), 3);
  a.nodes.bottomRows(b.nodes.rows()) = b.nodes;
  a.tets.conservativeResize(nt + b.tets.rows(), 4);
  a.tets.bottomRows(b.tets.rows()) = b.tets.array() + static_cast<int32_t>(nv);
}

// The two crossing tubes: A along x at the origin, B along y, moving down z through A.
Scene tubes_crossing(int scale) {
  Scene s;
  s.name = "tubes-crossing";
  const double r = 5.0, len = 40.0;
  const int nc = 4 * scale, na = 16 * scale;
  s.objects.push_back(tube_object("tube-a", r, len, nc, na, kZtoX, {-len / 2, 0, 0}));
  s.objects.push_back(tube_object("tube-b", r, len, nc, na, kZtoY, {0, -len / 2, 0}));
  s.pairs = {{0, 1}};
  s.frames = 24;
  const MatrixX3d rest_a = s.objects[0].rest.nodes, rest_b = s.objects[1].rest.nodes;
  s.pose = [rest_a, rest_b, r, frames = s.frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / frames;
    smooth_deform(rest_a, t, 0.4, 25.0, x[0]);
    smooth_deform(rest_b, t + 0.37, 0.4, 25.0, x[1]);
    // B's height sweeps from well above A (no contact) to 0.6 r below A's top and back.
    const double z = 2.0 * r + 3.0 - (3.0 + 1.4 * r) * std::sin(kPi * t);
    x[1].col(2).array() += z;
  };
  return s;
}

// One tube bent into a U (a half circle of radius 2r between two straight arms) whose arms are
// pushed towards each other, more the farther from the bend, until their tips overlap.
Scene tube_self_fold(int scale) {
  Scene s;
  s.name = "tube-self-fold";
  const double r = 3.0, bend_radius = 2.0 * r, arm = 20.0;
  const double bend = kPi * bend_radius, len = bend + 2.0 * arm;
  const int nc = 3 * scale, na = 30 * scale;
  SceneObject o = tube_object("folded-tube", r, len, nc, na, kIdentity, {0, 0, 0});
  // Rest shape: the straight tube's axis s in [0, len] bent into the U in the xz plane.
  MatrixX3d& x = o.rest.nodes;
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const double px = x(i, 0), py = x(i, 1), u = x(i, 2) - 0.5 * len;
    double cx, cz, tx, tz;  // centre line point and unit tangent in the xz plane
    if (std::abs(u) <= 0.5 * bend) {
      const double a = kPi * (u / bend + 0.5);  // 0 .. pi over the bend
      cx = -bend_radius * std::cos(a);
      cz = bend_radius * std::sin(a);
      tx = std::sin(a);
      tz = std::cos(a);
    } else {
      cx = u < 0 ? -bend_radius : bend_radius;
      cz = -(std::abs(u) - 0.5 * bend);
      tx = 0.0;
      tz = u < 0 ? 1.0 : -1.0;
    }
    // The section's x goes along the in-plane normal (tz, -tx), which points into the U; this
    // keeps the frame right-handed, so tets stay positive.
    x(i, 0) = cx + px * tz;
    x(i, 1) = py;
    x(i, 2) = cz - px * tx;
  }
  s.objects.push_back(o);
  s.pairs = {{0, 0}};
  s.frames = 16;
  const MatrixX3d rest = o.rest.nodes;
  s.pose = [rest, r, arm, frames = s.frames](int f, std::vector<MatrixX3d>& out) {
    out.resize(1);
    const double t = static_cast<double>(f) / (frames - 1);
    smooth_deform(rest, t, 0.15, 30.0, out[0]);
    // Arms move inward by up to 1.5 r at their tips (the inner surfaces start 2r apart).
    const double push = 1.5 * r * t;
    for (Eigen::Index i = 0; i < rest.rows(); ++i) {
      const double depth = std::min(1.0, std::max(0.0, -rest(i, 2) / arm));
      const double w = depth * depth * (3.0 - 2.0 * depth);  // smoothstep
      out[0](i, 0) -= (rest(i, 0) < 0 ? -1.0 : 1.0) * push * w;
    }
  };
  return s;
}

// A tube and a kinematic probe (thin tube) pushed into its side and withdrawn.
Scene probe(int scale) {
  Scene s;
  s.name = "probe";
  const double r = 5.0, len = 40.0;
  s.objects.push_back(tube_object("vessel", r, len, 4 * scale, 16 * scale, kZtoX, {-len / 2, 0, 0}));
  SceneObject tool = tube_object("probe", 0.8, 20.0, 2, 10 * scale, kIdentity, {0, 0, 0});
  tool.kinematic = true;
  s.objects.push_back(tool);
  s.pairs = {{0, 1}};
  s.frames = 20;
  const MatrixX3d rest_v = s.objects[0].rest.nodes, rest_t = s.objects[1].rest.nodes;
  s.pose = [rest_v, rest_t, r, frames = s.frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / frames;
    smooth_deform(rest_v, t, 0.3, 30.0, x[0]);
    x[1] = rest_t;
    // Tip from 2 mm above the wall to 0.5 r inside it, and back.
    x[1].col(2).array() += r + 2.0 - (2.0 + 0.5 * r) * std::sin(kPi * t);
  };
  return s;
}

Scene stretched(int scale) {
  Scene s;
  s.name = "stretched";
  const double r = 4.0, len = 20.0;
  const int nc = 4 * scale, na = 8 * scale;
  s.objects.push_back(tube_object("tube-a", r, len, nc, na, kZtoX, {-len / 2, 0, 0}));
  s.objects.push_back(tube_object("tube-b", r, len, nc, na, kZtoY, {0, -len / 2, 1.2 * r}));
  s.pairs = {{0, 1}};
  s.frames = 16;
  const MatrixX3d rest_a = s.objects[0].rest.nodes, rest_b = s.objects[1].rest.nodes;
  s.pose = [rest_a, rest_b, frames = s.frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / (frames - 1);
    const double stretch = 1.0 + 3.0 * t;  // 1x .. 4x along each tube's axis
    smooth_deform(rest_a, t, 0.3, 25.0, x[0]);
    smooth_deform(rest_b, t + 0.5, 0.3, 25.0, x[1]);
    x[0].col(0) *= stretch;
    x[1].col(1) *= stretch;
  };
  return s;
}

// Each object: a fine tube (radius 3, 30 mm) continued by a coarse one (radius 12, 60 mm, edges 4
// times longer) with half as many tets, so the count-weighted mean edge (the uniform grid's
// cell) fits neither part: a vessel entering an organ meshed 4x coarser. B's fine part is pressed
// across A's coarse part, so the contact region holds both sizes: B's fine vertices in A's coarse
// tets and A's coarse vertices in B's fine tets. (Until 2026-12-15 the fine parts crossed each
// other and the coarse parts only lay nearby, so no coarse tet was ever hashed by either grid,
// measured: 0 of ~5,000 hashed tets per frame, and the scene did not test what it is for.)
Scene mixed_sizes(int scale) {
  Scene s;
  s.name = "mixed-sizes";
  auto mixed = [&](const std::string& name, const double* rot, const Vector3d& shift) {
    SceneObject o;
    o.name = name;
    o.rest = structured_tube(3.0, 30.0, 4 * scale, 20 * scale);  // fine: z in [-30, 0]
    o.rest.nodes.col(2).array() -= 30.0;
    append_mesh(o.rest, structured_tube(12.0, 60.0, 4 * scale, 10 * scale));  // coarse: z in [0, 60]
    transform_nodes(o.rest.nodes, rot, shift);
    return o;
  };
  // A along +x (fine for x < 0, coarse for x > 0, top of the coarse part at z = 12); B along +y,
  // its fine part (y in [-15, 15]) across A's coarse part at x = 24, its coarse part (y > 15)
  // beside A's, 3 mm apart.
  s.objects.push_back(mixed("mixed-a", kZtoX, {0, 0, 0}));
  s.objects.push_back(mixed("mixed-b", kZtoY, {24.0, 15.0, 0}));
  s.pairs = {{0, 1}};
  s.frames = 16;
  const MatrixX3d rest_a = s.objects[0].rest.nodes, rest_b = s.objects[1].rest.nodes;
  s.pose = [rest_a, rest_b, frames = s.frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / frames;
    smooth_deform(rest_a, t, 0.2, 25.0, x[0]);
    smooth_deform(rest_b, t + 0.2, 0.2, 25.0, x[1]);
    // B's fine part (bottom at z = -3 at rest) comes down onto A's coarse part (top at z = 12):
    // from 2 mm apart to 1.5 mm into it, and back.
    x[1].col(2).array() += 17.0 - 3.5 * std::sin(kPi * t);
  };
  return s;
}

Scene containment(int scale) {
  Scene s;
  s.name = "containment";
  s.objects.push_back(tube_object("outer", 8.0, 40.0, 4 * scale, 10 * scale, kIdentity, {0, 0, 0}));
  s.objects.push_back(tube_object("inner", 1.5, 6.0, 2 * scale, 3 * scale, kIdentity, {0, 0, 0}));
  s.pairs = {{0, 1}};
  s.frames = 12;
  const MatrixX3d rest_o = s.objects[0].rest.nodes, rest_i = s.objects[1].rest.nodes;
  s.pose = [rest_o, rest_i, frames = s.frames](int f, std::vector<MatrixX3d>& x) {
    x.resize(2);
    const double t = static_cast<double>(f) / frames;
    smooth_deform(rest_o, t, 0.2, 30.0, x[0]);
    x[1] = rest_i;
    // The inner tube travels along x from outside (x = 20) to the axis (x = 0): fully inside.
    x[1].col(0).array() += 20.0 * (1.0 - std::sin(0.5 * kPi * std::min(1.0, 1.5 * t)));
    x[1].col(2).array() += 15.0;
  };
  return s;
}

}  // namespace

std::vector<std::string> scene_names() {
  return {"tubes-crossing", "tube-self-fold", "probe", "stretched", "mixed-sizes", "containment"};
}

Scene make_named_scene(const std::string& name, int scale) {
  if (scale < 1) throw std::invalid_argument("make_named_scene: scale must be >= 1");
  if (name == "tubes-crossing") return tubes_crossing(scale);
  if (name == "tube-self-fold") return tube_self_fold(scale);
  if (name == "probe") return probe(scale);
  if (name == "stretched") return stretched(scale);
  if (name == "mixed-sizes") return mixed_sizes(scale);
  if (name == "containment") return containment(scale);
  throw std::invalid_argument("unknown collision scene '" + name + "'");
}

}  // namespace vessel::collision_scenes
