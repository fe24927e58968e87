// SceneDesc -> Model: particles, lumped masses, constraint batches, colliders.
// Stiffness -> compliance mappings (docs/scene-format.md, METHODS.md section 2):
//   rope stretch   k = Y pi r^2 / l0                 alpha = 1/k        (exact for a 1-D bar)
//   cloth stretch  k = Y t A_e / l0^2                alpha = 1/k        (A_e: a third of the
//                  incident triangles' area; a spring network, so Poisson's ratio is not modelled)
//   bending        E = D/2 (beta |e|^2 / A) (theta - theta0)^2  (Grinspun et al. 2003, discrete
//                  shells), D = Y t^3 / (12 (1 - nu^2))      alpha = A / (beta D |e|^2),
//                  beta = kHingeWeight = 6/5 (derived below; Grinspun's 3 is 5/2 too stiff here)
//   isometric      E = k/2 |sum K_i x_i|^2, k = beta D / A    (Bergou et al. 2006; the same beta:
//                  it linearises to the dihedral energy)      alpha = A / (beta D)
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/model.hpp>
#include <taut/state.hpp>

#include "collision/body_contact.hpp"
#include "collision/mesh_collider.hpp"
#include "elements/element_types.hpp"
#include "model/coloring.hpp"
#include "model/mesh_topology.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <queue>

namespace taut {

namespace {

// An open mesh collider's least shell thickness, relative to its bounding box's diagonal: far
// above the round-off of a distance (1e-16 of the coordinates), far below what a simulation sees.
constexpr Real kMinShellThickness = 1e-6;

// The hinge weight beta in E_e = D/2 beta |e|^2/A (theta - theta0)^2, A the rest area of the
// hinge's two triangles. Grinspun et al. 2003 (the flexural energy sum (theta - theta0)^2 |e|/h_e,
// h_e a third of the mean height of the two triangles) and Tamstorf & Grinspun 2013 (the
// integrated mean curvature theta |e|/2 spread over A/3) give beta = 3, which assumes the
// curvature is shared by all three edges of a triangle. On taut's cloth grid (square cells,
// checkerboard diagonals) a cylindrical bend along a grid axis puts all of it on the edges
// across the bend, one edge in three, so beta = 3 costs 3 D before relaxation; the grid's zig-zag
// mode (free heights of the 2 x 2-cell pattern) relaxes that to exactly (5/2) D: the linearised
// periodic cell problem, minimised over the pattern's four heights (docs/scene-format.md,
// "Bending"). beta = 3 (2/5) = 6/5 makes the homogenised stiffness D along either grid axis,
// Kirchhoff's plate (tests/solvers/test_bending_plate.cpp). The grid is not isotropic: a bend along
// a diagonal then costs 1.6 D, a twist 2.4 D; irregular meshes get the same beta, not derived.
constexpr Real kHingeWeight = Real(6) / 5;

// Degrees about x, then y, then z: R = Rz Ry Rx (pin motions, collider rotations and motions).
Eigen::Quaternion<Real> rotation_from_degrees(const Vec3& degrees) {
  const Vec3 r = degrees * (std::numbers::pi / 180);
  return Eigen::Quaternion<Real>(Eigen::AngleAxis<Real>(r.z(), Vec3::UnitZ()) * Eigen::AngleAxis<Real>(r.y(), Vec3::UnitY()) *
                                 Eigen::AngleAxis<Real>(r.x(), Vec3::UnitX()));
}

// A mesh object's file vertices in the scene: translate + R (scale * v), R from `rotate` (left
// out when there is none, so an unrotated mesh's positions are the same bits as before).
void place_mesh(const ObjectDesc& o, std::vector<Vec3>& vertices) {
  if (o.rotate == Vec3::Zero()) {
    for (Vec3& v : vertices) v = v.cwiseProduct(o.scale) + o.translate;
    return;
  }
  const Mat3 R = rotation_from_degrees(o.rotate).toRotationMatrix();
  for (Vec3& v : vertices) v = o.translate + R * v.cwiseProduct(o.scale);
}

// The keys of a scene motion; the caller sets the centroid (what it rotates about).
PinMotion make_motion(const std::vector<PinKey>& keys) {
  PinMotion pm;
  for (const PinKey& key : keys) {
    pm.time.push_back(key.time);
    pm.translate.push_back(key.translate);
    const Eigen::Quaternion<Real> q = rotation_from_degrees(key.rotate);
    pm.rotate.push_back({q.x(), q.y(), q.z(), q.w()});
  }
  return pm;
}

struct ObjectGeometry {
  std::vector<Vec3> position;
  std::vector<std::array<Index, 3>> triangles;  // local indices
  std::vector<Index> polyline;                  // local indices
  std::vector<Real> mass;
};

// In-sheet axes (u, v) with u x v = n: u along world x where possible.
void sheet_axes(const Vec3& n, Vec3& u, Vec3& v) {
  Vec3 t = Vec3::UnitY().cross(n);
  if (t.norm() < 1e-6) t = Vec3::UnitX();
  u = t.normalized();
  v = n.cross(u).normalized();
}

ObjectGeometry make_rope(const ObjectDesc& o, Real density) {
  ObjectGeometry g;
  const int n = o.segments;
  for (int i = 0; i <= n; ++i) {
    g.position.push_back(o.start + (o.end - o.start) * (Real(i) / n));
    g.polyline.push_back(i);
  }
  const Real segment_mass = density * (o.end - o.start).norm() / n;
  g.mass.assign(n + 1, 0);
  for (int i = 0; i < n; ++i) {
    g.mass[i] += segment_mass / 2;
    g.mass[i + 1] += segment_mass / 2;
  }
  return g;
}

void lump_area_mass(ObjectGeometry& g, Real density) {
  g.mass.assign(g.position.size(), 0);
  for (const auto& t : g.triangles) {
    const Real m = density * triangle_area(g.position[t[0]], g.position[t[1]], g.position[t[2]]) / 3;
    for (Index i : t) g.mass[i] += m;
  }
}

ObjectGeometry make_cloth(const ObjectDesc& o, Real density) {
  ObjectGeometry g;
  const int nx = o.resolution[0], ny = o.resolution[1];
  Vec3 u, v;
  sheet_axes(o.normal, u, v);
  g.position.reserve(std::size_t(nx) * ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      g.position.push_back(o.center + (Real(i) / (nx - 1) - Real(0.5)) * o.size[0] * u +
                           (Real(j) / (ny - 1) - Real(0.5)) * o.size[1] * v);
  // Diagonals alternate (checkerboard) so the grid has no preferred shear direction.
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const Index p00 = j * nx + i, p10 = p00 + 1, p01 = p00 + nx, p11 = p01 + 1;
      if ((i + j) % 2 == 0) {
        g.triangles.push_back({p00, p10, p11});
        g.triangles.push_back({p00, p11, p01});
      } else {
        g.triangles.push_back({p00, p10, p01});
        g.triangles.push_back({p10, p11, p01});
      }
    }
  lump_area_mass(g, density);
  return g;
}

ObjectGeometry make_mesh(const ObjectDesc& o, Real density, const std::string& where) {
  TriangleMesh mesh = read_obj(o.file);
  place_mesh(o, mesh.vertices);
  // An unwelded export's seams joined (a sheet of separate triangles would fall apart), its
  // zero-area faces re-triangulated away (they have no rest shape), then the vertices no face
  // uses dropped (they would have no mass); the file's order otherwise.
  const std::vector<Index> seams = seam_joins(mesh.triangles, {&mesh.vertices});
  mesh.triangles = joined(std::move(mesh.triangles), seams);
  retriangulate_zero_area(mesh, {&mesh.vertices}, o.file);
  std::vector<Index> remap(mesh.vertices.size(), -1);
  ObjectGeometry g;
  for (const auto& t : mesh.triangles)
    for (Index i : t)
      if (remap[i] < 0) remap[i] = 0;
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i)
    if (remap[i] == 0) {
      remap[i] = Index(g.position.size());
      g.position.push_back(mesh.vertices[i]);
    }
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    std::array<Index, 3> r{remap[tri[0]], remap[tri[1]], remap[tri[2]]};
    const Real area = triangle_area(g.position[r[0]], g.position[r[1]], g.position[r[2]]);
    if (!(area > 0))
      throw InputError(o.file + ":" + std::to_string(mesh.triangle_line[t]),
                       "face " + std::to_string(t) + " has zero area (repeated or collinear vertices)");
    g.triangles.push_back(r);
  }
  (void)where;
  lump_area_mass(g, density);
  return g;
}

// A box of cells[0] x cells[1] x cells[2] cubes, each split into 5 tetrahedra; neighbouring
// cubes alternate between the two mirror-image splits, so face diagonals match and the mesh has
// no preferred direction (unlike the 6-tet Kuhn split along one diagonal).
void make_box(const ObjectDesc& o, std::vector<Vec3>& position, std::vector<std::array<Index, 4>>& tets) {
  const int nx = o.cells[0], ny = o.cells[1], nz = o.cells[2];
  auto id = [&](int i, int j, int k) { return Index((k * (ny + 1) + j) * (nx + 1) + i); };
  for (int k = 0; k <= nz; ++k)
    for (int j = 0; j <= ny; ++j)
      for (int i = 0; i <= nx; ++i)
        position.push_back(o.center + Vec3((Real(i) / nx - Real(0.5)) * o.box_size[0],
                                           (Real(j) / ny - Real(0.5)) * o.box_size[1],
                                           (Real(k) / nz - Real(0.5)) * o.box_size[2]));
  // Corner c = a + 2b + 4c' of a cube.
  static constexpr int even[5][4] = {{0, 1, 2, 4}, {3, 2, 1, 7}, {5, 1, 4, 7}, {6, 4, 2, 7}, {1, 2, 4, 7}};
  static constexpr int odd[5][4] = {{1, 0, 3, 5}, {2, 3, 0, 6}, {4, 5, 6, 0}, {7, 6, 5, 3}, {0, 3, 5, 6}};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        Index corner[8];
        for (int c = 0; c < 8; ++c) corner[c] = id(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
        const auto& split = (i + j + k) % 2 == 0 ? even : odd;
        for (const auto& t : split) tets.push_back({corner[t[0]], corner[t[1]], corner[t[2]], corner[t[3]]});
      }
}

// Boundary triangles (faces of exactly one tet), oriented outward, in a deterministic order.
std::vector<std::array<Index, 3>> boundary_faces(const std::vector<std::array<Index, 4>>& tets) {
  static constexpr int face[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};  // outward for positive tets
  std::map<std::array<Index, 3>, std::pair<int, std::array<Index, 3>>> count;
  for (const auto& t : tets)
    for (const auto& f : face) {
      std::array<Index, 3> tri{t[f[0]], t[f[1]], t[f[2]]};
      std::array<Index, 3> key = tri;
      std::sort(key.begin(), key.end());
      auto [it, inserted] = count.try_emplace(key, 0, tri);
      ++it->second.first;
    }
  std::vector<std::array<Index, 3>> out;
  for (const auto& [key, value] : count)
    if (value.first == 1) out.push_back(value.second);
  return out;
}

}  // namespace

const ObjectRange& Model::object_of(Index particle) const {
  for (const auto& o : objects)
    if (particle >= o.first_particle && particle < o.first_particle + o.particle_count) return o;
  return objects.front();
}

void prepare_batches(Model& model) {
  // Each batch colour by colour: a Gauss-Seidel sweep in this order has no dependency
  // chain between neighbouring constraints, and each colour is a parallel batch. Coloured by
  // the particles a projection moves (a tether's kinematic anchor is not one; two pins on one
  // particle get different colours).
  model.pins.motion.resize(model.pins.size(), -1);  // hand-built models: no motion
  elements::for_each_element_type([&]<class E>() {
    for (auto& batch : E::batches(model)) {
      std::vector<decltype(E::moved(batch, 0))> moved(batch.size());
      for (std::size_t j = 0; j < batch.size(); ++j) moved[j] = E::moved(batch, Index(j));
      const auto order = color_constraints(moved, model.particle_count(), batch.color_begin, batch.has_overflow);
      E::permute(batch, order);
    }
  });
  // Kinematic particles: every particle with inverse mass 0, ascending, with the motion the
  // builder recorded for it (the last pin that selected it), else none.
  {
    std::vector<Index> motion_of(model.particle_count(), -1);
    for (std::size_t k = 0; k < model.kinematic.size() && k < model.kinematic_motion.size(); ++k)
      motion_of[std::size_t(model.kinematic[k])] = model.kinematic_motion[k];
    model.kinematic.clear();
    model.kinematic_motion.clear();
    for (std::size_t i = 0; i < model.particle_count(); ++i)
      if (model.inverse_mass[i] == 0) {
        model.kinematic.push_back(Index(i));
        model.kinematic_motion.push_back(motion_of[i]);
      }
  }
  {
    Real longest = 0;
    const auto& x = model.rest_position;
    auto edges = [&](const auto& particles) {
      for (const auto& p : particles)
        for (std::size_t a = 0; a < p.size(); ++a)
          for (std::size_t b = a + 1; b < p.size(); ++b) longest = std::max(longest, (x[p[a]] - x[p[b]]).norm());
    };
    edges(model.distance.particles);
    edges(model.membranes.particles);
    for (const auto& t : model.tets) edges(t.particles);
    edges(model.volume.particles);
    model.longest_rest_edge = longest;
  }
  {
    // IPC's default dhat, unless the scene gives one: 1e-3 of the bounding box diagonal (Li et
    // al. 2020, sec. 8).
    Vec3 lo = Vec3::Constant(std::numeric_limits<Real>::infinity()), hi = -lo;
    for (const Vec3& x : model.rest_position) {
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
    }
    const Real diagonal = model.rest_position.empty() ? 0 : (hi - lo).norm();
    if (!(model.barrier.distance > 0)) model.barrier.distance = diagonal > 0 ? 1e-3 * diagonal : 1e-3;
  }
  mark_changed(model);
}

// Pins of one object (particles [base, base + count)): hard pins zero the inverse mass and move
// the particle to its target; compliant ones become pin constraints.
void apply_pins(Model& m, const ObjectDesc& o, const std::string& where, Index base, Index count) {
    for (std::size_t pi = 0; pi < o.pins.size(); ++pi) {
      const PinDesc& pin = o.pins[pi];
      const std::string pwhere = where + ".pin" + (o.pins.size() > 1 ? "[" + std::to_string(pi) + "]" : "");
      std::vector<Index> selected;
      for (std::size_t k = 0; k < pin.indices.size(); ++k) {
        if (pin.indices[k] >= count)
          throw InputError(pwhere + ".indices[" + std::to_string(k) + "]",
                           "particle index " + std::to_string(pin.indices[k]) + " is out of range (object '" +
                               o.name + "' has " + std::to_string(count) + " particles)");
        selected.push_back(pin.indices[k] + base);
      }
      if (pin.box_min) {
        for (Index i = 0; i < count; ++i) {
          const Vec3& x = m.rest_position[base + i];
          if ((x.array() >= pin.box_min->array()).all() && (x.array() <= pin.box_max->array()).all())
            selected.push_back(base + i);
        }
        if (selected.empty())
          throw InputError(pwhere + ".box_min", "the pin box contains no particle of object '" + o.name + "'");
      }
      if (pin.target && selected.size() != 1)
        throw InputError(pwhere + ".target", "a target point needs exactly one pinned particle (" +
                                                 std::to_string(selected.size()) + " selected); use offset");
      Index motion = -1;
      if (!pin.motion.empty()) {
        PinMotion pm = make_motion(pin.motion);
        for (Index i : selected) pm.centroid += pin.target ? *pin.target : Vec3(m.rest_position[i] + pin.offset);
        pm.centroid /= Real(selected.size());
        motion = Index(m.motions.size());
        m.motions.push_back(std::move(pm));
      }
      for (Index i : selected) {
        const Vec3 target = pin.target ? *pin.target : Vec3(m.rest_position[i] + pin.offset);
        if (pin.compliance == 0) {
          m.inverse_mass[i] = 0;
          m.rest_position[i] = target;
          m.initial_velocity[i].setZero();
          m.kinematic.push_back(i);  // sorted and completed by prepare_batches
          m.kinematic_motion.push_back(motion);
        } else {
          m.pins.particle.push_back(i);
          m.pins.target.push_back(target);
          m.pins.compliance.push_back(pin.compliance);
          m.pins.motion.push_back(motion);
        }
      }
    }
}

// Long-range attachments of one object (Kim et al. 2012): from every free particle to the hard
// pin nearest along the edges (multi-source Dijkstra on the rest geometry `position`, local
// indices), with that geodesic distance as the tether's length. Particles no pin reaches (another
// component of the mesh) get none.
void add_tethers(Model& m, const std::vector<Vec3>& position, const std::vector<std::array<Index, 2>>& edges, Index base) {
  const std::size_t n = position.size();
  std::vector<std::vector<std::pair<Index, Real>>> adjacent(n);
  for (const auto& e : edges) {
    const Real l = (position[std::size_t(e[0])] - position[std::size_t(e[1])]).norm();
    adjacent[std::size_t(e[0])].push_back({e[1], l});
    adjacent[std::size_t(e[1])].push_back({e[0], l});
  }
  std::vector<Real> distance(n, std::numeric_limits<Real>::infinity());
  std::vector<Index> anchor(n, -1);
  using Entry = std::pair<Real, Index>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
  for (std::size_t i = 0; i < n; ++i)
    if (m.inverse_mass[base + i] == 0) {
      distance[i] = 0;
      anchor[i] = Index(i);
      queue.push({0, Index(i)});
    }
  while (!queue.empty()) {
    const auto [d, i] = queue.top();
    queue.pop();
    if (d > distance[std::size_t(i)]) continue;
    for (const auto& [j, l] : adjacent[std::size_t(i)])
      if (d + l < distance[std::size_t(j)]) {
        distance[std::size_t(j)] = d + l;
        anchor[std::size_t(j)] = anchor[std::size_t(i)];
        queue.push({d + l, j});
      }
  }
  for (std::size_t i = 0; i < n; ++i)
    if (m.inverse_mass[base + i] > 0 && anchor[i] >= 0) {
      m.tethers.particles.push_back({base + Index(i), base + anchor[i]});
      m.tethers.max_length.push_back(distance[i]);
    }
}

// Solids: a box or a tetrahedral mesh, lumped masses density * V / 4, one tet batch per material.
void add_solid(Model& m, const ObjectDesc& o, const std::string& where, Tetrahedralizer tetrahedralizer) {
  std::vector<Vec3> position;
  std::vector<std::array<Index, 4>> tets;
  if (o.type == ObjectType::box) {
    make_box(o, position, tets);
  } else {
    if (o.tetrahedralize_max_edge > 0 && !tetrahedralizer)
      throw InputError(where + ".tetrahedralize",
                       "tetrahedralising a surface needs Gmsh, which taut::core does not link: build the model with "
                       "taut::tetrahedralize (taut::io), as `taut run` does");
    TetMesh mesh = o.tetrahedralize_max_edge > 0 ? tetrahedralizer(read_obj(o.file), o.tetrahedralize_max_edge, o.file,
                                                                   o.tetrahedralize_keep_surface)
                                                 : read_tet_mesh(o.file);
    place_mesh(o, mesh.vertices);
    position = std::move(mesh.vertices);
    tets = std::move(mesh.tets);
  }
  const MaterialDesc& mat = o.material;
  const Real density = mat.density.value_or(1000);
  const elements::Lame lame = elements::Lame::from_young_poisson(mat.young.value_or(1e5), mat.poisson.value_or(0.3));
  const SolidMaterial kind = mat.model == "stvk" ? SolidMaterial::stvk
                             : mat.model == "corotated" ? SolidMaterial::corotated
                                                        : SolidMaterial::neo_hookean;
  const std::size_t first = m.rest_position.size();
  if (first + position.size() > std::size_t(std::numeric_limits<Index>::max()))
    throw InputError(where, "too many particles for 32-bit indices");
  const Index base = Index(first), count = Index(position.size());
  std::vector<Real> mass(position.size(), 0);
  auto batch = std::find_if(m.tets.begin(), m.tets.end(), [&](const TetBatch& b) { return b.material == kind; });
  if (batch == m.tets.end()) {
    m.tets.push_back(TetBatch{});
    m.tets.back().material = kind;
    batch = m.tets.end() - 1;
  }
  ObjectRange range;
  range.name = o.name;
  range.type = o.type;
  range.first_particle = base;
  range.particle_count = count;
  for (std::size_t t = 0; t < tets.size(); ++t) {
    auto& tet = tets[t];
    Real v = elements::signed_volume(position[tet[0]], position[tet[1]], position[tet[2]], position[tet[3]]);
    if (v < 0) {  // orient positively
      std::swap(tet[2], tet[3]);
      v = -v;
    }
    if (!(v > 0)) throw InputError(where, "tetrahedron " + std::to_string(t) + " has zero volume");
    Mat3 Dm;
    Dm << position[tet[1]] - position[tet[0]], position[tet[2]] - position[tet[0]], position[tet[3]] - position[tet[0]];
    std::array<Index, 4> global{tet[0] + base, tet[1] + base, tet[2] + base, tet[3] + base};
    batch->particles.push_back(global);
    batch->rest_inverse.push_back(Dm.inverse());
    batch->rest_volume.push_back(v);
    batch->mu.push_back(lame.mu);
    // Stable neo-Hookean linearises to mu |eps|^2 + (lambda - mu)/2 tr(eps)^2, so lambda =
    // lambda_Lame + mu gives linear elasticity's (Y, nu) at small strain (Smith et al. 2018,
    // sec. 3.4); it also keeps gamma = 1 + mu/lambda <= 2 for small nu.
    batch->lambda.push_back(kind == SolidMaterial::neo_hookean ? lame.lambda + lame.mu : lame.lambda);
    if (mat.volume_compliance) {
      m.volume.particles.push_back(global);
      m.volume.rest_inverse.push_back(Dm.inverse());
      m.volume.rest_volume.push_back(v);
      m.volume.compliance.push_back(*mat.volume_compliance / v);
    }
    for (Index i : tet) mass[i] += density * v / 4;
    range.tetrahedra.push_back(global);
  }
  for (const auto& f : boundary_faces(tets)) range.triangles.push_back({f[0] + base, f[1] + base, f[2] + base});
  for (Index i = 0; i < count; ++i) {
    if (!(mass[i] > 0)) throw InputError(where, "vertex " + std::to_string(i) + " belongs to no tetrahedron");
    m.rest_position.push_back(position[i]);
    m.initial_velocity.push_back(o.velocity);
    m.mass.push_back(mass[i]);
    m.inverse_mass.push_back(1 / mass[i]);
  }
  apply_pins(m, o, where, base, count);
  m.objects.push_back(std::move(range));
}

// Peak resident bytes per particle of `taut run` with XPBD, measured with /usr/bin/time -v on
// 1e6-particle objects (docs/reliability.md): model, state, solver work arrays and the transient
// maps of surface_topology. Measured regression values, not derived.
constexpr double kClothBytesPerParticle = 830;
constexpr double kRopeBytesPerParticle = 390;
constexpr double kBoxBytesPerParticle = 1500;

MemoryEstimate estimate_memory(const SceneDesc& scene) {
  MemoryEstimate e;
  double largest = 0;
  for (std::size_t oi = 0; oi < scene.objects.size(); ++oi) {
    const ObjectDesc& o = scene.objects[oi];
    double particles = 0, per_particle = 0;
    switch (o.type) {
      case ObjectType::rope: particles = double(o.segments) + 1, per_particle = kRopeBytesPerParticle; break;
      case ObjectType::cloth: particles = double(o.resolution[0]) * o.resolution[1], per_particle = kClothBytesPerParticle; break;
      case ObjectType::box:
        particles = (o.cells[0] + 1.0) * (o.cells[1] + 1.0) * (o.cells[2] + 1.0), per_particle = kBoxBytesPerParticle;
        break;
      case ObjectType::mesh: break;
    }
    e.particles += particles;
    e.bytes += particles * per_particle;
    if (particles * per_particle > largest) largest = particles * per_particle, e.largest_object = int(oi);
  }
  return e;
}

double available_memory(std::string* source) {
  double avail = 0;
  if (source) *source = "MemAvailable";
  if (std::ifstream f("/proc/meminfo"); f)
    for (std::string key; f >> key;) {
      double kib = 0;
      f >> kib;
      if (key == "MemAvailable:") { avail = kib * 1024; break; }
      f.ignore(std::numeric_limits<std::streamsize>::max(), '\n');
    }
  if (const char* cap = std::getenv("TAUT_MEMORY_LIMIT")) {
    char* end = nullptr;
    const double c = std::strtod(cap, &end);
    if (end != cap && *end == '\0' && c > 0 && (avail <= 0 || c < avail)) {
      avail = c;
      if (source) *source = "TAUT_MEMORY_LIMIT";
    }
  }
  return avail;
}

namespace {

std::string gigabytes(double bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g GB", bytes / 1e9);
  return buf;
}

// Refuses, before anything is allocated, a scene that cannot fit: exit 2 with the estimate
// rather than std::bad_alloc (or the OOM killer) after minutes of building.
void check_memory(const SceneDesc& scene) {
  const MemoryEstimate e = estimate_memory(scene);
  std::string source;
  const double avail = available_memory(&source);
  if (avail <= 0 || e.bytes <= avail) return;
  const ObjectDesc& o = scene.objects[std::size_t(e.largest_object)];
  const char* field = o.type == ObjectType::rope ? "segments" : o.type == ObjectType::cloth ? "resolution" : "cells";
  char counts[64];
  std::snprintf(counts, sizeof counts, "%.3g particles", e.particles);
  throw InputError(scene.source + ":objects[" + std::to_string(e.largest_object) + "]." + field,
                   "the scene needs at least " + gigabytes(e.bytes) + " of memory (" + counts +
                       ", estimated), more than the " + gigabytes(avail) + " available (" + source + ")");
}

}  // namespace

Model build_model(const SceneDesc& scene, Tetrahedralizer tetrahedralizer) {
  check_memory(scene);
  Model m;
  m.scene_name = scene.name;
  m.gravity = scene.gravity;
  m.damping = scene.damping;
  m.barrier.distance = scene.solver.barrier_distance;  // 0: prepare_batches fills IPC's default
  m.barrier.stiffness = scene.solver.barrier_stiffness;
  m.barrier.friction_velocity = scene.solver.friction_velocity;

  for (std::size_t oi = 0; oi < scene.objects.size(); ++oi) {
    const ObjectDesc& o = scene.objects[oi];
    const std::string where = scene.source + ":objects[" + std::to_string(oi) + "]";
    const MaterialDesc& mat = o.material;
    const Real density = mat.density.value_or(o.type == ObjectType::rope ? 0.1 : 0.2);

    if (o.type == ObjectType::box || (o.type == ObjectType::mesh && o.volumetric)) {
      add_solid(m, o, where, tetrahedralizer);
      continue;
    }
    ObjectGeometry g;
    switch (o.type) {
      case ObjectType::rope: g = make_rope(o, density); break;
      case ObjectType::cloth: g = make_cloth(o, density); break;
      case ObjectType::mesh: g = make_mesh(o, density, where); break;
      case ObjectType::box: break;
    }
    const std::size_t first = m.rest_position.size();
    if (first + g.position.size() > std::size_t(std::numeric_limits<Index>::max()))
      throw InputError(where, "too many particles for 32-bit indices");
    const Index base = Index(first);
    const Index count = Index(g.position.size());

    ObjectRange range;
    range.name = o.name;
    range.type = o.type;
    range.first_particle = base;
    range.particle_count = count;
    for (auto t : g.triangles) range.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
    for (Index i : g.polyline) range.polyline.push_back(i + base);

    for (Index i = 0; i < count; ++i) {
      m.rest_position.push_back(g.position[i]);
      m.initial_velocity.push_back(o.velocity);
      m.mass.push_back(g.mass[i]);
      m.inverse_mass.push_back(g.mass[i] > 0 ? 1 / g.mass[i] : 0);
    }

    // Stretch.
    auto stretch_compliance = [&](Real rest, Real area_share) -> Real {
      if (mat.stretch_compliance) return *mat.stretch_compliance;
      if (!mat.young) return 0;  // inextensible
      if (o.type == ObjectType::rope) {
        if (!mat.radius)
          throw InputError(where + ".material.radius", "missing: a rope with young needs radius");
        return rest / (*mat.young * std::numbers::pi * *mat.radius * *mat.radius);
      }
      if (!mat.thickness)
        throw InputError(where + ".material.thickness", "missing: a cloth with young needs thickness");
      return rest * rest / (*mat.young * *mat.thickness * area_share);
    };
    if (o.type == ObjectType::rope) {
      for (std::size_t s = 0; s + 1 < g.polyline.size(); ++s) {
        const Index a = g.polyline[s] + base, b = g.polyline[s + 1] + base;
        const Real rest = (m.rest_position[a] - m.rest_position[b]).norm();
        m.distance.particles.push_back({a, b});
        m.distance.rest_length.push_back(rest);
        m.distance.compliance.push_back(stretch_compliance(rest, 0));
        m.distance.pbd_stiffness.push_back(mat.pbd_stretch_stiffness);
      }
    } else {
      const SurfaceTopology topo = surface_topology(g.triangles, g.position);
      if (mat.membrane) {
        // St. Venant-Kirchhoff membranes replace the edge springs (parse_material requires
        // young and thickness).
        const elements::Lame lame = elements::Membrane::plane_stress(*mat.young, mat.poisson.value_or(0.3));
        for (const auto& t : g.triangles) {
          const std::array<Index, 3> p{t[0] + base, t[1] + base, t[2] + base};
          Real area = 0;
          const elements::Mat2 B = elements::Membrane::rest_inverse(m.rest_position[p[0]], m.rest_position[p[1]],
                                                                    m.rest_position[p[2]], area);
          if (!(area > 0) || !B.allFinite())
            throw InputError(where, "triangle (" + std::to_string(t[0]) + ", " + std::to_string(t[1]) + ", " +
                                        std::to_string(t[2]) + ") has zero area");
          m.membranes.particles.push_back(p);
          m.membranes.rest_inverse.push_back({B(0, 0), B(1, 0), B(0, 1), B(1, 1)});
          m.membranes.measure.push_back(area * *mat.thickness);
          m.membranes.mu.push_back(lame.mu);
          m.membranes.lambda.push_back(lame.lambda);
          m.membranes.pbd_stiffness.push_back(mat.pbd_stretch_stiffness);
        }
      }
      for (std::size_t e = 0; !mat.membrane && e < topo.edges.size(); ++e) {
        const Index a = topo.edges[e][0] + base, b = topo.edges[e][1] + base;
        const Real rest = (m.rest_position[a] - m.rest_position[b]).norm();
        if (!(rest > 0))
          throw InputError(where, "zero-length edge between particles " + std::to_string(a - base) +
                                      " and " + std::to_string(b - base));
        m.distance.particles.push_back({a, b});
        m.distance.rest_length.push_back(rest);
        m.distance.compliance.push_back(stretch_compliance(rest, topo.edge_area[e]));
        m.distance.pbd_stiffness.push_back(mat.pbd_stretch_stiffness);
      }
      // Bending: present when the material asks for it in any form.
      std::optional<Real> rigidity = mat.bending_stiffness;
      if (!rigidity && !mat.bend_compliance && mat.young && mat.thickness) {
        const Real nu = mat.poisson.value_or(0.3);
        rigidity = *mat.young * std::pow(*mat.thickness, 3) / (12 * (1 - nu * nu));
      }
      // Bending exists when the material asks for it: a rigidity, a compliance, or a PBD factor
      // alone (then hard for XPBD).
      const bool asks_bending = rigidity || mat.bend_compliance || mat.pbd_bend_stiffness;
      if (o.bending == BendingModel::isometric && asks_bending) {
        // Bergou et al. 2006 (elements/isometric_bending.hpp): k = beta D / (A1 + A2), or from
        // bend_compliance (the angle's, 1/(N m)) through |C| = |e| theta: alpha = bend_compliance |e|^2.
        if (!(rigidity && *rigidity > 0) && !(mat.bend_compliance && *mat.bend_compliance > 0) &&
            !(rigidity && *rigidity == 0))
          throw InputError(where + ".bending", "isometric bending is an energy: it needs young and thickness, "
                                               "bending_stiffness or bend_compliance > 0 (no hard form)");
        for (std::size_t h = 0; h < topo.hinges.size() && !(rigidity && *rigidity == 0); ++h) {
          std::array<Index, 4> p = topo.hinges[h];
          for (auto& i : p) i += base;
          const Vec3 &xa = m.rest_position[p[0]], &xb = m.rest_position[p[1]], &xc = m.rest_position[p[2]],
                     &xd = m.rest_position[p[3]];
          const Real rest = elements::Bending::angle(xa, xb, xc, xd);
          // Flat rest only: a bent stencil has C = K x != 0 at rest (a force that moves it).
          if (std::abs(rest) > 1e-6)
            throw InputError(where + ".bending",
                             "isometric bending needs a flat rest shape (Bergou et al. 2006); the hinge on edge (" +
                                 std::to_string(p[0] - base) + ", " + std::to_string(p[1] - base) + ") is bent by " +
                                 std::to_string(rest) + " rad: use \"dihedral\"");
          const Real e2 = (xb - xa).squaredNorm();
          m.isometric_bending.particles.push_back(p);
          m.isometric_bending.weight.push_back(elements::IsometricBending::weights(xa, xb, xc, xd));
          m.isometric_bending.compliance.push_back(
              mat.bend_compliance ? *mat.bend_compliance * e2
                                  : topo.hinge_area[h] / (kHingeWeight * *rigidity));
          m.isometric_bending.pbd_stiffness.push_back(mat.pbd_bend_stiffness.value_or(1.0));
        }
      }
      const bool has_bending = o.bending == BendingModel::dihedral && asks_bending;
      if (has_bending) {
        for (std::size_t h = 0; h < topo.hinges.size(); ++h) {
          std::array<Index, 4> p = topo.hinges[h];
          for (auto& i : p) i += base;
          const Real rest = elements::Bending::angle(m.rest_position[p[0]], m.rest_position[p[1]],
                                                     m.rest_position[p[2]], m.rest_position[p[3]]);
          const Real e2 = (m.rest_position[p[1]] - m.rest_position[p[0]]).squaredNorm();
          Real alpha = 0;
          if (mat.bend_compliance) alpha = *mat.bend_compliance;
          else if (rigidity && *rigidity > 0) alpha = topo.hinge_area[h] / (kHingeWeight * *rigidity * e2);
          else if (rigidity) continue;  // zero rigidity: no bending resistance at all
          m.bending.particles.push_back(p);
          m.bending.rest_angle.push_back(rest);
          m.bending.compliance.push_back(alpha);
          m.bending.pbd_stiffness.push_back(mat.pbd_bend_stiffness.value_or(1.0));
        }
      }
    }

    apply_pins(m, o, where, base, count);
    if (o.tethers) {
      std::vector<std::array<Index, 2>> edges;
      if (o.type == ObjectType::rope)
        for (std::size_t s = 0; s + 1 < g.polyline.size(); ++s) edges.push_back({g.polyline[s], g.polyline[s + 1]});
      else
        edges = surface_topology(g.triangles, g.position).edges;
      add_tethers(m, g.position, edges, base);
    }
    m.objects.push_back(std::move(range));
  }

  prepare_batches(m);

  for (std::size_t ci = 0; ci < scene.colliders.size(); ++ci) {
    const ColliderDesc& c = scene.colliders[ci];
    Collider k;
    k.type = c.type;
    k.point = c.point;
    k.normal = c.normal;
    k.center = c.center;
    k.radius = c.radius;
    k.a = c.a;
    k.b = c.b;
    k.half_size = c.size / 2;
    k.friction = c.friction;
    k.static_friction = c.static_friction;
    k.margin = c.margin;
    switch (c.type) {
      case ColliderType::plane: k.reference = c.point; break;
      case ColliderType::sphere: k.reference = c.center; break;
      case ColliderType::capsule: k.reference = c.a; break;
      case ColliderType::box:
        k.reference = c.center;
        k.rotation = rotation_from_degrees(c.rotate).toRotationMatrix();
        break;
      case ColliderType::mesh: {
        // world = translate + R (scale * v); the motion rotates about the mesh's origin, `translate`.
        k.reference = c.translate;
        TriangleMesh surface = read_obj(c.file);
        const Mat3 R = rotation_from_degrees(c.rotate).toRotationMatrix();
        for (auto& v : surface.vertices) v = c.translate + R * v.cwiseProduct(c.scale);
        const auto first_triangles = surface.triangles;
        const std::size_t vertex_count = surface.vertices.size();
        // Every animation frame in the defined pose; the topology is the first file's.
        std::shared_ptr<std::vector<std::vector<Vec3>>> frames;
        if (c.sequence.size() > 1) {
          frames = std::make_shared<std::vector<std::vector<Vec3>>>();
          frames->push_back(surface.vertices);
          for (std::size_t f = 1; f < c.sequence.size(); ++f) {
            TriangleMesh next = read_obj(c.sequence[f]);
            if (next.vertices.size() != vertex_count || next.triangles != first_triangles)
              throw InputError(c.sequence[f], "the topology differs from the first frame '" + c.file + "' (" +
                                                  std::to_string(next.vertices.size()) + " vertices and " +
                                                  std::to_string(next.triangles.size()) + " triangles, against " +
                                                  std::to_string(vertex_count) + " and " +
                                                  std::to_string(first_triangles.size()) + "; or other faces)");
            for (auto& v : next.vertices) v = c.translate + R * v.cwiseProduct(c.scale);
            frames->push_back(std::move(next.vertices));
          }
        }
        // An unwelded export's seams joined where its copies of a corner coincide in every file
        // (so a closed body given face by face is solid; a surface closed as read is kept).
        {
          std::vector<const std::vector<Vec3>*> positions;
          if (frames)
            for (const auto& f : *frames) positions.push_back(&f);
          else
            positions.push_back(&surface.vertices);
          const std::vector<Index> seams = seam_joins(surface.triangles, positions);
          surface.triangles = joined(std::move(surface.triangles), seams);
          retriangulate_zero_area(surface, positions, c.file);
        }
        auto mesh = std::make_shared<ColliderMesh>(
            collision::make_collider_mesh(surface.vertices, std::move(surface.triangles), c.file, surface.triangle_line));
        if (frames) {
          k.mesh_frames = std::move(frames);
          k.fps = c.fps;
        }
        // An open shell's side is the one a particle starts its substep on: one projected onto
        // a shell of no thickness would rest on it, its side lost to round-off, and fall through
        // at the next substep. So the shell is at least kMinShellThickness of its size thick.
        if (!mesh->closed) k.margin = std::max(k.margin, kMinShellThickness * (mesh->nodes[0].hi - mesh->nodes[0].lo).norm());
        k.mesh = std::move(mesh);
        break;
      }
    }
    if (!c.motion.empty()) {
      PinMotion pm = make_motion(c.motion);
      pm.centroid = k.reference;
      k.motion = Index(m.motions.size());
      m.motions.push_back(std::move(pm));
    }
    m.colliders.push_back(std::move(k));
  }
  collision::build_contact_surface(m, scene);
  return m;
}

void mark_changed(Model& model) {
  static std::atomic<std::uint64_t> next{1};
  model.revision = next.fetch_add(1);
}

void PinMotion::pose(Real t, std::array<Real, 4>& rotation, Vec3& translation) const {
  // Before the first key and after the last the pose is held; between keys translation is
  // linear and rotation spherical-linear (Shoemake 1985).
  std::size_t k = 0;
  while (k + 1 < time.size() && t >= time[k + 1]) ++k;
  // Quaternions are stored as arrays (x, y, z, w): Eigen's aligned types stay out of the
  // public structs, whose layout must not depend on the -march a consumer uses.
  auto quaternion = [&](std::size_t j) { return Eigen::Quaternion<Real>(rotate[j][3], rotate[j][0], rotate[j][1], rotate[j][2]); };
  translation = translate[k];
  Eigen::Quaternion<Real> R = quaternion(k);
  if (k + 1 < time.size() && t > time[k]) {
    const Real s = (t - time[k]) / (time[k + 1] - time[k]);
    translation = (1 - s) * translate[k] + s * translate[k + 1];
    R = quaternion(k).slerp(s, quaternion(k + 1));
  }
  rotation = {R.x(), R.y(), R.z(), R.w()};
}

Vec3 PinMotion::apply(Real t, const Vec3& p0) const {
  std::array<Real, 4> q;
  Vec3 T;
  pose(t, q, T);
  return centroid + T + Eigen::Quaternion<Real>(q[3], q[0], q[1], q[2]) * (p0 - centroid);
}

State initial_state(const Model& model) {
  State s;
  s.position = model.rest_position;
  s.velocity = model.initial_velocity;
  s.controls.kinematic_target.resize(model.kinematic.size());
  for (std::size_t k = 0; k < model.kinematic.size(); ++k) {
    const Index i = model.kinematic[k];
    const Index m = model.kinematic_motion[k];
    if (m >= 0) s.position[std::size_t(i)] = model.motions[std::size_t(m)].apply(0, model.rest_position[std::size_t(i)]);
    s.controls.kinematic_target[k] = s.position[std::size_t(i)];
  }
  s.controls.pin_target = model.pins.target;
  for (std::size_t j = 0; j < model.pins.size(); ++j)
    if (const Index m = model.pins.motion[j]; m >= 0)
      s.controls.pin_target[j] = model.motions[std::size_t(m)].apply(0, model.pins.target[j]);
  return s;
}

}  // namespace taut
