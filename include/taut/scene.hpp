#pragma once
// SceneDesc: what a scene file says, validated, with defaults filled in. Nothing downstream
// of parse_scene() reads JSON. Every field is in SI units (m, kg, s, Pa).
#include <taut/types.hpp>

#include <optional>
#include <string>
#include <vector>

namespace taut {

struct MaterialDesc {
  std::optional<Real> density;             // kg/m (rope), kg/m^2 (cloth, mesh)
  std::optional<Real> young;               // Pa
  std::optional<Real> poisson;             // 1
  std::optional<Real> thickness;           // m (cloth, mesh)
  std::optional<Real> radius;              // m (rope cross-section)
  std::optional<Real> bending_stiffness;   // N m (flexural rigidity D)
  std::optional<Real> stretch_compliance;  // m/N, for C = |x_i - x_j| - rest_length
  std::optional<Real> bend_compliance;     // 1/(N m), for C = theta - theta_rest
  Real pbd_stretch_stiffness = 1.0;        // PBD stiffness factor k in [0, 1] (Mueller 2007)
  // Cloth/mesh stretch: springs on the edges (false) or St. Venant-Kirchhoff triangle
  // membranes with young, poisson, thickness (true; scene key "stretch": "membrane").
  bool membrane = false;
  // Solids (box, tetrahedral meshes).
  std::string model = "neo-hookean";        // stvk | neo-hookean | corotated
  std::optional<Real> volume_compliance;    // 1/Pa: adds C = det F - 1, alpha = this / V; 0 = hard
  std::optional<Real> pbd_bend_stiffness;  // default 1 where bending exists
};

/// One key of a rigid motion (a pin's or a collider's): at `time`, the pinned particles (the
/// collider) are translated by `translate` and rotated by `rotate` (degrees about x, then y,
/// then z) about their time-0 centroid (the collider's reference point).
struct PinKey {
  Real time = 0.0;
  Vec3 translate = Vec3::Zero();
  Vec3 rotate = Vec3::Zero();
};

struct PinDesc {
  std::vector<Index> indices;         // object-local particle indices
  std::optional<Vec3> box_min, box_max;  // or every particle inside this box (initial state)
  Real compliance = 0.0;              // 0: hard pin (inverse mass 0); > 0: compliant, m/N
  Vec3 offset = Vec3::Zero();         // target = initial position + offset
  std::optional<Vec3> target;         // or one world point (exactly one particle selected)
  std::vector<PinKey> motion;         // keys with increasing times; empty: the pin stays put
};

enum class ObjectType { rope, cloth, mesh, box };
enum class BendingModel { none, dihedral, isometric };

struct ObjectDesc {
  std::string name;
  ObjectType type = ObjectType::cloth;
  // rope
  Vec3 start = Vec3::Zero(), end = Vec3::UnitX();
  int segments = 10;
  // cloth
  Real size[2] = {1.0, 1.0};
  int resolution[2] = {10, 10};
  Vec3 center = Vec3::Zero();
  Vec3 normal = Vec3::UnitZ();
  // box: a grid of cells, each split into 5 tetrahedra
  Vec3 box_size = Vec3::Ones();
  int cells[3] = {4, 4, 4};
  // mesh: an OBJ surface treated as a shell, or (volume) a tetrahedral mesh
  std::string file;  // resolved path
  bool volumetric = false;       // .msh/.node/.ele, or an OBJ with tetrahedralize
  Real tetrahedralize_max_edge = 0;  // > 0: tetrahedralise the OBJ surface
  bool tetrahedralize_keep_surface = false;  // its own triangles bound the tets (not remeshed)
  Vec3 scale = Vec3::Ones();
  Vec3 translate = Vec3::Zero();
  Vec3 rotate = Vec3::Zero();  // degrees about x, then y, then z: world = translate + R (scale * v)
  BendingModel bending = BendingModel::dihedral;
  MaterialDesc material;
  std::vector<PinDesc> pins;
  Vec3 velocity = Vec3::Zero();  // initial velocity of every particle
  // cloth, mesh shell, rope: long-range attachments from every particle to its nearest hard pin
  // along the mesh (Kim et al. 2012; scene key "tethers")
  bool tethers = false;
};

enum class ColliderType { plane, sphere, capsule, box, mesh };

struct ColliderDesc {
  ColliderType type = ColliderType::plane;
  Vec3 point = Vec3::Zero(), normal = Vec3::UnitY();  // plane
  Vec3 center = Vec3::Zero();                          // sphere, box
  Real radius = 1.0;                                   // sphere, capsule
  Vec3 a = Vec3::Zero(), b = Vec3::UnitY();            // capsule: the axis segment's ends
  Vec3 size = Vec3::Ones();                            // box: edge lengths, m
  Vec3 rotate = Vec3::Zero();                          // box, mesh: degrees about x, then y, then z
  std::string file;                                    // mesh: resolved OBJ path
  std::vector<std::string> sequence;                   // deforming mesh: one resolved OBJ per animation frame
  Real fps = 24;                                       // sequence: animation frames per second
  Vec3 scale = Vec3::Ones(), translate = Vec3::Zero(); // mesh: world = translate + R (scale * v)
  Real friction = 0.0;         // kinetic coefficient mu_k
  Real static_friction = 0.0;  // mu_s (defaults to friction)
  Real margin = 0.0;           // contact offset added to the surface, m
  std::vector<PinKey> motion;  // rigid path about the reference point; empty: static
};

/// Contact between simulated bodies (scene key `contact`; docs/scene-format.md): vertex-triangle
/// and edge-edge proximity of the bodies' surfaces (cloth and shell triangles, solid boundary
/// triangles, rope segments with their radius) kept `thickness` apart. Absent: none, as before.
struct ContactDesc {
  bool self = true;        // each object against itself
  bool objects = true;     // every object against every other
  Real thickness = 0.004;  // m, the distance kept between surfaces (plus rope radii)
  Real friction = 0.0;     // Coulomb coefficient of the relative tangential motion
  bool any() const { return self || objects; }
};

/// A fixed view for `taut render` (docs/rendering.md): pinhole camera at `position` looking at
/// `target`, vertical field of view `fov` in degrees; "up" is against gravity.
struct CameraDesc {
  Vec3 position = Vec3(0, 0, 3);
  Vec3 target = Vec3::Zero();
  Real fov = 40.0;  // degrees, vertical, in (0, 180)
};

struct SolverDesc {
  std::string name = "xpbd";
  std::string scheme = "gauss-seidel";
  int iterations = 10;
  int substeps = 1;
  // Adaptive substeps (docs/scene-format.md#adaptive-substeps): each step takes the fewest
  // substeps in [substeps, max_substeps] in which no particle moves farther than substep_motion
  // relative to what it may meet. 0: max_substeps = substeps (fixed); substep_motion the
  // contact thickness.
  int max_substeps = 0;
  Real substep_motion = 0;
  Real relaxation = 1.0;         // factor omega on every correction (Jacobi: over valence)
  Real tolerance = 1e-9;         // newton: stop at |grad G| <= tolerance |grad G(x_n)|
  // newton: each substep is the static equilibrium of its loads (no inertia term), with load
  // stepping (docs/solvers.md#static-equilibrium); velocities are zero after it.
  bool static_solve = false;
  bool primal_correction = false;  // XPBD: restore x = y + M^-1 grad C^T lambda each iteration
  int anderson = 5;  // XPBD with primal_correction: Anderson history m (0: off), solvers.md
  // Chebyshev semi-iterative acceleration (Wang 2015): off, a given spectral radius rho in
  // (0, 1), or estimated (chebyshev_auto) from the decay of the first iterations' updates.
  bool chebyshev = false;
  bool chebyshev_auto = false;
  Real chebyshev_rho = 0.0;
  int chebyshev_delay = 2;  // plain iterations before acceleration starts (and for the estimate)
  // vbd: where a substep starts ("previous" x_n, "inertia" y, "lower-potential" the lower-G of
  // the two, "adaptive" Chen et al. 2024 sec. 3.7) and whether each vertex step backtracks on G.
  std::string initial_guess = "lower-potential";
  bool line_search = true;
  // The contact barrier of newton, quasi-newton, vbd and projective (docs/solvers.md#contact):
  // dhat (0: 1e-3 of the rest bounding box's diagonal), kappa (0: m/h^2 per particle), eps_v.
  Real barrier_distance = 0;
  Real barrier_stiffness = 0;
  Real friction_velocity = 1e-3;
};

struct SceneDesc {
  std::string name = "scene";
  Real dt = 1.0 / 60.0;
  int frames = 120;
  Vec3 gravity = Vec3(0, -9.81, 0);
  Real damping = 0.0;  // per second: v <- exp(-damping h) v each substep
  SolverDesc solver;
  std::vector<ObjectDesc> objects;
  std::vector<ColliderDesc> colliders;
  std::optional<CameraDesc> camera;  // none: taut render fits one to the frames
  std::optional<ContactDesc> contact;  // none: no contact between simulated bodies
  std::string source;  // file it came from, or "builtin:<name>"
  // The scene JSON after the overrides, as one canonical text (keys sorted, numbers in
  // nlohmann's round-trip form): what the checkpoint's scene hash is taken over.
  std::string resolved_json;
};

/// Parses and validates scene JSON text. `where` names the source in errors; `base_dir`
/// resolves relative mesh paths; `overrides` are `PATH=VALUE` strings (`--set`).
/// Throws InputError naming the file and JSON path.
SceneDesc parse_scene(const std::string& text, const std::string& where,
                      const std::string& base_dir,
                      const std::vector<std::string>& overrides = {});

/// Loads a scene from a .json file or a built-in scene name.
SceneDesc load_scene(const std::string& file_or_name,
                     const std::vector<std::string>& overrides = {});

/// A scene's text as load_scene reads it, with what parse_scene needs besides: `where` (the
/// file, or "builtin:<name>") and `base_dir` (where its relative mesh paths start).
struct SceneSource {
  std::string text, where, base_dir;
};
/// Reads a .json file or a built-in scene's text (InputError as load_scene: missing file,
/// directory, unknown name). load_scene = parse_scene of this.
SceneSource read_scene_source(const std::string& file_or_name);

/// Applies `PATH=VALUE` overrides (`--set`) to scene JSON text and returns the edited JSON
/// (keys sorted, numbers in the shortest form that reads back exactly). Errors as
/// parse_scene's: invalid JSON at `where:line:column`, a bad override at `--set PATH`. The
/// scene itself is not validated: parse_scene the result for that.
std::string override_scene_json(const std::string& text, const std::string& where,
                                const std::vector<std::string>& overrides);

struct BuiltinSceneInfo {
  std::string name, description;
};
std::vector<BuiltinSceneInfo> list_builtin_scenes();

}  // namespace taut
