# The library in four parts, each a target (docs/architecture.md, "Targets"):
#   taut::core    scene, model, elements, solvers, collision, potential, diagnostics, the mesh
#                 readers build_model needs (OBJ, TetGen, Gmsh text): Eigen and OpenMP only
#   taut::io      frame writers (obj, ply, vtu, pc2), stats JSON, checkpoints, tetrahedralisation (Gmsh)
#   taut::render  taut render: Embree ray casting, PNG, ffmpeg
#   taut::tools   the run loop, taut compare, taut bench
# taut::taut is all four.

# Architecture flags are PRIVATE to each part: a consumer never inherits -march. The public
# headers hold Eigen types, so everything that includes them must agree on Eigen's alignment
# whatever its -march: pinned here, PUBLIC, to 64 bytes (AVX-512's; a multiple of every
# narrower ISA's, which Eigen accepts).
function(taut_library target)
  add_library(${target})
  target_include_directories(${target}
    PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
    PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${target} PRIVATE $<BUILD_INTERFACE:taut_warnings>)
  target_compile_definitions(${target} PUBLIC TAUT_VERSION="${PROJECT_VERSION}"
    EIGEN_MAX_ALIGN_BYTES=64 EIGEN_MAX_STATIC_ALIGN_BYTES=64 $<$<BOOL:${TAUT_PORTABLE_LANES}>:TAUT_PORTABLE_LANES>)
  # The kernels are branch-free lane loops (src/elements/lane_math.hpp): they vectorise only
  # with SSE4.1 or newer and without errno-setting sqrt.
  target_compile_options(${target} PRIVATE -fno-math-errno ${TAUT_MARCH_FLAG})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  taut_precompile(${target})
endfunction()

taut_library(taut_core)
add_library(taut::core ALIAS taut_core)
set_target_properties(taut_core PROPERTIES EXPORT_NAME core OUTPUT_NAME taut_core)
target_sources(taut_core PRIVATE
  scene/scene_parse.cpp
  scene/json_override.cpp
  ${PROJECT_BINARY_DIR}/generated/builtin_scenes.cpp
  model/build_model.cpp
  model/mesh_topology.cpp
  elements/tet.cpp
  collision/barrier.cpp
  collision/body_contact.cpp
  collision/contacts.cpp
  collision/mesh_collider.cpp
  solvers/registry.cpp
  solvers/step.cpp
  solvers/pbd/position_based_solver.cpp
  solvers/newton/newton_solver.cpp
  solvers/hard_constraints.cpp
  solvers/fast_projection/fast_projection_solver.cpp
  solvers/projective/projective_system.cpp
  solvers/projective/projective_solver.cpp
  solvers/quasi_newton/quasi_newton_solver.cpp
  solvers/vbd/vbd_solver.cpp
  solvers/stable_constrained/stable_constrained_solver.cpp
  io/obj.cpp
  io/tet_mesh.cpp
  io/file_util.cpp
  diagnostics.cpp
  potential.cpp
)
target_link_libraries(taut_core PUBLIC Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
# On the one source that reads it, not the whole target: a path in every object's command line
# would keep ccache from sharing objects between checkouts (worktrees, CI clones).
set_property(SOURCE scene/scene_parse.cpp APPEND PROPERTY COMPILE_DEFINITIONS TAUT_SCENE_DIR="${TAUT_SCENE_DIR}")

# Tetrahedralisation of closed surfaces with Gmsh's C API (Debian libgmsh-dev, docs/meshes.md):
# only its header at build time; libgmsh is loaded at the first tetrahedralisation (dlopen in
# io/tetrahedralize.cpp), so no program linking taut pays for its ~90 libraries at start-up.
# The tests also call Gmsh's C++ API directly (taut::gmsh, tests/CMakeLists.txt).
find_library(GMSH_LIB gmsh REQUIRED)
find_path(GMSH_INCLUDE_DIR gmshc.h REQUIRED)
add_library(taut::gmsh UNKNOWN IMPORTED GLOBAL)
set_target_properties(taut::gmsh PROPERTIES IMPORTED_LOCATION ${GMSH_LIB} INTERFACE_INCLUDE_DIRECTORIES ${GMSH_INCLUDE_DIR})

taut_library(taut_io)
add_library(taut::io ALIAS taut_io)
set_target_properties(taut_io PROPERTIES EXPORT_NAME io)
target_sources(taut_io PRIVATE
  io/frame_writer.cpp
  io/ply.cpp
  io/pc2.cpp
  io/vtu.cpp
  io/stats.cpp
  io/checkpoint.cpp
  io/tetrahedralize.cpp
)
target_link_libraries(taut_io PUBLIC taut_core PRIVATE nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
target_include_directories(taut_io PRIVATE ${GMSH_INCLUDE_DIR})

# Pictures (docs/rendering.md): Embree 3 ray casting on the CPU (Debian libembree-dev), PNG with
# libpng; videos through the ffmpeg command at run time.
find_package(embree 3 REQUIRED)
find_package(PNG REQUIRED)
taut_library(taut_render)
add_library(taut::render ALIAS taut_render)
set_target_properties(taut_render PROPERTIES EXPORT_NAME render)
target_sources(taut_render PRIVATE render/render_setup.cpp render/renderer.cpp render/image_io.cpp render/render_dir.cpp)
target_link_libraries(taut_render PUBLIC taut_io PRIVATE nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX embree PNG::PNG)

# The run loop (taut run), taut compare and the taut bench suite.
taut_library(taut_tools)
add_library(taut::tools ALIAS taut_tools)
set_target_properties(taut_tools PROPERTIES EXPORT_NAME tools)
target_sources(taut_tools PRIVATE simulation.cpp compare/compare.cpp bench/bench_suite.cpp)
target_link_libraries(taut_tools PUBLIC taut_render PRIVATE nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)

add_library(taut INTERFACE)
add_library(taut::taut ALIAS taut)
set_target_properties(taut PROPERTIES EXPORT_NAME taut)
target_link_libraries(taut INTERFACE taut_tools)
