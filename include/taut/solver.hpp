#pragma once
// The solver interface, the one step pipeline every solver runs in, and the registry.
//
// One frame = `substeps` times:
//   check -> predict -> collide -> solver.solve -> update velocities,   then check finite.
// predict writes the substep's inertial target y = x_n + h v_n' + h^2 (g + f/m) into StepData
// and moves kinematic particles (and compliant pin targets) along their controls or motion;
// collide writes the substep's particle-collider contacts into StepData; a solver's solve()
// turns (x_n, y, contacts) into x_(n+1) and nothing else (METHODS.md section 1). A static
// solver (solves_statics) starts each substep at rest and ends it at rest (v = 0). A solver keeps
// no Model: prepare(model) sizes its scratch and caches, and the pipeline re-runs it when it is
// handed another model or a model with another revision.
#include <taut/scene.hpp>
#include <taut/types.hpp>

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace taut {

struct Model;
struct State;

struct StepOptions {
  Real dt = 1.0 / 60.0;  // frame time step; each substep is dt / substeps
  int substeps = 1;
  int iterations = 10;
  int threads = 0;  // 0 = all cores
  // Adaptive substeps (step_substeps): where max_substeps > substeps, each step takes the fewest
  // substeps in [substeps, max_substeps] in which no particle moves farther than substep_motion
  // (m, > 0) relative to what it may meet.
  int max_substeps = 0;
  Real substep_motion = 0;
};

enum class StepStatus : std::uint8_t {
  ok,
  non_finite,  // a position or velocity became NaN or Inf (StepReport::bad_particle)
};

/// Conditions a step met and went on from, as bits of StepReport::warnings.
enum StepWarning : std::uint32_t {
  warning_not_converged = 1u << 0,  // an iterative solve stopped at its iteration limit above its tolerance
  warning_substep_limit = 1u << 1,  // adaptive substeps: max_substeps left a substep's motion above substep_motion
};

/// The stats' names of the StepWarning bits set in `warnings`, in bit order.
std::vector<std::string> step_warning_names(std::uint32_t warnings);

/// What a step reports about its last substep (METHODS.md section 4).
struct StepReport {
  Real primal_residual = 0.0;      // ||M (x - y) - grad C^T lambda||, kg m
  Real constraint_residual = 0.0;  // ||C + alpha~ lambda|| (XPBD) or ||C|| (PBD)
  int iterations = 0;              // iterations done in the last substep
  int substeps = 0;                // substeps the step took (options.substeps, or more: step_substeps)
  // Static solves (newton "static"): load increments solved over the step (1 when the full
  // load converged at once, 0 when there was no load), halvings of an increment that did not
  // converge, and the fraction of the last substep's load reached (1 unless the halvings ran out).
  bool static_solve = false;
  int load_steps = 0, load_halvings = 0;
  Real load_fraction = 1.0;
  StepStatus status = StepStatus::ok;
  Index bad_particle = -1;         // status non_finite: the first particle that is not finite
  std::uint32_t warnings = 0;      // StepWarning bits, over every substep of the step
  std::size_t contacts = 0;        // particle-collider contact candidates of the last substep
  // Contact between bodies (scene `contact`): candidate pairs of the last substep by kind.
  std::size_t vertex_triangle_contacts = 0, edge_edge_contacts = 0;
  double collide_ms = 0;           // wall time of the collide stage, summed over the substeps
  // Contact between bodies, summed over the substeps: the broad phase's full detections and
  // repairs, the lists carried into a new step without a detection (extensions;
  // src/collision/body_contact.hpp) and their wall time (part of collide_ms; the rest
  // of collide_ms is the narrow phase and the collider contacts), and the wall time of the pair
  // projections in the solve (pbd, xpbd).
  std::size_t body_detections = 0, body_repairs = 0, body_extensions = 0;
  double broad_phase_ms = 0, pair_projection_ms = 0;
};

/// One particle-collider contact candidate of a substep (collide stage).
struct Contact {
  Index particle;
  std::uint32_t collider;  // index into Model::colliders
  Index triangle = -1;     // a mesh collider's triangle nearest y: the solve's searches start from it
  // The collider's signed distance at y, where the solve measures it (its end pose, a deforming
  // mesh's end surface): a 1-Lipschitz function of the position for the shapes and a closed
  // mesh, so the solve skips the contact while clearance - |x - y| stays above the margin
  // (collision::clear_of: no mesh search); -infinity for an open mesh shell, whose distance
  // signed by the particle's side is not continuous.
  Real clearance = -std::numeric_limits<Real>::infinity();
  // A rigid mesh collider's triangles near y (StepData::collider_nearby[nearby_first, +
  // nearby_count); none: count 0): every triangle within |d(c)| + 2 rho of their centre c
  // (nearby_center, in the collider's defined pose; rho = collision::nearby_reach), so that the
  // nearest to any x within rho of c is among them and the solve's searches there need no
  // hierarchy. c is y, or the centre of the last substep's triangles where y is within rho of
  // it (they are then kept, collision::collide).
  std::uint32_t nearby_first = 0, nearby_count = 0;
  Vec3 nearby_center = Vec3::Zero();
};

/// The collide stage's lower bound on a particle's signed distance to a closed rigid mesh
/// collider, kept between substeps (StepData::collider_clearance): at least `clearance` at `at`
/// (the collider's defined pose), so at least clearance - |x - at| at any x (1-Lipschitz). A
/// particle provably beyond the stage's reach is no candidate, and needs no search.
struct ClearanceBound {
  Vec3 at = Vec3::Zero();
  Real clearance = -std::numeric_limits<Real>::infinity();
};

/// One candidate pair of contact between simulated bodies (collide stage, scene `contact`):
/// vertex-triangle (particles p; a, b, c) or edge-edge (p0, p1; q0, q1), to be kept `distance`
/// apart (the thickness plus the primitives' radii; src/collision/body_contact.hpp).
enum class SurfaceContactKind : std::uint8_t { vertex_triangle, edge_edge };
struct SurfaceContact {
  std::array<Index, 4> particles;
  Real distance;
  SurfaceContactKind kind;
};

/// Where a collider with a scene motion is during one substep, as two rigid poses about its
/// reference point c: world = c + T + R (p - c), p in the collider's defined pose; `start` at the
/// substep's start, `end` at its end (the collide stage evaluates both). Static colliders keep
/// `moving` false and are used as defined, without a transform.
struct DeformedMesh;  // src/collision/mesh_collider.hpp
namespace collision {
struct BodyContactScratch;  // src/collision/body_contact.hpp
}
struct ColliderPose {
  bool moving = false;
  Mat3 rotation = Mat3::Identity(), start_rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero(), start_translation = Vec3::Zero();
  // A deforming mesh collider: its surface at the substep's end, refitted in place each substep
  // (made at the first step), with the vertices at the substep's start (null otherwise).
  std::shared_ptr<DeformedMesh> deformed;
};

/// Per-substep data: written by the pipeline's predict and collide stages, read by solve().
/// Sized once per model; no allocation in a step after the first.
struct StepData {
  Real h = 0;                         // substep, s
  int iterations = 10, threads = 1;   // of this step
  std::vector<Vec3> start_position;   // (n) x_n, kinematic particles included
  std::vector<Vec3> inertial_target;  // (n) y; kinematic particles: their substep target
  std::vector<Vec3> acceleration;     // (n) g + f/m of the free particles: y = x_n + h v_n' + h^2 a
  std::vector<Vec3> pin_target;       // (pins) compliant pin targets of this substep
  std::vector<Contact> contacts;      // sorted by particle, then collider
  std::vector<std::vector<Contact>> contact_parts;  // the collide stage's lists on several threads
  std::vector<Index> collider_nearby;  // the contacts' nearby triangles (Contact::nearby_first)
  // The last substep's contacts and nearby triangles, for the collide stage to keep the
  // triangles of a contact whose y is still within their reach (of the model of revision
  // clearance_revision)
  std::vector<Contact> previous_contacts;
  std::vector<Index> previous_nearby;
  std::vector<std::vector<Index>> nearby_parts;  // the same, part by part on several threads
  std::vector<Index> collider_triangle;  // (particles x colliders) each mesh's triangle nearest at the last search
  // (particles x colliders) each closed rigid mesh's distance at its last search, for the
  // model of revision clearance_revision (collision::collide)
  std::vector<ClearanceBound> collider_clearance;
  std::uint64_t clearance_revision = 0;
  std::vector<ColliderPose> collider_pose;  // (colliders) this substep's poses
  std::vector<Vec3> kinematic_start;  // (kinematic) positions at the start of the step
  std::vector<SurfaceContact> surface_contacts;  // contact between bodies: in the broad phase's order
  // The broad phase's boxes and grid, grown to the largest detection and reused (made at the
  // first step of a model with contact between bodies).
  std::shared_ptr<collision::BodyContactScratch> body_contact;
  std::uint32_t warnings = 0;         // StepWarning bits the step's solves raised (its report's)
};

class Solver {
 public:
  virtual ~Solver() = default;
  virtual std::string name() const = 0;
  /// Name of the quantity reported as `residual` in the stats.
  virtual std::string residual_name() const = 0;
  /// Checks that this solver can take the model (InputError naming `solver.name` if not) and
  /// sizes scratch and caches for it. Ends with prepared(model).
  virtual void prepare(const Model& model) = 0;
  /// One substep: on entry state.position is x_n (kinematic particles already at their targets),
  /// data holds y and the contacts; on exit state.position is x_(n+1). Velocities and time are
  /// the pipeline's.
  virtual void solve(const Model& model, const StepData& data, State& state, StepReport& report) = 0;
  /// Residuals of the last substep at `state` (diagnostics: kept out of the step, so a step's
  /// wall time is the simulation's alone).
  virtual void residuals(const Model& model, const State& state, const StepData& data, StepReport& report) = 0;
  /// How much farther than its own reach the collide stage must search for this solver (m): the
  /// energy-based solvers' contact barrier acts before contact (IncrementalPotential::contact_reach).
  virtual Real contact_reach(const Model& model) const {
    (void)model;
    return 0;
  }

  /// Whether solve() projects StepData::surface_contacts (contact between bodies, scene
  /// `contact`); the pipeline refuses a model with it for a solver that does not.
  virtual bool takes_body_contact() const { return false; }
  /// Whether solve() finds the static equilibrium of the substep's loads (newton "static"): the
  /// pipeline then starts every substep at rest and leaves the velocities zero.
  virtual bool solves_statics() const { return false; }

  /// One frame through the pipeline (taut::step) with this solver's own StepData.
  StepReport step(const Model& model, State& state, const StepOptions& options);
  /// residuals() after step(model, state, options).
  void residuals(const Model& model, const State& state, StepReport& report) { residuals(model, state, data_, report); }
  /// The StepData of the last step(model, state, options).
  const StepData& step_data() const { return data_; }
  /// Whether prepare() ran for this very model at its current revision.
  bool is_prepared_for(const Model& model) const;

 protected:
  void prepared(const Model& model);

 private:
  StepData data_;
  const Model* prepared_model_ = nullptr;
  std::uint64_t prepared_revision_ = 0;
};

/// The step pipeline: advances `state` by one frame of options.dt with `solver`. Throws
/// InputError (where "state") when the state does not fit the model.
StepReport step(Solver& solver, const Model& model, State& state, const StepOptions& options, StepData& data);

/// The substeps the next step from `state` takes: options.substeps, or where options.max_substeps
/// exceeds it, the fewest n in [substeps, max_substeps] with M / n <= substep_motion, M the
/// largest motion over the step of a particle relative to what it may meet (step_motion). `limited` (optional) is set where even max_substeps leaves M / n above it. A
/// non-finite M (a non-finite state, which the step reports) takes options.substeps.
int step_substeps(const Model& model, const State& state, const StepOptions& options, bool* limited = nullptr);

/// A bound on how far any particle moves over the next step of options.dt from `state` relative
/// to what it may meet (docs/scene-format.md#adaptive-substeps): with contact between bodies,
/// twice the largest motion of a surface particle less the surface's mean velocity and
/// acceleration; for each collider within reach of the particles' box (grown by the farthest
/// any moves), every particle's own motion ((|v| + |a| dt) dt, a kinematic one its target's
/// path) plus the collider's sweep there (its motion's path length A and rotation angle Theta
/// over the step: A + Theta (r + own motion), r from the collider's reference; a deforming
/// mesh: its vertices' longest path). 0 where nothing is within reach; non-finite where a
/// particle's motion or position is.
Real step_motion(const Model& model, const State& state, const StepOptions& options);

struct SolverInfo {
  std::string name, description;
};

/// Every registered solver name with a one-line description.
std::vector<SolverInfo> solver_list();
/// Iteration schemes a position-based solver accepts.
std::vector<std::string> scheme_list();
/// The solvers that take contact between bodies (Solver::takes_body_contact), for messages:
/// "pbd, xpbd or newton".
std::string body_contact_solvers();

/// Creates a solver by name for `model` (prepared for it). Throws InputError naming
/// `solver.name` or `solver.scheme` when unknown or when the solver cannot take the model.
std::unique_ptr<Solver> make_solver(const SolverDesc& desc, const Model& model);

}  // namespace taut
