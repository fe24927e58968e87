#pragma once
// Umbrella header of the public API.
#include <taut/checkpoint.hpp>
#include <taut/diagnostics.hpp>
#include <taut/error.hpp>
#include <taut/io.hpp>
#include <taut/model.hpp>
#include <taut/potential.hpp>
#include <taut/render.hpp>
#include <taut/scene.hpp>
#include <taut/simulation.hpp>
#include <taut/solver.hpp>
#include <taut/state.hpp>
#include <taut/types.hpp>
#include <taut/version.hpp>
#include <taut/bench.hpp>
#include <taut/compare.hpp>
