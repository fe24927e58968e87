#pragma once
// State: everything that changes during a run, structure of arrays (the "mjData" of taut):
// positions and velocities, the controls a caller may set between steps, and whatever a solver
// carries from one step to the next. Copying a State into a fresh solver and stepping on gives
// the same bits as never stopping (tests/solvers/test_pipeline.cpp).
#include <taut/types.hpp>

#include <optional>
#include <vector>

namespace taut {

struct Model;

/// Inputs of the next step, settable between steps (a script, the Python API, a mouse drag).
/// Targets are where a kinematic or pinned particle should be at the end of the next step; a
/// pin with a scene `motion` overrides its entries with the path at every substep.
struct Controls {
  /// (model.kinematic.size()) position of each kinematic (hard-pinned, inverse mass 0) particle
  /// at the end of the next step; substeps follow the straight line from where it is.
  std::vector<Vec3> kinematic_target;
  /// (model.pins.size()) target of each compliant pin, C = x - target (held over the step).
  std::vector<Vec3> pin_target;
  /// (n, or empty for none) external force on each particle, N, added to gravity in the
  /// prediction y = x + h v + h^2 (g + f / m).
  std::vector<Vec3> external_force;
};

/// What a solver carries across steps. Everything else a solver keeps is scratch or a cache
/// derived from the model (rebuilt by Solver::prepare).
struct SolverMemory {
  /// VBD's adaptive start (Chen et al. 2024, sec. 3.7): the velocity at the start of the last
  /// substep (empty before the first).
  std::vector<Vec3> previous_velocity;
  /// PBD/XPBD `chebyshev: "auto"`: the spectral radius estimated at the first substep.
  std::optional<Real> spectral_radius;
};

struct State {
  std::vector<Vec3> position;  // (n) m
  std::vector<Vec3> velocity;  // (n) m/s
  double time = 0.0;
  int frame = 0;
  Controls controls;
  SolverMemory memory;
};

/// Frame-0 state of a model: rest positions and initial velocities, controls at the model's
/// targets (pins with a `motion` at its time-0 pose).
State initial_state(const Model& model);

}  // namespace taut
