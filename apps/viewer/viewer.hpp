#pragma once
// `taut view SCENE` (docs/viewer.md): the simulation live in an OpenGL 3.3 window (GLFW) with a
// Dear ImGui panel. Built only when GLFW, OpenGL and imgui are found (apps/viewer/CMakeLists.txt);
// the CLI says so otherwise.
#include <taut/scene.hpp>
#include <taut/types.hpp>

#include <optional>
#include <stdexcept>
#include <string>

namespace taut_view {

struct ViewerOptions {
  taut::SceneDesc scene;  // loaded with the run options as overrides
  int threads = 0;        // 0: all cores
  int width = 960, height = 540;
  std::optional<int> frames;              // play this many frames, then exit (headless tests)
  std::optional<std::string> screenshot;  // with frames: the window's picture, PNG, at the end
  std::optional<std::string> record;      // record the frames that play to DIR (frame_NNNN.obj)
  struct Drag {
    taut::Index particle = 0;
    taut::Vec3 target = taut::Vec3::Zero();
  };
  std::optional<Drag> drag;  // scripted mouse drag: grab `particle` at frame 0, hold it at `target`
};

/// Opens the window and runs until it is closed (or `frames` have played). Returns the exit code.
/// Throws taut::InputError for bad options (exit 2); no display (or a failed glfwInit / GL 3.3
/// context) throws NoDisplay.
int run_viewer(const ViewerOptions& options);

struct NoDisplay : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace taut_view
