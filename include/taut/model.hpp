#pragma once
// Model: built once from a SceneDesc and immutable during a run (the "mjModel" of taut).
// Particles are structure-of-arrays; each constraint type is one flat batch.
#include <taut/scene.hpp>
#include <taut/types.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace taut {

/// Distance (stretch) constraints, C = |x_a - x_b| - rest_length  (metres).
/// Energy 1/2 C^2 / compliance (compliance in m/N; 0 = hard).
struct DistanceBatch {
  std::vector<std::array<Index, 2>> particles;  // (n x 2)
  std::vector<Real> rest_length;                // (n)
  std::vector<Real> compliance;                 // (n)
  std::vector<Real> pbd_stiffness;              // (n) PBD factor k in [0, 1]
  std::vector<Index> color_begin;               // (colours + 1) ranges, see coloring.hpp
  bool has_overflow = false;                    // last range is a serial overflow group
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Dihedral-angle bending (Mueller et al. 2007, appendix), C = theta - rest_angle (rad).
/// particles = (edge a, edge b, wing c, wing d): triangles (a, b, c) and (b, a, d).
struct BendingBatch {
  std::vector<std::array<Index, 4>> particles;  // (n x 4)
  std::vector<Real> rest_angle;                 // (n)
  std::vector<Real> compliance;                 // (n) 1/(N m)
  std::vector<Real> pbd_stiffness;              // (n)
  std::vector<Index> color_begin;               // (colours + 1)
  bool has_overflow = false;
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Isometric bending (Bergou et al. 2006; src/elements/isometric_bending.hpp): per interior edge
/// the dihedral hinge's stencil (a, b, c, d), its rest cotangent weights K (dimensionless) and
/// C = sum_i K_i x_i (3 rows, metres), E = 1/2 |C|^2 / compliance. Flat rest shapes only.
struct IsometricBendingBatch {
  std::vector<std::array<Index, 4>> particles;  // (n x 4)
  std::vector<std::array<Real, 4>> weight;      // (n x 4) K
  std::vector<Real> compliance;                 // (n) m/N, > 0
  std::vector<Real> pbd_stiffness;              // (n)
  std::vector<Index> color_begin;               // (colours + 1)
  bool has_overflow = false;
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Compliant attachment of a particle to a world point, C = x - target (3 rows, metres).
struct PinBatch {
  std::vector<Index> particle;  // (n)
  std::vector<Vec3> target;     // (n) the target at time 0; the current one is State::controls
  std::vector<Real> compliance; // (n) m/N, > 0 (hard pins are inverse_mass = 0)
  std::vector<Index> motion;    // (n) index into Model::motions, -1: none
  std::vector<Index> color_begin;  // two pins on one particle get different colours
  bool has_overflow = false;
  std::size_t size() const { return particle.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Long-range attachments (src/elements/tether.hpp), C = |x_free - x_anchor| - max_length <= 0,
/// hard and unilateral. The anchor is a kinematic particle (inverse mass 0), so tethers are
/// coloured by their free particle alone: each free particle has at most one tether.
struct TetherBatch {
  std::vector<std::array<Index, 2>> particles;  // (n x 2) free particle, anchor
  std::vector<Real> max_length;                 // (n) m, the rest geodesic distance
  std::vector<Index> color_begin;
  bool has_overflow = false;
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Tetrahedra of one material (METHODS.md section 2; src/elements/tet.hpp). Per element: rest
/// shape matrix inverse B = Dm^-1, rest volume V, Lame parameters.
struct TetBatch {
  SolidMaterial material = SolidMaterial::neo_hookean;
  std::vector<std::array<Index, 4>> particles;  // (n x 4), positive rest orientation
  std::vector<Mat3> rest_inverse;               // (n) Dm^-1
  std::vector<Real> rest_volume;                // (n) m^3
  std::vector<Real> mu, lambda;                 // (n) Pa
  std::vector<Index> color_begin;
  bool has_overflow = false;
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Triangle membranes, St. Venant-Kirchhoff in plane stress (src/elements/membrane.hpp): the
/// cloth alternative to stretch springs. Per element: B = Dm^-1 in the rest triangle's frame,
/// measure = rest area x thickness (m^3), plane-stress Lame parameters. XPBD projects
/// C = (e00, e11, 2 e01) as one block with alpha = (A t K)^-1.
struct MembraneBatch {
  std::vector<std::array<Index, 3>> particles;         // (n x 3)
  std::vector<std::array<Real, 4>> rest_inverse;       // (n) Dm^-1, column-major 2 x 2
  std::vector<Real> measure;                           // (n) A t, m^3
  std::vector<Real> mu, lambda;                        // (n) Pa, lambda = Y nu / (1 - nu^2)
  std::vector<Real> pbd_stiffness;                     // (n) PBD factor k (the cloth's stretch k)
  std::vector<Index> color_begin;
  bool has_overflow = false;
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// Volume preservation, C = det F - 1 per tetrahedron, compliance alpha = volume_compliance / V.
struct VolumeBatch {
  std::vector<std::array<Index, 4>> particles;
  std::vector<Mat3> rest_inverse;
  std::vector<Real> rest_volume;
  std::vector<Real> compliance;  // (n) 1/J: volume_compliance / V; 0 = hard
  std::vector<Index> color_begin;
  bool has_overflow = false;
  std::size_t size() const { return particles.size(); }
  std::size_t color_count() const { return color_begin.empty() ? 0 : color_begin.size() - 1; }
};

/// A pin's scene `motion`: piecewise-linear translation and spherical-linear rotation of its
/// particles about their time-0 centroid, held before the first key and after the last.
/// pose(t) maps a time-0 target p0 to c + T(t) + R(t) (p0 - c).
struct PinMotion {
  std::vector<Real> time;                      // (keys) s, strictly increasing
  std::vector<Vec3> translate;                 // (keys) m
  std::vector<std::array<Real, 4>> rotate;     // (keys) unit quaternion (x, y, z, w) of R = Rz Ry Rx
  Vec3 centroid = Vec3::Zero();                // of the pinned particles' time-0 targets
                                               // (a collider's: its reference point)
  /// Where the time-0 point p0 is at time t.
  Vec3 apply(Real t, const Vec3& p0) const;
  /// The pose at time t: p0 -> centroid + translation + R(rotation) (p0 - centroid), rotation a
  /// unit quaternion (x, y, z, w). apply() is this pose applied to one point.
  void pose(Real t, std::array<Real, 4>& rotation, Vec3& translation) const;
};

/// A triangle-mesh collider's surface with its bounding-volume hierarchy and pseudonormals
/// (src/collision/mesh_collider.hpp). Built once by build_model, shared by copies of a Model.
struct ColliderMesh;

/// A collider in its defined (scene) pose; `motion` moves it rigidly about `reference`
/// (src/collision/contacts.hpp: ColliderPose, evaluated per substep by the collide stage).
struct Collider {
  ColliderType type = ColliderType::plane;
  Vec3 point = Vec3::Zero(), normal = Vec3::UnitY();  // plane
  Vec3 center = Vec3::Zero();                          // sphere, box
  Real radius = 1.0;                                   // sphere, capsule
  Vec3 a = Vec3::Zero(), b = Vec3::UnitY();            // capsule axis
  Vec3 half_size = Vec3::Constant(0.5);                // box half edge lengths
  Mat3 rotation = Mat3::Identity();                    // box: body -> world, R = Rz Ry Rx
  std::shared_ptr<const ColliderMesh> mesh;            // mesh: surface in the defined pose
  // A deforming mesh (scene `sequence`): every animation frame's vertices in the defined pose
  // (`mesh` holds the first, and the topology), interpolated linearly at `fps`, the last held.
  std::shared_ptr<const std::vector<std::vector<Vec3>>> mesh_frames;
  Real fps = 24;
  Real friction = 0.0, static_friction = 0.0, margin = 0.0;
  Index motion = -1;                                   // index into Model::motions, -1: static
  Vec3 reference = Vec3::Zero();  // what the motion rotates about: point, center, a, mesh origin
};

/// Contact between simulated bodies (scene `contact`; src/collision/body_contact.hpp): every
/// object's surface primitives in global particle indices, each with its object (index into
/// Model::objects) and radius (a rope's cross-section; 0 for surfaces). Triangles: cloth, mesh
/// shells, solids' boundary faces; edges: the triangles' unique edges and rope segments;
/// vertices: the particles of those. Empty unless the scene has a `contact` block.
struct ContactSurface {
  bool self = false, objects = false;
  Real thickness = 0, friction = 0;
  std::vector<std::array<Index, 3>> triangles;
  std::vector<Index> triangle_object;
  std::vector<std::array<Index, 2>> edges;
  std::vector<Index> edge_object;
  std::vector<Real> edge_radius;
  std::vector<Index> vertices;
  std::vector<Index> vertex_object;
  std::vector<Real> vertex_radius;
  bool enabled() const { return self || objects; }
};

/// One scene object's slice of the particle arrays and its surface for output.
struct ObjectRange {
  std::string name;
  ObjectType type = ObjectType::cloth;
  Index first_particle = 0, particle_count = 0;
  std::vector<std::array<Index, 3>> triangles;  // global particle indices (cloth, mesh)
  std::vector<Index> polyline;                  // global particle indices (rope)
  std::vector<std::array<Index, 4>> tetrahedra; // global particle indices (solids)
};

struct Model {
  std::string scene_name;
  // Particles (n each).
  std::vector<Vec3> rest_position;   // initial positions (frame 0)
  std::vector<Vec3> initial_velocity;
  std::vector<Real> mass;            // lumped mass, kg (kept also for pinned particles)
  std::vector<Real> inverse_mass;    // 1/mass, 0 = pinned
  // Kinematic particles (hard pins, inverse mass 0), ascending; their positions follow
  // State::controls.kinematic_target or a motion.
  std::vector<Index> kinematic;
  std::vector<Index> kinematic_motion;  // (kinematic) index into motions, -1: none
  std::vector<PinMotion> motions;       // pins' and colliders' scene motions
  // Constraint batches.
  DistanceBatch distance;
  BendingBatch bending;
  IsometricBendingBatch isometric_bending;
  PinBatch pins;
  MembraneBatch membranes;
  std::vector<TetBatch> tets;  // one batch per solid material in use
  VolumeBatch volume;
  TetherBatch tethers;
  std::vector<Collider> colliders;
  std::vector<ObjectRange> objects;
  ContactSurface contact;  // contact between the simulated bodies (off unless the scene asks)
  // World.
  Vec3 gravity = Vec3(0, -9.81, 0);
  Real damping = 0.0;

  /// Changes whenever the model is built or edited (build_model, prepare_batches, mark_changed):
  /// solvers re-run Solver::prepare when it differs from the one they were prepared for.
  std::uint64_t revision = 0;
  /// Longest rest edge of any element (m): the collide stage's search reach beyond a particle's
  /// own predicted motion (src/collision/contacts.hpp).
  Real longest_rest_edge = 0;
  /// The contact barrier of the energy-based solvers (src/collision/barrier.hpp; scene
  /// `solver.barrier_distance`, `barrier_stiffness`, `friction_velocity`).
  struct Barrier {
    Real distance = 0;             // dhat, m: the barrier acts where 0 < d < dhat
    Real stiffness = 0;            // kappa, N/m; 0: each particle's m / h^2 (its inertia's stiffness)
    Real friction_velocity = 1e-3; // eps_v, m/s: slip speed below which friction is static
  } barrier;

  std::size_t particle_count() const { return rest_position.size(); }
  /// Object owning a particle (for error messages).
  const ObjectRange& object_of(Index particle) const;
};

/// Colours every constraint batch and stores it colour by colour (no two constraints of a colour
/// share a particle). build_model() calls it; call it yourself after filling a Model by hand.
void prepare_batches(Model& model);

/// Gives the model a new revision: call it after editing a Model by hand (rest data, masses,
/// constraints) so that solvers rebuild what they derived from it.
void mark_changed(Model& model);

struct TriangleMesh;
struct TetMesh;
/// Turns a closed surface into tetrahedra of at most `max_edge` (m), keeping its own triangles as
/// the boundary where `keep_surface`; `where` names the input in errors. taut::io provides one,
/// taut::tetrahedralize (Gmsh).
using Tetrahedralizer = TetMesh (*)(const TriangleMesh& surface, double max_edge, const std::string& where,
                                    bool keep_surface);

/// Memory a run of the scene needs at least, known before anything is built: the particles of
/// its generated objects (rope, cloth, box) times the peak resident bytes per particle measured
/// for each kind with XPBD (docs/reliability.md). Mesh objects are not counted (their size is
/// that of a file already read). Newton-type solvers need more than this.
struct MemoryEstimate {
  double bytes = 0;
  double particles = 0;
  int largest_object = -1;  // index in scene.objects of the object needing the most, -1: none
};
MemoryEstimate estimate_memory(const SceneDesc& scene);

/// Bytes this process may still allocate: MemAvailable of /proc/meminfo, lowered by the
/// environment variable TAUT_MEMORY_LIMIT (bytes) when it is set; 0 when neither is known.
/// `source`, when given, receives which of the two it was.
double available_memory(std::string* source = nullptr);

/// Builds the model (particles, masses, constraints, colliders) from a validated scene.
/// Throws InputError for problems only visible after meshing (e.g. a degenerate OBJ), before
/// allocating when estimate_memory() exceeds available_memory(), and for a `mesh` object with
/// `tetrahedralize` when no tetrahedralizer is given (taut::core alone links no mesher: pass
/// taut::tetrahedralize).
Model build_model(const SceneDesc& scene, Tetrahedralizer tetrahedralizer = nullptr);

}  // namespace taut
