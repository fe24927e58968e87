#pragma once
// State: what changes during a run. Structure of arrays.
#include <taut/types.hpp>

#include <vector>

namespace taut {

struct Model;

struct State {
  std::vector<Vec3> position;  // (n)
  std::vector<Vec3> velocity;  // (n)
  double time = 0.0;
  int frame = 0;
};

/// Frame-0 state of a model: rest positions and initial velocities.
State initial_state(const Model& model);

}  // namespace taut
